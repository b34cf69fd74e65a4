//! Ctrl-C at any dt (issue 26 item 2): a run advances a sample batch in
//! pieces of ~0.1 s and looks at the flag between them, so that SIGINT stops
//! a run or a sweep within a second however many steps lie between two
//! samples, and the piston's walls are computed a piece at a time, so that
//! memory does not grow with them. The pieces change no bit: a run in
//! pieces of one step writes the bytes of a run in whole
//! batches, on every backend.

mod common;
mod gpu_common;

use common::{bin, cpu32, cpu64, fast, signal, summary, vm_hwm_kib};
use slidefric_gpu::config::Params;
use slidefric_gpu::model::ParticleState;
use slidefric_gpu::study::checkpoint;
use slidefric_gpu::study::{self, RunOptions, Status};
use slidefric_gpu::{Stepper, System};
use std::path::Path;
use std::process::Stdio;
use std::sync::atomic::AtomicBool;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// The timed tests measure wall time: no other test of this file runs
/// beside them.
static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

fn one_at_a_time() -> std::sync::MutexGuard<'static, ()> {
    ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner())
}

type Make = dyn Fn(&System, &[ParticleState]) -> Box<dyn Stepper>;

/// The small slider sampled every 2500 steps (more than a GPU round of
/// 1024), with a trajectory frame every 5000, then `extra` tables.
fn params(extra: &str) -> Params {
    common::params(&format!(
        "{}sample_every = 2500\ntrajectory_every = 5000\n{extra}",
        common::SMALL
    ))
}

const VERLET: &str = "[integrator]\nscheme = \"velocity-verlet\"\n";
/// Adhesion with ageing and a slide–hold–slide.
const ADHESION: &str = "[adhesion]\nbreak_length = 0.004\nbeta = 0.5\ntau_c = 0.05\n\
[piston.slide_hold_slide]\nholds = [2.0, 5.0]\nslide = 1.5\n";

fn opts(dir: &Path, piece_seconds: f64) -> RunOptions {
    RunOptions {
        out_dir: Some(dir.to_path_buf()),
        keep_rows: false,
        checkpoint_every: Some(0.0),
        piece_seconds,
        ..RunOptions::default()
    }
}

/// Runs `p` in whole batches and in pieces of one step and
/// asserts the same files.
fn pieces_change_nothing(p: &Params, make: &Make) {
    let sys = System::new(p.clone()).unwrap();
    let st = study::start_state(&sys);
    let tmp = tempfile::tempdir().unwrap();
    let (whole, pieces) = (tmp.path().join("whole"), tmp.path().join("pieces"));
    let a = study::run(&sys, make(&sys, &st).as_mut(), &opts(&whole, f64::INFINITY)).unwrap();
    let b = study::run(&sys, make(&sys, &st).as_mut(), &opts(&pieces, 0.0)).unwrap();
    assert_eq!(a.status, Status::Completed);
    assert_eq!(b.status, Status::Completed);
    for f in ["timeseries.csv", "trajectory.xyz"] {
        assert!(
            std::fs::read(whole.join(f)).unwrap() == std::fs::read(pieces.join(f)).unwrap(),
            "{f}: a run in pieces of one step differs from one in whole batches ({})",
            make(&sys, &st).describe()
        );
    }
    assert_eq!(summary(&whole), summary(&pieces));
}

#[test]
fn pieces_give_the_bits_of_whole_batches_on_the_cpu() {
    let _g = one_at_a_time();
    for extra in ["", VERLET] {
        pieces_change_nothing(&params(extra), &cpu64);
        pieces_change_nothing(&params(extra), &cpu32);
        pieces_change_nothing(&params(extra), &fast(1));
        pieces_change_nothing(&params(extra), &fast(2));
    }
    pieces_change_nothing(&params(&format!("{ADHESION}{VERLET}")), &cpu64);
}

#[test]
fn pieces_give_the_bits_of_whole_batches_on_the_gpu() {
    let _g = one_at_a_time();
    let Some(ctx) = gpu_common::gpu() else {
        return;
    };
    // The three kernels: the column walker and the loop (a round of steps
    // per dispatch, here rounds of one step), and a dispatch per step.
    for (force_per_step, per_sphere_loop) in [(false, false), (false, true), (true, false)] {
        let make = gpu_common::maker(&ctx, force_per_step, per_sphere_loop);
        for extra in ["", VERLET, ADHESION] {
            pieces_change_nothing(&params(extra), &make);
        }
    }
}

/// timeseries.csv's columns that are sums over the steps (the piston's work
/// and the dissipation): split at a stop inside a batch, their last bits
/// may differ from an unbroken run's.
const SUMMED: [&str; 2] = ["w_piston", "dissipation"];

#[test]
fn a_stop_inside_a_batch_resumes_to_the_same_trajectory() {
    let _g = one_at_a_time();
    let p = params("");
    let sys = System::new(p.clone()).unwrap();
    let st = study::start_state(&sys);
    let tmp = tempfile::tempdir().unwrap();
    let (whole, parts) = (tmp.path().join("whole"), tmp.path().join("parts"));
    study::run(&sys, &mut *cpu64(&sys, &st), &opts(&whole, 0.0)).unwrap();

    let flag = Arc::new(AtomicBool::new(false));
    // Pieces of one step: the 7000th advance is inside the third batch.
    let mut stop = common::Hooked {
        flag: flag.clone(),
        stop_at_advance: 7000,
        ..common::hooked(cpu64(&sys, &st))
    };
    let o = RunOptions {
        interrupt: Some(flag),
        ..opts(&parts, 0.0)
    };
    let o = study::run(&sys, &mut stop, &o).unwrap();
    assert_eq!(o.status, Status::Interrupted);
    assert!(
        !o.steps_done.is_multiple_of(p.sample_every as u64),
        "the stop at step {} is not inside a batch",
        o.steps_done
    );
    assert!(
        o.steps_done <= 7000,
        "it went on for {} steps",
        o.steps_done
    );
    let cp = checkpoint::Checkpoint::read(&parts).unwrap();
    assert_eq!(cp.steps_done, o.steps_done);

    let resumed = RunOptions {
        resume: true,
        ..opts(&parts, 0.0)
    };
    let o = study::run(&sys, &mut *cpu64(&sys, &st), &resumed).unwrap();
    assert_eq!(o.status, Status::Completed);
    let read = |d: &Path| std::fs::read_to_string(d.join("timeseries.csv")).unwrap();
    let (a, b) = (read(&whole), read(&parts));
    let header: Vec<&str> = a.lines().next().unwrap().split(',').collect();
    assert_eq!(a.lines().count(), b.lines().count());
    for (la, lb) in a.lines().zip(b.lines()).skip(1) {
        for ((name, x), y) in header.iter().zip(la.split(',')).zip(lb.split(',')) {
            if SUMMED.contains(name) {
                let (x, y): (f64, f64) = (x.parse().unwrap(), y.parse().unwrap());
                assert!(
                    (x - y).abs() <= 1e-9 * x.abs().max(1.0),
                    "{name}: {x} vs {y}"
                );
            } else {
                assert_eq!(x, y, "{name} differs after a stop inside a batch");
            }
        }
    }
}

/// What a command did when SIGINT came `after` its start.
struct Stopped {
    /// From SIGINT to the process's exit.
    latency: Duration,
    peak_kib: u64,
    code: Option<i32>,
    stderr: String,
}

/// Starts `args` (with `--out out`), sends SIGINT after `after`, and waits
/// for the exit, reading the memory peak as it goes.
fn interrupt(args: &[&str], out: &Path, after: Duration) -> Stopped {
    let mut child = bin()
        .args(args)
        .arg("--out")
        .arg(out)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    let mut peak = 0;
    while start.elapsed() < after {
        assert!(
            child.try_wait().unwrap().is_none(),
            "{args:?} ended before it could be interrupted"
        );
        peak = peak.max(vm_hwm_kib(child.id()).unwrap_or(0));
        std::thread::sleep(Duration::from_millis(10));
    }
    signal(&child, "-INT");
    let sent = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        peak = peak.max(vm_hwm_kib(child.id()).unwrap_or(0));
        assert!(
            sent.elapsed() < Duration::from_secs(60),
            "{args:?} did not stop within 60 s of SIGINT"
        );
        std::thread::sleep(Duration::from_millis(2));
    };
    let latency = sent.elapsed();
    let mut stderr = String::new();
    use std::io::Read;
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut stderr)
        .unwrap();
    Stopped {
        latency,
        peak_kib: peak,
        code: status.code(),
        stderr,
    }
}

/// The backends a run is interrupted on: the CPU reference in f64 and f32,
/// cpu-fast on one and two threads, and the GPU where it has one.
fn backends() -> Vec<Vec<&'static str>> {
    let mut b = vec![
        vec!["--backend", "cpu"],
        vec!["--backend", "cpu", "--precision", "f32"],
        vec!["--backend", "cpu-fast", "--threads", "1"],
        vec!["--backend", "cpu-fast", "--threads", "2"],
    ];
    if gpu_common::gpu().is_some() {
        b.push(vec!["--backend", "vulkan"]);
    }
    b
}

/// A whole file's rows: every line ends with a newline, and each has the
/// header's count of fields (an empty file, before the first row, too).
fn whole_rows(path: &Path) {
    let text = std::fs::read_to_string(path).unwrap();
    if text.is_empty() {
        return;
    }
    assert!(text.ends_with('\n'), "{} ends mid-row", path.display());
    let mut lines = text.lines();
    let n = lines.next().unwrap().split(',').count();
    for l in lines {
        assert_eq!(l.split(',').count(), n, "a torn row in {}", path.display());
    }
}

#[test]
fn sigint_stops_a_run_within_a_second_at_dt_1e_8_in_bounded_memory() {
    let _g = one_at_a_time();
    let tmp = tempfile::tempdir().unwrap();
    for (i, be) in backends().iter().enumerate() {
        // dt = 1e-8: 1e8 steps between two samples (`check`), batches of
        // the 2^20 steps of batch_cap.
        let mut fine = vec!["run", "configs/default.toml", "-q"];
        fine.extend(be);
        fine.extend(["--set", "integrator.dt=1e-8"]);
        let mut coarse = fine.clone();
        *coarse.last_mut().unwrap() = "integrator.dt=1e-4";
        let out = tmp.path().join(format!("fine{i}"));
        let f = interrupt(&fine, &out, Duration::from_millis(1500));
        let c = interrupt(
            &coarse,
            &tmp.path().join(format!("coarse{i}")),
            Duration::from_millis(1500),
        );
        assert_eq!(f.code, Some(130), "{be:?}: {}", f.stderr);
        assert!(
            f.latency < Duration::from_secs(1),
            "{be:?}: {:?} from SIGINT to the exit",
            f.latency
        );
        assert!(
            f.peak_kib <= 2 * c.peak_kib,
            "{be:?}: peak {} KiB at dt = 1e-8, {} KiB at dt = 1e-4",
            f.peak_kib,
            c.peak_kib
        );
        let s = summary(&out);
        assert_eq!(s["status"], "interrupted", "{be:?}");
        assert!(
            s["steps_done"].as_u64().unwrap() > 0,
            "{be:?}: no step done"
        );
        assert!(checkpoint::path(&out).exists(), "{be:?}: no checkpoint");
        whole_rows(&out.join("timeseries.csv"));
        eprintln!(
            "{be:?}: stopped {:?} after SIGINT; peak {} KiB (dt = 1e-4: {} KiB)",
            f.latency, f.peak_kib, c.peak_kib
        );
    }
}

#[test]
fn sigint_stops_a_sweep_within_a_second() {
    let _g = one_at_a_time();
    let tmp = tempfile::tempdir().unwrap();
    let mut runs = vec![vec!["--backend", "cpu"]];
    if gpu_common::gpu().is_some() {
        // Small sliders of one size: an ensemble on the GPU.
        runs.push(vec!["--backend", "vulkan"]);
    }
    for (i, be) in runs.iter().enumerate() {
        let mut args = vec!["sweep", "configs/sweep-velocity.toml", "-q"];
        args.extend(be);
        args.extend(["--set", "integrator.dt=1e-8"]);
        let out = tmp.path().join(format!("sweep{i}"));
        let s = interrupt(&args, &out, Duration::from_millis(2500));
        assert!(
            s.latency < Duration::from_secs(1),
            "{be:?}: the sweep took {:?} from SIGINT to the exit: {}",
            s.latency,
            s.stderr
        );
        assert_ne!(s.code, Some(0), "an interrupted sweep exits non-zero");
        eprintln!("sweep {be:?}: stopped {:?} after SIGINT", s.latency);
    }
}

#[test]
fn a_second_sigint_exits_at_once() {
    let _g = one_at_a_time();
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("r");
    let mut child = bin()
        .args(["run", "configs/default.toml", "-q", "--backend", "cpu"])
        .args(["--set", "integrator.dt=1e-8", "--out"])
        .arg(&out)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    // SIGINT every 2 ms until it exits: two sent together arrive as one,
    // but the first stop (summary, figures) takes ~20 ms, in which a later
    // one is the second Ctrl-C.
    let start = Instant::now();
    while child.try_wait().unwrap().is_none() {
        signal(&child, "-INT");
        std::thread::sleep(Duration::from_millis(2));
        assert!(
            start.elapsed() < Duration::from_secs(10),
            "it does not exit"
        );
    }
    let o = child.wait_with_output().unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(130), "{e}");
    assert!(e.contains("second Ctrl-C: exiting now"), "{e}");
    // The folder is as a kill leaves it, rows whole.
    whole_rows(&out.join("timeseries.csv"));
}
