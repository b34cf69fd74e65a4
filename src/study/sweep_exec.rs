//! Executing a [`SweepPlan`]: each run in its own folder (`runs/run_NNNN/`
//! with its summary.json, timeseries.csv and µ(t) plot), independent runs on
//! all CPU cores or one after another on a GPU, resumable, shardable; then
//! the aggregation over replicas, the fits and the plots.
//!
//! Every run folder records the fingerprint of the config it ran
//! ([`crate::config::Params::fingerprint`]), and so does sweep_plan.json for
//! every run of the plan: `--resume`, `merge` and the aggregation reuse a
//! run only when the two match.

pub use super::aggregate::{aggregate, plot_run};
use super::checkpoint::Checkpoint;
use super::estimate::{self, Engine};
pub use super::merge::{merge, MergeOptions, MergeOutcome};
use super::summary::Summary;
use super::sweep::{PlanFile, RunSpec, SweepPlan};
use super::{run, start_state, Batch, Progress, RunMachine, RunOptions, Status};
use crate::cpu::CpuStepper;
use crate::error::{Error, Result};
use crate::fast::{self, FastOptions, FastStepper};
use crate::gpu::{EnsReq, Ensemble, GpuContext, GpuOptions, GpuStepper, BATCH_CAP, WORKGROUP_CAP};
use crate::output::folder::{self, json_diff, Reuse, RUNS_DIR};
use crate::stepper::Stepper;
use crate::System;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

/// Where the runs of a sweep execute.
#[derive(Clone)]
pub enum Executor {
    /// The f64 CPU reference, `threads` runs at a time.
    Cpu { threads: usize },
    /// The fast CPU stepper, `runs` runs at a time on `cores` cores: each
    /// run takes its share of them (fast::default_threads), so a few large
    /// sliders split the cores between runs and threads. With `auto` a run
    /// cpu-fast cannot do (junction adhesion) falls back to the reference.
    CpuFast {
        runs: usize,
        cores: usize,
        auto: bool,
    },
    /// A GPU, one run at a time.
    Gpu(Arc<GpuContext>),
}

impl Executor {
    /// Refuses `runs` when the largest of them, as many at a time as this
    /// executor runs, needs more memory than this machine has.
    pub fn check_memory(&self, runs: &[&RunSpec]) -> Result<()> {
        let n = runs.len().max(1);
        let (engine, concurrent) = match self {
            Executor::Gpu(_) => (Engine::Gpu, 1),
            Executor::Cpu { threads } => (Engine::CpuF64, (*threads).min(n)),
            Executor::CpuFast { runs, .. } => (Engine::CpuF64, (*runs).min(n)),
        };
        match runs
            .iter()
            .filter_map(|r| r.config.as_ref().ok().map(|(_, p)| p))
            .max_by_key(|p| estimate::host_bytes(p, engine))
        {
            Some(p) => estimate::check_memory(p, engine, concurrent),
            None => Ok(()),
        }
    }
}

/// Options of a sweep.
#[derive(Clone)]
pub struct SweepOptions {
    pub out: PathBuf,
    pub executor: Executor,
    /// Continue the sweep in `out`: skip its completed runs of the same
    /// config, rerun the others; refuse runs of another config.
    pub resume: bool,
    /// Remove the sweep in `out` (its own files only) and start again.
    pub overwrite: bool,
    /// Shard k of n (1-based); (1, 1) is the whole sweep.
    pub shard: (usize, usize),
    pub interrupt: Option<Arc<AtomicBool>>,
    pub progress: Progress,
    /// On a GPU, advance small sliders of the same size together (default).
    pub batch: bool,
}

/// What a sweep did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SweepOutcome {
    pub completed: usize,
    pub failed: usize,
    pub skipped: usize,
    pub interrupted: bool,
}

fn run_dir(out: &Path, id: &str) -> PathBuf {
    out.join(RUNS_DIR).join(id)
}

/// Whether the run folder holds a completed run of the planned config.
fn completed(out: &Path, spec: &RunSpec) -> bool {
    Summary::read(&run_dir(out, &spec.id).join("summary.json"))
        .is_some_and(|s| s.status == Status::Completed && s.config_hash == spec.fingerprint())
}

/// Before a resumed sweep starts: every run folder in `out` must be a run of
/// `plan` that ran the config the plan now gives it. Lists the others.
fn check_resumable(plan: &SweepPlan, out: &Path) -> Result<()> {
    let mut conflicts = vec![];
    let mut names: Vec<String> = std::fs::read_dir(out.join(RUNS_DIR))
        .map(|rd| {
            rd.flatten()
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .collect()
        })
        .unwrap_or_default();
    names.sort();
    for name in names {
        let Some(spec) = plan.runs.iter().find(|r| r.id == name) else {
            conflicts.push(format!(
                "runs/{name} is not a run of this sweep (it has {} runs)",
                plan.runs.len()
            ));
            continue;
        };
        // A folder without a summary was killed before its run started.
        let Some(s) = Summary::read(&run_dir(out, &name).join("summary.json")) else {
            continue;
        };
        if s.config_hash != spec.fingerprint() {
            let json =
                |c: Option<&crate::config::Config>| serde_json::to_value(c).unwrap_or_default();
            let planned = spec.config.as_ref().ok().map(|(c, _)| c);
            let mut d = json_diff(&json(s.config.as_ref()), &json(planned), 3);
            if d.is_empty() {
                d = vec!["the resolved parameters differ".into()];
            }
            conflicts.push(format!("runs/{name} ran another config ({})", d.join("; ")));
        }
    }
    if conflicts.is_empty() {
        return Ok(());
    }
    let n = conflicts.len();
    conflicts.truncate(5);
    Err(Error::output(
        out,
        format!(
            "--resume: {n} run folder(s) do not belong to the sweep as now configured: {}{}; a resumed sweep reuses only runs of the same config, so choose another --out, or pass --overwrite (instead of --resume) to start again",
            conflicts.join("; "),
            if n > 5 { "; …" } else { "" }
        ),
    ))
}

/// Checks the plan and the folder before anything runs, prepares the folder
/// and writes the plan; returns the shard's runs still to do and how many
/// are done already.
fn prepare<'p>(plan: &'p SweepPlan, opts: &SweepOptions) -> Result<(Vec<&'p RunSpec>, usize)> {
    let (k, n) = opts.shard;
    let mine = plan.shard(k, n)?;
    if opts.resume && opts.overwrite {
        return Err(Error::config(
            "--resume / --overwrite",
            "both",
            "one of the two",
            "--resume continues the sweep in the folder, --overwrite replaces it",
        ));
    }
    if !mine.is_empty() && mine.iter().all(|r| r.config.is_err()) {
        let e = mine[0].config.as_ref().err().cloned().unwrap_or_default();
        return Err(Error::output(
            &opts.out,
            format!("no run of this sweep resolves, so none was started; the first error: {e}"),
        ));
    }
    let reuse = match (opts.resume, opts.overwrite) {
        (true, _) => Reuse::Resume,
        (_, true) => Reuse::Overwrite,
        _ => Reuse::Refuse,
    };
    if folder::prepare_sweep(&opts.out, reuse)? {
        check_resumable(plan, &opts.out)?;
    }
    PlanFile::of(plan, (k, n)).write(&opts.out)?;
    let todo: Vec<&RunSpec> = mine
        .iter()
        .filter(|r| !(opts.resume && completed(&opts.out, r)))
        .copied()
        .collect();
    let skipped = mine.len() - todo.len();
    Ok((todo, skipped))
}

/// Counts finished runs (completed, failed; an interrupted run is neither)
/// and shows them on a bar or in log lines.
struct Tally<'a> {
    opts: &'a SweepOptions,
    total: usize,
    counts: Mutex<(usize, usize)>,
    bar: Option<indicatif::ProgressBar>,
}

impl<'a> Tally<'a> {
    fn new(opts: &'a SweepOptions, total: usize) -> Self {
        let bar = (opts.progress == Progress::Bar).then(|| {
            let b = indicatif::ProgressBar::new(total as u64);
            if let Ok(s) = indicatif::ProgressStyle::with_template(
                "{spinner} [{elapsed_precise}] {wide_bar} {pos}/{len} runs  ETA {eta}  {msg}",
            ) {
                b.set_style(s);
            }
            b
        });
        Tally {
            opts,
            total,
            counts: Mutex::new((0, 0)),
            bar,
        }
    }

    fn stopped(&self) -> bool {
        self.opts
            .interrupt
            .as_ref()
            .is_some_and(|f| f.load(Ordering::Relaxed))
    }

    fn count(&self, ok: bool) {
        let mut t = self.counts.lock().unwrap_or_else(|p| p.into_inner());
        if ok {
            t.0 += 1;
        } else if !self.stopped() {
            t.1 += 1;
        }
        if let Some(b) = &self.bar {
            b.inc(1);
            b.set_message(format!("{} failed", t.1));
        } else if self.opts.progress == Progress::Log {
            eprintln!("  run {}/{} done ({} failed)", t.0 + t.1, self.total, t.1);
        }
    }
}

/// Runs `todo` on the CPU, `threads` at a time.
fn run_on_cpu(
    todo: &[&RunSpec],
    (threads, fast): (usize, Option<(usize, bool)>),
    opts: &SweepOptions,
    tally: &Tally,
) {
    let next = AtomicUsize::new(0);
    let how = match fast {
        Some((cores, auto)) => Make::Fast { cores, auto },
        None => Make::Cpu,
    };
    let work = || loop {
        let i = next.fetch_add(1, Ordering::Relaxed);
        if i >= todo.len() || tally.stopped() {
            break;
        }
        tally.count(run_one(todo[i], how, opts));
    };
    std::thread::scope(|s| {
        for _ in 0..threads.max(1).min(todo.len().max(1)) {
            s.spawn(work);
        }
    });
}

/// Runs `todo` on a GPU: small sliders of the same size (and junction
/// slots, a kernel constant) advance together in the same dispatches (one
/// workgroup each); the rest one after another.
fn run_on_gpu(c: &Arc<GpuContext>, todo: &[&RunSpec], opts: &SweepOptions, tally: &Tally) {
    type Key = (u32, u32, Option<usize>);
    let mut groups: std::collections::BTreeMap<Key, Vec<&RunSpec>> = Default::default();
    let mut single = Vec::new();
    for r in todo {
        match &r.config {
            Ok((_, p))
                if opts.batch
                    && p.n_particles() <= WORKGROUP_CAP as u64
                    && p.trajectory_every == 0 =>
            {
                let slots = p.adhesion.map(|a| a.slots as usize);
                groups.entry((p.nx, p.ny, slots)).or_default().push(r)
            }
            _ => single.push(*r),
        }
    }
    for chunk in groups.values().flat_map(|g| g.chunks(ENSEMBLE_CHUNK)) {
        if tally.stopped() {
            break;
        }
        match run_ensemble(c, chunk, opts) {
            Ok(results) => results.into_iter().for_each(|ok| tally.count(ok)),
            // The device failed: fall back to one run at a time.
            Err(e) => {
                eprintln!(
                    "ensemble of {} runs failed ({e}); running them one at a time",
                    chunk.len()
                );
                chunk
                    .iter()
                    .for_each(|r| tally.count(run_one(r, Make::Gpu(c), opts)))
            }
        }
    }
    for r in single {
        if tally.stopped() {
            break;
        }
        tally.count(run_one(r, Make::Gpu(c), opts));
    }
}

/// Which stepper a run of a sweep gets.
#[derive(Clone, Copy)]
enum Make<'a> {
    Cpu,
    /// cpu-fast with its share of `cores`; `auto`: the reference for what
    /// cpu-fast lacks.
    Fast {
        cores: usize,
        auto: bool,
    },
    Gpu(&'a Arc<GpuContext>),
}

impl Make<'_> {
    /// How the run of `dir` goes on from its checkpoint: cpu-fast on the
    /// threads it started with (its sums, hence the last bits of its
    /// measurements, depend on them), though this sweep's share of the
    /// cores may differ (fewer runs left).
    fn resumed(self, dir: &Path) -> Self {
        let Make::Fast { auto, .. } = self else {
            return self;
        };
        match Checkpoint::read(dir).ok().and_then(|c| c.snapshot.threads) {
            Some(cores) => Make::Fast { cores, auto },
            None => self,
        }
    }

    fn stepper(self, sys: &System, st: &[crate::model::ParticleState]) -> Result<Box<dyn Stepper>> {
        Ok(match self {
            Make::Gpu(c) => Box::new(GpuStepper::new(c.clone(), sys, st, GpuOptions::default())?),
            Make::Fast { auto: true, .. } if fast::lacks(&sys.params) => {
                Box::new(CpuStepper::<f64>::new(sys, st))
            }
            Make::Fast { cores, .. } => {
                let opts = FastOptions {
                    threads: Some(fast::default_threads(&sys.params, cores)),
                    level: None,
                };
                Box::new(FastStepper::new(sys, st, opts)?)
            }
            Make::Cpu => Box::new(CpuStepper::<f64>::new(sys, st)),
        })
    }
}

/// Runs the shard's runs of `plan` into `opts.out`, then aggregates every run
/// of the plan found there.
pub fn run_sweep(plan: &SweepPlan, opts: &SweepOptions) -> Result<SweepOutcome> {
    let (todo, skipped) = prepare(plan, opts)?;
    let tally = Tally::new(opts, todo.len());
    match &opts.executor {
        Executor::Cpu { threads } => run_on_cpu(&todo, (*threads, None), opts, &tally),
        &Executor::CpuFast { runs, cores, auto } => {
            let share = (cores / runs.min(todo.len()).max(1)).max(1);
            run_on_cpu(&todo, (runs, Some((share, auto))), opts, &tally)
        }
        Executor::Gpu(c) => run_on_gpu(c, &todo, opts, &tally),
    }
    if let Some(b) = &tally.bar {
        b.finish_and_clear();
    }
    let interrupted = tally.stopped();
    let (completed, failed) = tally.counts.into_inner().unwrap_or_else(|p| p.into_inner());
    aggregate(&opts.out)?;
    Ok(SweepOutcome {
        completed,
        failed,
        skipped,
        interrupted,
    })
}

/// Systems per ensemble dispatch.
const ENSEMBLE_CHUNK: usize = 256;

/// Seconds of wall time between the checkpoints of a sweep's run on its
/// own stepper (it keeps one when interrupted too): `sweep --resume` goes
/// on from it. Runs of an ensemble are small and start again instead.
pub const RUN_CHECKPOINT_EVERY: f64 = 600.0;

/// The options of a run of the sweep: going on from its checkpoint
/// (`resume`), or started again, its old files removed.
fn run_options(spec: &RunSpec, opts: &SweepOptions, resume: bool) -> Option<RunOptions> {
    let (cfg, _) = spec.config.as_ref().ok()?;
    Some(RunOptions {
        out_dir: Some(run_dir(&opts.out, &spec.id)),
        progress: Progress::Quiet,
        interrupt: opts.interrupt.clone(),
        config: Some(cfg.clone()),
        keep_rows: false,
        overwrite: !resume,
        checkpoint_every: Some(RUN_CHECKPOINT_EVERY),
        resume,
        ..RunOptions::default()
    })
}

/// One run on its own stepper; true when it completed. A resumed sweep
/// goes on from the run's checkpoint, if it kept one, and starts the run
/// again when the checkpoint cannot be used (another backend, damaged).
fn run_one(spec: &RunSpec, how: Make, opts: &SweepOptions) -> bool {
    let dir = run_dir(&opts.out, &spec.id);
    let resume = opts.resume && super::checkpoint::path(&dir).exists();
    let how = if resume { how.resumed(&dir) } else { how };
    let (Ok((_, params)), Some(ro)) = (&spec.config, run_options(spec, opts, resume)) else {
        let e = spec.config.as_ref().err().cloned().unwrap_or_default();
        write_failed(&dir, spec, &e);
        return false;
    };
    // Errors before the run starts are recorded here; the run records its
    // own (summary.json with the error, by RunMachine::finish).
    let started = (|| -> Result<(System, Box<dyn Stepper>)> {
        let sys = System::new(params.clone())?;
        let st = start_state(&sys);
        let stepper = how.stepper(&sys, &st)?;
        Ok((sys, stepper))
    })();
    let (sys, mut stepper) = match started {
        Ok(s) => s,
        Err(e) => {
            write_failed(&dir, spec, &e.to_string());
            return false;
        }
    };
    let outcome = match run(&sys, stepper.as_mut(), &ro) {
        Err(e @ Error::Checkpoint { .. }) if resume => {
            eprintln!("{}: {e}; the sweep runs it again from its start", spec.id);
            let again = RunOptions {
                resume: false,
                overwrite: true,
                ..ro.clone()
            };
            how.stepper(&sys, &start_state(&sys))
                .and_then(|mut s| run(&sys, s.as_mut(), &again))
        }
        o => o,
    };
    let Ok(o) = outcome else {
        return false;
    };
    let _ = plot_run(&dir);
    o.status == Status::Completed
}

/// Records a run that could not start or finish, with its error and the
/// config it was given, so the sweep goes on and runs.csv lists it as
/// failed.
fn write_failed(dir: &Path, spec: &RunSpec, error: &str) {
    if folder::prepare_run(dir, true).is_err() {
        return;
    }
    let config = spec.config.as_ref().ok().map(|(c, _)| c);
    let _ = Summary::failed(config, spec.fingerprint(), error).write(&dir.join("summary.json"));
}

/// One system's share of an ensemble round: the walls of its next steps
/// (at most BATCH_CAP of its batch), whether the first is sampled, where in
/// the batch they end, and whether it is observed after them: at the
/// batch's end, or after Ctrl-C (`stop`), when its run stops there.
struct Round {
    walls: Vec<f64>,
    sample: bool,
    end: usize,
    observe: bool,
}

fn next_rounds(
    current: &[Option<(Batch, usize)>],
    machines: &[Option<RunMachine>],
    stop: bool,
) -> Vec<Option<Round>> {
    current
        .iter()
        .zip(machines)
        .map(|(c, m)| {
            let ((b, off), m) = (c.as_ref()?, m.as_ref()?);
            let end = (off + BATCH_CAP).min(b.len);
            Some(Round {
                walls: m.walls(b, *off..end),
                sample: b.sample && *off == 0,
                end,
                observe: end == b.len || stop,
            })
        })
        .collect()
}

/// Runs `specs` (same X × Y, small) together on an [`Ensemble`]: each run's
/// [`RunMachine`] asks for its batches, which go to the device in rounds of
/// at most BATCH_CAP steps per system. Returns whether each completed.
fn run_ensemble(
    ctx: &Arc<GpuContext>,
    specs: &[&RunSpec],
    opts: &SweepOptions,
) -> Result<Vec<bool>> {
    let systems: Vec<System> = specs
        .iter()
        .map(|r| match &r.config {
            Ok((_, p)) => System::new(p.clone()),
            Err(e) => Err(Error::Gpu(e.clone())),
        })
        .collect::<Result<_>>()?;
    let ropts: Vec<RunOptions> = specs
        .iter()
        .filter_map(|r| run_options(r, opts, false))
        .collect();
    let states: Vec<_> = systems.iter().map(start_state).collect();
    let refs: Vec<&System> = systems.iter().collect();
    let mut ens = Ensemble::new(ctx.clone(), &refs, &states)?;
    let label = format!(
        "gpu: {} [ensemble of {}, one workgroup each]",
        ctx.describe(),
        systems.len()
    );
    let mut machines: Vec<Option<RunMachine>> = systems
        .iter()
        .zip(&ropts)
        .zip(specs)
        .map(|((s, o), r)| {
            RunMachine::new(s, o, label.clone())
                .map_err(|e| write_failed(&run_dir(&opts.out, &r.id), r, &e.to_string()))
                .ok()
        })
        .collect();
    let mut done = vec![false; specs.len()];
    // The batch each machine is in, and how many of its steps went already.
    let mut current: Vec<Option<(Batch, usize)>> = vec![None; specs.len()];
    loop {
        for s in 0..specs.len() {
            if current[s].is_some() {
                continue;
            }
            let Some(m) = machines[s].as_mut() else {
                continue;
            };
            match m.next(ens.frame(s)) {
                Some(b) => current[s] = Some((b, 0)),
                None => {
                    if let Some(m) = machines[s].take() {
                        let dir = run_dir(&opts.out, &specs[s].id);
                        done[s] = match m.finish(None) {
                            Ok(o) => o.status == Status::Completed,
                            Err(e) => {
                                write_failed(&dir, specs[s], &e.to_string());
                                false
                            }
                        };
                        let _ = plot_run(&dir);
                    }
                }
            }
        }
        if current.iter().all(|c| c.is_none()) {
            break;
        }
        let stop = machines.iter().flatten().any(RunMachine::interrupted);
        let rounds = next_rounds(&current, &machines, stop);
        let reqs: Vec<Option<EnsReq>> = rounds
            .iter()
            .map(|r| {
                r.as_ref().map(|r| EnsReq {
                    walls: &r.walls,
                    sample: r.sample,
                    observe: r.observe,
                })
            })
            .collect();
        let observed: Vec<bool> = reqs.iter().map(|r| r.is_some_and(|r| r.observe)).collect();
        let got = ens.round(&reqs)?;
        for s in 0..specs.len() {
            let Some((_, off)) = current[s].as_mut() else {
                continue;
            };
            if !observed[s] {
                *off += BATCH_CAP;
                continue;
            }
            current[s] = None;
            let (Some(m), Some(obs)) = (machines[s].as_mut(), got[s].as_ref()) else {
                continue;
            };
            if let Some(r) = &rounds[s] {
                m.cut_short(r.end);
            }
            match m.complete(obs, ens.frame(s)) {
                Ok(Some(shift)) => ens.rebase(s, shift),
                Ok(None) => {}
                Err(e) => {
                    if let Some(m) = machines[s].take() {
                        let _ = m.finish(Some(e));
                    }
                }
            }
        }
    }
    Ok(done)
}
