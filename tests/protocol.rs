//! The laboratory protocols (issue 13, MODEL §4 [ext]): the rate-and-state
//! fitter recovers known a, b, D_c from a synthetic series made by
//! integrating seed eqs. 2.6–2.7 (an independent RK4 of a spring–slider)
//! with noise; the piston schedules of velocity steps and slide–hold–slide
//! are what the config says; with ageing on, the peak µ after a hold rises
//! with the hold time.

mod common;

use slidefric_gpu::config::{PistonSchedule, Protocol};
use slidefric_gpu::observe::protocol::{fit_rate_state, ProtocolResults};
use slidefric_gpu::study::{self, RunOptions};
use slidefric_gpu::{cpu::CpuStepper, System};

/// The law's true parameters.
const MU0: f64 = 0.6;
const A: f64 = 0.010;
const B: f64 = 0.015;
const DC: f64 = 0.5;

/// A quasi-static spring–slider under the Dieterich–Ruina law with the
/// ageing law: dµ/dt = k (V_lp − V), V = v0 exp((µ − µ0 − b ln(v0 θ/D_c))
/// / a), dθ/dt = 1 − V θ / D_c, dx/dt = V, by classical RK4 with `h`;
/// sampled every `every` steps. The load point moves at `v_lp(t)`; µ0 and
/// D_c are [`MU0`] and [`DC`].
fn spring_slider(
    (a, b): (f64, f64),
    v_lp: impl Fn(f64) -> f64,
    t_end: f64,
    h: f64,
    every: usize,
    v0: f64,
) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let k = 0.05;
    let vel = |mu: f64, th: f64| v0 * ((mu - MU0 - b * (v0 * th / DC).ln()) / a).exp();
    let f = |t: f64, y: [f64; 3]| {
        let v = vel(y[0], y[1]);
        [k * (v_lp(t) - v), 1.0 - v * y[1] / DC, v]
    };
    // Steady state at v0: θ = D_c/v0, µ = µ0.
    let mut y = [MU0, DC / v0, 0.0];
    let (mut t, mut out) = (0.0, (vec![], vec![], vec![]));
    let mut k_step = 0;
    while t < t_end {
        if k_step % every == 0 {
            out.0.push(t);
            out.1.push(y[2]);
            out.2.push(y[0]);
        }
        let k1 = f(t, y);
        let add =
            |y: [f64; 3], k: [f64; 3], s: f64| [y[0] + s * k[0], y[1] + s * k[1], y[2] + s * k[2]];
        let k2 = f(t + h / 2.0, add(y, k1, h / 2.0));
        let k3 = f(t + h / 2.0, add(y, k2, h / 2.0));
        let k4 = f(t + h, add(y, k3, h));
        for i in 0..3 {
            y[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
        t += h;
        k_step += 1;
    }
    out
}

/// Deterministic Gaussian noise (Box–Muller on a 64-bit LCG).
fn noise(n: usize, sigma: f64, seed: u64) -> Vec<f64> {
    let mut s = seed;
    let mut u = || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((s >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    };
    (0..n)
        .map(|_| sigma * (-2.0 * u().ln()).sqrt() * (2.0 * std::f64::consts::PI * u()).cos())
        .collect()
}

#[test]
fn the_rate_and_state_fitter_recovers_a_b_and_d_c_from_a_noisy_synthetic_series() {
    let v0 = 1.0;
    // Up by a decade at t = 5, back down at t = 7 (slip 5, 20, 15).
    let v_lp = |t: f64| if (5.0..7.0).contains(&t) { 10.0 } else { 1.0 };
    let (t, slip, mu) = spring_slider((A, B), v_lp, 25.0, 2e-4, 10, v0);
    let sigma = 5e-4;
    for seed in [1, 2, 3] {
        let noisy: Vec<f64> = mu
            .iter()
            .zip(noise(mu.len(), sigma, seed))
            .map(|(m, e)| m + e)
            .collect();
        let f = fit_rate_state(&t, &slip, &noisy, v0).unwrap();
        eprintln!(
            "seed {seed}: a = {:.5} ± {:.5}, b = {:.5} ± {:.5}, D_c = {:.4} ± {:.4}, µ0 = {:.5}, rms {:.2e}, blocks of {}",
            f.a,
            f.a_se.unwrap(),
            f.b,
            f.b_se.unwrap(),
            f.d_c,
            f.d_c_se.unwrap(),
            f.mu0,
            f.rms_residual,
            f.block_samples
        );
        // Stated tolerances: a and b within 5 %, D_c within 10 %, µ0 within
        // 1e-3, a − b within 1e-3; the residual at the noise level; and
        // each within 4 standard errors of the truth.
        for (name, got, want, tol, se) in [
            ("a", f.a, A, 0.05 * A, f.a_se),
            ("b", f.b, B, 0.05 * B, f.b_se),
            ("D_c", f.d_c, DC, 0.10 * DC, f.d_c_se),
            ("µ0", f.mu0, MU0, 1e-3, f.mu0_se),
            ("a − b", f.a_minus_b, A - B, 1e-3, f.a_minus_b_se),
        ] {
            let se = se.unwrap();
            assert!(
                (got - want).abs() <= tol,
                "seed {seed}: {name} = {got}, want {want} ± {tol}"
            );
            assert!(
                (got - want).abs() <= 4.0 * se + 1e-12,
                "seed {seed}: {name} = {got} ± {se}, want {want}"
            );
        }
        assert!(f.rms_residual < 2.0 * sigma && !f.d_c_at_bound);
    }
}

#[test]
fn the_fitter_tells_a_law_without_state_evolution() {
    // b = 0: µ follows ln V alone; the fit must find b ≈ 0 (D_c is then
    // undetermined), not invent a state effect.
    let v0 = 1.0;
    let v_lp = |t: f64| if (5.0..7.0).contains(&t) { 10.0 } else { 1.0 };
    let (t, slip, mu) = spring_slider((0.02, 0.0), v_lp, 25.0, 2e-4, 10, v0);
    let noisy: Vec<f64> = mu
        .iter()
        .zip(noise(mu.len(), 5e-4, 9))
        .map(|(m, e)| m + e)
        .collect();
    let f = fit_rate_state(&t, &slip, &noisy, v0).unwrap();
    eprintln!(
        "b = 0: a = {} ± {:?}, b = {} ± {:?}, D_c = {}",
        f.a, f.a_se, f.b, f.b_se, f.d_c
    );
    assert!((f.a - 0.02).abs() < 1e-3, "a = {}", f.a);
    assert!(f.b.abs() < 1e-3, "b = {} ± {:?}", f.b, f.b_se);
}

#[test]
fn a_slider_that_sticks_gives_a_reason_not_a_fit() {
    let t: Vec<f64> = (0..100).map(|i| i as f64).collect();
    // Forwards and back: no block size leaves the slip moving forwards.
    let slip: Vec<f64> = t.iter().map(|x| (x * 0.9).sin()).collect();
    let e = fit_rate_state(&t, &slip, &vec![0.1; 100], 1.0).unwrap_err();
    assert!(e.contains("slipping forwards"), "{e}");
}

/// The default config, short, with a protocol table.
fn params(extra: &str, sets: &[&str]) -> slidefric_gpu::config::Params {
    let text = format!(
        "{}\n{extra}",
        include_str!("../configs/default.toml").replace("distance = 40.0", "")
    );
    let cfg = slidefric_gpu::config::Config::from_text_with_overrides(
        &text,
        "test",
        &sets.iter().map(|s| s.to_string()).collect::<Vec<_>>(),
    )
    .unwrap();
    slidefric_gpu::config::resolve(&cfg, None).unwrap()
}

#[test]
fn velocity_steps_move_the_piston_as_configured() {
    let p = params(
        "[piston.velocity_steps]\nv = [0.4, 0.05]\nat_distance = [3.0, 7.0]\n",
        &["piston.t_a=4"],
    );
    let s = PistonSchedule::from_params(&p);
    // The ramp's travel v t_a / 2 = 0.2, then 0.1 until travel 3 (t = 32),
    // 0.4 until travel 7 (t = 42), then 0.05.
    let Some(Protocol::VelocitySteps { steps }) = &p.protocol else {
        panic!()
    };
    assert!((steps[0].t - 32.0).abs() < 1e-12 && (steps[1].t - 42.0).abs() < 1e-12);
    for (t, v, x) in [(10.0, 0.1, 0.8), (35.0, 0.4, 4.2), (50.0, 0.05, 7.4)] {
        assert!((s.velocity(t) - v).abs() < 1e-15, "v({t})");
        assert!(
            (s.travel(t) - x).abs() < 1e-12,
            "travel({t}) = {}",
            s.travel(t)
        );
        let dt = 1e-6;
        assert!(((s.travel(t + dt) - s.travel(t - dt)) / (2.0 * dt) - v).abs() < 1e-6);
    }
    // Continuous at the steps; the default run ends one more segment
    // (4 l0) after the last step.
    for st in steps {
        assert!((s.travel(st.t - 1e-9) - s.travel(st.t + 1e-9)).abs() < 1e-8);
    }
    assert!((p.travel - 11.0).abs() < 1e-3, "travel {}", p.travel);
    assert!((s.time_at_travel(5.0) - 37.0).abs() < 1e-12);
}

#[test]
fn slide_hold_slide_stops_the_piston_for_each_hold() {
    let p = params(
        "[piston.slide_hold_slide]\nholds = [3.0, 30.0]\nslide = 1.0\n",
        &["piston.t_a=4"],
    );
    let s = PistonSchedule::from_params(&p);
    let Some(Protocol::SlideHoldSlide { holds, .. }) = &p.protocol else {
        panic!()
    };
    // Ramp to t = 4 (travel 0.2), slide 1 l0 (10 t0), hold 3, slide 1, hold 30, slide 1.
    assert_eq!(
        holds.iter().map(|h| (h.t, h.duration)).collect::<Vec<_>>(),
        vec![(14.0, 3.0), (27.0, 30.0)]
    );
    for (t, v, x) in [
        (10.0, 0.1, 0.8),
        (15.0, 0.0, 1.2),
        (20.0, 0.1, 1.5),
        (40.0, 0.0, 2.2),
        (60.0, 0.1, 2.5),
    ] {
        assert_eq!(s.velocity(t), v, "v({t})");
        assert!(
            (s.travel(t) - x).abs() < 1e-12,
            "travel({t}) = {}",
            s.travel(t)
        );
    }
    assert!((p.travel - 3.2).abs() < 1e-3 && (p.total_time - 67.0).abs() < 1e-2);
    // The first time at a hold's travel is the hold's start.
    assert_eq!(s.time_at_travel(1.2), 14.0);
}

#[test]
fn check_prints_the_schedule() {
    let o = common::bin()
        .args([
            "check",
            "configs/default.toml",
            "--set",
            "piston.slide_hold_slide.holds=[2.0, 20.0]",
            "--set",
            "run.distance=20",
        ])
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        out.contains("piston schedule")
            && out.contains("hold of 2.0000 t0")
            && out.contains("hold of 20.0000 t0"),
        "{out}"
    );
}

#[test]
fn with_ageing_the_peak_after_a_hold_rises_with_the_hold_time() {
    // Strong, fast ageing so that holds of 1 … 100 t0 differ; a stiff
    // enough load that the reload's peak is the static friction.
    let p = params(
        "[piston.slide_hold_slide]\nholds = [1.0, 10.0, 100.0]\n[adhesion]\nbreak_length = 0.01\nbeta = 0.5\ntau_c = 1.0\n",
        &["piston.t_a=2", "slider.x=16", "slider.y=4", "run.sample_interval=0.05"],
    );
    let sys = System::new(p).unwrap();
    let st = study::start_state(&sys);
    let mut cpu = CpuStepper::<f64>::new(&sys, &st);
    let o = study::run(&sys, &mut cpu, &RunOptions::default()).unwrap();
    let Some(ProtocolResults::SlideHoldSlide { holds, healing, .. }) = &o.results.protocol else {
        panic!("{:?}", o.results.protocol)
    };
    let peaks: Vec<f64> = holds.iter().map(|h| h.mu_peak.unwrap()).collect();
    eprintln!("peaks {peaks:?}, healing {healing:?}");
    assert!(
        peaks.windows(2).all(|w| w[1] > w[0]),
        "peak µ_s after holds of 1, 10, 100: {peaks:?}"
    );
    let h = healing.as_ref().unwrap();
    assert!(h.rate_per_decade > 0.0 && h.n == 3);
}
