//! The headline µ agrees with the forces (issue 21 item 1, MODEL §8): on
//! every shipped single-run config, the force gauge's µ = ⟨F_piston⟩ / N
//! and the base's ⟨−F_x^base⟩ / N agree within their combined blocking
//! errors (they differ by the slider's mean acceleration, M Δv_cm / T);
//! where the piston's velocity is constant (the default config, and at
//! 128 × 32) so does the dissipation rate over N v, within the combined
//! errors plus the integrator's energy error it carries.

mod common;

use serde_json::Value;

fn run(config: &str, sets: &[&str], backend: &str) -> Value {
    let dir = tempfile::tempdir().unwrap();
    let mut cmd = common::bin();
    cmd.args(["run", config, "--backend", backend, "--out"])
        .arg(dir.path());
    for s in sets {
        cmd.args(["--set", s]);
    }
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "{config}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    common::summary(dir.path())["results"].clone()
}

/// (mean, sem) of a MeanStd, failing with its note when it has no sem.
fn mean_se(r: &Value, key: &str, what: &str) -> (f64, f64) {
    let m = &r[key];
    let (Some(mean), Some(se)) = (m["mean"].as_f64(), m["sem"].as_f64()) else {
        panic!("{what}: {key} has no mean or no sem: {m}");
    };
    (mean, se)
}

fn agree(r: &Value, a: &str, b: &str, extra: f64, what: &str) {
    let ((ma, sa), (mb, sb)) = (mean_se(r, a, what), mean_se(r, b, what));
    let tol = (sa * sa + sb * sb).sqrt() + extra;
    eprintln!(
        "{what}: {a} {ma:.5} ± {sa:.5}, {b} {mb:.5} ± {sb:.5}: |Δ| {:.5} against {tol:.5}",
        (ma - mb).abs()
    );
    assert!(
        (ma - mb).abs() <= tol,
        "{what}: {a} = {ma} ± {sa} and {b} = {mb} ± {sb} differ by more than {tol}"
    );
}

fn check(config: &str, sets: &[&str], backend: &str, constant_v: bool) {
    let r = run(config, sets, backend);
    let what = format!("{config} {sets:?}");
    // The headline is the piston's time mean over the intervals between
    // samples (tests/impulse.rs checks the impulses themselves); the force
    // at the sampled steps estimates the same.
    assert_eq!(
        r["mu"]["n"].as_u64().unwrap() + 1,
        r["mu_piston"]["n"].as_u64().unwrap(),
        "{what}"
    );
    agree(&r, "mu", "mu_piston", 0.0, &what);
    agree(&r, "mu", "mu_load", 0.0, &what);
    if constant_v {
        let e = r["mu_dissipation_integrator_error"].as_f64().unwrap();
        agree(&r, "mu", "mu_dissipation", e.abs(), &what);
    }
}

#[test]
fn the_force_gauge_agrees_with_the_base_force_and_the_dissipation_on_the_default_config() {
    check("configs/default.toml", &[], "cpu", true);
}

#[test]
fn the_force_gauge_agrees_with_the_dissipation_at_128_by_32() {
    check(
        "configs/default.toml",
        &["slider.x=128", "slider.y=32"],
        "cpu-fast",
        true,
    );
}

#[test]
fn the_force_gauge_agrees_with_the_base_force_through_velocity_steps() {
    check("configs/velocity-step.toml", &[], "auto", false);
}

#[test]
fn the_force_gauge_agrees_with_the_base_force_through_holds() {
    check("configs/slide-hold-slide.toml", &[], "auto", false);
}
