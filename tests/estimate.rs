//! `check`'s memory estimate against what a run really takes (issue 26
//! item 2): the resident peak of a whole `run` process, measured from
//! /proc (VmHWM), is within 2× of `check`'s "peak memory" for every shipped
//! single-run config, and for a run at dt = 1e-8, with 1e8
//! steps between two samples.

mod common;

use common::{bin, vm_hwm_kib};
use std::path::Path;
use std::process::Stdio;
use std::time::{Duration, Instant};

/// "14.1 MiB", "800 KiB", "1.5 GiB" in bytes.
fn bytes(s: &str) -> f64 {
    let mut it = s.split_whitespace();
    let x: f64 = it.next().unwrap().parse().unwrap();
    let unit = match it.next().unwrap() {
        "KiB" => 1024.0,
        "MiB" => 1024.0 * 1024.0,
        "GiB" => 1024.0 * 1024.0 * 1024.0,
        u => panic!("unit {u}"),
    };
    x * unit
}

/// `check`'s estimate of a whole run's peak on the f64 reference [B].
fn estimated(config: &str, sets: &[&str]) -> f64 {
    let o = bin().args(["check", config]).args(sets).output().unwrap();
    let text = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(
        o.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let line = text
        .lines()
        .find(|l| l.starts_with("peak memory"))
        .unwrap_or_else(|| panic!("no peak memory line in\n{text}"));
    let at = line.find("about ").unwrap() + 6;
    bytes(&line[at..at + line[at..].find(" for ").unwrap()])
}

/// The resident peak [B] of `run config` on the f64 reference, to its end
/// or, with `stop_after`, to its exit after SIGINT then.
fn measured(config: &str, sets: &[&str], out: &Path, stop_after: Option<Duration>) -> f64 {
    let mut child = bin()
        .args(["run", config, "-q", "--backend", "cpu", "--out"])
        .arg(out)
        .args(sets)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let start = Instant::now();
    let mut peak = 0f64;
    let mut sent = false;
    loop {
        // The high-water mark only grows: the last reading before the
        // exit is the peak, but for the last 2 ms.
        peak = peak.max(vm_hwm_kib(child.id()).map_or(0.0, |k| k as f64 * 1024.0));
        if let Some(st) = child.try_wait().unwrap() {
            assert!(sent || st.success(), "{config} failed");
            return peak;
        }
        if stop_after.is_some_and(|d| start.elapsed() > d) && !sent {
            std::process::Command::new("kill")
                .args(["-INT", &child.id().to_string()])
                .status()
                .unwrap();
            sent = true;
        }
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "{config} runs too long"
        );
        std::thread::sleep(Duration::from_millis(2));
    }
}

fn within_2x(what: &str, est: f64, peak: f64) {
    eprintln!(
        "{what}: check {:.1} MiB, measured peak {:.1} MiB",
        est / 1048576.0,
        peak / 1048576.0
    );
    assert!(
        est <= 2.0 * peak && peak <= 2.0 * est,
        "{what}: check estimates {:.1} MiB, the run peaked at {:.1} MiB",
        est / 1048576.0,
        peak / 1048576.0
    );
}

#[test]
fn check_estimates_the_peak_of_every_shipped_run_within_2x() {
    let tmp = tempfile::tempdir().unwrap();
    // Every shipped config that is one run (a sweep's [sweep] table aside).
    let mut configs = Vec::new();
    for dir in ["configs", "configs/validation"] {
        for e in std::fs::read_dir(Path::new(env!("CARGO_MANIFEST_DIR")).join(dir)).unwrap() {
            let path = e.unwrap().path();
            let text = std::fs::read_to_string(&path).unwrap_or_default();
            let name = path.file_name().unwrap().to_string_lossy().into_owned();
            if name.ends_with(".toml") && !text.lines().any(|l| l.starts_with("[sweep")) {
                configs.push(format!("{dir}/{name}"));
            }
        }
    }
    configs.sort();
    assert!(configs.len() >= 6, "{configs:?}");
    for (i, c) in configs.iter().enumerate() {
        let est = estimated(c, &[]);
        let peak = measured(c, &[], &tmp.path().join(i.to_string()), None);
        within_2x(c, est, peak);
    }
}

#[test]
fn check_estimates_the_peak_of_a_run_at_dt_1e_8_within_2x() {
    let tmp = tempfile::tempdir().unwrap();
    let sets = ["--set", "integrator.dt=1e-8"];
    let est = estimated("configs/default.toml", &sets);
    let peak = measured(
        "configs/default.toml",
        &sets,
        &tmp.path().join("fine"),
        Some(Duration::from_millis(1500)),
    );
    within_2x("default at dt = 1e-8, interrupted", est, peak);
}
