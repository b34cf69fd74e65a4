//! Fits for the studies of MODEL §9: straight lines with their uncertainties,
//! means with confidence intervals, the steady-state rate law, Amontons' law and
//! a resolution-convergence measure.
//!
//! # Straight line ([`linear_fit`])
//!
//! `y = intercept + slope · x` by least squares with weights `w_i = 1/σ_i²`
//! (`w_i = 1` without σ). With the weighted means `x̄ = Σ w x / Σ w`,
//! `ȳ = Σ w y / Σ w` and `Sxx = Σ w (x − x̄)²`, `Sxy = Σ w (x − x̄)(y − ȳ)`:
//!
//! ```text
//! slope = Sxy / Sxx,            intercept = ȳ − slope · x̄
//! s²    = Σ w r² / (n − 2)      (r = y − intercept − slope · x)
//! se(slope)²     = s² / Sxx
//! se(intercept)² = s² (1 / Σ w + x̄² / Sxx)
//! ci95 = value ± t_{0.975}(n − 2) · se
//! ```
//!
//! Without σ, `s²` is the residual variance (ordinary least squares). With σ the
//! covariance `1/Sxx` of the weighted fit is **scaled by max(1, χ²_red)**
//! (`s² = max(1, χ² / (n − 2))`): when the points scatter about the line more
//! than their σ say, the scatter sets the size of the errors (the σ, standard
//! errors of a few replicas, are themselves uncertain, and what they miss shows
//! as χ²_red > 1); when they scatter less, the σ set it, since a small χ² from a
//! few points is chance and no reason to trust the line more than its points.
//! The interval keeps the t quantile of `n − 2` degrees of freedom either way
//! (conservative when χ²_red < 1).
//!
//! `r2 = 1 − Σ w r² / Σ w (y − ȳ)²`, absent when all y are equal.
//!
//! # Mean ([`mean_ci`])
//!
//! Sample mean, standard deviation with `n − 1`, `sem = std / √n`, and
//! `mean ± t_{0.975}(n − 1) · sem`.
//!
//! # Rate law ([`rate_fit`])
//!
//! The steady-state law `µ_ss = µ0 + (a − b) ln(v / v0)` (seed eq. 2.8, MODEL §9)
//! is a straight line in `ln(v / v0)`: `a − b` is its slope and `µ0` its
//! intercept, the friction at `v0`. `v0` defaults to the geometric mean of the
//! velocities, which centres `ln(v / v0)` so `µ0` and `a − b` are uncorrelated.
//!
//! # Amontons' law ([`amontons_fit`])
//!
//! `F = µ N + F0` (MODEL §9, µ(N) study): the slope is µ and the intercept the
//! load-independent part F0 (zero for pure Amontons friction; adhesion, MODEL §7,
//! makes it positive). The real contact area `A_r(N)` is fitted the same way.
//!
//! # Convergence in l0 ([`convergence`])
//!
//! For an l0 resolution sweep (MODEL §9), the relative change between the two
//! finest resolutions, `|µ(l0_finest) − µ(l0_next)| / |µ(l0_finest)|`.
//!
//! Bad input (too few points, mismatched lengths, non-finite values, all x
//! equal, σ ≤ 0) is an [`Error::Config`] whose key names the fit and the
//! argument, never a panic, and no result holds a NaN.

use crate::error::{Error, Result};
use serde::Serialize;

/// A straight-line fit `y = intercept + slope · x` with standard errors and
/// 95% confidence intervals (see the module docs for the formulas).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LinearFit {
    /// Number of points.
    pub n: usize,
    pub slope: f64,
    pub intercept: f64,
    pub slope_se: f64,
    pub intercept_se: f64,
    /// `slope ± t_{0.975}(dof) · slope_se`.
    pub slope_ci95: [f64; 2],
    /// `intercept ± t_{0.975}(dof) · intercept_se`.
    pub intercept_ci95: [f64; 2],
    /// Coefficient of determination (weighted when σ are given); `None` when
    /// all y are equal.
    pub r2: Option<f64>,
    /// Degrees of freedom, `n − 2`.
    pub dof: usize,
    /// Covariance of intercept and slope, −x̄ s²/Sxx: with the standard
    /// errors, the fitted line's band (not written to JSON).
    #[serde(skip)]
    pub cov: f64,
}

impl LinearFit {
    /// Standard error of the fitted line at x.
    pub fn se_at(&self, x: f64) -> f64 {
        (self.intercept_se.powi(2) + x * x * self.slope_se.powi(2) + 2.0 * x * self.cov)
            .max(0.0)
            .sqrt()
    }
}

/// Mean of a sample with its spread and a 95% confidence interval.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MeanCi {
    pub n: usize,
    pub mean: f64,
    /// Sample standard deviation (divisor `n − 1`); `None` for one value.
    pub std: Option<f64>,
    /// Standard error of the mean, `std / √n`; `None` for one value.
    pub sem: Option<f64>,
    /// `mean ± t_{0.975}(n − 1) · sem`; `None` for one value.
    pub ci95: Option<[f64; 2]>,
}

/// The steady-state rate law `µ_ss = µ0 + (a − b) ln(v / v0)` (seed eq. 2.8).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RateFit {
    /// Friction at the reference velocity `v0` (the intercept).
    pub mu0: f64,
    /// `a − b`, the slope of µ against `ln(v / v0)`; negative is
    /// velocity-weakening.
    pub a_minus_b: f64,
    pub a_minus_b_se: f64,
    pub a_minus_b_ci95: [f64; 2],
    /// Reference velocity, in the unit of the input velocities.
    pub v0: f64,
    /// The underlying fit of µ against `x = ln(v / v0)`.
    pub fit: LinearFit,
}

/// Amontons' law for a load sweep.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct AmontonsFit {
    /// `F = µ N + F0`: slope = µ, intercept = F0.
    pub friction: LinearFit,
    /// `A_r(N)` as a straight line, when the areas were given.
    pub area: Option<LinearFit>,
}

/// Relative change of µ between the two finest resolutions of an l0 sweep.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Convergence {
    pub l0_finest: f64,
    pub l0_next: f64,
    pub mu_finest: f64,
    pub mu_next: f64,
    /// `|mu_finest − mu_next| / |mu_finest|`.
    pub relative_change: f64,
}

/// The error for bad fit input: the key names the fit and the argument.
fn bad(
    key: &str,
    value: impl std::fmt::Display,
    allowed: &str,
    reason: impl Into<String>,
) -> Error {
    Error::config(key, value, allowed, reason)
}

fn check_len(fit: &str, arg: &str, len: usize, expected: usize) -> Result<()> {
    if len == expected {
        Ok(())
    } else {
        Err(bad(
            &format!("{fit}: {arg}"),
            format!("{len} values"),
            &format!("{expected} values, one per x"),
            "the input arrays have different lengths",
        ))
    }
}

fn check_finite(fit: &str, arg: &str, values: &[f64]) -> Result<()> {
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(i) => Err(bad(
            &format!("{fit}: {arg}[{i}]"),
            values[i],
            "a finite number",
            "a point is NaN or infinite",
        )),
    }
}

fn check_positive(fit: &str, arg: &str, values: &[f64]) -> Result<()> {
    match values.iter().position(|v| !(v.is_finite() && *v > 0.0)) {
        None => Ok(()),
        Some(i) => Err(bad(
            &format!("{fit}: {arg}[{i}]"),
            values[i],
            "> 0 and finite",
            format!("{arg} must be positive"),
        )),
    }
}

/// Least-squares straight line through `(x, y)`, weighted by `1/σ²` when
/// `sigma` is given (then the standard errors are scaled by max(1, χ²_red);
/// see the module docs).
///
/// Errors for fewer than 3 points, arrays of different lengths, a NaN or
/// infinite value, all x equal, or a σ that is not positive.
pub fn linear_fit(x: &[f64], y: &[f64], sigma: Option<&[f64]>) -> Result<LinearFit> {
    linear_fit_named("linear_fit", x, y, sigma)
}

fn linear_fit_named(fit: &str, x: &[f64], y: &[f64], sigma: Option<&[f64]>) -> Result<LinearFit> {
    let n = x.len();
    check_len(fit, "y", y.len(), n)?;
    if n < 3 {
        return Err(bad(
            &format!("{fit}: points"),
            n,
            ">= 3",
            "a line with uncertainties needs at least 3 points (2 leave no degrees of freedom)",
        ));
    }
    check_finite(fit, "x", x)?;
    check_finite(fit, "y", y)?;
    if let Some(s) = sigma {
        check_len(fit, "sigma", s.len(), n)?;
        check_positive(fit, "sigma", s)?;
    }
    let weight = |i: usize| sigma.map_or(1.0, |s| 1.0 / (s[i] * s[i]));

    let (x_min, x_max) = x
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
            (lo.min(v), hi.max(v))
        });
    // Differences at rounding level are not a spread of x: the slope would be
    // noise divided by noise.
    let x_scale = x_min.abs().max(x_max.abs());
    if x_max - x_min <= 8.0 * f64::EPSILON * x_scale {
        return Err(bad(
            &format!("{fit}: x"),
            x_min,
            "at least two different x values",
            "all x are equal, so the slope is undefined",
        ));
    }

    let mut sw = 0.0;
    let mut swx = 0.0;
    let mut swy = 0.0;
    for i in 0..n {
        let w = weight(i);
        sw += w;
        swx += w * x[i];
        swy += w * y[i];
    }
    let xm = swx / sw;
    let ym = swy / sw;
    let mut sxx = 0.0;
    let mut sxy = 0.0;
    let mut syy = 0.0;
    for i in 0..n {
        let w = weight(i);
        let dx = x[i] - xm;
        let dy = y[i] - ym;
        sxx += w * dx * dx;
        sxy += w * dx * dy;
        syy += w * dy * dy;
    }
    let slope = sxy / sxx;
    let intercept = ym - slope * xm;
    let chi2: f64 = (0..n)
        .map(|i| {
            let r = y[i] - intercept - slope * x[i];
            weight(i) * r * r
        })
        .sum();
    let dof = n - 2;
    // With σ the errors are 1/Sxx times max(1, χ²_red): a scatter larger
    // than the σ say inflates them, a smaller one never shrinks them.
    let s2 = match sigma {
        None => chi2 / dof as f64,
        Some(_) => (chi2 / dof as f64).max(1.0),
    };
    let slope_se = (s2 / sxx).sqrt();
    let intercept_se = (s2 * (1.0 / sw + xm * xm / sxx)).sqrt();
    let t = student_t_975(dof);
    let r2 = (syy > 0.0).then(|| (1.0 - chi2 / syy).clamp(0.0, 1.0));

    let out = LinearFit {
        n,
        slope,
        intercept,
        slope_se,
        intercept_se,
        slope_ci95: [slope - t * slope_se, slope + t * slope_se],
        intercept_ci95: [intercept - t * intercept_se, intercept + t * intercept_se],
        r2,
        dof,
        cov: -xm * s2 / sxx,
    };
    let all_finite = [slope, intercept, slope_se, intercept_se]
        .iter()
        .chain(&out.slope_ci95)
        .chain(&out.intercept_ci95)
        .all(|v| v.is_finite());
    if all_finite {
        Ok(out)
    } else {
        // Only reachable through overflow (values or weights near f64::MAX).
        Err(bad(
            &format!("{fit}: input"),
            format!("x in [{x_min:e}, {x_max:e}]"),
            "magnitudes whose squares fit in f64",
            "the sums overflowed; rescale the data",
        ))
    }
}

/// The 97.5% quantile of Student's t distribution with `dof` degrees of
/// freedom: the half-width factor of a two-sided 95% interval (12.706 for 1,
/// 2.228 for 10, → 1.960).
///
/// Up to 1000 degrees of freedom it inverts the exact closed-form CDF for
/// integer dof (Abramowitz & Stegun 26.7.3–4) by bisection on
/// `θ = atan(t/√dof)`, to machine precision; above that it uses the
/// Cornish–Fisher expansion in 1/dof (A&S 26.7.5), whose error there is below
/// 1e-12. `dof = 0` has no quantile and returns `f64::INFINITY`.
pub fn student_t_975(dof: usize) -> f64 {
    const Z_975: f64 = 1.959_963_984_540_054;
    t_quantile(0.95, Z_975, dof)
}

/// The half-width factor of a two-sided interval of Student's t with `dof`
/// degrees of freedom that holds the value with probability `coverage`:
/// `P(|T| < t) = coverage` (1.837 for 68.27 % and one degree of freedom,
/// 12.706 for 95 %; → the normal quantile for many).
///
/// Exact as [`student_t_975`] up to 1000 degrees of freedom, Cornish–Fisher
/// above. `dof = 0`, or a coverage not in (0, 1), returns `f64::INFINITY` (0
/// for a coverage of 0 or less).
pub fn student_t_two_sided(coverage: f64, dof: usize) -> f64 {
    if coverage.is_nan() || coverage >= 1.0 {
        return f64::INFINITY;
    }
    if coverage <= 0.0 {
        return 0.0;
    }
    t_quantile(coverage, normal_two_sided(coverage), dof)
}

/// The z with `P(|Z| < z) = coverage` for a standard normal Z, by bisection
/// on erf(z/√2).
fn normal_two_sided(coverage: f64) -> f64 {
    let (mut lo, mut hi) = (0.0_f64, 40.0_f64);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if erf(mid / std::f64::consts::SQRT_2) < coverage {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// erf(x) for x ≥ 0 by the series of positive terms
/// `(2x/√π) e^(−x²) Σ (2x²)^k / (1·3·…·(2k + 1))` (A&S 7.1.6), no
/// cancellation; 1 beyond x = 6, where 1 − erf is below 2e-17.
fn erf(x: f64) -> f64 {
    if x >= 6.0 {
        return 1.0;
    }
    let (mut term, mut sum) = (1.0, 1.0);
    let x2 = 2.0 * x * x;
    let mut k = 0.0;
    while term > 1e-17 * sum {
        k += 1.0;
        term *= x2 / (2.0 * k + 1.0);
        sum += term;
    }
    2.0 * x / std::f64::consts::PI.sqrt() * (-x * x).exp() * sum
}

/// `P(|T| < t) = coverage` for Student's t, `z` the normal quantile of the
/// same coverage (for the expansion above 1000 degrees of freedom).
fn t_quantile(coverage: f64, z: f64, dof: usize) -> f64 {
    match dof {
        0 => f64::INFINITY,
        1..=1000 => {
            // P(|T| < t) as a function of θ is increasing on (0, π/2).
            let (mut lo, mut hi) = (0.0_f64, std::f64::consts::FRAC_PI_2);
            for _ in 0..200 {
                let mid = 0.5 * (lo + hi);
                if mid <= lo || mid >= hi {
                    break;
                }
                if t_two_sided_prob(mid, dof) < coverage {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            (dof as f64).sqrt() * (0.5 * (lo + hi)).tan()
        }
        _ => {
            let z2 = z * z;
            let g1 = (z2 + 1.0) * z / 4.0;
            let g2 = ((5.0 * z2 + 16.0) * z2 + 3.0) * z / 96.0;
            let g3 = (((3.0 * z2 + 19.0) * z2 + 17.0) * z2 - 15.0) * z / 384.0;
            let g4 =
                ((((79.0 * z2 + 776.0) * z2 + 1482.0) * z2 - 1920.0) * z2 - 945.0) * z / 92160.0;
            let u = 1.0 / dof as f64;
            z + u * (g1 + u * (g2 + u * (g3 + u * g4)))
        }
    }
}

/// `P(|T| < √dof · tan θ)` for Student's t with integer `dof ≥ 1`
/// (A&S 26.7.3 for odd dof, 26.7.4 for even dof).
fn t_two_sided_prob(theta: f64, dof: usize) -> f64 {
    let (s, c) = theta.sin_cos();
    let c2 = c * c;
    if dof % 2 == 1 {
        // (2/π) [θ + sin θ (cos θ + (2/3) cos³θ + … + (2·4…(ν−3))/(3·5…(ν−2)) cos^(ν−2)θ)]
        let mut sum = 0.0;
        if dof > 1 {
            let mut term = c;
            sum = term;
            for j in 1..=(dof - 3) / 2 {
                term *= c2 * (2 * j) as f64 / (2 * j + 1) as f64;
                sum += term;
            }
        }
        std::f64::consts::FRAC_2_PI * (theta + s * sum)
    } else {
        // sin θ [1 + (1/2) cos²θ + (1·3)/(2·4) cos⁴θ + … + (1·3…(ν−3))/(2·4…(ν−2)) cos^(ν−2)θ]
        let mut term = 1.0;
        let mut sum = 1.0;
        for j in 1..=(dof - 2) / 2 {
            term *= c2 * (2 * j - 1) as f64 / (2 * j) as f64;
            sum += term;
        }
        s * sum
    }
}

/// Mean, standard deviation, standard error and 95% interval of `values`.
/// `None` when there are no values or one of them is NaN or infinite; for a
/// single value only the mean is given.
pub fn mean_ci(values: &[f64]) -> Option<MeanCi> {
    let n = values.len();
    if n == 0 || values.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let m = super::MeanStd::of_independent(values);
    let mean = m.mean?;
    let (Some(std), Some(sem)) = (m.std, m.sem) else {
        return Some(MeanCi {
            n,
            mean,
            std: None,
            sem: None,
            ci95: None,
        });
    };
    let half = student_t_975(n - 1) * sem;
    let finite = mean.is_finite() && std.is_finite();
    finite.then_some(MeanCi {
        n,
        mean,
        std: Some(std),
        sem: Some(sem),
        ci95: Some([mean - half, mean + half]),
    })
}

/// Fits `µ = µ0 + (a − b) ln(v / v0)` (seed eq. 2.8) to friction against
/// velocity, weighted by `1/σ²` when `sigma` (the standard errors of µ) is
/// given. `v0` defaults to the geometric mean of `v`.
///
/// Errors as [`linear_fit`], and for a velocity or `v0` that is not positive.
pub fn rate_fit(v: &[f64], mu: &[f64], sigma: Option<&[f64]>, v0: Option<f64>) -> Result<RateFit> {
    const FIT: &str = "rate_fit";
    check_positive(FIT, "v", v)?;
    if v.is_empty() {
        return Err(bad(
            &format!("{FIT}: points"),
            0,
            ">= 3",
            "no velocities given",
        ));
    }
    let v0 = match v0 {
        Some(v0) if v0.is_finite() && v0 > 0.0 => v0,
        Some(v0) => {
            return Err(bad(
                &format!("{FIT}: v0"),
                v0,
                "> 0 and finite",
                "the reference velocity must be positive",
            ))
        }
        None => (v.iter().map(|v| v.ln()).sum::<f64>() / v.len() as f64).exp(),
    };
    let x: Vec<f64> = v.iter().map(|v| (v / v0).ln()).collect();
    let fit = linear_fit_named(FIT, &x, mu, sigma)?;
    Ok(RateFit {
        mu0: fit.intercept,
        a_minus_b: fit.slope,
        a_minus_b_se: fit.slope_se,
        a_minus_b_ci95: fit.slope_ci95,
        v0,
        fit,
    })
}

/// Fits Amontons' law `F = µ N + F0` to the friction force against the
/// normal load `n` (weighted by `1/f_sigma²` when given), and, when `area`
/// gives `(A_r, σ of A_r)` at the same loads, `A_r(N)` as a straight line.
///
/// Errors as [`linear_fit`], for either fit.
pub fn amontons_fit(
    n: &[f64],
    f: &[f64],
    f_sigma: Option<&[f64]>,
    area: Option<(&[f64], Option<&[f64]>)>,
) -> Result<AmontonsFit> {
    let friction = linear_fit_named("amontons_fit (friction)", n, f, f_sigma)?;
    let area = match area {
        Some((a, a_sigma)) => Some(linear_fit_named("amontons_fit (area)", n, a, a_sigma)?),
        None => None,
    };
    Ok(AmontonsFit { friction, area })
}

/// The relative change of µ between the two smallest `l0` of a resolution
/// sweep (input in any order).
///
/// Errors for fewer than 2 points, arrays of different lengths, a NaN or
/// infinite value, an `l0` that is not positive, two finest `l0` that are
/// equal, or `µ(finest) = 0`.
pub fn convergence(l0: &[f64], mu: &[f64]) -> Result<Convergence> {
    const FIT: &str = "convergence";
    check_len(FIT, "mu", mu.len(), l0.len())?;
    if l0.len() < 2 {
        return Err(bad(
            &format!("{FIT}: points"),
            l0.len(),
            ">= 2",
            "a change needs two resolutions",
        ));
    }
    check_positive(FIT, "l0", l0)?;
    check_finite(FIT, "mu", mu)?;
    let mut order: Vec<usize> = (0..l0.len()).collect();
    order.sort_by(|&a, &b| l0[a].total_cmp(&l0[b]));
    let (i, j) = (order[0], order[1]);
    if l0[i] == l0[j] {
        return Err(bad(
            &format!("{FIT}: l0"),
            l0[i],
            "distinct values for the two finest resolutions",
            "the two finest runs have the same l0; average replicas first",
        ));
    }
    if mu[i] == 0.0 {
        return Err(bad(
            &format!("{FIT}: mu"),
            mu[i],
            "non-zero",
            "µ at the finest l0 is zero, so a relative change is undefined",
        ));
    }
    Ok(Convergence {
        l0_finest: l0[i],
        l0_next: l0[j],
        mu_finest: mu[i],
        mu_next: mu[j],
        relative_change: (mu[i] - mu[j]).abs() / mu[i].abs(),
    })
}
