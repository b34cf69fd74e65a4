//! The study fits (MODEL §9): straight lines against known slopes, coverage of
//! their 95% intervals on noisy data, the χ² rule of weighted fits, the rate
//! law, Amontons' law, convergence in l0, Student's t quantiles, and the
//! errors for bad input.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use slidefric_gpu::observe::fit::{
    amontons_fit, convergence, linear_fit, mean_ci, rate_fit, student_t_975, student_t_two_sided,
};

/// Standard normal deviates by Box–Muller, from a seeded generator so every
/// run sees the same data.
struct Gauss(ChaCha8Rng);

impl Gauss {
    fn new(seed: u64) -> Self {
        Gauss(ChaCha8Rng::seed_from_u64(seed))
    }
    fn next(&mut self) -> f64 {
        // 1 − u lies in (0, 1], so the log is finite.
        let u1: f64 = 1.0 - self.0.random::<f64>();
        let u2: f64 = self.0.random::<f64>();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

fn std_dev(v: &[f64]) -> f64 {
    let m = v.iter().sum::<f64>() / v.len() as f64;
    (v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (v.len() - 1) as f64).sqrt()
}

/// The errors of a weighted fit with unit reduced χ²: se(slope)² = 1/Sxx and
/// se(intercept)² = 1/Σw + x̄²/Sxx, from the weights alone (computed here
/// independently of the crate).
fn sigma_only_errors(x: &[f64], sigma: &[f64]) -> (f64, f64) {
    let w: Vec<f64> = sigma.iter().map(|s| 1.0 / (s * s)).collect();
    let sw: f64 = w.iter().sum();
    let xm = x.iter().zip(&w).map(|(x, w)| w * x).sum::<f64>() / sw;
    let sxx: f64 = x.iter().zip(&w).map(|(x, w)| w * (x - xm).powi(2)).sum();
    ((1.0 / sxx).sqrt(), (1.0 / sw + xm * xm / sxx).sqrt())
}

#[test]
fn exact_line_is_recovered_with_zero_errors() {
    let x: Vec<f64> = (0..8).map(|i| 0.5 * i as f64 - 1.0).collect();
    let y: Vec<f64> = x.iter().map(|x| -1.25 + 3.5 * x).collect();
    let sig = vec![0.1, 0.2, 0.3, 0.1, 0.5, 1.0, 0.1, 0.2];
    for sigma in [None, Some(sig.clone())] {
        let f = linear_fit(&x, &y, sigma.as_deref()).unwrap();
        assert!((f.slope - 3.5).abs() < 1e-12, "slope {}", f.slope);
        assert!(
            (f.intercept + 1.25).abs() < 1e-12,
            "intercept {}",
            f.intercept
        );
        assert_eq!((f.n, f.dof), (8, 6));
        let r2 = f.r2.expect("r2 defined for a sloped line");
        assert!((r2 - 1.0).abs() < 1e-12, "r2 {r2}");
        assert!(f.slope_ci95[0] <= f.slope && f.slope <= f.slope_ci95[1]);
        match &sigma {
            // Without σ the errors come from the scatter alone: zero.
            None => {
                assert!(f.slope_se < 1e-12, "slope_se {}", f.slope_se);
                assert!(f.intercept_se < 1e-12, "intercept_se {}", f.intercept_se);
            }
            // With σ, χ² = 0 < 1 never shrinks the errors below the σ's.
            Some(s) => {
                let (slope_se, intercept_se) = sigma_only_errors(&x, s);
                assert!(
                    (f.slope_se / slope_se - 1.0).abs() < 1e-12,
                    "slope_se {} vs 1/√Sxx {slope_se}",
                    f.slope_se
                );
                assert!(
                    (f.intercept_se / intercept_se - 1.0).abs() < 1e-12,
                    "intercept_se {} vs {intercept_se}",
                    f.intercept_se
                );
            }
        }
    }
}

/// The χ² rule (MODEL §9): the covariance 1/Sxx is scaled by
/// max(1, χ²_red). Points much closer to the line than their σ keep the
/// σ-based errors; points scattered far more than their σ get errors
/// inflated by √χ²_red, here computed from the residuals independently.
#[test]
fn weighted_errors_scale_by_chi2_only_when_it_exceeds_one() {
    let x: Vec<f64> = (0..10).map(|i| i as f64).collect();
    let sigma: Vec<f64> = (0..10).map(|i| 0.1 + 0.02 * i as f64).collect();
    let (slope_se0, intercept_se0) = sigma_only_errors(&x, &sigma);
    let mut g = Gauss::new(11);
    let dev: Vec<f64> = (0..10).map(|_| g.next()).collect();
    for (scatter, inflated) in [(0.01, false), (10.0, true)] {
        // Residuals of `scatter` × σ about the line 1 + 2x.
        let y: Vec<f64> = (0..10)
            .map(|i| 1.0 + 2.0 * x[i] + scatter * sigma[i] * dev[i])
            .collect();
        let f = linear_fit(&x, &y, Some(&sigma)).unwrap();
        let chi2: f64 = (0..10)
            .map(|i| ((y[i] - f.intercept - f.slope * x[i]) / sigma[i]).powi(2))
            .sum();
        let chi2_red = chi2 / 8.0;
        assert_eq!(chi2_red > 1.0, inflated, "χ²_red = {chi2_red}");
        let k = if inflated { chi2_red.sqrt() } else { 1.0 };
        assert!(
            (f.slope_se / (k * slope_se0) - 1.0).abs() < 1e-10,
            "scatter {scatter}: slope_se {} vs {}",
            f.slope_se,
            k * slope_se0
        );
        assert!(
            (f.intercept_se / (k * intercept_se0) - 1.0).abs() < 1e-10,
            "scatter {scatter}: intercept_se {} vs {}",
            f.intercept_se,
            k * intercept_se0
        );
        if inflated {
            assert!(f.slope_se > 5.0 * slope_se0, "not inflated: {}", f.slope_se);
        }
    }
}

/// Over many noisy realisations the 95% interval holds the true slope about
/// 95% of the time, and the reported standard error matches the scatter of
/// the fitted slopes. Checked for ordinary and for weighted fits.
#[test]
fn noisy_line_intervals_cover_the_true_slope() {
    const SLOPE: f64 = 0.7;
    const INTERCEPT: f64 = 2.0;
    let x: Vec<f64> = (0..10).map(|i| i as f64).collect();
    // Heteroscedastic σ for the weighted case: the noise really has these σ.
    let sig_w: Vec<f64> = (0..10).map(|i| 0.05 + 0.05 * i as f64).collect();
    for weighted in [false, true] {
        let mut g = Gauss::new(if weighted { 2 } else { 1 });
        let (mut slopes, mut ses, mut covered, mut int_covered) = (vec![], vec![], 0, 0);
        for _ in 0..200 {
            let y: Vec<f64> = x
                .iter()
                .zip(&sig_w)
                .map(|(x, s)| {
                    let s = if weighted { *s } else { 0.3 };
                    INTERCEPT + SLOPE * x + s * g.next()
                })
                .collect();
            let f = linear_fit(&x, &y, weighted.then_some(&sig_w[..])).unwrap();
            slopes.push(f.slope);
            ses.push(f.slope_se);
            covered += usize::from(f.slope_ci95[0] <= SLOPE && SLOPE <= f.slope_ci95[1]);
            int_covered +=
                usize::from(f.intercept_ci95[0] <= INTERCEPT && INTERCEPT <= f.intercept_ci95[1]);
        }
        assert!(
            covered >= 180,
            "weighted = {weighted}: the slope CI covered {covered}/200"
        );
        assert!(
            int_covered >= 180,
            "weighted = {weighted}: the intercept CI covered {int_covered}/200"
        );
        let mean_se = ses.iter().sum::<f64>() / ses.len() as f64;
        let emp = std_dev(&slopes);
        assert!(
            (mean_se / emp - 1.0).abs() < 0.2,
            "weighted = {weighted}: mean slope_se {mean_se} vs empirical std {emp}"
        );
    }
}

#[test]
fn weighted_fit_down_weights_an_outlier_with_huge_sigma() {
    let x: Vec<f64> = (0..9).map(|i| i as f64).collect();
    let mut y: Vec<f64> = x.iter().map(|x| 1.0 + 2.0 * x).collect();
    let mut g = Gauss::new(3);
    for y in &mut y {
        *y += 0.01 * g.next();
    }
    y[8] += 50.0;
    let mut sigma = vec![0.01; 9];
    sigma[8] = 1e3;
    let w = linear_fit(&x, &y, Some(&sigma)).unwrap();
    let o = linear_fit(&x, &y, None).unwrap();
    assert!((w.slope - 2.0).abs() < 0.01, "weighted slope {}", w.slope);
    assert!(
        (w.intercept - 1.0).abs() < 0.03,
        "weighted intercept {}",
        w.intercept
    );
    // The same data unweighted is pulled far off: the weights matter.
    assert!((o.slope - 2.0).abs() > 1.0, "unweighted slope {}", o.slope);
}

#[test]
fn rate_fit_recovers_a_minus_b_over_three_decades() {
    // µ = 0.3 + 0.012 ln(v / 1e-3) + noise, v from 1e-4 to 1e-1.
    let v: Vec<f64> = (0..13).map(|i| 1e-4 * 10f64.powf(i as f64 / 4.0)).collect();
    let mut g = Gauss::new(4);
    let sigma = vec![0.002; v.len()];
    let mu: Vec<f64> = v
        .iter()
        .map(|v| 0.3 + 0.012 * (v / 1e-3).ln() + 0.002 * g.next())
        .collect();

    let f = rate_fit(&v, &mu, Some(&sigma), Some(1e-3)).unwrap();
    assert_eq!(f.v0, 1e-3);
    assert!(
        (f.a_minus_b - 0.012).abs() < 0.001,
        "a - b = {}",
        f.a_minus_b
    );
    assert!(
        f.a_minus_b_ci95[0] <= 0.012 && 0.012 <= f.a_minus_b_ci95[1],
        "CI {:?}",
        f.a_minus_b_ci95
    );
    assert!(f.a_minus_b_se > 0.0 && f.a_minus_b_se < 0.001);
    assert!((f.mu0 - 0.3).abs() < 0.005, "mu0 {}", f.mu0);
    assert_eq!(f.a_minus_b, f.fit.slope);

    // Default v0: the geometric mean, 10^-2.5; same slope, µ0 moved along the law.
    let d = rate_fit(&v, &mu, None, None).unwrap();
    assert!((d.v0 / 10f64.powf(-2.5) - 1.0).abs() < 1e-12, "v0 {}", d.v0);
    assert!((d.a_minus_b - f.a_minus_b).abs() < 1e-12);
    let expected_mu0 = f.mu0 + f.a_minus_b * (d.v0 / 1e-3).ln();
    assert!((d.mu0 - expected_mu0).abs() < 1e-12, "mu0 {}", d.mu0);
}

#[test]
fn amontons_fit_recovers_mu_and_f0() {
    let n: Vec<f64> = (1..=10).map(|i| 5.0 * i as f64).collect();
    let mut g = Gauss::new(5);
    let f: Vec<f64> = n.iter().map(|n| 0.42 * n + 0.8 + 0.05 * g.next()).collect();
    let a: Vec<f64> = n.iter().map(|n| 0.004 * n + 0.05).collect();
    let fit = amontons_fit(&n, &f, Some(&[0.05; 10]), Some((&a, None))).unwrap();
    let fr = fit.friction;
    assert!((fr.slope - 0.42).abs() < 0.01, "µ = {}", fr.slope);
    assert!((fr.intercept - 0.8).abs() < 0.2, "F0 = {}", fr.intercept);
    assert!(fr.slope_ci95[0] <= 0.42 && 0.42 <= fr.slope_ci95[1]);
    let ar = fit.area.expect("area fit requested");
    assert!((ar.slope - 0.004).abs() < 1e-12 && (ar.intercept - 0.05).abs() < 1e-12);

    let no_area = amontons_fit(&n, &f, None, None).unwrap();
    assert!(no_area.area.is_none());
    // An area array of the wrong length is an error, not a silent truncation.
    assert!(amontons_fit(&n, &f, None, Some((&a[..9], None))).is_err());
}

#[test]
fn convergence_uses_the_two_finest_l0_in_any_order() {
    let l0 = [0.5, 0.125, 1.0, 0.25];
    let mu = [0.40, 0.32, 0.50, 0.34];
    let c = convergence(&l0, &mu).unwrap();
    assert_eq!((c.l0_finest, c.l0_next), (0.125, 0.25));
    assert_eq!((c.mu_finest, c.mu_next), (0.32, 0.34));
    assert!((c.relative_change - 0.02 / 0.32).abs() < 1e-12);

    assert!(convergence(&[0.5], &[0.3]).is_err(), "one point");
    assert!(
        convergence(&[0.5, 0.25], &[0.3, 0.0]).is_err(),
        "µ(finest) = 0"
    );
    assert!(convergence(&[0.5, 0.25], &[0.3]).is_err(), "lengths");
    assert!(convergence(&[0.5, -0.25], &[0.3, 0.2]).is_err(), "l0 < 0");
    assert!(
        convergence(&[0.25, 0.25, 1.0], &[0.3, 0.2, 0.1]).is_err(),
        "tie"
    );
    assert!(convergence(&[0.5, 0.25], &[0.3, f64::NAN]).is_err(), "NaN");
}

#[test]
fn student_t_matches_the_table() {
    let table = [
        (1, 12.706_204_736),
        (2, 4.302_652_730),
        (3, 3.182_446_305),
        (5, 2.570_581_836),
        (10, 2.228_138_852),
        (30, 2.042_272_456),
        (100, 1.983_971_519),
        (1000, 1.962_339_081),
    ];
    for (dof, want) in table {
        let got = student_t_975(dof);
        assert!((got - want).abs() < 1e-6, "dof {dof}: {got} vs {want}");
    }
    // Across the switch to the asymptotic series and towards the normal limit.
    let (a, b) = (student_t_975(1000), student_t_975(1001));
    assert!(a > b && a - b < 1e-5, "t(1000) = {a}, t(1001) = {b}");
    assert!((student_t_975(1_000_000_000) - 1.959_963_985).abs() < 1e-8);
    assert!((student_t_975(10_000) - 1.960_201).abs() < 1e-4);
    assert!(student_t_975(0).is_infinite());
    let mut prev = f64::INFINITY;
    for dof in 1..2000 {
        let t = student_t_975(dof);
        assert!(t < prev && t > 1.959_96, "not decreasing at dof {dof}: {t}");
        prev = t;
    }
}

#[test]
fn student_t_intervals_of_any_coverage() {
    const ONE_SIGMA: f64 = 0.682_689_492_137_086;
    // Closed forms: one degree of freedom is Cauchy, P(|T| < t) = (2/π)
    // atan t; two give P(|T| < t) = t / √(2 + t²).
    for c in [0.5, ONE_SIGMA, 0.9, 0.95, 0.99] {
        let t1 = (std::f64::consts::FRAC_PI_2 * c).tan();
        let t2 = c * (2.0 / (1.0 - c * c)).sqrt();
        let (g1, g2) = (student_t_two_sided(c, 1), student_t_two_sided(c, 2));
        assert!((g1 / t1 - 1.0).abs() < 1e-12, "dof 1, {c}: {g1} vs {t1}");
        assert!((g2 / t2 - 1.0).abs() < 1e-12, "dof 2, {c}: {g2} vs {t2}");
    }
    // Tables: 68.27 % with 3 and 10 dof; 95 % as student_t_975.
    assert!((student_t_two_sided(ONE_SIGMA, 3) - 1.196_8).abs() < 1e-3);
    assert!((student_t_two_sided(ONE_SIGMA, 10) - 1.052_6).abs() < 1e-3);
    for dof in [1, 3, 7, 30, 999, 1000, 1001, 5000] {
        let (a, b) = (student_t_two_sided(0.95, dof), student_t_975(dof));
        assert!((a - b).abs() < 1e-9 * b, "dof {dof}: {a} vs {b}");
    }
    // The normal limit: ±1 holds 68.27 %, ±1.96 holds 95 %.
    assert!((student_t_two_sided(ONE_SIGMA, 1_000_000_000) - 1.0).abs() < 1e-8);
    assert!((student_t_two_sided(0.95, 1_000_000_000) - 1.959_963_985).abs() < 1e-8);
    assert!(student_t_two_sided(ONE_SIGMA, 0).is_infinite());
    assert!(student_t_two_sided(1.0, 5).is_infinite());
    assert_eq!(student_t_two_sided(0.0, 5), 0.0);
}

#[test]
fn mean_ci_of_small_samples() {
    assert!(mean_ci(&[]).is_none());
    assert!(mean_ci(&[1.0, f64::NAN]).is_none());
    let one = mean_ci(&[0.3]).unwrap();
    assert_eq!((one.n, one.mean), (1, 0.3));
    assert!(one.std.is_none() && one.sem.is_none() && one.ci95.is_none());

    let m = mean_ci(&[1.0, 2.0, 3.0, 4.0]).unwrap();
    assert_eq!(m.mean, 2.5);
    let std = (5.0f64 / 3.0).sqrt();
    assert!((m.std.unwrap() - std).abs() < 1e-12);
    assert!((m.sem.unwrap() - std / 2.0).abs() < 1e-12);
    let [lo, hi] = m.ci95.unwrap();
    let half = 3.182_446_305 * std / 2.0;
    assert!((lo - (2.5 - half)).abs() < 1e-6 && (hi - (2.5 + half)).abs() < 1e-6);
}

#[test]
fn bad_input_is_an_error() {
    let x = [0.0, 1.0, 2.0, 3.0];
    let y = [1.0, 2.0, 3.0, 4.0];
    assert!(linear_fit(&x[..2], &y[..2], None).is_err(), "n < 3");
    assert!(linear_fit(&[], &[], None).is_err(), "empty");
    assert!(linear_fit(&x, &y[..3], None).is_err(), "lengths");
    assert!(linear_fit(&[2.0; 4], &y, None).is_err(), "all x equal");
    assert!(
        linear_fit(&[1e8; 4], &y, None).is_err(),
        "all x equal, large"
    );
    assert!(
        linear_fit(&[f64::NAN, 1.0, 2.0, 3.0], &y, None).is_err(),
        "NaN x"
    );
    assert!(
        linear_fit(&x, &[1.0, f64::NAN, 3.0, 4.0], None).is_err(),
        "NaN y"
    );
    assert!(
        linear_fit(&x, &[1.0, 2.0, f64::INFINITY, 4.0], None).is_err(),
        "inf y"
    );
    assert!(
        linear_fit(&x, &y, Some(&[1.0, 0.0, 1.0, 1.0])).is_err(),
        "σ = 0"
    );
    assert!(
        linear_fit(&x, &y, Some(&[1.0, -1.0, 1.0, 1.0])).is_err(),
        "σ < 0"
    );
    assert!(
        linear_fit(&x, &y, Some(&[1.0, 1.0, 1.0])).is_err(),
        "σ length"
    );
    assert!(
        rate_fit(&[1.0, 0.0, 2.0], &[0.3, 0.3, 0.3], None, None).is_err(),
        "v = 0"
    );
    assert!(rate_fit(&[1.0, 2.0, 3.0], &[0.3, 0.3, 0.3], None, Some(0.0)).is_err());
    assert!(rate_fit(&[], &[], None, None).is_err(), "empty v");
    assert!(amontons_fit(&x, &y[..3], None, None).is_err());

    // The message names the fit, the argument and the value.
    let msg = linear_fit(&x, &y, Some(&[1.0, -1.0, 1.0, 1.0]))
        .unwrap_err()
        .to_string();
    assert!(msg.contains("sigma[1]") && msg.contains("-1"), "{msg}");

    // Constant y is a valid fit with zero slope and no r2 (not NaN).
    let f = linear_fit(&x, &[0.5; 4], None).unwrap();
    assert_eq!(f.slope, 0.0);
    assert!(f.r2.is_none());
}

#[test]
fn the_fitted_lines_standard_error_is_the_textbook_band() {
    // Unweighted: var ŷ(x) = s² (1/n + (x − x̄)²/Sxx), s² = χ²/(n − 2), a
    // band that is narrowest at x̄ (issue 12: the µ(v) fit's band).
    let x = [0.0, 1.0, 2.0, 3.0, 5.0, 8.0];
    let y = [1.1, 1.9, 3.2, 3.8, 6.1, 9.2];
    let f = slidefric_gpu::observe::fit::linear_fit(&x, &y, None).unwrap();
    let n = x.len() as f64;
    let xm = x.iter().sum::<f64>() / n;
    let sxx: f64 = x.iter().map(|v| (v - xm).powi(2)).sum();
    let chi2: f64 = x
        .iter()
        .zip(&y)
        .map(|(a, b)| (b - f.intercept - f.slope * a).powi(2))
        .sum();
    let s2 = chi2 / (n - 2.0);
    for q in [-2.0, 0.0, xm, 4.0, 10.0] {
        let want = (s2 * (1.0 / n + (q - xm).powi(2) / sxx)).sqrt();
        assert!(
            (f.se_at(q) - want).abs() < 1e-12 * want.max(1.0),
            "x = {q}: {} vs {want}",
            f.se_at(q)
        );
    }
    assert!(f.se_at(xm) < f.se_at(0.0) && f.se_at(xm) < f.se_at(8.0));
}
