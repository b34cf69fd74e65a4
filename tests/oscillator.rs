//! A pair of spheres joined by one spring (MODEL §2, §5): frequency with and
//! without damping, critical damping, and the euler-trapezoid energy growth.

mod common;

use slidefric_gpu::config::Scheme;
use slidefric_gpu::cpu::CpuStepper;

const K: f64 = 100.0;
const STRETCH: f64 = 0.01;

/// Two spheres (X = 2, Y = 1) with gravity off and the piston far away,
/// stretched by 2·STRETCH·… and released at rest. Returns the spring
/// extension after each step.
fn pair(q: f64, scheme: Scheme, dt: f64, steps: usize) -> Vec<f64> {
    let mut p = common::params(&format!(
        "[slider]\nx = 2\ny = 1\n[material]\nk1 = {K}\nq = {q}\n[base]\njitter = 0.0\n"
    ));
    p.g = 0.0;
    p.scheme = scheme;
    p.dt = dt;
    let (sys, _) = common::stepper(p, None);
    let mut st = sys.initial_state();
    st[0][0] = -STRETCH;
    st[1][0] = STRETCH;
    let mut s = CpuStepper::<f64>::new(&sys, &st);
    (0..steps)
        .map(|_| {
            s.step_once(-100.0, false);
            let r = s.state_raw();
            1.0 + r[1][0] - r[0][0] - 1.0
        })
        .collect()
}

/// Mean period from upward zero crossings (linear interpolation).
fn period(ext: &[f64], dt: f64) -> f64 {
    let mut crossings = Vec::new();
    for k in 1..ext.len() {
        if ext[k - 1] < 0.0 && ext[k] >= 0.0 {
            let frac = -ext[k - 1] / (ext[k] - ext[k - 1]);
            crossings.push((k as f64 - 1.0 + frac) * dt);
        }
    }
    assert!(crossings.len() >= 3, "too few oscillations");
    (crossings[crossings.len() - 1] - crossings[0]) / (crossings.len() - 1) as f64
}

/// MODEL §2 for the pair's relative coordinate (reduced mass m/2):
/// ω² = k/µ − η²/(4µ²) = 2k − η², η = 2 q √k.
fn expected_period(q: f64) -> f64 {
    let eta = 2.0 * q * K.sqrt();
    2.0 * std::f64::consts::PI / (2.0 * K - eta * eta).sqrt()
}

#[test]
fn undamped_pair_oscillates_at_the_model_frequency() {
    let dt = 1e-4;
    let ext = pair(0.0, Scheme::VelocityVerlet, dt, 30_000);
    let (t, want) = (period(&ext, dt), expected_period(0.0));
    assert!((t / want - 1.0).abs() < 1e-3, "period {t} vs {want}");
}

#[test]
fn damped_pair_oscillates_at_the_model_frequency() {
    let dt = 1e-4;
    // q = 0.1 gives ζ = 0.14: several oscillations before the motion dies.
    let ext = pair(0.1, Scheme::VelocityVerlet, dt, 30_000);
    let (t, want) = (period(&ext, dt), expected_period(0.1));
    assert!((t / want - 1.0).abs() < 2e-3, "period {t} vs {want}");
    // The undamped period is measurably shorter, so the check has teeth.
    assert!(t / expected_period(0.0) > 1.005);
    // Amplitude decay between maxima ≈ exp(−ζ ω_n T_d), ζ = q √2.
    let eth = pair(0.1, Scheme::EulerTrapezoid, 1e-4, 30_000);
    let t2 = period(&eth, 1e-4);
    assert!(
        (t2 / want - 1.0).abs() < 2e-3,
        "euler-trapezoid period {t2} vs {want}"
    );
}

#[test]
fn critical_damping_gives_no_overshoot_and_underdamping_the_right_one() {
    // q = 1: ζ = √2 for the pair, so the extension never changes sign.
    let ext = pair(1.0, Scheme::VelocityVerlet, 1e-4, 20_000);
    let min = ext.iter().copied().fold(f64::INFINITY, f64::min);
    assert!(min > 0.0, "q = 1 overshoots: min extension {min}");
    // q = 0.5: ζ = 1/√2, first overshoot exp(−π ζ/√(1−ζ²)) = e^−π of the
    // initial 2·STRETCH.
    let ext = pair(0.5, Scheme::VelocityVerlet, 1e-4, 20_000);
    let min = ext.iter().copied().fold(f64::INFINITY, f64::min);
    let want = -2.0 * STRETCH * (-std::f64::consts::PI).exp();
    assert!((min / want - 1.0).abs() < 0.02, "overshoot {min} vs {want}");
}

#[test]
fn euler_trapezoid_energy_grows_as_model_section_5_says() {
    // MODEL §5: each step multiplies an undamped oscillator's energy by
    // ≈ 1 + ω²dt²/2 (exactly, the determinant of the step map).
    let omega = (2.0 * K).sqrt();
    let dt = 0.04 / omega;
    let per = (2.0 * std::f64::consts::PI / omega / dt).round() as usize;
    let n_periods = 12;
    let ext = pair(0.0, Scheme::EulerTrapezoid, dt, per * n_periods);
    // Energy ∝ amplitude²: compare the mean of ext² over the first and the
    // last period.
    let ms = |a: &[f64]| a.iter().map(|x| x * x).sum::<f64>() / a.len() as f64;
    let first = ms(&ext[..per]);
    let last = ms(&ext[per * (n_periods - 1)..]);
    let steps = (per * (n_periods - 1)) as f64;
    let measured = (last / first).ln() / steps;
    let want = (1.0 + omega * omega * dt * dt / 2.0).ln();
    assert!(
        (measured / want - 1.0).abs() < 0.03,
        "growth per step {measured:e} vs {want:e}"
    );
    // Velocity Verlet does not grow.
    let vv = pair(0.0, Scheme::VelocityVerlet, dt, per * n_periods);
    let g = (ms(&vv[per * (n_periods - 1)..]) / ms(&vv[..per])).ln() / steps;
    assert!(g.abs() < 0.05 * want, "velocity verlet grows: {g:e}");
}
