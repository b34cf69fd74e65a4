//! Base topographies (MODEL §6): seeded, reproducible, with the asked shape.

mod common;

use slidefric_gpu::config::{BaseParams, Distribution, TopographyParams};
use slidefric_gpu::model::Base;

fn base(t: TopographyParams, seed: u64, n: u32) -> Base {
    Base::build(&BaseParams {
        jitter: 0.3,
        seed,
        j_min: -8,
        length: n,
        topography: t,
    })
    .unwrap()
}

#[test]
fn same_seed_same_base_bit_for_bit() {
    for t in [
        TopographyParams::Flat,
        TopographyParams::Random {
            rms: 0.2,
            distribution: Distribution::Gaussian,
        },
        TopographyParams::SelfAffine {
            rms: 0.2,
            hurst: 0.7,
            min_wavelength: 2.0,
        },
    ] {
        let (a, b, c) = (
            base(t.clone(), 5, 500),
            base(t.clone(), 5, 500),
            base(t, 6, 500),
        );
        assert_eq!(a, b);
        assert_ne!(a.dx, c.dx);
    }
}

#[test]
fn jitter_is_uniform_within_bounds() {
    let b = base(TopographyParams::Flat, 1, 20_000);
    assert!(b.dx.iter().all(|d| d.abs() <= 0.3));
    let mean = b.dx.iter().sum::<f64>() / b.len() as f64;
    let var = b.dx.iter().map(|d| d * d).sum::<f64>() / b.len() as f64;
    assert!(mean.abs() < 0.01);
    assert!(
        (var / (0.09 / 3.0) - 1.0).abs() < 0.03,
        "uniform ±a has variance a²/3"
    );
    assert!(b.z.iter().all(|&z| z == 0.0));
}

#[test]
fn sine_follows_its_formula() {
    let b = base(
        TopographyParams::Sine {
            amplitude: 0.4,
            wavelength: 10.0,
        },
        1,
        100,
    );
    for (k, z) in b.z.iter().enumerate() {
        let j = (k as i64 - 8) as f64;
        assert!((z - 0.4 * (2.0 * std::f64::consts::PI * j / 10.0).sin()).abs() < 1e-12);
    }
}

#[test]
fn random_heights_have_the_asked_rms() {
    for d in [Distribution::Uniform, Distribution::Gaussian] {
        let b = base(
            TopographyParams::Random {
                rms: 0.15,
                distribution: d,
            },
            3,
            20_000,
        );
        assert!(
            (b.rms_height() / 0.15 - 1.0).abs() < 0.03,
            "{d:?}: rms {}",
            b.rms_height()
        );
    }
    // Gaussian heights: fourth moment 3 σ⁴; uniform: 1.8 σ⁴.
    let kurt = |b: &Base| {
        let s2 = b.z.iter().map(|z| z * z).sum::<f64>() / b.len() as f64;
        b.z.iter().map(|z| z.powi(4)).sum::<f64>() / b.len() as f64 / (s2 * s2)
    };
    let g = base(
        TopographyParams::Random {
            rms: 0.1,
            distribution: Distribution::Gaussian,
        },
        3,
        50_000,
    );
    let u = base(
        TopographyParams::Random {
            rms: 0.1,
            distribution: Distribution::Uniform,
        },
        3,
        50_000,
    );
    assert!((kurt(&g) - 3.0).abs() < 0.15 && (kurt(&u) - 1.8).abs() < 0.05);
}

#[test]
fn self_affine_has_the_rms_and_the_hurst_scaling() {
    let h = 0.8;
    let b = base(
        TopographyParams::SelfAffine {
            rms: 0.3,
            hurst: h,
            min_wavelength: 2.0,
        },
        9,
        1 << 14,
    );
    assert!((b.rms_height() / 0.3 - 1.0).abs() < 1e-9);
    // Height-difference correlation ⟨(z(x+r) − z(x))²⟩ ∝ r^(2H) at small r.
    let c = |r: usize| {
        b.z.windows(r + 1)
            .map(|w| (w[r] - w[0]).powi(2))
            .sum::<f64>()
            / (b.len() - r) as f64
    };
    let slope = (c(32) / c(4)).ln() / 8f64.ln();
    assert!(
        (slope - 2.0 * h).abs() < 0.2,
        "2H = {slope}, want {}",
        2.0 * h
    );
}

#[test]
fn heights_from_a_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("h.csv");
    let n = 300;
    let text: String = std::iter::once("height\n".to_string())
        .chain((0..n).map(|k| format!("{}\n", 0.001 * k as f64)))
        .collect();
    std::fs::write(&path, text).unwrap();
    let toml = format!(
        "{}\n[base.topography]\nkind = \"file\"\npath = \"{}\"\n",
        common::SMALL,
        path.display()
    );
    let p = common::params(&toml);
    let b = Base::build(&p.base).unwrap();
    assert_eq!(b.z[10], 0.01);
    // Too short a file names the count it needs.
    std::fs::write(&path, "0.1\n0.2\n").unwrap();
    let e = common::error_of(&toml, &[]);
    assert!(
        e.contains("base.topography.path") && e.contains("2 heights"),
        "{e}"
    );
}
