//! The laboratory protocols (issue 13, MODEL §4 [ext]): the rate-and-state
//! fitter recovers known a, b, D_c from a synthetic series made by
//! integrating seed eqs. 2.6–2.7 (an independent RK4 of a spring–slider)
//! with noise, under the ageing and the slip law; its standard errors and
//! the healing rate's intervals cover the truth as often as they say on
//! correlated noise with ringing (issue 21); implausible fits are flagged;
//! the piston schedules of velocity steps and slide–hold–slide are what the
//! config says; with ageing on, the peak µ after a hold rises with the hold
//! time.

mod common;

use slidefric_gpu::config::{Hold, PistonSchedule, Protocol, VelocityStep};
use slidefric_gpu::observe::protocol::{
    analyse, fit_rate_state, fit_rate_state_law, rate_state_response, ProtocolResults, StateLaw,
    Trace,
};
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
/// D_c are [`MU0`] and [`DC`], k = 0.05.
fn spring_slider(
    (a, b): (f64, f64),
    v_lp: impl Fn(f64) -> f64,
    t_end: f64,
    h: f64,
    every: usize,
    v0: f64,
) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    spring_slider_law(
        StateLaw::Ageing,
        (a, b, DC),
        0.05,
        v_lp,
        t_end,
        h,
        every,
        v0,
    )
}

/// [`spring_slider`] with the state law, D_c and stiffness k (µ per unit
/// slip) given: the slip law is dθ/dt = −(V θ / D_c) ln(V θ / D_c).
#[allow(clippy::too_many_arguments)]
fn spring_slider_law(
    law: StateLaw,
    (a, b, d_c): (f64, f64, f64),
    k: f64,
    v_lp: impl Fn(f64) -> f64,
    t_end: f64,
    h: f64,
    every: usize,
    v0: f64,
) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let vel = |mu: f64, th: f64| v0 * ((mu - MU0 - b * (v0 * th / d_c).ln()) / a).exp();
    let f = |t: f64, y: [f64; 3]| {
        let v = vel(y[0], y[1]);
        let omega = v * y[1] / d_c;
        let dth = match law {
            StateLaw::Ageing => 1.0 - omega,
            StateLaw::Slip => -omega * omega.ln(),
        };
        [k * (v_lp(t) - v), dth, v]
    };
    // Steady state at v0: θ = D_c/v0, µ = µ0.
    let mut y = [MU0, d_c / v0, 0.0];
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

/// AR(1) noise of marginal standard deviation `sigma` whose correlation
/// falls as exp(−lag / tau) (tau in samples): e_i = φ e_(i−1) + √(1 − φ²)
/// w_i, φ = exp(−1/tau), w white of the same σ, e_0 = w_0 (stationary).
fn ar1_noise(n: usize, sigma: f64, tau: f64, seed: u64) -> Vec<f64> {
    let phi = (-1.0 / tau).exp();
    let c = (1.0 - phi * phi).sqrt();
    let w = noise(n, sigma, seed);
    let mut e = w[0];
    let mut out = Vec::with_capacity(n);
    out.push(e);
    for wi in &w[1..] {
        e = phi * e + c * wi;
        out.push(e);
    }
    out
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
        assert!(f.valid && f.law == StateLaw::Ageing, "{:?}", f.flags);
    }
}

/// The curve mu_slip.png draws (issue 22 item 7) is the fitted law's own
/// response to the load point's velocities: at a step ×10 it jumps by
/// a ln 10 at once, reaches (a − b) ln 10 long after, and in between
/// follows the closed form of each law at constant V: ageing, v0 θ/D_c =
/// v0/V + (1 − v0/V) e^(−s/D_c) after slip s; slip law, ψ decays as
/// e^(−s/D_c) towards ln(v0/V).
#[test]
fn the_drawn_model_curve_is_the_laws_response_to_the_steps() {
    let v0 = 1.0;
    let v_lp = |t: f64| if (5.0..7.0).contains(&t) { 10.0 } else { 1.0 };
    let (t, slip, mu) = spring_slider((A, B), v_lp, 25.0, 2e-4, 10, v0);
    for law in [StateLaw::Ageing, StateLaw::Slip] {
        let f = fit_rate_state_law(&t, &slip, &mu, v0, law, None).unwrap();
        // Before the step, the step twice, D_c of slip after it, long after.
        let after = 5.0 + f.d_c / 10.0;
        let times = [4.0, 5.0, 5.0, after, 6.999];
        let v = [1.0, 1.0, 10.0, 10.0, 10.0];
        let m = rate_state_response(&f, &times, &v);
        let ln10 = 10f64.ln();
        let close = |got: f64, want: f64, what: &str| {
            assert!((got - want).abs() < 1e-9, "{law:?} {what}: {got} vs {want}");
        };
        close(m[0], f.mu0, "steady before the step");
        close(m[1], f.mu0, "at the step, before it");
        close(m[2] - m[1], f.a * ln10, "the jump a ln 10");
        let psi = match law {
            StateLaw::Ageing => (0.1 + 0.9 * (-1.0f64).exp()).ln(),
            StateLaw::Slip => -ln10 * (1.0 - (-1.0f64).exp()),
        };
        close(
            m[3],
            f.mu0 + f.a * ln10 + f.b * psi,
            "D_c of slip after the step",
        );
        // 2 t0 at V = 10 is 20 l0 of slip: steady to e^(−20/D_c).
        assert!(20.0 / f.d_c > 30.0, "D_c = {}", f.d_c);
        close(m[4] - m[0], (f.a - f.b) * ln10, "steady after the step");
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
    assert!(h.rate_per_decade > 0.0 && h.n == 3 && h.valid);
    assert!(h.rate_ci68[0] < h.rate_per_decade && h.rate_per_decade < h.rate_ci68[1]);
    // One degree of freedom: the 95 % interval is 12.7 standard errors wide
    // each side, the 68 % one 1.84.
    let half = |[lo, hi]: [f64; 2]| 0.5 * (hi - lo) / h.rate_se;
    assert!((half(h.rate_ci95) - 12.706).abs() < 1e-2 && (half(h.rate_ci68) - 1.837).abs() < 1e-2);
}

/// The velocity steps of the coverage tests, a laboratory ladder 1 → 3 →
/// 10 → 3 → 1 (RSF notes): (t, v_before, v_after); the series ends at
/// [`LADDER_END`], sampled every 2e-3 (10 000 samples; the evolution after
/// the step to 10 spans 25 samples, after the last step 250).
const LADDER: [(f64, f64, f64); 4] = [
    (5.0, 1.0, 3.0),
    (7.0, 3.0, 10.0),
    (8.0, 10.0, 3.0),
    (10.0, 3.0, 1.0),
];
const LADDER_END: f64 = 20.0;

fn ladder_v(t: f64) -> f64 {
    LADDER.iter().rev().find(|s| t >= s.0).map_or(1.0, |s| s.2)
}

/// The ringing's period, in samples: a few tens, like a block ringing on
/// its loading spring; it decays as exp(−x / (2 period)), to 5 % after six
/// periods.
const RING_PERIOD: f64 = 30.0;

/// µ with the noise of the coverage tests: AR(1) noise of σ = 5e-4 and
/// correlation `tau` samples, plus after each step a decaying oscillation
/// whose rms amplitude is the step's direct effect a |ln(v_after /
/// v_before)| (Gaussian cosine and sine amplitudes drawn per step and
/// seed: the ringing's phase and size vary from run to run).
fn noisy_ladder(t: &[f64], mu: &[f64], tau: f64, seed: u64) -> Vec<f64> {
    let dt = t[1] - t[0];
    let e = ar1_noise(t.len(), 5e-4, tau, seed);
    let z = noise(
        2 * LADDER.len(),
        std::f64::consts::FRAC_1_SQRT_2,
        seed ^ 0x9e37_79b9_7f4a_7c15,
    );
    (0..t.len())
        .map(|i| {
            let mut ring = 0.0;
            for (k, &(ts, vb, va)) in LADDER.iter().enumerate() {
                if t[i] > ts {
                    let x = (t[i] - ts) / dt;
                    let w = std::f64::consts::TAU * x / RING_PERIOD;
                    ring += A
                        * (va / vb).ln().abs()
                        * (-x / (2.0 * RING_PERIOD)).exp()
                        * (z[2 * k] * w.cos() + z[2 * k + 1] * w.sin());
                }
            }
            mu[i] + e[i] + ring
        })
        .collect()
}

/// Noise seeds per coverage case. With 20, the 55–80 % window is ± 1.2
/// binomial standard deviations wide around 68 %, so exact 1σ intervals
/// would fail it about one time in five per parameter (and exact 2σ ones the
/// ≥ 90 % bar one time in sixteen); with 100 the window is −2.9 to +2.6
/// standard deviations, so a failure says the errors are wrong. The first 20
/// seeds' figures are printed too.
const SEEDS: u64 = 100;

/// Counts of |estimate − truth| ≤ k × reported interval half-width, k = 1
/// and 2, over the seeds, for (a, b, D_c).
#[derive(Default)]
struct Covered {
    n: usize,
    one: [usize; 3],
    two: [usize; 3],
}

impl Covered {
    fn add(&mut self, est: [(f64, Option<f64>); 3], truth: [f64; 3]) {
        self.n += 1;
        for k in 0..3 {
            let (v, se) = est[k];
            let d = (v - truth[k]).abs();
            // A missing error covers nothing.
            let se = se.unwrap_or(0.0);
            self.one[k] += usize::from(d <= se);
            self.two[k] += usize::from(d <= 2.0 * se);
        }
    }
    fn pct(count: usize, n: usize) -> f64 {
        100.0 * count as f64 / n as f64
    }
    fn describe(&self) -> String {
        ["a", "b", "D_c"]
            .iter()
            .enumerate()
            .map(|(k, name)| {
                format!(
                    "{name} 1σ {:.0} % 2σ {:.0} %",
                    Self::pct(self.one[k], self.n),
                    Self::pct(self.two[k], self.n)
                )
            })
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// Fits `SEEDS` noisy realisations of the ladder generated under `law` with
/// AR(1) correlation `tau` and ringing, with the same law, and checks that
/// ± 1 se covers the true a, b and D_c in 55–80 % of them and ± 2 se in
/// ≥ 90 %.
fn rate_state_coverage(name: &str, law: StateLaw, tau: f64, base_seed: u64) {
    let (t, slip, mu) =
        spring_slider_law(law, (A, B, DC), 0.05, ladder_v, LADDER_END, 2e-4, 10, 1.0);
    let truth = [A, B, DC];
    let (mut all, mut first) = (Covered::default(), Covered::default());
    let mut flagged = 0;
    // (a, b) per seed and the correlation of a and b each fit reports.
    let (mut ab, mut r_ab) = (vec![], vec![]);
    for seed in 1..=SEEDS {
        let y = noisy_ladder(&t, &mu, tau, base_seed + seed);
        let f = fit_rate_state_law(&t, &slip, &y, 1.0, law, Some(LADDER[3].0)).unwrap();
        assert_eq!(f.law, law);
        let lab = f.lab.as_ref().unwrap();
        let want = if law == StateLaw::Ageing {
            "Dieterich (ageing)"
        } else {
            "Ruina (slip)"
        };
        assert_eq!((lab.law.as_str(), lab.state_variables), (want, 1));
        let [lo, hi] = lab.d_c_1sigma.unwrap();
        assert!((lo * hi).sqrt() - f.d_c < 1e-9 * f.d_c && lo < f.d_c && f.d_c < hi);
        let c = lab.correlation.unwrap();
        for (p, row) in c.iter().enumerate() {
            assert!((row[p] - 1.0).abs() < 1e-12);
            for (q, &x) in row.iter().enumerate() {
                assert!(x == c[q][p] && x.abs() <= 1.0 + 1e-12);
            }
        }
        ab.push((f.a, f.b));
        r_ab.push(c[1][2]);
        flagged += usize::from(!f.valid);
        let est = [(f.a, f.a_se), (f.b, f.b_se), (f.d_c, f.d_c_se)];
        all.add(est, truth);
        if seed <= 20 {
            first.add(est, truth);
        }
        if seed == 1 {
            eprintln!(
                "{name}, seed 1: a = {:.5} ± {:.5}, b = {:.5} ± {:.5}, D_c = {:.4} ± {:.4}, τ = {:.2}, window {}",
                f.a,
                f.a_se.unwrap(),
                f.b,
                f.b_se.unwrap(),
                f.d_c,
                f.d_c_se.unwrap(),
                f.residual_tau,
                f.error_window
            );
        }
    }
    eprintln!(
        "coverage, {name}: {} seeds: {}; first 20 seeds: {}; {flagged} fit(s) flagged",
        all.n,
        all.describe(),
        first.describe()
    );
    // The reported correlation of a and b against their correlation over
    // the noise seeds.
    let n = ab.len() as f64;
    let (ma, mb) = (
        ab.iter().map(|x| x.0).sum::<f64>() / n,
        ab.iter().map(|x| x.1).sum::<f64>() / n,
    );
    let cov = |f: &dyn Fn(&(f64, f64)) -> f64| ab.iter().map(f).sum::<f64>() / (n - 1.0);
    let sample = cov(&|x| (x.0 - ma) * (x.1 - mb))
        / (cov(&|x| (x.0 - ma).powi(2)) * cov(&|x| (x.1 - mb).powi(2))).sqrt();
    let reported = r_ab.iter().sum::<f64>() / n;
    eprintln!("{name}: corr(a, b) over the seeds {sample:.3}, reported {reported:.3}");
    assert!(
        (sample - reported).abs() < 0.03,
        "{name}: corr(a, b) {sample:.3} over the seeds, {reported:.3} reported"
    );
    for (k, param) in ["a", "b", "D_c"].iter().enumerate() {
        let (one, two) = (
            Covered::pct(all.one[k], all.n),
            Covered::pct(all.two[k], all.n),
        );
        assert!(
            (55.0..=80.0).contains(&one),
            "{name}: ± 1 se covers the true {param} in {one:.0} % of {} seeds, not 55–80 %",
            all.n
        );
        assert!(
            two >= 90.0,
            "{name}: ± 2 se covers the true {param} in {two:.0} % of {} seeds, not ≥ 90 %",
            all.n
        );
    }
}

#[test]
fn rate_state_errors_cover_the_truth_on_ar1_noise_of_1_sample_with_ringing() {
    rate_state_coverage(
        "ageing law, AR(1) τ = 1 sample + ringing",
        StateLaw::Ageing,
        1.0,
        0,
    );
}

#[test]
fn rate_state_errors_cover_the_truth_on_ar1_noise_of_5_samples_with_ringing() {
    rate_state_coverage(
        "ageing law, AR(1) τ = 5 samples + ringing",
        StateLaw::Ageing,
        5.0,
        1000,
    );
}

#[test]
fn rate_state_errors_cover_the_truth_on_ar1_noise_of_the_ringing_period() {
    rate_state_coverage(
        "ageing law, AR(1) τ = 30 samples (the ringing period) + ringing",
        StateLaw::Ageing,
        RING_PERIOD,
        2000,
    );
}

#[test]
fn slip_law_errors_cover_the_truth_on_correlated_noise_with_ringing() {
    rate_state_coverage(
        "slip law, AR(1) τ = 5 samples + ringing",
        StateLaw::Slip,
        5.0,
        3000,
    );
}

/// The velocity-step analysis of a run reports both laws: on a series made
/// with the slip law, `rate_state_slip` (the slip law's fit) recovers a, b
/// and D_c and fits better than `rate_state` (the ageing law's); both are
/// labelled and carry `valid` and `flags` in the JSON.
#[test]
fn velocity_steps_report_the_ageing_and_the_slip_law_fits() {
    let (t, slip, mu) = spring_slider_law(
        StateLaw::Slip,
        (A, B, DC),
        0.05,
        ladder_v,
        LADDER_END,
        2e-4,
        10,
        1.0,
    );
    let y: Vec<f64> = mu
        .iter()
        .zip(noise(mu.len(), 5e-4, 77))
        .map(|(m, e)| m + e)
        .collect();
    let steps = LADDER
        .iter()
        .map(|&(ts, vb, va)| VelocityStep {
            t: ts,
            travel: slip[t.partition_point(|&x| x < ts)],
            v_before: vb,
            v: va,
        })
        .collect();
    let trace = Trace {
        t: t.clone(),
        slip,
        mu: y,
    };
    let r = analyse(&Protocol::VelocitySteps { steps }, &trace, 0.0, LADDER_END);
    let ProtocolResults::VelocitySteps {
        rate_state,
        rate_state_slip,
        ..
    } = &r
    else {
        panic!("{r:?}")
    };
    let (ageing, slip_fit) = (
        rate_state.as_ref().unwrap(),
        rate_state_slip.as_ref().unwrap(),
    );
    eprintln!(
        "slip-law series: slip law a = {:.5}, b = {:.5}, D_c = {:.4}, rms {:.3e}; ageing law a = {:.5}, b = {:.5}, D_c = {:.4}, rms {:.3e}",
        slip_fit.a, slip_fit.b, slip_fit.d_c, slip_fit.rms_residual, ageing.a, ageing.b, ageing.d_c, ageing.rms_residual
    );
    assert_eq!(
        (ageing.law, slip_fit.law),
        (StateLaw::Ageing, StateLaw::Slip)
    );
    assert!(slip_fit.valid, "{:?}", slip_fit.flags);
    for (name, got, want, se) in [
        ("a", slip_fit.a, A, slip_fit.a_se),
        ("b", slip_fit.b, B, slip_fit.b_se),
        ("D_c", slip_fit.d_c, DC, slip_fit.d_c_se),
    ] {
        assert!(
            (got / want - 1.0).abs() < 0.05 && (got - want).abs() <= 4.0 * se.unwrap(),
            "slip law {name} = {got} ± {se:?}, want {want}"
        );
    }
    assert!(
        slip_fit.rms_residual < ageing.rms_residual,
        "the right law fits better: {} vs {}",
        slip_fit.rms_residual,
        ageing.rms_residual
    );
    let j = serde_json::to_value(&r).unwrap();
    assert_eq!(j["rate_state"]["law"], "ageing");
    assert_eq!(j["rate_state_slip"]["law"], "slip");
    assert_eq!(j["rate_state_slip"]["valid"], true);
    assert!(j["rate_state_slip"]["flags"].as_array().unwrap().is_empty());
    assert!(j["rate_state"]["residual_tau"].as_f64().unwrap() >= 1.0);
    let back: ProtocolResults = serde_json::from_value(j).unwrap();
    assert_eq!(back, r);
}

/// A kinematic series (no spring): the slip rate imposed, `v0` until
/// `v[0].0` and `v[k].1` from `v[k].0` on, θ by the ageing law's exact
/// solution at constant V from steady state at v0, µ = µ0 + a ln(V/v0) +
/// b ln(v0 θ/D_c), plus noise of σ 1e-5; sampled every `dt` to `t_end`.
fn imposed(
    (a, b, d_c): (f64, f64, f64),
    v0: f64,
    v: &[(f64, f64)],
    dt: f64,
    t_end: f64,
) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let n = (t_end / dt).round() as usize;
    let speed = |t: f64| v.iter().rev().find(|s| t >= s.0 - 1e-9).map_or(v0, |s| s.1);
    let (mut th, mut x) = (d_c / v0, 0.0);
    let (mut ts, mut xs, mut mus) = (vec![], vec![], vec![]);
    for i in 0..n {
        let t = i as f64 * dt;
        let vi = speed(t);
        ts.push(t);
        xs.push(x);
        mus.push(MU0 + a * (vi / v0).ln() + b * (v0 * th / d_c).ln());
        let ss = d_c / vi;
        th = ss + (th - ss) * (-vi * dt / d_c).exp();
        x += vi * dt;
    }
    let e = noise(n, 1e-5, 5);
    let mus = mus.iter().zip(e).map(|(m, e)| m + e).collect();
    (ts, xs, mus)
}

#[test]
fn a_negative_direct_effect_is_flagged() {
    let (t, slip, mu) = imposed(
        (-0.005, 0.01, 0.5),
        1.0,
        &[(5.0, 10.0), (10.0, 1.0)],
        0.01,
        25.0,
    );
    let f = fit_rate_state(&t, &slip, &mu, 1.0).unwrap();
    eprintln!("a < 0: a = {}, valid {}, flags {:?}", f.a, f.valid, f.flags);
    assert!(f.a < 0.0 && !f.valid);
    assert!(
        f.flags
            .iter()
            .any(|s| s.starts_with("a = -") && s.contains("≤ 0") && s.contains("wrong sign")),
        "{:?}",
        f.flags
    );
}

#[test]
fn a_d_c_shorter_than_two_samples_slip_is_flagged() {
    // V = 10 but for a stretch at 1: the median slip per sample is 0.5, so
    // two samples' slip is 1.0, and D_c = 0.01 relaxes within a sample even
    // at V = 1 (slip 0.05 per sample). The fit lands near the resolution of
    // the slow stretch (or the search's lower end, 10⁻³ × the slip 282).
    let (t, slip, mu) = imposed(
        (0.01, 0.015, 0.01),
        10.0,
        &[(5.0, 1.0), (7.0, 10.0)],
        0.05,
        30.0,
    );
    let f = fit_rate_state(&t, &slip, &mu, 10.0).unwrap();
    eprintln!(
        "D_c ≪ a sample: D_c = {}, valid {}, flags {:?}",
        f.d_c, f.valid, f.flags
    );
    assert!(f.d_c < 1.0 && !f.valid);
    assert!(
        f.flags.iter().any(|s| s.starts_with("D_c = ")
            && s.contains("is shorter than two fitted points' slip (2 × 5.0000e-1")
            && s.contains("not resolved")),
        "{:?}",
        f.flags
    );
}

#[test]
fn a_d_c_longer_than_the_slip_after_the_last_step_is_flagged() {
    // D_c = 0.5, and the series ends 0.3 after the last step (at V = 1).
    let (t, slip, mu) = imposed(
        (0.01, 0.015, 0.5),
        1.0,
        &[(5.0, 10.0), (10.0, 1.0)],
        0.002,
        10.3,
    );
    let f = fit_rate_state_law(&t, &slip, &mu, 1.0, StateLaw::Ageing, Some(10.0)).unwrap();
    eprintln!("short tail: D_c = {}, flags {:?}", f.d_c, f.flags);
    assert!(!f.valid);
    assert!(
        f.flags
            .iter()
            .any(|s| s.contains("longer than the slip after the last velocity step")),
        "{:?}",
        f.flags
    );
    // Without the step's time the reference is the whole range's slip,
    // which D_c is well inside.
    let g = fit_rate_state(&t, &slip, &mu, 1.0).unwrap();
    assert!(g.valid, "{:?}", g.flags);
}

/// A slide–hold–slide on the spring–slider (ageing law, D_c = 0.05, k =
/// 0.5, so the holds of 2 … 200 are 40 … 4000 × D_c/V and µ_s is close to
/// linear in log t_h): slides of 10 at V = 1 before, between and after the
/// holds. Returns the protocol, the trace and its end.
fn slide_hold_slide_series() -> (Protocol, Trace, f64) {
    let slide = 10.0;
    let mut holds = Vec::new();
    let mut t0 = slide;
    for (k, d) in [2.0, 6.0, 20.0, 60.0, 200.0].into_iter().enumerate() {
        holds.push(Hold {
            t: t0,
            travel: slide * (k + 1) as f64,
            duration: d,
        });
        t0 += d + slide;
    }
    let end = t0;
    let hs = holds.clone();
    let v_lp = move |t: f64| {
        if hs.iter().any(|h| t >= h.t && t < h.t + h.duration) {
            0.0
        } else {
            1.0
        }
    };
    let (t, slip, mu) = spring_slider_law(
        StateLaw::Ageing,
        (A, B, 0.05),
        0.5,
        v_lp,
        end,
        1e-3,
        10,
        1.0,
    );
    (
        Protocol::SlideHoldSlide { slide, holds },
        Trace { t, slip, mu },
        end,
    )
}

fn healing_of(p: &Protocol, tr: &Trace, end: f64) -> slidefric_gpu::observe::protocol::Healing {
    match analyse(p, tr, 0.0, end) {
        ProtocolResults::SlideHoldSlide { healing, .. } => healing.expect("a healing fit"),
        r => panic!("{r:?}"),
    }
}

/// Seeds for the healing rate's coverage (each analysis takes about a
/// millisecond): at 200 the binomial noise of a coverage is ± 3.3 %.
const HEALING_SEEDS: u64 = 200;

/// The healing rate's intervals, through the analysis a run uses
/// (`analyse` with a slide–hold–slide): over noise seeds, `rate_ci68`
/// covers the true rate in 55–80 % of them and `rate_ci95` in ≥ 90 %, where
/// ± 1 and ± 2 standard errors cover far less with 3 degrees of freedom.
/// The true rate is that of the line through the noise-free series' peaks
/// (the quantity the fit estimates: µ_s is not exactly linear in log t_h).
#[test]
fn healing_rate_intervals_cover_the_truth() {
    let (p, tr, end) = slide_hold_slide_series();
    let truth = healing_of(&p, &tr, end);
    assert!(truth.valid && truth.n == 5 && truth.dof == 3, "{truth:?}");
    let x = truth.rate_per_decade;
    let (mut ci68, mut ci95, mut se1, mut se2) = (0, 0, 0, 0);
    let mut first = (0, 0);
    for seed in 1..=HEALING_SEEDS {
        let noisy = Trace {
            mu: tr
                .mu
                .iter()
                .zip(noise(tr.mu.len(), 2e-3, 5000 + seed))
                .map(|(m, e)| m + e)
                .collect(),
            ..tr.clone()
        };
        let h = healing_of(&p, &noisy, end);
        let inside = |[lo, hi]: [f64; 2]| usize::from(lo <= x && x <= hi);
        ci68 += inside(h.rate_ci68);
        ci95 += inside(h.rate_ci95);
        let d = (h.rate_per_decade - x).abs();
        se1 += usize::from(d <= h.rate_se);
        se2 += usize::from(d <= 2.0 * h.rate_se);
        if seed == 20 {
            first = (ci68, ci95);
        }
    }
    let pct = |c: usize| 100.0 * c as f64 / HEALING_SEEDS as f64;
    eprintln!(
        "coverage, healing rate ({} per decade, 5 holds, 3 dof): {HEALING_SEEDS} seeds: rate_ci68 {:.0} %, rate_ci95 {:.0} % (± 1 se {:.0} %, ± 2 se {:.0} %); first 20 seeds: rate_ci68 {} %, rate_ci95 {} %",
        x,
        pct(ci68),
        pct(ci95),
        pct(se1),
        pct(se2),
        5 * first.0,
        5 * first.1
    );
    assert!(
        (55.0..=80.0).contains(&pct(ci68)),
        "rate_ci68 covers the true healing rate in {:.0} %",
        pct(ci68)
    );
    assert!(
        pct(ci95) >= 90.0,
        "rate_ci95 covers the true healing rate in {:.0} %",
        pct(ci95)
    );
}

#[test]
fn a_healing_rate_of_zero_or_less_is_flagged() {
    // Peaks after the holds that fall with the hold time.
    let holds: Vec<Hold> = (0..3)
        .map(|k| Hold {
            t: 10.0 + 20.0 * k as f64,
            travel: 0.0,
            duration: [1.0, 10.0, 100.0][k],
        })
        .collect();
    let t: Vec<f64> = (0..10_000).map(|i| i as f64 * 0.02).collect();
    let mu = t
        .iter()
        .map(|&x| {
            let bump = holds
                .iter()
                .enumerate()
                .map(|(k, h)| {
                    let s = x - (h.t + h.duration) - 1.0;
                    (0.03 - 0.01 * k as f64) * (-s * s).exp()
                })
                .sum::<f64>();
            0.5 + bump
        })
        .collect();
    let slip = t.clone();
    let tr = Trace { t, slip, mu };
    let p = Protocol::SlideHoldSlide {
        slide: 1.0,
        holds: holds.clone(),
    };
    let h = healing_of(&p, &tr, 200.0);
    eprintln!("falling peaks: {h:?}");
    assert!(h.rate_per_decade < 0.0 && !h.valid);
    assert!(
        h.flags.iter().any(|s| s.contains("no healing measured")),
        "{:?}",
        h.flags
    );
}

/// Holds under load on the spring–slider (issue 22 item 3): during each
/// hold the loading spring keeps pressing, so the slider creeps forward
/// and the stress relaxes by the spring's k (0.5 in µ per unit slip) ×
/// the creep, as the load point stands still; the peak comes after the
/// reload.
#[test]
fn holds_report_creep_stress_relaxation_and_the_reload_to_the_peak() {
    let (p, tr, end) = slide_hold_slide_series();
    let ProtocolResults::SlideHoldSlide {
        holds,
        excluded_note,
        ..
    } = analyse(&p, &tr, 0.0, end)
    else {
        panic!("not a slide–hold–slide");
    };
    assert!(excluded_note.is_none(), "{excluded_note:?}");
    for h in &holds {
        let (creep, relax) = (h.creep.unwrap(), h.relaxation.unwrap());
        assert!(creep > 0.0 && relax > 0.0, "t_h {}: {h:?}", h.hold);
        assert!(h.mu_hold_end.unwrap() < h.mu_ss_before.unwrap());
        // The load point stands still: the spring (k = 0.5 in µ per unit
        // slip) unloads by k × the creep.
        assert!(
            (relax - 0.5 * creep).abs() < 0.1 * relax,
            "t_h {}: {h:?}",
            h.hold
        );
        assert!(h.reload_to_peak.unwrap() > 0.0 && h.peak_slip.unwrap() > 0.0);
        assert!(h.in_fit);
        // The quasi-static spring never goes slack: pressed throughout.
        assert_eq!(h.under_load, Some(1.0), "t_h {}", h.hold);
    }
    // A trace whose spring goes slack halfway through each hold (µ = 0,
    // the push-only piston losing touch) reports it.
    let mut slack = tr.clone();
    for h in &holds {
        for (t, m) in slack.t.iter().zip(slack.mu.iter_mut()) {
            if *t >= h.t + 0.5 * h.hold && *t < h.t + h.hold {
                *m = 0.0;
            }
        }
    }
    let ProtocolResults::SlideHoldSlide { holds: got, .. } = analyse(&p, &slack, 0.0, end) else {
        unreachable!()
    };
    for h in &got {
        let f = h.under_load.unwrap();
        assert!((f - 0.5).abs() < 0.02, "t_h {}: under load {f}", h.hold);
    }
}

/// A hold shorter than D_c / v (estimated by the median time from the
/// reload to the peak) is left out of the healing fit, with a note.
#[test]
fn holds_shorter_than_d_c_over_v_are_left_out_of_the_healing_fit() {
    let (p, tr, end) = slide_hold_slide_series();
    let Protocol::SlideHoldSlide { slide, mut holds } = p else {
        unreachable!()
    };
    let r = analyse(
        &Protocol::SlideHoldSlide {
            slide,
            holds: holds.clone(),
        },
        &tr,
        0.0,
        end,
    );
    let ProtocolResults::SlideHoldSlide {
        holds: measured, ..
    } = r
    else {
        unreachable!()
    };
    let t_c = {
        let mut v: Vec<f64> = measured.iter().filter_map(|h| h.reload_to_peak).collect();
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    // Claim the first hold lasted less than that: the analysis must drop it.
    holds[0].duration = 0.5 * t_c;
    let mut r = analyse(&Protocol::SlideHoldSlide { slide, holds }, &tr, 0.0, end);
    r.leave_out_short_holds();
    let ProtocolResults::SlideHoldSlide {
        holds: measured,
        healing,
        excluded_note,
        ..
    } = r
    else {
        unreachable!()
    };
    assert!(!measured[0].in_fit && measured[1..].iter().all(|h| h.in_fit));
    assert_eq!(healing.unwrap().n, 4);
    let note = excluded_note.unwrap();
    assert!(
        note.contains("D_c / v") && note.contains("left out"),
        "{note}"
    );
}
