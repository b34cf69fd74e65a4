//! The attached load point (MODEL §2 [ext]), the direct effect and the
//! ageing clock (MODEL §7 [ext]) on the CPU reference: each law against
//! its formula, the energy it books, and the config errors.

mod common;

use slidefric_gpu::config::Params;
use slidefric_gpu::cpu::{Coeffs, CpuStepper, JunctionEvents};
use slidefric_gpu::stepper::Slot;
use slidefric_gpu::study::{self, RunOptions};
use slidefric_gpu::{Stepper, System};

/// SMALL with its piston replaced by `piston` (the lines of a [piston]
/// table) and `extra` tables after it.
fn params(piston: &str, extra: &str) -> Params {
    let text = common::SMALL.replace("[piston]\nv = 0.2\nt_a = 5.0\n", "");
    common::params(&format!(
        "{text}\n[piston]\nv = 0.2\nt_a = 5.0\n{piston}\n{extra}"
    ))
}

const ATTACHED: &str = "driver = \"attached\"\nstiffness = 300.0\nattach_rows = [1, 2]";

/// One sampled step from the start state with the wall at `wall`: the
/// piston force the sample saw and the new state.
fn one_step(p: &Params, wall: f64) -> (f64, Vec<[f64; 4]>, Vec<[f64; 4]>) {
    let sys = System::new(p.clone()).unwrap();
    let st = study::start_state(&sys);
    let mut s = CpuStepper::<f64>::new(&sys, &st);
    s.advance(&[wall], true).unwrap();
    let o = s.observe(true).unwrap();
    (o.sample.unwrap().piston_f, st, s.read_state().unwrap())
}

#[test]
fn the_attached_load_point_pulls_and_pushes_column_0_of_its_rows_and_no_other_sphere() {
    let att = params(ATTACHED, "");
    let push = params("k_p = 150.0", "");
    let lp = att.load_point.unwrap();
    assert_eq!((lp.stiffness, lp.rows, att.k_p), (300.0, [1, 3], 150.0));
    let nx = att.nx as usize;
    for wall in [-0.4, 0.25] {
        let (f, st, next) = one_step(&att, wall);
        // F = Σ over the held spheres of k (wall − x), x = 0 + ux.
        let want: f64 = [1, 2].iter().map(|r| 150.0 * (wall - st[r * nx][0])).sum();
        assert!(
            (f - want).abs() <= 1e-12 * want.abs(),
            "wall {wall}: F = {f}, want {want}"
        );
        assert_eq!(f < 0.0, wall < 0.0, "behind the slider it pulls");
        // Against the push-only piston of the same per-sphere stiffness:
        // behind the slider it exerts nothing, so the two steps differ
        // only at the held spheres, by k (wall − x) dt in v_x.
        let (fp, _, push_next) = one_step(&push, wall);
        if wall < 0.0 {
            assert_eq!(fp, 0.0);
            for (i, (a, b)) in next.iter().zip(&push_next).enumerate() {
                let held = i % nx == 0 && (1..3).contains(&(i / nx));
                if held {
                    let dv = 150.0 * (wall - st[i][0]) * att.dt;
                    assert!(((a[2] - b[2]) - dv).abs() <= 1e-12, "sphere {i}");
                } else {
                    assert_eq!(a, b, "sphere {i} is not held");
                }
            }
        }
    }
}

/// A run of the small slider sliding 6 l0 with velocity Verlet: the
/// energy balance error and µ.
fn balance(piston: &str, extra: &str) -> (f64, f64) {
    let p = params(
        piston,
        &format!("{extra}\n[integrator]\nscheme = \"velocity-verlet\"\n"),
    );
    let sys = System::new(p).unwrap();
    let st = study::start_state(&sys);
    let mut s = CpuStepper::<f64>::new(&sys, &st);
    let out = study::run(&sys, &mut s, &RunOptions::default()).unwrap();
    let r = out.results;
    (r.energy.balance_error.unwrap(), r.mu.mean.unwrap())
}

#[test]
fn the_load_points_work_and_the_direct_effects_dissipation_close_the_energy_balance() {
    let (e0, mu0) = balance("k_p = 50.0", "");
    let (e1, _) = balance(ATTACHED, "");
    let direct = "[contact]\nalpha = 0.5\nv_ref = 0.01\n";
    let (e2, mu2) = balance(ATTACHED, direct);
    eprintln!("balance error: push {e0:.2e}, attached {e1:.2e}, attached + direct {e2:.2e}");
    for (what, e) in [("attached", e1), ("attached + direct", e2)] {
        assert!(
            e <= 1e-3 && e <= 20.0 * e0.max(1e-5),
            "{what}: {e:.3e} vs {e0:.3e}"
        );
    }
    // The direct effect raises the friction (s > 1 at every speed).
    assert!(mu2 > 1.2 * mu0, "µ {mu2} with α = 0.5 vs {mu0}");
}

#[test]
fn the_direct_factor_is_its_formula() {
    let p = params("k_p = 50.0", "[contact]\nalpha = 0.2\nv_ref = 0.05\n");
    let d = Coeffs::<f64>::from_params(&p).direct.unwrap();
    for v in [0.0, 1e-4, 0.05, -0.3, 2.0] {
        let s = slidefric_gpu::cpu::laws::direct_factor(d.alpha, d.inv_v_ref, v);
        let want = 1.0 + 0.2 * (1.0 + v.abs() / 0.05).ln();
        assert!((s - want).abs() <= 1e-15, "v {v}: {s} vs {want}");
    }
    // The f32 twin's log is within a few ulp of the true one.
    let d32 = Coeffs::<f32>::from_params(&p).direct.unwrap();
    for v in [1e-4f32, 0.05, 0.3, 2.0] {
        let s = slidefric_gpu::cpu::laws::direct_factor(d32.alpha, d32.inv_v_ref, v);
        let want = 1.0 + 0.2 * (1.0 + v as f64 / 0.05).ln();
        assert!((s as f64 - want).abs() <= 4e-7, "f32 v {v}: {s} vs {want}");
    }
}

/// A junction at step 100 formed at step 0, its sphere straight above the
/// base sphere at height h (h > 1: in tension): its slot afterwards.
fn aged(clock: &str, h: f64) -> Slot {
    let p = params(
        "k_p = 50.0",
        &format!(
            "[adhesion]\nbreak_length = 0.05\nbeta = 1.0\ntau_c = 1.0\nageing_clock = \"{clock}\"\n"
        ),
    );
    let c = Coeffs::<f64>::from_params(&p);
    let a = c.adhesion.unwrap();
    let mut slots = [Slot { b: 0, formed: 0 }];
    let mut ev = JunctionEvents::default();
    slidefric_gpu::cpu::step::junction_contacts(
        &c,
        &a,
        &[[0.0, 0.0]],
        0,
        (0.0, h),
        &mut slots,
        100,
        false,
        &mut ev,
    );
    assert_eq!(slots[0].b, 0, "the junction holds");
    slots[0]
}

#[test]
fn a_junction_ages_only_while_compressed_unless_the_clock_is_bonded() {
    // Compressed: the step counts (its clock is unchanged, age 100 → 101).
    assert_eq!(aged("compressed", 0.98).formed, 0);
    // Stretched: the step does not count (its clock moves on one step).
    assert_eq!(aged("compressed", 1.01).formed, 1);
    // "bonded": every step counts.
    assert_eq!(aged("bonded", 1.01).formed, 0);
    // The default is "compressed".
    let p = params(
        "k_p = 50.0",
        "[adhesion]\nbreak_length = 0.05\nbeta = 1.0\n",
    );
    assert!(
        !Coeffs::<f64>::from_params(&p)
            .adhesion
            .unwrap()
            .age_in_tension
    );
}

#[test]
fn the_loading_is_reported_with_its_periods() {
    let p = params(ATTACHED, "");
    let l = p.loading();
    // 16 × 4 spheres of unit mass on K = 300.
    assert_eq!((l.stiffness, l.mass), (300.0, 64.0));
    assert!((l.block_period - std::f64::consts::TAU * (64.0f64 / 300.0).sqrt()).abs() < 1e-12);
    // The bar speed √(E/ρ) = √(4 k1 / 3); free–free: T = 2 X / c.
    assert!((l.first_mode_period - 32.0 / (4000.0f64 / 3.0).sqrt()).abs() < 1e-12);
    // The push-only piston's K is Y k_p.
    assert_eq!(params("k_p = 50.0", "").loading().stiffness, 200.0);
}

#[test]
fn bad_load_point_and_direct_effect_keys_are_refused_naming_key_value_and_fix() {
    let text = common::SMALL.replace("[piston]\nv = 0.2\nt_a = 5.0\n", "");
    for (piston, extra, key, fix) in [
        (
            "driver = \"attached\"",
            "",
            "piston.stiffness",
            "needs its total stiffness",
        ),
        (
            "driver = \"attached\"\nstiffness = 10.0\nk_p = 5.0",
            "",
            "piston.k_p",
            "piston.stiffness",
        ),
        (
            "driver = \"attached\"\nstiffness = 10.0\nattach_rows = [2, 4]",
            "",
            "piston.attach_rows",
            "0 ≤ first ≤ last ≤ 3",
        ),
        (
            "stiffness = 10.0",
            "",
            "piston.stiffness",
            "piston.driver = \"attached\"",
        ),
        (
            "",
            "[contact]\nalpha = 0.1\n",
            "contact.v_ref",
            "needs its velocity scale",
        ),
        (
            "",
            "[contact]\nv_ref = 0.1\n",
            "contact.v_ref",
            "give contact.alpha",
        ),
        (
            "",
            "[contact]\nalpha = -0.1\nv_ref = 0.1\n",
            "contact.alpha",
            "α ≥ 0",
        ),
        (
            "",
            "[contact]\nalpha = 0.1\nv_ref = 0.0\n",
            "contact.v_ref",
            "positive",
        ),
    ] {
        let toml = format!("{text}\n[piston]\nv = 0.2\nt_a = 5.0\n{piston}\n{extra}");
        let e = common::error_of(&toml, &[]);
        assert!(
            e.contains(key) && e.contains(fix),
            "{piston:?} {extra:?}: {e}"
        );
    }
}

/// Runs `toml` with the CLI on the reference into a fresh folder.
fn cli_run(toml: &str) -> tempfile::TempDir {
    common::cli_in_fresh_dir("run", toml, "r")
}

fn csv(path: &std::path::Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let head = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| {
            l.split(',')
                .map(|v| v.parse::<f64>().unwrap_or(f64::NAN))
                .collect()
        })
        .collect();
    (head, rows)
}

/// A protocol run writes rsf.csv (issue 22 item 5): time, load-point
/// displacement and velocity, the load cell's µ, σ_n, slip and slip
/// velocity, row for row the run's timeseries.csv, in SI when the config
/// gave scales; a run without a protocol writes none.
#[test]
fn a_protocol_run_writes_the_laboratorys_series_in_si() {
    let (l0, t0) = (2e-3, 5e-5);
    let si = format!(
        "units = \"si\"\n[slider]\nx = 16\ny = 4\n[material]\ne = 1e7\nrho = 1200.0\nl0 = {l0}\nt0 = {t0}\nq = 0.2\n\
         [piston]\nv = 0.01\nt_a = 0.002\nk_p_over_k1 = 0.05\n[piston.velocity_steps]\nv = [0.03]\nat_distance = [0.006]\n\
         [load]\ng = -9.81\n[run]\ndistance = 0.02\nwindow = 0.004\n"
    );
    let dir = cli_run(&si);
    let run = dir.path().join("r");
    let (head, lab) = csv(&run.join("rsf.csv"));
    assert_eq!(head[0], "time_s");
    assert_eq!(head[4], "normal_stress_pa");
    let (th, ts) = csv(&run.join("timeseries.csv"));
    let col = |name: &str| th.iter().position(|h| h == name).unwrap();
    assert_eq!(lab.len(), ts.len());
    let p = common::params(&si);
    let s = p.scales.unwrap();
    let sigma = p.normal_load * s.force() / (16.0 * l0 * l0);
    let (x0, c0) = (ts[0][col("x_p")], ts[0][col("x_cm")]);
    let mut speeds = vec![];
    for (a, b) in lab.iter().zip(&ts) {
        let rel = |x: f64, y: f64| (x - y).abs() <= 1e-12 * (x.abs() + y.abs()) + 1e-300;
        assert!(rel(a[0], b[col("t")] * t0));
        assert!(rel(a[1], (b[col("x_p")] - x0) * l0));
        assert!(rel(a[3], b[col("mu_piston")]));
        assert!(rel(a[4], sigma));
        assert!(rel(a[5], (b[col("x_cm")] - c0) * l0));
        assert!(rel(a[6], b[col("v_cm")] * l0 / t0));
        speeds.push(a[2]);
    }
    // The load point's velocity is the schedule's: 0.01 then 0.03 m/s.
    for v in [0.01, 0.03] {
        assert!(speeds.iter().any(|&u| (u - v).abs() < 1e-9), "{v} m/s");
    }
    // Without a protocol there is none.
    let plain = cli_run(&si.replace(
        "[piston.velocity_steps]\nv = [0.03]\nat_distance = [0.006]\n",
        "",
    ));
    assert!(!plain.path().join("r/rsf.csv").exists());
}

#[test]
fn the_critical_stiffness_is_n_b_minus_a_over_d_c_and_k_is_compared_only_when_attached() {
    use slidefric_gpu::observe::protocol::RateStateFit;
    let fit = |a: f64, b: f64| -> RateStateFit {
        serde_json::from_value(serde_json::json!({
            "mu0": 0.3, "a": a, "b": b, "d_c": 0.5, "a_minus_b": a - b, "v0": 1.0,
            "n": 100, "excluded": 0, "from_t": 0.0, "to_t": 1.0, "rms_residual": 0.01,
            "residual_autocorrelation": 0.0, "block_samples": 1, "d_c_at_bound": false
        }))
        .unwrap()
    };
    let mut f = fit(0.01, 0.03);
    f.set_critical_stiffness(Some(100.0), 256.0);
    // K_c = 256 × 0.02 / 0.5 = 10.24.
    assert!((f.k_c.unwrap() - 10.24).abs() < 1e-12);
    assert!((f.k_over_k_c.unwrap() - 100.0 / 10.24).abs() < 1e-12);
    f.set_critical_stiffness(None, 256.0);
    assert!(f.k_c.is_some() && f.k_over_k_c.is_none());
    // Velocity strengthening (b ≤ a): stable at any stiffness, no K_c.
    let mut g = fit(0.03, 0.01);
    g.set_critical_stiffness(Some(100.0), 256.0);
    assert!(g.k_c.is_none() && g.k_over_k_c.is_none());
}
