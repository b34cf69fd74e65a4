//! Whole runs through the driver: energy balance, reproducibility, outputs.

mod common;

use slidefric_gpu::config::{resolve, Config, Params};
use slidefric_gpu::cpu::CpuStepper;
use slidefric_gpu::study::{self, RunOptions, RunOutcome};
use slidefric_gpu::System;

fn run_params(p: Params, opts: &RunOptions) -> RunOutcome {
    let sys = System::new(p).unwrap();
    let st = study::start_state(&sys);
    let mut s = CpuStepper::<f64>::new(&sys, &st);
    study::run(&sys, &mut s, opts).unwrap()
}

fn run_toml(toml: &str, sets: &[&str]) -> RunOutcome {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    let cfg = Config::from_text_with_overrides(toml, "test", &sets).unwrap();
    run_params(resolve(&cfg, None).unwrap(), &RunOptions::default())
}

fn balance(o: &RunOutcome) -> f64 {
    o.results
        .energy
        .balance_error
        .expect("energy balance defined")
}

#[test]
fn energy_balance_closes_for_both_schemes() {
    for (scheme, tol) in [("euler-trapezoid", 0.1), ("velocity-verlet", 0.01)] {
        let o = run_toml(common::SMALL, &[&format!("integrator.scheme={scheme}")]);
        let e = balance(&o);
        let w = o.results.energy.piston_work;
        assert!(w > 1.0, "the piston did work: {w}");
        assert!(o.results.energy.dissipation > 0.0);
        assert!(e < tol, "{scheme}: |ΔE − W + D| / W = {e}");
    }
}

#[test]
fn euler_trapezoid_energy_error_falls_as_dt() {
    // The thesis scheme is first order in its energy error (MODEL §5).
    let errs: Vec<f64> = [0.2, 0.1, 0.05]
        .iter()
        .map(|f| {
            balance(&run_toml(
                common::SMALL,
                &[&format!("integrator.dt_safety={f}")],
            ))
        })
        .collect();
    for w in errs.windows(2) {
        let ratio = w[0] / w[1];
        assert!(
            (1.6..2.6).contains(&ratio),
            "halving dt divided the error by {ratio} ({errs:?}), want ≈ 2"
        );
    }
}

#[test]
fn velocity_verlet_energy_error_falls_as_dt_squared() {
    let errs: Vec<f64> = [0.2, 0.1, 0.05]
        .iter()
        .map(|f| {
            balance(&run_toml(
                common::SMALL,
                &[
                    "integrator.scheme=velocity-verlet",
                    &format!("integrator.dt_safety={f}"),
                ],
            ))
        })
        .collect();
    for w in errs.windows(2) {
        let ratio = w[0] / w[1];
        assert!(
            (3.0..5.5).contains(&ratio),
            "halving dt divided the error by {ratio} ({errs:?}), want ≈ 4"
        );
    }
}

#[test]
fn same_seed_gives_a_bit_identical_summary_and_another_seed_does_not() {
    let strip = |o: &RunOutcome| {
        let mut v = serde_json::to_value(&o.summary).unwrap();
        v.as_object_mut().unwrap().remove("timing");
        serde_json::to_string(&v).unwrap()
    };
    let a = strip(&run_toml(common::SMALL, &["base.seed=7"]));
    let b = strip(&run_toml(common::SMALL, &["base.seed=7"]));
    let c = strip(&run_toml(common::SMALL, &["base.seed=8"]));
    assert_eq!(a, b);
    assert_ne!(a, c);
}

#[test]
fn run_writes_valid_files_and_measures_friction() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = Config::from_toml_str(&format!("{}\n", common::SMALL), "test").unwrap();
    let p = resolve(&cfg, None).unwrap();
    let opts = RunOptions {
        out_dir: Some(dir.path().to_path_buf()),
        config: Some(cfg),
        ..RunOptions::default()
    };
    let o = run_params(p.clone(), &opts);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("summary.json")).unwrap())
            .unwrap();
    assert_eq!(summary["status"], "completed");
    assert_eq!(summary["steps_done"], p.steps);
    let mu_d = summary["results"]["mu_d"]["mean"].as_f64().unwrap();
    assert!(mu_d > 0.0 && mu_d < 1.0, "µ_d = {mu_d}");
    // The headline µ, with a blocking error over its samples.
    let mu = &summary["results"]["mu"];
    assert!(
        mu["mean"].as_f64().unwrap() > 0.0 && mu["mean"].as_f64().unwrap() < 1.0,
        "{mu}"
    );
    assert!(mu["sem"].as_f64().unwrap() > 0.0, "{mu}");
    assert!(mu["block_samples"].as_u64().unwrap() >= 1, "{mu}");
    let text = std::fs::read_to_string(dir.path().join("timeseries.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    for col in [
        "t",
        "x_p",
        "mu_load",
        "mu_normal",
        "mu_piston",
        "f_piston",
        "v_cm",
        "junctions",
        "e_total",
        "w_piston",
        "dissipation",
    ] {
        assert!(header.contains(&col), "timeseries.csv lacks {col}");
    }
    let rows: Vec<&str> = lines.collect();
    assert_eq!(rows.len(), o.rows.len());
    assert!(rows.iter().all(|r| !r.contains("NaN")));
    // The piston ends where the schedule says (MODEL §4).
    let last = o.rows.last().unwrap();
    let schedule = slidefric_gpu::config::PistonSchedule::from_params(&p);
    assert!((last.x_p - schedule.position(p.total_time)).abs() < 1e-9);
    // The slider followed it: the frame moved along, keeping ux small.
    assert!(last.x_cm > 7.5 + 0.5 * p.travel, "x_cm = {}", last.x_cm);
    // µ from the piston and from the base agree on average once sliding is steady.
    let (ml, mp) = (
        o.results.mu_load.mean.unwrap(),
        o.results.mu_piston.mean.unwrap(),
    );
    assert!(
        (ml - mp).abs() < 0.3 * ml.abs().max(0.02),
        "µ_load {ml} vs µ_piston {mp}"
    );
}

#[test]
fn trajectory_frames_are_extended_xyz() {
    let dir = tempfile::tempdir().unwrap();
    let mut p = common::params(common::SMALL);
    p.trajectory_every = 2000;
    let opts = RunOptions {
        out_dir: Some(dir.path().to_path_buf()),
        ..RunOptions::default()
    };
    run_params(p.clone(), &opts);
    let text = std::fs::read_to_string(dir.path().join("trajectory.xyz")).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let n = p.n_particles() as usize;
    let base = System::new(p.clone()).unwrap().base.len();
    assert_eq!(lines[0], (n + base).to_string());
    assert!(lines[1].contains("Properties=species:S:1:pos:R:3:velo:R:3"));
    let frames = p.steps / 2000 + 1;
    assert_eq!(lines.len() as u64, frames * ((n + base) as u64 + 2));
    let first: Vec<f64> = lines[2]
        .split_whitespace()
        .skip(1)
        .map(|v| v.parse().unwrap())
        .collect();
    assert_eq!(first.len(), 8);
}

#[test]
fn interrupt_keeps_valid_files() {
    let dir = tempfile::tempdir().unwrap();
    let flag = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(true));
    let opts = RunOptions {
        out_dir: Some(dir.path().to_path_buf()),
        interrupt: Some(flag),
        ..RunOptions::default()
    };
    let o = run_params(common::params(common::SMALL), &opts);
    assert_eq!(o.status, study::Status::Interrupted);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("summary.json")).unwrap())
            .unwrap();
    assert_eq!(summary["status"], "interrupted");
    let text = std::fs::read_to_string(dir.path().join("timeseries.csv")).unwrap();
    assert_eq!(text.lines().count(), 2, "header and the first sample");
}

#[test]
fn unstable_run_is_an_error_not_nans() {
    // Bypass the config check on purpose: dt far above the limit.
    let mut p = common::params(common::SMALL);
    p.dt = 5.0 * p.dt_max;
    let sys = System::new(p).unwrap();
    let st = study::start_state(&sys);
    let mut s = CpuStepper::<f64>::new(&sys, &st);
    let dir = tempfile::tempdir().unwrap();
    let opts = RunOptions {
        out_dir: Some(dir.path().to_path_buf()),
        ..RunOptions::default()
    };
    let e = study::run(&sys, &mut s, &opts).unwrap_err().to_string();
    assert!(e.contains("unstable") && e.contains("integrator.dt"), "{e}");
    let text = std::fs::read_to_string(dir.path().join("timeseries.csv")).unwrap();
    assert!(
        !text.contains("NaN") && !text.contains("inf"),
        "no non-finite numbers written"
    );
    let summary = std::fs::read_to_string(dir.path().join("summary.json")).unwrap();
    assert!(summary.contains("\"failed\""));
}
