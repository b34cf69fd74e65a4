//! Checkpoint and resume of one run (`run --resume`): a run stopped part
//! way, its files then damaged as a kill between two checkpoints leaves
//! them, and resumed with a new stepper, writes the same bytes as a run
//! that never stopped — on the CPU reference in f64 and f32, cpu-fast on
//! one and two threads, and the GPU's three kernels — with junction adhesion,
//! a slide–hold–slide, velocity Verlet, a trajectory and a frame that has
//! moved. A checkpoint of another config or backend is refused by name.

mod common;
mod gpu_common;

use common::{cpu32, cpu64, hooked, summary, Hooked};
use slidefric_gpu::config::Params;
use slidefric_gpu::model::ParticleState;
use slidefric_gpu::study::checkpoint::{self, Checkpoint};
use slidefric_gpu::study::{self, RunOptions, Status};
use slidefric_gpu::{Stepper, System};
use std::io::Write;
use std::path::Path;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

/// SMALL with a trajectory frame every 400 steps, then `extra` tables.
fn params(extra: &str) -> Params {
    common::params(&format!("{}trajectory_every = 400\n{extra}", common::SMALL))
}

/// Adhesion with ageing, a slide–hold–slide (the piston stops and goes
/// again) and velocity Verlet.
const EVERYTHING: &str = "[adhesion]\nbreak_length = 0.004\nbeta = 0.5\ntau_c = 0.05\n\
[piston.slide_hold_slide]\nholds = [2.0, 5.0]\nslide = 1.5\n\
[integrator]\nscheme = \"velocity-verlet\"\n";

type Make = dyn Fn(&System, &[ParticleState]) -> Box<dyn Stepper>;

fn opts(dir: &Path) -> RunOptions {
    RunOptions {
        out_dir: Some(dir.to_path_buf()),
        keep_rows: false,
        checkpoint_every: Some(0.0),
        ..RunOptions::default()
    }
}

/// Appends what a run killed after its checkpoint would have written.
fn append(path: &Path, junk: &str) {
    let mut f = std::fs::OpenOptions::new().append(true).open(path).unwrap();
    f.write_all(junk.as_bytes()).unwrap();
}

/// Runs `p` on `make`'s steppers whole, and in three parts: stopped at
/// 40 % of its observations, resumed and stopped again 30 % later, and
/// resumed to the end; asserts the same files, and returns the checkpoint
/// of the second stop.
fn stop_and_resume(p: &Params, make: &Make) -> Checkpoint {
    let sys = System::new(p.clone()).unwrap();
    let st = study::start_state(&sys);
    let tmp = tempfile::tempdir().unwrap();
    let (whole, parts) = (tmp.path().join("whole"), tmp.path().join("parts"));
    let o = study::run(&sys, make(&sys, &st).as_mut(), &opts(&whole)).unwrap();
    assert_eq!(o.status, Status::Completed);
    assert!(
        !checkpoint::path(&whole).exists(),
        "a completed run keeps no checkpoint"
    );

    let batches = (p.steps / p.sample_every as u64) as usize;
    let mut last = None;
    for (k, tenths) in [4, 3].into_iter().enumerate() {
        let flag = Arc::new(AtomicBool::new(false));
        let mut stop = Hooked {
            flag: flag.clone(),
            stop_at: batches * tenths / 10,
            ..hooked(make(&sys, &st))
        };
        let o = RunOptions {
            interrupt: Some(flag),
            resume: k > 0,
            ..opts(&parts)
        };
        let o = study::run(&sys, &mut stop, &o).unwrap();
        assert_eq!(o.status, Status::Interrupted);
        let cp = Checkpoint::read(&parts).unwrap();
        assert_eq!(cp.steps_done, o.steps_done);
        assert!(cp.steps_done < p.steps);
        // A kill after the checkpoint: rows and a frame it does not know of.
        append(&parts.join("timeseries.csv"), "1,2,3\n");
        append(&parts.join("trajectory.xyz"), "7\nhalf a frame\n");
        last = Some(cp);
    }

    let resumed = RunOptions {
        resume: true,
        ..opts(&parts)
    };
    let o = study::run(&sys, make(&sys, &st).as_mut(), &resumed).unwrap();
    assert_eq!(o.status, Status::Completed);
    assert_eq!(o.steps_done, p.steps);
    for f in ["timeseries.csv", "trajectory.xyz"] {
        let (a, b) = (whole.join(f), parts.join(f));
        assert!(
            std::fs::read(&a).unwrap() == std::fs::read(&b).unwrap(),
            "{f} of the resumed run differs from the whole run's"
        );
    }
    assert_eq!(summary(&whole), summary(&parts));
    assert!(!checkpoint::path(&parts).exists());
    last.unwrap()
}

#[test]
fn the_reference_resumes_bit_for_bit() {
    let p = params(EVERYTHING);
    let cp = stop_and_resume(&p, &cpu64);
    // The stop came after the frame moved and junctions formed, so that
    // both were restored, not rebuilt from nothing.
    assert_ne!(cp.snapshot.frame, 0);
    let (slots, _) = cp.snapshot.junctions.as_ref().unwrap();
    assert!(slots.iter().any(|s| s.b >= 0), "no junction at the stop");
    assert!(
        cp.measurements.mu_d.len() >= 2,
        "µ_d windows were closed before the stop"
    );
    stop_and_resume(&p, &cpu32);
    // The thesis stepper, no adhesion.
    stop_and_resume(&params(""), &cpu64);
}

#[test]
fn cpu_fast_resumes_bit_for_bit_on_one_and_two_threads() {
    for threads in [1, 2] {
        let make = common::fast(threads);
        let verlet = "[integrator]\nscheme = \"velocity-verlet\"\n";
        let cp = stop_and_resume(&params(verlet), &make);
        assert_ne!(cp.snapshot.frame, 0);
    }
}

#[test]
fn every_gpu_kernel_resumes_bit_for_bit() {
    let Some(ctx) = gpu_common::gpu() else {
        return;
    };
    // The column kernel lavapipe takes, the invocation per sphere, the
    // dispatch per step; the plain model and everything at once.
    for (per_sphere_loop, force_per_step) in [(false, false), (true, false), (false, true)] {
        for extra in ["", EVERYTHING] {
            let make = gpu_common::maker(&ctx, force_per_step, per_sphere_loop);
            let cp = stop_and_resume(&params(extra), &make);
            assert_ne!(cp.snapshot.frame, 0);
        }
    }
}

/// Stops the run of `p` on the f64 reference at its first observation
/// and returns the folder.
fn stopped(p: &Params) -> tempfile::TempDir {
    let sys = System::new(p.clone()).unwrap();
    let st = study::start_state(&sys);
    let dir = tempfile::tempdir().unwrap();
    let flag = Arc::new(AtomicBool::new(true));
    let o = RunOptions {
        interrupt: Some(flag),
        ..opts(dir.path())
    };
    let r = study::run(&sys, cpu64(&sys, &st).as_mut(), &o).unwrap();
    assert_eq!(r.status, Status::Interrupted);
    dir
}

fn resume_error(p: &Params, dir: &Path, make: &Make) -> String {
    let sys = System::new(p.clone()).unwrap();
    let st = study::start_state(&sys);
    let o = RunOptions {
        resume: true,
        ..opts(dir)
    };
    match study::run(&sys, make(&sys, &st).as_mut(), &o) {
        Ok(_) => panic!("resumed what it should have refused"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn a_checkpoint_of_another_config_or_backend_is_refused() {
    let p = params("");
    let dir = stopped(&p);
    let before = std::fs::read(dir.path().join("timeseries.csv")).unwrap();

    let mut faster = p.clone();
    faster.v = 0.3;
    let e = resume_error(&faster, dir.path(), &cpu64);
    assert!(
        e.contains("another config") && e.contains("v: 0.2 → 0.3"),
        "{e}"
    );
    assert!(e.contains("--overwrite"), "{e}");

    let e = resume_error(&p, dir.path(), &cpu32);
    assert!(
        e.contains("was written on cpu (f64 reference)") && e.contains("cpu (f32 reference)"),
        "{e}"
    );
    // Refusals leave the run as it was: it still resumes.
    assert_eq!(
        std::fs::read(dir.path().join("timeseries.csv")).unwrap(),
        before
    );
    let sys = System::new(p.clone()).unwrap();
    let st = study::start_state(&sys);
    let o = RunOptions {
        resume: true,
        ..opts(dir.path())
    };
    let r = study::run(&sys, cpu64(&sys, &st).as_mut(), &o).unwrap();
    assert_eq!(r.status, Status::Completed);
}

#[test]
fn a_damaged_or_missing_checkpoint_or_a_cut_file_is_named() {
    let p = params("");
    let dir = stopped(&p);
    let cut = dir.path().join("timeseries.csv");
    let text = std::fs::read(&cut).unwrap();
    std::fs::write(&cut, &text[..text.len() / 2]).unwrap();
    let e = resume_error(&p, dir.path(), &cpu64);
    assert!(
        e.contains("timeseries.csv") && e.contains("bytes long"),
        "{e}"
    );

    std::fs::write(checkpoint::path(dir.path()), b"not cbor").unwrap();
    let e = resume_error(&p, dir.path(), &cpu64);
    assert!(
        e.contains("checkpoint.cbor") && e.contains("cannot be read"),
        "{e}"
    );

    std::fs::remove_file(checkpoint::path(dir.path())).unwrap();
    let e = resume_error(&p, dir.path(), &cpu64);
    assert!(e.contains("nothing to resume"), "{e}");

    let empty = tempfile::tempdir().unwrap();
    let e = resume_error(&p, empty.path(), &cpu64);
    assert!(e.contains("holds no run to resume"), "{e}");
}

/// A resume checks every file before it cuts any: with trajectory.xyz
/// gone, timeseries.csv keeps the rows written after the checkpoint.
#[test]
fn a_missing_file_is_named_before_any_is_cut() {
    let p = params("");
    let dir = stopped(&p);
    let ts = dir.path().join("timeseries.csv");
    append(&ts, "1,2,3\n");
    let before = std::fs::read(&ts).unwrap();
    std::fs::remove_file(dir.path().join("trajectory.xyz")).unwrap();
    let e = resume_error(&p, dir.path(), &cpu64);
    assert!(
        e.contains("trajectory.xyz") && e.contains("is missing") && e.contains("--overwrite"),
        "{e}"
    );
    assert_eq!(std::fs::read(&ts).unwrap(), before);
    // Run again without --resume: refused, naming both ways on.
    let sys = System::new(p.clone()).unwrap();
    let st = study::start_state(&sys);
    let e = study::run(&sys, cpu64(&sys, &st).as_mut(), &opts(dir.path()))
        .map(|o| o.status)
        .expect_err("ran into a stopped run's folder")
        .to_string();
    assert!(e.contains("--resume") && e.contains("--overwrite"), "{e}");
}

/// A checkpoint that cannot be written is a warning and the run goes on
/// to the same results; a run that fails keeps no checkpoint (it would
/// fail again), nor its temporary.
#[test]
fn a_failed_checkpoint_warns_and_a_failed_run_keeps_none() {
    let p = params("");
    let sys = System::new(p.clone()).unwrap();
    let st = study::start_state(&sys);
    let tmp = tempfile::tempdir().unwrap();
    let (good, bad) = (tmp.path().join("good"), tmp.path().join("bad"));
    let o = study::run(&sys, cpu64(&sys, &st).as_mut(), &opts(&good)).unwrap();
    let mut f = Hooked {
        snap_fails: true,
        ..hooked(cpu64(&sys, &st))
    };
    // A checkpoint after every batch.
    let often = |d: &Path| RunOptions {
        checkpoint_every: Some(1e-9),
        overwrite: true,
        ..opts(d)
    };
    let w = study::run(&sys, &mut f, &often(&bad)).unwrap();
    assert_eq!(w.status, Status::Completed);
    assert_eq!(w.results.mu_d, o.results.mu_d);
    assert!(
        w.warnings
            .iter()
            .any(|m| m.contains("checkpoint") && m.contains("no room")),
        "{:?}",
        w.warnings
    );
    assert!(
        summary(&bad)["warnings"].to_string().contains("no room"),
        "{}",
        summary(&bad)
    );

    let batches = (p.steps / p.sample_every as u64) as usize;
    let failing = tmp.path().join("failing");
    std::fs::create_dir(&failing).unwrap();
    std::fs::write(failing.join("checkpoint.cbor.tmp"), b"cut off").unwrap();
    let mut f = Hooked {
        fail_at: batches / 2,
        ..hooked(cpu64(&sys, &st))
    };
    let e = study::run(&sys, &mut f, &often(&failing));
    assert!(e.is_err());
    assert_eq!(summary(&failing)["status"], "failed");
    assert!(
        !checkpoint::path(&failing).exists(),
        "a failed run kept its checkpoint"
    );
    assert!(!failing.join("checkpoint.cbor.tmp").exists());
}

/// `run` killed (SIGKILL, no chance to clean up) after a checkpoint, then
/// the same command with `--resume`: the files of a run never stopped.
#[test]
fn the_command_resumes_a_killed_run() {
    let tmp = tempfile::tempdir().unwrap();
    let (whole, parts) = (tmp.path().join("whole"), tmp.path().join("parts"));
    let run = |out: &Path, more: &[&str]| {
        let mut c = common::bin();
        c.args(["run", "configs/default.toml", "--backend", "cpu", "-q"])
            .args(["--set", "run.distance=60", "--out", out.to_str().unwrap()])
            .args(more);
        c
    };
    let o = run(&whole, &[]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));

    let mut child = run(&parts, &["--checkpoint-every", "0.2"])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let cp = checkpoint::path(&parts);
    let t0 = std::time::Instant::now();
    while !cp.exists() {
        assert!(
            child.try_wait().unwrap().is_none(),
            "the run ended before its first checkpoint"
        );
        assert!(
            t0.elapsed().as_secs() < 120,
            "no checkpoint after 2 minutes"
        );
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    assert_eq!(summary(&parts)["status"], "running");

    let o = run(&parts, &["--resume"]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let same =
        |f: &str| std::fs::read(whole.join(f)).unwrap() == std::fs::read(parts.join(f)).unwrap();
    assert!(
        same("timeseries.csv"),
        "timeseries.csv differs after the resume"
    );
    assert_eq!(summary(&whole), summary(&parts));
    assert!(!cp.exists());

    // Nothing left to resume, and settings that make no sense, by name.
    let o = run(&parts, &["--resume"]).output().unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && e.contains("nothing to resume"),
        "{e}"
    );
    let o = run(&parts, &["--checkpoint-every", "-1"]).output().unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && e.contains("--checkpoint-every -1"),
        "{e}"
    );
    let o = run(&parts, &["--resume", "--overwrite"]).output().unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && e.contains("cannot be used with"),
        "{e}"
    );
}

/// Stops the run `k` of `plan` in the sweep folder `parts` half way on
/// `make`'s stepper, as a killed sweep would leave it, and marks its
/// second sample row (t → 9…), which a resume keeps and a run started
/// again writes anew; returns the rows, marked.
fn stop_in_sweep(
    plan: &slidefric_gpu::study::sweep::SweepPlan,
    parts: &Path,
    k: usize,
    make: &Make,
) -> Vec<String> {
    let spec = &plan.runs[k];
    let (cfg, p) = spec.config.as_ref().unwrap();
    let sys = System::new(p.clone()).unwrap();
    let st = study::start_state(&sys);
    let flag = Arc::new(AtomicBool::new(false));
    let mut s = Hooked {
        flag: flag.clone(),
        stop_at: (p.steps / p.sample_every as u64) as usize / 2,
        ..hooked(make(&sys, &st))
    };
    let dir = parts.join("runs").join(&spec.id);
    let o = RunOptions {
        config: Some(cfg.clone()),
        overwrite: true,
        interrupt: Some(flag),
        ..opts(&dir)
    };
    assert_eq!(
        study::run(&sys, &mut s, &o).unwrap().status,
        Status::Interrupted
    );
    let ts = dir.join("timeseries.csv");
    let text = std::fs::read_to_string(&ts).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    assert!(lines[2].starts_with('0'), "{}", lines[2]);
    lines[2].replace_range(0..1, "9");
    std::fs::write(&ts, lines.join("\n") + "\n").unwrap();
    lines
}

fn timeseries(sweep: &Path, id: &str) -> String {
    std::fs::read_to_string(sweep.join("runs").join(id).join("timeseries.csv")).unwrap()
}

/// The resumed run `id` of `parts` has the rows of `whole`'s, but for the
/// `marked` one of before its stop.
fn assert_resumed(whole: &Path, parts: &Path, id: &str, marked: &[String]) {
    let (a, b) = (timeseries(whole, id), timeseries(parts, id));
    let (a, b): (Vec<&str>, Vec<&str>) = (a.lines().collect(), b.lines().collect());
    assert_eq!(b[2], marked[2], "{id} was run again instead of resumed");
    assert_eq!(a.len(), b.len());
    for (i, (x, y)) in a.iter().zip(&b).enumerate() {
        assert!(i == 2 || x == y, "row {i} of {id} differs after the resume");
    }
    let (x, y) = (whole.join("runs").join(id), parts.join("runs").join(id));
    assert_eq!(summary(&x)["results"], summary(&y)["results"]);
    assert!(!checkpoint::path(&y).exists());
}

fn sweep_options(
    out: &Path,
    executor: slidefric_gpu::study::sweep_exec::Executor,
    resume: bool,
) -> slidefric_gpu::study::sweep_exec::SweepOptions {
    slidefric_gpu::study::sweep_exec::SweepOptions {
        out: out.to_path_buf(),
        executor,
        batch: true,
        resume,
        overwrite: false,
        shard: (1, 1),
        interrupt: None,
        progress: study::Progress::Quiet,
    }
}

/// A sweep whose run_0002 was stopped half way (and whose run_0003 was
/// stopped on another backend): `sweep --resume` goes on from run_0002's
/// checkpoint — a row from before the stop, marked, is still there —
/// and starts run_0003 again.
#[test]
fn a_resumed_sweep_goes_on_from_a_runs_checkpoint() {
    use slidefric_gpu::study::sweep::SweepPlan;
    use slidefric_gpu::study::sweep_exec::{run_sweep, Executor};
    let plan = SweepPlan::from_text(common::TINY_SWEEP, "test", &[], None).unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let (whole, parts) = (tmp.path().join("whole"), tmp.path().join("parts"));
    let so = |out: &Path, resume| sweep_options(out, Executor::Cpu { threads: 1 }, resume);
    run_sweep(&plan, &so(&whole, false)).unwrap();
    run_sweep(&plan, &so(&parts, false)).unwrap();
    let marked = stop_in_sweep(&plan, &parts, 2, &cpu64);
    stop_in_sweep(&plan, &parts, 3, &cpu32);
    let o = run_sweep(&plan, &so(&parts, true)).unwrap();
    assert_eq!((o.completed, o.skipped, o.failed), (2, 4, 0));
    assert_resumed(&whole, &parts, "run_0002", &marked);
    assert_eq!(
        timeseries(&whole, "run_0003"),
        timeseries(&parts, "run_0003")
    );
    let y = parts.join("runs").join("run_0003");
    assert_eq!(
        summary(&whole.join("runs").join("run_0003"))["results"],
        summary(&y)["results"]
    );
    assert!(!checkpoint::path(&y).exists());
    assert_eq!(common::sweep_results(&whole), common::sweep_results(&parts));
}

/// A cpu-fast sweep of two runs on two cores gives each run one thread;
/// the one run left when it resumes would get both, and so its sums
/// another order: it goes on with the one thread it started with.
#[test]
fn a_resumed_cpu_fast_sweep_keeps_a_runs_threads() {
    use slidefric_gpu::study::sweep::SweepPlan;
    use slidefric_gpu::study::sweep_exec::{run_sweep, Executor};
    // 1024 × 4 spheres: large enough for cpu-fast to use both cores.
    let text = "[slider]\nx = 1024\ny = 4\n[material]\nk1 = 500.0\nq = 0.2\n\
        [piston]\nt_a = 1.0\n[run]\ndistance = 1.5\nsettle_distance = 0.2\nwindow = 0.5\n\
        [[sweep.param]]\nkey = \"piston.v\"\nvalues = [0.2, 0.4]\n";
    let plan = SweepPlan::from_text(text, "test", &[], None).unwrap();
    let fast = Executor::CpuFast {
        runs: 2,
        cores: 2,
        auto: false,
    };
    let tmp = tempfile::tempdir().unwrap();
    let (whole, parts) = (tmp.path().join("whole"), tmp.path().join("parts"));
    run_sweep(&plan, &sweep_options(&whole, fast.clone(), false)).unwrap();
    run_sweep(&plan, &sweep_options(&parts, fast.clone(), false)).unwrap();
    let one = common::fast(1);
    let marked = stop_in_sweep(&plan, &parts, 1, &one);
    let cp = Checkpoint::read(&parts.join("runs").join("run_0001")).unwrap();
    assert_eq!(cp.snapshot.threads, Some(1));
    let o = run_sweep(&plan, &sweep_options(&parts, fast, true)).unwrap();
    assert_eq!((o.completed, o.skipped, o.failed), (1, 1, 0));
    assert_resumed(&whole, &parts, "run_0001", &marked);
}
