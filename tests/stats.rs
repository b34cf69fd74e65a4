//! The blocking standard error (observe::stats, Flyvbjerg–Petersen with
//! Jonsson's lag-one test) against AR(1) series whose error of the mean is
//! known in closed form, and the refusal of a series too short to plateau.

use slidefric_gpu::observe::{MeanStd, Stats};

/// Gaussian AR(1) x_i = φ x_{i−1} + e_i, var(e) = 1, started in its
/// stationary law (Box–Muller on a 64-bit LCG).
fn ar1(n: usize, phi: f64, seed: u64) -> Vec<f64> {
    let mut s = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    let mut u = || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((s >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    };
    let mut g = || (-2.0 * u().ln()).sqrt() * (2.0 * std::f64::consts::PI * u()).cos();
    let mut x = g() / (1.0 - phi * phi).sqrt();
    (0..n)
        .map(|_| {
            x = phi * x + g();
            x
        })
        .collect()
}

/// The exact standard error of the mean of n samples of a stationary AR(1)
/// with unit innovations: var = γ0/n² · [n (1+φ)/(1−φ) − 2φ(1−φⁿ)/(1−φ)²].
fn exact_sem(n: usize, phi: f64) -> f64 {
    let g0 = 1.0 / (1.0 - phi * phi);
    let nf = n as f64;
    let s = nf * (1.0 + phi) / (1.0 - phi)
        - 2.0 * phi * (1.0 - phi.powi(n as i32)) / (1.0 - phi).powi(2);
    (g0 * s).sqrt() / nf
}

#[test]
fn the_blocking_error_of_an_ar1_mean_is_the_exact_one_within_20_percent() {
    let n = 1 << 16;
    for &phi in &[0.0, 0.5, 0.9, 0.97] {
        for seed in 1..=4 {
            let xs = ar1(n, phi, seed);
            let m = MeanStd::of(&xs);
            let exact = exact_sem(n, phi);
            let sem = m.sem.expect("a plateau on 65536 samples");
            let naive = m.std.unwrap() / (n as f64).sqrt();
            eprintln!(
                "φ = {phi}: blocked sem {sem:.3e}, exact {exact:.3e} ({:+.1} %), naive {naive:.3e}, block {} samples, n_eff {:.0}",
                100.0 * (sem / exact - 1.0),
                m.block_samples.unwrap(),
                m.n_eff.unwrap()
            );
            assert!(
                (sem / exact - 1.0).abs() < 0.2,
                "φ = {phi}, seed {seed}: sem {sem} against the exact {exact}"
            );
            // The effective count is what the correlation time implies.
            let n_eff = n as f64 * (1.0 - phi) / (1.0 + phi);
            assert!(
                (m.n_eff.unwrap() / n_eff - 1.0).abs() < 0.45,
                "n_eff {:?} vs {n_eff}",
                m.n_eff
            );
        }
    }
}

#[test]
fn a_series_too_short_for_a_plateau_has_no_standard_error_and_says_why() {
    // 200 samples with a correlation time of ~200: no level is uncorrelated
    // while it still has 16 blocks.
    let xs = ar1(200, 0.995, 3);
    let m = MeanStd::of(&xs);
    assert!(m.mean.is_some() && m.std.is_some());
    assert_eq!(m.sem, None, "{m:?}");
    assert!(m.note.as_deref().unwrap().contains("too few"), "{m:?}");
    // White noise of the same length does plateau at once.
    let w = MeanStd::of(&ar1(200, 0.0, 3));
    assert_eq!(w.block_samples, Some(1), "{w:?}");
}

#[test]
fn streaming_and_slices_agree_and_survive_serialisation() {
    let xs = ar1(5000, 0.8, 9);
    let mut s = Stats::default();
    for (i, &x) in xs.iter().enumerate() {
        s.push(x);
        if i == 2500 {
            // A checkpoint in the middle reads back to the same state.
            let j = serde_json::to_string(&s).unwrap();
            s = serde_json::from_str(&j).unwrap();
        }
    }
    assert_eq!(s.summary(), MeanStd::of(&xs));
    let mean = xs.iter().sum::<f64>() / xs.len() as f64;
    assert!((s.summary().mean.unwrap() - mean).abs() < 1e-12);
    // A large offset changes nothing but the mean (the sums are shifted).
    let shifted: Vec<f64> = xs.iter().map(|x| x + 1e6).collect();
    let b = MeanStd::of(&shifted);
    let a = s.summary();
    assert!((b.sem.unwrap() / a.sem.unwrap() - 1.0).abs() < 1e-6);
    assert_eq!(a.block_samples, b.block_samples);
}

#[test]
fn independent_values_get_std_over_root_n() {
    let m = MeanStd::of_independent(&[1.0, 2.0, 3.0, 4.0]);
    let std = (5.0f64 / 3.0).sqrt();
    assert!((m.sem.unwrap() - std / 2.0).abs() < 1e-12);
    assert_eq!(MeanStd::of_independent(&[1.0]).sem, None);
}
