//! Issue 10 through the command line: output folders whose files come from
//! one run, writes that leave no torn or temporary files, honest exit
//! statuses, and warnings for runs that pass the checks but go physically
//! wrong. (tests/bad_input.rs has the catalogue of refused input.)

mod common;
mod gpu_common;

use common::{bin, signal, QUICK_SETS};

use std::path::Path;
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_slidefric-gpu");

/// `run` of the default config made quick (common::QUICK_SETS), with
/// `extra` arguments, into `out`.
fn quick(extra: &[&str], out: &Path) -> Output {
    quick_cmd()
        .args(extra)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap()
}

/// The quick run's command, for more settings before its arguments.
fn quick_cmd() -> Command {
    let mut c = bin();
    c.args(["run", "configs/default.toml", "-q"])
        .args(QUICK_SETS);
    c
}

/// A run of tens of seconds: long enough to be killed or interrupted.
const LONG: &[&str] = &[
    "run",
    "configs/default.toml",
    "--backend",
    "cpu",
    "-q",
    "--set",
    "run.distance=400",
    "--set",
    "run.sample_every=50",
];

fn ok(o: &Output) -> String {
    let e = String::from_utf8_lossy(&o.stderr).to_string();
    assert!(o.status.success(), "{e}");
    String::from_utf8_lossy(&o.stdout).to_string() + &e
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// Waits until the run in `dir` has started (its summary says "running")
/// and its timeseries.csv has more than `rows` lines.
fn wait_for_rows(child: &mut Child, dir: &Path, rows: usize) {
    let start = Instant::now();
    loop {
        let running = std::fs::read_to_string(dir.join("summary.json"))
            .ok()
            .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
            .is_some_and(|v| v["status"] == "running");
        let n = std::fs::read_to_string(dir.join("timeseries.csv"))
            .map(|t| t.lines().count())
            .unwrap_or(0);
        if running && n > rows {
            return;
        }
        assert!(
            child.try_wait().unwrap().is_none(),
            "the run ended before it could be stopped"
        );
        assert!(start.elapsed() < Duration::from_secs(60), "no rows written");
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Starts the long run into `out`, stderr kept.
fn spawn_long(extra: &[&str], out: &Path) -> Child {
    bin()
        .args(LONG)
        .args(extra)
        .arg("--out")
        .arg(out)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

#[test]
fn overwrite_replaces_the_old_run_whole() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r");
    // A first run with a trajectory, then one without it over it.
    ok(&quick(
        &["--backend", "cpu", "--set", "run.trajectory_every=500"],
        &out,
    ));
    assert!(out.join("trajectory.xyz").exists());
    let again = quick(&["--backend", "cpu", "--set", "base.seed=7"], &out);
    assert_eq!(again.status.code(), Some(1), "a second run into the folder");
    assert!(String::from_utf8_lossy(&again.stderr).contains("--overwrite"));
    ok(&quick(
        &["--backend", "cpu", "--set", "base.seed=7", "--overwrite"],
        &out,
    ));
    assert_eq!(
        names(&out),
        ["mu_t.png", "mu_t.svg", "summary.json", "timeseries.csv"],
        "only the new run's files"
    );
    let s = json(&out.join("summary.json"));
    assert_eq!(s["status"], "completed");
    assert_eq!(s["params"]["base"]["seed"], 7);
    assert_eq!(s["config_hash"].as_str().map(str::len), Some(16));
}

#[test]
fn a_killed_run_leaves_a_folder_of_that_run_only() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r");
    ok(&quick(&["--backend", "cpu"], &out));
    let mut child = spawn_long(&["--set", "base.seed=7", "--overwrite"], &out);
    wait_for_rows(&mut child, &out, 3);
    signal(&child, "-KILL");
    child.wait().unwrap();
    // The summary is that of the killed run (seed 7, still "running"), and
    // nothing of the first run (seed 1, completed) is left.
    let s = json(&out.join("summary.json"));
    assert_eq!(s["status"], "running");
    assert_eq!(s["params"]["base"]["seed"], 7);
    assert_eq!(s["config"]["base"]["seed"], 7);
    assert_eq!(names(&out), ["summary.json", "timeseries.csv"]);
    let text = std::fs::read_to_string(out.join("timeseries.csv")).unwrap();
    assert!(text.lines().count() > 3);
}

#[test]
fn ctrl_c_exits_130_with_valid_files() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r");
    let mut child = spawn_long(&[], &out);
    wait_for_rows(&mut child, &out, 2);
    signal(&child, "-INT");
    let o = child.wait_with_output().unwrap();
    assert_eq!(
        o.status.code(),
        Some(130),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let s = json(&out.join("summary.json"));
    assert_eq!(s["status"], "interrupted");
    let rows = std::fs::read_to_string(out.join("timeseries.csv")).unwrap();
    let n = rows.lines().count();
    assert!(
        n > 2 && rows.lines().all(|l| l.split(',').count() == 20),
        "{n} rows"
    );
    assert!(out.join("mu_t.png").exists(), "the plot of what was run");

    // A sweep too.
    let cfg = dir.path().join("sweep.toml");
    std::fs::write(
        &cfg,
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/configs/default.toml"))
            .unwrap()
            + "[sweep]\n[[sweep.param]]\nkey = \"piston.v\"\nvalues = [0.1, 0.11]\n",
    )
    .unwrap();
    let sout = dir.path().join("s");
    let mut child = bin()
        .args([
            "sweep",
            "--backend",
            "cpu",
            "-q",
            "--threads",
            "1",
            "--set",
            "run.distance=400",
            "--set",
            "run.sample_every=50",
            "--out",
        ])
        .arg(&sout)
        .arg(&cfg)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    wait_for_rows(&mut child, &sout.join("runs/run_0000"), 2);
    signal(&child, "-INT");
    let st = child.wait().unwrap();
    assert_eq!(st.code(), Some(130));
    assert_eq!(
        json(&sout.join("runs/run_0000/summary.json"))["status"],
        "interrupted"
    );
    assert_eq!(json(&sout.join("sweep.json"))["complete"], false);
}

#[test]
fn a_full_disk_leaves_no_temporary_file_and_names_folder_and_cause() {
    // A file-size limit makes writes fail as a full disk does (EFBIG rather
    // than ENOSPC, the same code path); SIGXFSZ is ignored so that the
    // write returns the error instead of killing the process.
    for limit_blocks in [4, 16] {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("r");
        let cmd = format!("trap '' XFSZ; ulimit -f {limit_blocks}; exec \"$0\" \"$@\"");
        let o = Command::new("sh")
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .env("NODEVICE_SELECT", "1")
            .args(["-c", &cmd, BIN, "run", "configs/default.toml", "-q"])
            .args(QUICK_SETS)
            .args(["--backend", "cpu", "--set", "run.sample_every=5", "--out"])
            .arg(&out)
            .output()
            .unwrap();
        let e = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "limit {limit_blocks}: {e}");
        assert!(
            e.contains(&out.display().to_string()) && e.contains("File too large"),
            "limit {limit_blocks}: {e}"
        );
        assert!(e.contains("ulimit") || e.contains("disk"), "{e}");
        let left = names(&out);
        assert!(
            left.iter().all(|n| !n.contains(".tmp")),
            "limit {limit_blocks}: {left:?}"
        );
        // What is there is whole: the summary parses.
        if out.join("summary.json").exists() {
            json(&out.join("summary.json"));
        }
    }
}

#[test]
fn runs_that_go_physically_wrong_say_so() {
    let dir = tempfile::tempdir().unwrap();
    // A piston far faster than sound and with no acceleration phase.
    let o = bin()
        .args([
            "run",
            "configs/default.toml",
            "--backend",
            "cpu",
            "-q",
            "--set",
            "piston.v=1000",
            "--set",
            "piston.t_a=0",
            "--set",
            "run.settle_distance=0",
            "--out",
        ])
        .arg(dir.path().join("fast"))
        .output()
        .unwrap();
    let text = ok(&o);
    assert!(text.contains("outruns the lattice's sound speed"), "{text}");
    let w = json(&dir.path().join("fast/summary.json"))["warnings"].to_string();
    assert!(
        w.contains("sound speed") && w.contains("exceeds the slider's length"),
        "{w}"
    );
    // At the stability limit the thesis stepper's energy balance fails.
    let o = quick(
        &["--backend", "cpu", "--set", "integrator.dt_safety=0.9999"],
        &dir.path().join("edge"),
    );
    let text = ok(&o);
    assert!(text.contains("warning: energy balance"), "{text}");
    let w = json(&dir.path().join("edge/summary.json"))["warnings"].to_string();
    assert!(
        w.contains("energy balance") && w.contains("exceeds 0.1"),
        "{w}"
    );
    // The default run does not warn.
    let o = quick(&["--backend", "cpu"], &dir.path().join("ok"));
    let text = ok(&o);
    assert!(!text.contains("energy balance |"), "{text}");
    assert!(json(&dir.path().join("ok/summary.json"))["warnings"]
        .as_array()
        .unwrap()
        .iter()
        .all(|w| !w.as_str().unwrap().contains("energy")));
}

#[test]
fn check_estimates_memory_and_wall_time() {
    let o = bin()
        .args([
            "check",
            "configs/default.toml",
            "--set",
            "integrator.dt=1e-9",
        ])
        .output()
        .unwrap();
    let s = ok(&o);
    assert!(
        s.contains("memory            about") && s.contains("available"),
        "{s}"
    );
    // 1.05e14 particle-steps at 2–6e7 per second: weeks to months.
    let days: f64 = s
        .lines()
        .find(|l| l.starts_with("wall time"))
        .and_then(|l| l.split_whitespace().nth(3)?.parse().ok())
        .unwrap_or_else(|| panic!("no wall time in days: {s}"));
    assert!((15.0..200.0).contains(&days), "{days} days");
    assert!(s.contains("days"));
    let o = bin()
        .args([
            "check",
            "configs/default.toml",
            "--set",
            "slider.x=16384",
            "--set",
            "slider.y=16384",
        ])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("64.0 GiB") && e.contains("available"), "{e}");
}

#[test]
fn a_sweep_with_failed_runs_exits_3_and_keeps_the_rest() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("sweep.toml");
    std::fs::write(
        &cfg,
        "[slider]\nx = 8\ny = 2\n[material]\nk1 = 500.0\nq = 0.2\n[piston]\nt_a = 2.0\n[run]\ndistance = 2.5\nsettle_distance = 0.2\nwindow = 0.5\n[sweep]\n[[sweep.param]]\nkey = \"integrator.dt\"\nvalues = [0.002, 5.0]\n",
    )
    .unwrap();
    let o = bin()
        .args(["sweep", "--backend", "cpu", "-q", "--out"])
        .arg(dir.path().join("s"))
        .arg(&cfg)
        .output()
        .unwrap();
    assert_eq!(
        o.status.code(),
        Some(3),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("1 run(s) failed") && e.contains("runs.csv"),
        "{e}"
    );
    let s = json(&dir.path().join("s/sweep.json"));
    assert_eq!(
        (s["runs_completed"].as_u64(), s["runs_failed"].as_u64()),
        (Some(1), Some(1))
    );
    assert_eq!(s["complete"], true);
}

#[test]
fn no_device_select_warning_on_gpu_runs() {
    if gpu_common::gpu().is_none() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let o = quick_cmd()
        .env_remove("NODEVICE_SELECT")
        .env_remove("XDG_RUNTIME_DIR")
        .args(["--backend", "vulkan", "--out"])
        .arg(dir.path().join("g"))
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{e}");
    assert!(!e.contains("XDG_RUNTIME_DIR"), "{e}");
}

#[test]
fn threads_on_a_gpu_sweep_are_refused() {
    if gpu_common::gpu().is_none() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let o = bin()
        .args([
            "sweep",
            "configs/sweep-load.toml",
            "--backend",
            "vulkan",
            "--threads",
            "2",
            "--out",
        ])
        .arg(dir.path().join("s"))
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(
        e.contains("--threads") && e.contains("--backend cpu"),
        "{e}"
    );
    assert!(!dir.path().join("s").exists());
}

#[test]
fn auto_never_takes_gl_unless_asked() {
    // Vulkan hidden, WGPU_BACKEND unset: GL through EGL may be there (Mesa
    // on this machine has it), but auto goes to the CPU.
    let dir = tempfile::tempdir().unwrap();
    let o = quick_cmd()
        .env("VK_DRIVER_FILES", "/nonexistent.json")
        .env("VK_ICD_FILENAMES", "/nonexistent.json")
        .env_remove("WGPU_BACKEND")
        .args(["--backend", "auto", "--out"])
        .arg(dir.path().join("a"))
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{e}");
    assert!(e.contains("no GPU, using cpu-fast"), "{e}");
    let backend = json(&dir.path().join("a/summary.json"))["backend"].clone();
    assert!(
        backend
            .as_str()
            .is_some_and(|b| b.starts_with("cpu-fast (f32, ")),
        "{backend}"
    );
}

#[test]
fn a_really_full_disk_names_the_folder_and_leaves_no_temporary_file() {
    // A 64 KiB tmpfs, where root may mount one (CI is root); else skipped.
    let dir = tempfile::tempdir().unwrap();
    let fs = dir.path().join("small");
    std::fs::create_dir(&fs).unwrap();
    let mounted = Command::new("mount")
        .args(["-t", "tmpfs", "-o", "size=64k", "tmpfs"])
        .arg(&fs)
        .status()
        .is_ok_and(|s| s.success());
    if !mounted {
        gpu_common::skip("the full-disk test: cannot mount a tmpfs here (needs root)");
        return;
    }
    let out = fs.join("r");
    let o = quick(
        &[
            "--backend",
            "cpu",
            "--set",
            "run.sample_every=2",
            "--set",
            "run.distance=40",
        ],
        &out,
    );
    let names_left = names(&out);
    let summary = std::fs::read_to_string(out.join("summary.json")).unwrap_or_default();
    let rows = std::fs::read_to_string(out.join("timeseries.csv")).unwrap_or_default();
    let _ = Command::new("umount").arg(&fs).status();
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{e}");
    // The folder is consistent: the summary says the run failed and why,
    // and timeseries.csv holds whole rows, the cut one removed.
    let s: serde_json::Value = serde_json::from_str(&summary)
        .unwrap_or_else(|err| panic!("summary.json is not JSON ({err}): {summary}"));
    assert_eq!(s["status"], "failed", "{summary}");
    assert!(
        s["error"]
            .as_str()
            .is_some_and(|m| m.contains("No space left")),
        "{summary}"
    );
    assert!(rows.lines().count() > 1, "no row was kept");
    assert!(rows.ends_with('\n'), "timeseries.csv ends mid-row");
    let fields = rows.lines().next().unwrap().split(',').count();
    assert!(
        rows.lines().all(|l| l.split(',').count() == fields),
        "a torn row in timeseries.csv"
    );
    assert!(
        e.contains(&out.display().to_string())
            && e.contains("No space left on device")
            && e.contains("disk is full"),
        "{e}"
    );
    assert!(
        names_left.iter().all(|n| !n.contains(".tmp")),
        "{names_left:?}"
    );
}
