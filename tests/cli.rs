//! The command line as a user meets it: the default run, check, bad input,
//! and backend choice with and without a GPU driver.

mod common;

use std::process::Command;

use common::{bin, QUICK_SETS};

/// Environment under which no GPU adapter can be found: Vulkan only, and a
/// Vulkan loader pointed at no driver.
fn no_gpu(c: &mut Command) -> &mut Command {
    c.env("WGPU_BACKEND", "vulkan")
        .env("VK_DRIVER_FILES", "/nonexistent.json")
        .env("VK_ICD_FILENAMES", "/nonexistent.json")
}

#[test]
fn default_run_prints_the_results_and_writes_the_files() {
    let dir = tempfile::tempdir().unwrap();
    let out = bin()
        .args(["run", "--backend", "cpu", "-q", "--out"])
        .arg(dir.path())
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for needle in ["µ_d", "±", "ε", "A_r", "run time", "particle-steps/s"] {
        assert!(stdout.contains(needle), "output lacks {needle}:\n{stdout}");
    }
    assert!(dir.path().join("summary.json").exists() && dir.path().join("timeseries.csv").exists());
}

#[test]
fn check_prints_the_resolved_parameters() {
    let out = bin()
        .args(["check", "configs/default.toml", "--set", "material.q=0.2"])
        .output()
        .unwrap();
    let s = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success());
    for needle in [
        "k1, k2",
        "1.000000e3, 5.000000e2",
        "q, η1, η2         0.2",
        "dt_max",
        "particle-steps",
        "normal load N     2.560000e2",
        "base ",
    ] {
        assert!(s.contains(needle), "check lacks {needle:?}:\n{s}");
    }
}

#[test]
fn bad_config_fails_with_key_value_and_reason() {
    let out = bin()
        .args([
            "check",
            "configs/default.toml",
            "--set",
            "integrator.dt=0.5",
        ])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(
        e.contains("integrator.dt") && e.contains("0.5") && e.contains("needs dt <"),
        "{e}"
    );
    assert!(!e.contains("panicked"), "{e}");
    let out = bin()
        .args([
            "run",
            "--backend",
            "cpu",
            "configs/default.toml",
            "--set",
            "slider.wheels=4",
        ])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("wheels"));
}

#[test]
fn explicit_backend_without_a_driver_fails_with_the_install_hint() {
    let out = no_gpu(&mut bin())
        .args(["run", "--backend", "vulkan", "-q"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(
        e.contains("no Vulkan GPU adapter") && e.contains("mesa-vulkan-drivers"),
        "{e}"
    );
}

#[test]
fn auto_backend_without_a_driver_falls_back_to_cpu_fast_and_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let out = no_gpu(&mut bin())
        .args(["run", "--backend", "auto", "-q"])
        .args(QUICK_SETS)
        .arg("--out")
        .arg(dir.path())
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{e}");
    assert!(e.contains("no GPU, using cpu-fast"), "{e}");
    assert!(
        e.contains("no GPU adapter found") && !e.contains("no any"),
        "{e}"
    );
    let s = std::fs::read_to_string(dir.path().join("summary.json")).unwrap();
    assert!(s.contains("\"backend\": \"cpu-fast (f32, "), "{s}");
}

#[test]
fn adapters_lists_what_the_gpu_tests_use() {
    let out = bin().arg("adapters").output().unwrap();
    assert!(out.status.success());
    let s = String::from_utf8_lossy(&out.stdout);
    // Under SLIDEFRIC_REQUIRE_GPU=1 (.ci/run) an adapter must be listed.
    let required = std::env::var("SLIDEFRIC_REQUIRE_GPU").is_ok_and(|v| v == "1");
    assert!(
        s.contains("workgroup ≤") || (!required && s.contains("no GPU adapter found")),
        "{s}"
    );
    let out = no_gpu(&mut bin()).arg("adapters").output().unwrap();
    assert!(String::from_utf8_lossy(&out.stdout).contains("mesa-vulkan-drivers"));
}

#[test]
fn bench_refuses_bad_strip_shapes_and_compares_the_ones_asked_for() {
    let out = bin()
        .args(["bench", "--backend", "cpu", "--strip", "1,0"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(e.contains("--strip 0") && e.contains("at least 1"), "{e}");
    for bad in ["0", "5"] {
        let out = bin()
            .args(["bench", "--backend", "cpu", "--rows", bad])
            .output()
            .unwrap();
        assert!(!out.status.success());
        let e = String::from_utf8_lossy(&out.stderr);
        assert!(
            e.contains(&format!("--rows {bad}")) && e.contains("1 to 4 rows"),
            "{e}"
        );
    }
    // One row per strip shape on the CPU reference (which ignores it).
    let out = bin()
        .args([
            "bench",
            "--backend",
            "cpu",
            "--sizes",
            "16x4",
            "--seconds",
            "0.05",
            "--batch",
            "10",
            "--strip",
            "1,8",
            "--rows",
            "2,4",
            "--no-cpu",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let o = String::from_utf8_lossy(&out.stdout);
    assert_eq!(
        o.lines().filter(|l| l.starts_with("| 16×4 |")).count(),
        4,
        "{o}"
    );
}

#[test]
fn sweep_refuses_bad_shards_threads_and_precision_naming_the_flag() {
    for (args, want) in [
        (vec!["--shard", "0/2"], "--shard"),
        (vec!["--shard", "3/2"], "--shard"),
        (vec!["--threads", "0"], "--threads 0"),
        (vec!["--precision", "f32"], "--precision f32"),
    ] {
        let dir = tempfile::tempdir().unwrap();
        let out = bin()
            .args([
                "sweep",
                "configs/sweep-load.toml",
                "--backend",
                "cpu",
                "-q",
                "--out",
            ])
            .arg(dir.path())
            .args(&args)
            .output()
            .unwrap();
        assert!(!out.status.success(), "{args:?} was accepted");
        let e = String::from_utf8_lossy(&out.stderr);
        assert!(e.contains(want) && !e.contains("panicked"), "{args:?}: {e}");
        assert!(!dir.path().join("runs").exists(), "{args:?} started runs");
    }
}
