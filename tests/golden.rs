//! Golden files (issue 11): the outputs of four short configs on the CPU
//! reference (f64), its f32 twin and lavapipe, compared byte for byte with
//! tests/golden/. They pin behaviour through refactors: a change that moves
//! a single bit of a result shows here. The Vulkan files hold on Mesa's
//! llvmpipe only (other GPUs fuse multiply-adds); elsewhere they are
//! skipped with a notice.
//!
//! Regenerate on purpose, and say why in the commit:
//!
//!     SLIDEFRIC_BLESS=1 cargo test --release --test golden
//!
//! (The sweep has no cpu-f32 files: sweeps on the CPU run the f64
//! reference.) What is compared: each run's summary.json without `timing` (wall time)
//! and `backend` (it names the adapter's LLVM build), its timeseries.csv,
//! and for the sweep runs.csv without its wall-time column and sweep.json.

mod common;
mod gpu_common;

use std::path::{Path, PathBuf};

/// (name, command and arguments after the binary; `{out}` is the output).
const CASES: &[(&str, &[&str])] = &[
    (
        "default",
        &[
            "run",
            "configs/default.toml",
            "--set",
            "run.distance=4",
            "--set",
            "piston.t_a=4",
            "--set",
            "run.settle_distance=0",
            "--set",
            "run.window=0.5",
        ],
    ),
    (
        "sine-verlet",
        &[
            "run",
            "configs/default.toml",
            "--set",
            "integrator.scheme=velocity-verlet",
            "--set",
            "base.topography={kind = \"sine\", amplitude = 0.3, wavelength = 7.0}",
            "--set",
            "run.distance=3",
            "--set",
            "piston.t_a=3",
            "--set",
            "run.settle_distance=0",
            "--set",
            "run.window=0.5",
        ],
    ),
    (
        "per-step-96x24",
        &[
            "run",
            "configs/default.toml",
            "--set",
            "slider.x=96",
            "--set",
            "slider.y=24",
            "--set",
            "run.distance=1.5",
            "--set",
            "piston.t_a=1",
            "--set",
            "run.settle_distance=0",
            "--set",
            "run.window=0.5",
        ],
    ),
    (
        "ensemble-sweep",
        &[
            "sweep",
            "configs/default.toml",
            "--set",
            "slider.x=16",
            "--set",
            "slider.y=4",
            "--set",
            "run.distance=2",
            "--set",
            "piston.t_a=1",
            "--set",
            "run.settle_distance=0",
            "--set",
            "run.window=0.5",
            "--set",
            "sweep.param=[{key = \"piston.v\", values = [0.05, 0.1, 0.2]}]",
        ],
    ),
];

/// (folder name, backend arguments).
const BACKENDS: &[(&str, &[&str])] = &[
    ("cpu-f64", &["--backend", "cpu"]),
    ("cpu-f32", &["--backend", "cpu", "--precision", "f32"]),
    ("lavapipe", &["--backend", "vulkan"]),
];

fn golden_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden")
}

/// summary.json without the fields that differ between two identical runs
/// or two machines.
fn summary(path: &Path) -> String {
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let o = v.as_object_mut().unwrap();
    o.remove("timing");
    o.remove("backend");
    serde_json::to_string_pretty(&v).unwrap() + "\n"
}

/// runs.csv without its last column (wall time).
fn runs_csv(path: &Path) -> String {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(|l| l.rsplit_once(',').map_or(l, |(a, _)| a).to_string() + "\n")
        .collect()
}

/// The compared files of one output folder, by their name in the fixture.
fn outputs(out: &Path) -> Vec<(String, String)> {
    let mut files = vec![];
    let mut run = |dir: &Path, prefix: &str| {
        files.push((
            format!("{prefix}summary.json"),
            summary(&dir.join("summary.json")),
        ));
        files.push((
            format!("{prefix}timeseries.csv"),
            std::fs::read_to_string(dir.join("timeseries.csv")).unwrap(),
        ));
    };
    if out.join("sweep_plan.json").exists() {
        let mut ids: Vec<String> = std::fs::read_dir(out.join("runs"))
            .unwrap()
            .flatten()
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .collect();
        ids.sort();
        for id in ids {
            run(&out.join("runs").join(&id), &format!("{id}-"));
        }
        files.push(("runs.csv".into(), runs_csv(&out.join("runs.csv"))));
        files.push((
            "sweep.json".into(),
            std::fs::read_to_string(out.join("sweep.json")).unwrap(),
        ));
    } else {
        run(out, "");
    }
    files
}

#[test]
fn outputs_equal_the_golden_files_byte_for_byte() {
    let bless = std::env::var("SLIDEFRIC_BLESS").is_ok_and(|v| v == "1");
    let lavapipe = gpu_common::gpu().is_some_and(|c| c.is_llvmpipe());
    if !lavapipe {
        gpu_common::skip("golden files of lavapipe: the adapter is not llvmpipe");
    }
    let mut failures = vec![];
    for (case, args) in CASES {
        for (backend, bargs) in BACKENDS {
            // Sweeps on the CPU run the f64 reference only.
            if (*backend == "lavapipe" && !lavapipe)
                || (*backend == "cpu-f32" && args[0] == "sweep")
            {
                continue;
            }
            let tmp = tempfile::tempdir().unwrap();
            let out = tmp.path().join("out");
            let o = common::bin()
                .args(*args)
                .args(*bargs)
                .args(["-q", "--out"])
                .arg(&out)
                .output()
                .unwrap();
            assert!(
                o.status.success(),
                "{case} on {backend}: {}",
                String::from_utf8_lossy(&o.stderr)
            );
            let dir = golden_dir().join(case).join(backend);
            for (name, text) in outputs(&out) {
                let path = dir.join(&name);
                if bless {
                    std::fs::create_dir_all(&dir).unwrap();
                    std::fs::write(&path, &text).unwrap();
                    continue;
                }
                match std::fs::read_to_string(&path) {
                    Ok(want) if want == text => {}
                    Ok(want) => {
                        let line = want
                            .lines()
                            .zip(text.lines())
                            .position(|(a, b)| a != b)
                            .map_or(want.lines().count().min(text.lines().count()), |l| l);
                        failures.push(format!(
                            "{case}/{backend}/{name}: differs from line {}:\n  golden: {}\n  now:    {}",
                            line + 1,
                            want.lines().nth(line).unwrap_or("(end)"),
                            text.lines().nth(line).unwrap_or("(end)")
                        ));
                    }
                    Err(e) => failures.push(format!("{}: {e}", path.display())),
                }
            }
        }
    }
    assert!(
        failures.is_empty(),
        "{} golden file(s) differ (SLIDEFRIC_BLESS=1 regenerates them, on purpose only):\n{}",
        failures.len(),
        failures.join("\n")
    );
}
