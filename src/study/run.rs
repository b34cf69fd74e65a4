//! The run driver: advances a stepper in batches between samples, feeds the
//! measurements, writes the outputs as it goes, and stops cleanly on Ctrl-C,
//! keeping a checkpoint from which `run --resume` goes on (checkpoint.rs).

use super::checkpoint::{self, Checkpoint};
use super::summary::{RunState, Summary};
use crate::config::{Config, Params, Scheme};
use crate::cpu::{step_particle, Coeffs};
use crate::error::{Error, Result};
use crate::model::{ParticleState, System};
use crate::observe::{Measurements, Results, Row};
use crate::output::{self, folder, TimeseriesWriter, XyzWriter};
use crate::stepper::{Observation, Stepper};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

/// How a run reports progress.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Progress {
    /// A progress bar with ETA (for a terminal).
    Bar,
    /// A plain log line every 10 % (for logs and pipes).
    Log,
    Quiet,
}

/// Options of one run.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Where to write `summary.json`, `timeseries.csv`, `trajectory.xyz`.
    pub out_dir: Option<PathBuf>,
    pub progress: Progress,
    /// Set (e.g. by Ctrl-C) to stop the run after the current batch.
    pub interrupt: Option<Arc<AtomicBool>>,
    /// The config as given, recorded in the summary.
    pub config: Option<Config>,
    /// Keep every row in memory (tests, plots).
    pub keep_rows: bool,
    /// Replace the files of a run already in `out_dir` (its own files only;
    /// see [`crate::output::folder::prepare_run`]). Without it a folder that
    /// holds anything is refused.
    pub overwrite: bool,
    /// Write a checkpoint into `out_dir` every this many seconds of wall
    /// time, and when interrupted; `Some(0.0)`: only when interrupted;
    /// `None`: never (a sweep reruns a run instead).
    pub checkpoint_every: Option<f64>,
    /// Go on with the run in `out_dir` from its checkpoint
    /// ([`RunMachine::resume`]).
    pub resume: bool,
    /// Wall time of a piece of a batch, between two looks at `interrupt`
    /// ([`PIECE_SECONDS`]; 0: one step at a time;
    /// infinite: each batch in one piece, Ctrl-C seen only between batches).
    pub piece_seconds: f64,
}

impl Default for RunOptions {
    fn default() -> Self {
        RunOptions {
            out_dir: None,
            progress: Progress::Quiet,
            interrupt: None,
            config: None,
            keep_rows: true,
            overwrite: false,
            checkpoint_every: None,
            resume: false,
            piece_seconds: PIECE_SECONDS,
        }
    }
}

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Status {
    /// Written when the run starts: a folder left in this state was killed.
    Running,
    Completed,
    Interrupted,
    Failed,
}

/// What a run returns.
#[derive(Debug, Clone)]
pub struct RunOutcome {
    pub status: Status,
    pub results: Results,
    /// The rows sampled (with `keep_rows`; after a resume, those since it).
    pub rows: Vec<Row>,
    pub steps_done: u64,
    pub wall_time: f64,
    /// What went physically wrong in a run that passed the checks (also in
    /// `summary.json` `warnings`, after the config's own warnings).
    pub warnings: Vec<String>,
    /// The whole `summary.json`.
    pub summary: Summary,
}

/// Energy-balance error |ΔE − W + D| / W above which a run is flagged.
/// Euler-trapezoid's error is first order in dt (4.3 % for the default run
/// at dt_safety 0.1, 9 % at 0.2): 10 % means the dissipation it reports is
/// off by as much. Velocity Verlet's is second order (3.6 × 10⁻⁵ at the
/// default dt, 4 × 10⁻³ at the stability limit): 1 % means something other
/// than the step size went wrong.
pub fn balance_threshold(scheme: Scheme) -> f64 {
    match scheme {
        Scheme::EulerTrapezoid => 0.10,
        Scheme::VelocityVerlet => 0.01,
    }
}

/// Warnings about a finished run whose numbers passed every check but whose
/// physics did not: an energy balance that does not close, and a piston
/// that drove into the slider further than the slider is long.
pub fn run_warnings(p: &Params, r: &Results) -> Vec<String> {
    let mut w = Vec::new();
    if let Some(e) = r.energy.balance_error {
        let limit = balance_threshold(p.scheme);
        if e > limit {
            w.push(format!(
                "energy balance |ΔE − W + D| / W = {e:.3} exceeds {limit} for {:?}: the energy terms (and the dissipation) are not to be trusted; lower integrator.dt_safety (now dt = {:.3} of the stability limit){}",
                p.scheme,
                p.dt / p.dt_max,
                if p.scheme == Scheme::EulerTrapezoid {
                    " or use integrator.scheme = \"velocity-verlet\""
                } else {
                    ""
                }
            ));
        }
    }
    if r.mu.n > 0 && r.mu.sem.is_none() {
        w.push(format!(
            "µ = {} has no standard error: {}",
            r.mu.mean
                .map_or_else(|| "n/a".into(), |m| format!("{m:.5}")),
            r.mu.note.as_deref().unwrap_or("no blocking plateau")
        ));
    }
    if let (Some(mp), Some(sp), Some(mb), Some(sb)) =
        (r.mu.mean, r.mu.sem, r.mu_load.mean, r.mu_load.sem)
    {
        let tol = 2.0 * (sp * sp + sb * sb).sqrt();
        if (mp - mb).abs() > tol {
            w.push(format!(
                "the collection phase is not steady: µ = {mp:.5} from the piston force and {mb:.5} from the base's (−F_x^base / N) differ by {:.5}, more than twice their combined error {:.5}; they differ by the slider's mean acceleration M Δv_cm / (N T), so the slider was still speeding up or slowing down: raise run.distance or run.settle_distance (MODEL §8)",
                (mp - mb).abs(),
                tol / 2.0
            ));
        }
    }
    if let Some(eps) = r.epsilon {
        if eps > p.nx as f64 {
            w.push(format!(
                "ε = {eps:.3} l0 exceeds the slider's length X = {} l0: the piston drove through the trailing edge instead of pushing the slider, so µ and ε mean nothing; lower piston.v or raise piston.t_a",
                p.nx
            ));
        }
    }
    w
}

/// The state a stepper starts from: at rest (MODEL §1). For velocity Verlet
/// the stored velocity is v(−dt/2) = v(0) − F(0) dt / 2 (leapfrog form).
pub fn start_state(system: &System) -> Vec<ParticleState> {
    let mut s = system.initial_state();
    if system.params.scheme == Scheme::VelocityVerlet {
        let c = Coeffs::<f64>::from_params(&system.params);
        let base = system.base.table(|x| x);
        let wall = system.schedule.position(0.0) + system.params.x_p0;
        let prev = s.clone();
        let nx = system.params.nx as usize;
        for (i, p) in s.iter_mut().enumerate() {
            let r = step_particle(
                &c,
                &base,
                -system.base.j_min,
                &prev,
                i % nx,
                i / nx,
                wall,
                false,
            );
            // r.state[2] = v + F dt  ⇒  v − F dt / 2 = (3 v − v') / 2.
            p[2] = prev[i][2] - 0.5 * (r.state[2] - prev[i][2]);
            p[3] = prev[i][3] - 0.5 * (r.state[3] - prev[i][3]);
        }
    }
    s
}

struct Reporter {
    mode: Progress,
    bar: Option<indicatif::ProgressBar>,
    next_log: u64,
    total: u64,
    /// The step it started at (a resumed run's), for the ETA.
    from: u64,
    started: Instant,
}

impl Reporter {
    fn new(mode: Progress, total: u64, from: u64) -> Self {
        let bar = (mode == Progress::Bar).then(|| {
            let b = indicatif::ProgressBar::new(total);
            if let Ok(style) = indicatif::ProgressStyle::with_template(
                "{spinner} [{elapsed_precise}] {wide_bar} {pos}/{len} steps  ETA {eta}  {msg}",
            ) {
                b.set_style(style);
            }
            b
        });
        if let Some(b) = &bar {
            b.set_position(from);
        }
        Reporter {
            mode,
            bar,
            next_log: from + total / 10,
            total,
            from,
            started: Instant::now(),
        }
    }

    fn update(&mut self, k: u64, row: Option<&Row>) {
        if let Some(b) = &self.bar {
            b.set_position(k);
            if let Some(r) = row {
                b.set_message(format!("t = {:.2}  µ = {:.4}", r.t, r.mu_load));
            }
        } else if self.mode == Progress::Log && k >= self.next_log && k < self.total {
            let el = self.started.elapsed().as_secs_f64();
            let frac = k as f64 / self.total as f64;
            let done = (k - self.from) as f64 / (self.total - self.from).max(1) as f64;
            eprintln!(
                "  {:5.1} %  step {k}/{}  elapsed {:.1} s  ETA {:.1} s",
                100.0 * frac,
                self.total,
                el,
                el * (1.0 - done) / done.max(1e-12)
            );
            self.next_log = k + self.total / 10;
        }
    }

    fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}

fn check_row(p: &Params, row: &Row, step: u64, j_min: i64, j_end: i64) -> Result<()> {
    let vals = [
        row.f_base_x,
        row.f_base_y,
        row.f_piston,
        row.x_cm,
        row.v_cm,
        row.e_total,
    ];
    if vals.iter().any(|v| !v.is_finite()) {
        return Err(Error::Unstable {
            t: row.t,
            step,
            reason: "a force, position or energy is not finite".into(),
        });
    }
    let n = p.n_particles() as f64;
    let scale = 1.0 + p.v * p.v + p.g.abs() * p.ny as f64;
    if row.e_kinetic / n > 1e4 * scale {
        return Err(Error::Unstable {
            t: row.t,
            step,
            reason: format!(
                "kinetic energy per sphere {:.3e} is far beyond what load and piston supply",
                row.e_kinetic / n
            ),
        });
    }
    let half = (p.nx as f64 - 1.0) / 2.0;
    let lead = row.x_cm + half;
    if lead + 3.0 >= j_end as f64 || row.x_cm - half - 3.0 <= j_min as f64 {
        return Err(Error::BaseOverrun {
            t: row.t,
            x: lead,
            end: j_end,
        });
    }
    Ok(())
}

/// One batch a run asks its stepper for: `len` steps from step `start`,
/// whether its first step is sampled, and whether a trajectory frame is due
/// before it. Its piston walls are computed a piece at a time
/// ([`RunMachine::walls`]), so that memory does not grow with the steps
/// between samples.
#[derive(Debug, Clone)]
pub struct Batch {
    pub start: u64,
    pub len: usize,
    /// The stepper's frame when the batch was handed out.
    pub frame: i64,
    pub sample: bool,
    pub trajectory: bool,
}

/// Particle-steps of the longest batch between two observations
/// ([`batch_cap`]): ~11 s on the f64 reference and ~2 s on one thread of
/// cpu-fast at the 2.5e7 and 1.5e8 particle-steps/s they ran the default
/// slider at here (2026-12-21).
const BATCH_PARTICLE_STEPS: u64 = 1 << 28;

/// The most steps of one batch of a slider of `n` spheres: a sample interval
/// longer than this is observed in batches of this length (counted from the
/// interval's start), so that the checkpoint clock advances inside it.
/// Shorter intervals, those of every shipped config, are one batch as
/// before.
pub fn batch_cap(n: u64) -> u64 {
    (BATCH_PARTICLE_STEPS / n.max(1)).max(1)
}

/// Wall time a run aims at between two looks at the Ctrl-C flag inside a
/// batch (the progress bar moves on at each).
pub const PIECE_SECONDS: f64 = 0.1;

/// The driver of one run as a state machine, so that one stepper
/// ([`run`]) or an ensemble of systems advancing together can drive it:
/// ask [`RunMachine::next`] for a batch, execute it, hand the observation to
/// [`RunMachine::complete`], and [`RunMachine::finish`] at the end.
pub struct RunMachine<'a> {
    system: &'a System,
    opts: &'a RunOptions,
    backend: String,
    started: Instant,
    /// Wall time before a resume [s].
    wall_before: f64,
    last_checkpoint: Instant,
    meas: Measurements,
    rows: Vec<Row>,
    ts: Option<TimeseriesWriter>,
    xyz: Option<XyzWriter>,
    reporter: Reporter,
    k: u64,
    /// (length, sampled, last) of the batch handed out and not completed.
    pending: Option<(u64, bool)>,
    status: Status,
    done: bool,
    /// The run's own warnings (a checkpoint not written).
    warnings: Vec<String>,
}

/// Where a [`RunMachine`] starts: at step 0, or at a checkpoint.
struct Start {
    meas: Measurements,
    k: u64,
    wall_before: f64,
    ts: Option<TimeseriesWriter>,
    xyz: Option<XyzWriter>,
}

impl<'a> RunMachine<'a> {
    pub fn new(system: &'a System, opts: &'a RunOptions, backend: String) -> Result<Self> {
        let p = &system.params;
        if let Some(d) = &opts.out_dir {
            folder::prepare_run(d, opts.overwrite)?;
        }
        let ts = match &opts.out_dir {
            Some(d) => Some(TimeseriesWriter::create(&run_files(d).0)?),
            None => None,
        };
        let xyz = match (&opts.out_dir, p.trajectory_every) {
            (Some(d), te) if te > 0 => Some(XyzWriter::create(
                &run_files(d).1,
                p.nx as usize,
                &system.base,
            )?),
            _ => None,
        };
        let start = Start {
            meas: Measurements::new(p),
            k: 0,
            wall_before: 0.0,
            ts,
            xyz,
        };
        Self::start(system, opts, backend, start)
    }

    /// Goes on with the run in `opts.out_dir` from its checkpoint: refused
    /// for another config or another backend than `stepper`'s (a new
    /// stepper at the system's start state, which this restores), and
    /// the output files cut back to where the checkpoint was taken.
    pub fn resume(
        system: &'a System,
        opts: &'a RunOptions,
        stepper: &mut dyn Stepper,
    ) -> Result<Self> {
        let p = &system.params;
        let Some(d) = &opts.out_dir else {
            return Err(Error::output("", "--resume needs the run's folder (--out)"));
        };
        folder::resume_run(d)?;
        let cp = Checkpoint::read(d)?;
        cp.check_matches(d, p, &stepper.identity())?;
        // Every file is checked before any is cut.
        let (ts_path, xyz_path) = run_files(d);
        output::check_resumable(&ts_path, cp.timeseries_bytes)?;
        if let Some(len) = cp.trajectory_bytes {
            output::check_resumable(&xyz_path, len)?;
        }
        // What stops the run from here on is the checkpoint's error, so
        // that a sweep starts the run again instead (sweep_exec::run_one).
        Self::restored(system, opts, stepper, cp, d).map_err(|e| match e {
            Error::Checkpoint { .. } => e,
            other => Error::checkpoint(
                checkpoint::path(d),
                format!("the run cannot go on from it: {other}"),
            ),
        })
    }

    /// [`Self::resume`] once the checkpoint is known to fit: the stepper
    /// restored and the files cut back.
    fn restored(
        system: &'a System,
        opts: &'a RunOptions,
        stepper: &mut dyn Stepper,
        cp: Checkpoint,
        d: &Path,
    ) -> Result<Self> {
        let p = &system.params;
        let (ts_path, xyz_path) = run_files(d);
        stepper.restore(&cp.snapshot, cp.steps_done)?;
        let ts = Some(TimeseriesWriter::resume(&ts_path, cp.timeseries_bytes)?);
        let xyz = match cp.trajectory_bytes {
            Some(len) => Some(XyzWriter::resume(
                &xyz_path,
                len,
                p.nx as usize,
                &system.base,
            )?),
            None => None,
        };
        let start = Start {
            meas: cp.measurements,
            k: cp.steps_done,
            wall_before: cp.wall_time,
            ts,
            xyz,
        };
        Self::start(system, opts, stepper.describe(), start)
    }

    fn start(system: &'a System, opts: &'a RunOptions, backend: String, s: Start) -> Result<Self> {
        let p = &system.params;
        let m = RunMachine {
            system,
            opts,
            backend,
            started: Instant::now(),
            wall_before: s.wall_before,
            last_checkpoint: Instant::now(),
            meas: s.meas,
            rows: Vec::new(),
            ts: s.ts,
            xyz: s.xyz,
            reporter: Reporter::new(opts.progress, p.steps, s.k),
            k: s.k,
            pending: None,
            status: Status::Completed,
            done: false,
            warnings: Vec::new(),
        };
        // A summary from the start: a run killed later leaves a folder that
        // says "running", with the config it ran.
        if let Some(d) = &opts.out_dir {
            let r = m.meas.results(p.v);
            let state = RunState {
                backend: &m.backend,
                status: Status::Running,
                failure: None,
                results: &r,
                run_warnings: &[],
                steps_done: m.k,
                wall_time: m.wall_before,
            };
            Summary::of_run(system, opts.config.as_ref(), &state).write(&d.join("summary.json"))?;
        }
        Ok(m)
    }

    /// Writes a checkpoint when one is due: every `checkpoint_every`
    /// seconds, and once when interrupted. Call it between batches, after
    /// [`Self::complete`] and the stepper's rebase. A checkpoint that
    /// cannot be written (disk full) is a warning of the run, which goes
    /// on: the previous one, if any, stays valid.
    pub fn checkpoint(&mut self, stepper: &mut dyn Stepper) {
        if let Err(e) = self.try_checkpoint(stepper) {
            self.warnings.push(format!(
                "the checkpoint at step {} was not written ({e}); the run went on, and --resume goes on from the one before, if any",
                self.k
            ));
        }
    }

    fn try_checkpoint(&mut self, stepper: &mut dyn Stepper) -> Result<()> {
        let (Some(d), Some(every)) = (&self.opts.out_dir, self.opts.checkpoint_every) else {
            return Ok(());
        };
        let due = if self.done {
            self.status == Status::Interrupted
        } else {
            every > 0.0 && self.last_checkpoint.elapsed().as_secs_f64() >= every
        };
        if !due {
            return Ok(());
        }
        let lens = (
            self.ts.as_ref().map_or(Ok(0), |w| w.synced_len())?,
            self.xyz.as_ref().map(|w| w.synced_len()).transpose()?,
        );
        let wall = self.wall_before + self.started.elapsed().as_secs_f64();
        let cp = Checkpoint::new(
            &self.system.params,
            stepper.identity(),
            self.k,
            wall,
            lens,
            stepper.snapshot()?,
            self.meas.clone(),
        );
        cp.write(d)?;
        self.last_checkpoint = Instant::now();
        Ok(())
    }

    /// The next batch, or None when the run is over.
    pub fn next(&mut self, frame: i64) -> Option<Batch> {
        if self.done {
            return None;
        }
        let p = &self.system.params;
        let (k, se, te) = (self.k, p.sample_every as u64, p.trajectory_every);
        let last = k >= p.steps;
        let sample = last || k % se == 0;
        let mut len = if last { 1 } else { se - k % se };
        if te > 0 && !last {
            len = len.min(te - k % te);
        }
        if !last {
            len = len.min(p.steps - k).min(batch_cap(p.n_particles()));
        }
        self.pending = Some((len, last));
        Some(Batch {
            start: k,
            len: len as usize,
            frame,
            sample,
            trajectory: self.xyz.is_some() && k % te.max(1) == 0,
        })
    }

    /// The piston walls x_p(t) + x_p0 of steps `range` of batch `b`,
    /// relative to the frame it was handed out in.
    pub fn walls(&self, b: &Batch, range: std::ops::Range<usize>) -> Vec<f64> {
        let p = &self.system.params;
        range
            .map(|m| {
                self.system
                    .schedule
                    .position((b.start + m as u64) as f64 * p.dt)
                    - b.frame as f64
                    + p.x_p0
            })
            .collect()
    }

    /// Whether Ctrl-C (or the caller's flag) asked the run to stop.
    pub fn interrupted(&self) -> bool {
        self.opts
            .interrupt
            .as_ref()
            .is_some_and(|f| f.load(Ordering::Relaxed))
    }

    /// The pending batch stopped after `done` of its steps (interrupted):
    /// [`Self::complete`] books only those, and the run stops there.
    pub fn cut_short(&mut self, done: usize) {
        if let Some((len, last)) = self.pending.as_mut() {
            if !*last && (done as u64) < *len {
                *len = done as u64;
            }
        }
    }

    /// Moves the progress bar to `done` steps into the pending batch.
    pub fn progress(&mut self, done: usize) {
        self.reporter.update(self.k + done as u64, None);
    }

    /// Writes the trajectory frame due before the pending batch: `state`
    /// in frame `frame`, its velocities at the frame's time (see [`run`]).
    pub fn write_frame(
        &mut self,
        frame: i64,
        state: &[crate::model::ParticleState],
        f64_state: bool,
    ) -> Result<()> {
        if let Some(w) = self.xyz.as_mut() {
            w.frame(
                self.k as f64 * self.system.params.dt,
                frame,
                state,
                f64_state,
            )?;
        }
        Ok(())
    }

    /// Takes the observation of the pending batch (stepper in frame
    /// `frame`); returns a frame shift for the stepper to apply, if any.
    pub fn complete(&mut self, obs: &Observation, frame: i64) -> Result<Option<i64>> {
        let Some((len, last)) = self.pending.take() else {
            return Ok(None);
        };
        let p = &self.system.params;
        let mut shift = None;
        let mut row = None;
        if let Some(s) = obs.sample {
            let t = self.k as f64 * p.dt;
            let r = self
                .meas
                .record(t, self.system.schedule.position(t), frame, &s);
            check_row(
                p,
                &r,
                self.k,
                self.system.base.j_min,
                self.system.base.j_end(),
            )?;
            if let Some(w) = self.ts.as_mut() {
                w.write(&r)?;
            }
            if self.opts.keep_rows {
                self.rows.push(r);
            }
            let mean_ux = s.sum_ux / p.n_particles() as f64;
            if mean_ux.abs() >= 1.0 {
                shift = Some(mean_ux.round() as i64);
            }
            row = Some(r);
        }
        if last {
            self.done = true;
            return Ok(shift);
        }
        self.meas.absorb(&obs.flush);
        self.k += len;
        self.reporter.update(self.k, row.as_ref());
        if self.interrupted() {
            self.status = Status::Interrupted;
            self.done = true;
        }
        Ok(shift)
    }

    /// Removes the checkpoint unless the run was interrupted, and the
    /// temporary of one whose writing was cut off.
    fn remove_checkpoint(&self, d: &Path) -> Result<()> {
        let cp = checkpoint::path(d);
        folder::remove_if_present(&output::tmp_path(&cp))?;
        if self.status != Status::Interrupted {
            folder::remove_if_present(&cp)?;
        }
        Ok(())
    }

    /// Writes summary.json (also for a failed run) and returns the outcome;
    /// `failure` is the error that stopped the run, returned again (and kept
    /// over a failure to write the summary, which is then appended to it).
    pub fn finish(mut self, failure: Option<Error>) -> Result<RunOutcome> {
        self.reporter.finish();
        if failure.is_some() {
            self.status = Status::Failed;
        }
        let wall_time = self.wall_before + self.started.elapsed().as_secs_f64();
        let results = self.meas.results(self.system.params.v);
        let mut warnings = run_warnings(&self.system.params, &results);
        warnings.append(&mut self.warnings);
        // Only an interrupted run keeps its checkpoint: a completed one has
        // nothing to resume, a failed one would fail again (sweep --resume
        // runs it from the start). Removed before the summary says so.
        let removed = match &self.opts.out_dir {
            Some(d) => self.remove_checkpoint(d),
            None => Ok(()),
        };
        let state = RunState {
            backend: &self.backend,
            status: self.status,
            failure: failure.as_ref(),
            results: &results,
            run_warnings: &warnings,
            steps_done: self.k,
            wall_time,
        };
        let summary = Summary::of_run(self.system, self.opts.config.as_ref(), &state);
        let written = match &self.opts.out_dir {
            Some(d) => removed.and_then(|()| summary.write(&d.join("summary.json"))),
            None => Ok(()),
        };
        match (failure, written) {
            (Some(e), Ok(())) => return Err(e),
            (Some(e), Err(w)) => {
                return Err(Error::output(
                    self.opts.out_dir.clone().unwrap_or_default(),
                    format!("{e}; and then {w}"),
                ))
            }
            (None, Err(w)) => return Err(w),
            (None, Ok(())) => {}
        }
        Ok(RunOutcome {
            status: self.status,
            results,
            rows: self.rows,
            steps_done: self.k,
            wall_time,
            warnings,
            summary,
        })
    }
}

/// The growing files of the run folder `d`: timeseries.csv and
/// trajectory.xyz.
fn run_files(d: &Path) -> (PathBuf, PathBuf) {
    (d.join("timeseries.csv"), d.join("trajectory.xyz"))
}

/// Runs the whole schedule of `system` on `stepper`, which must start at
/// [`start_state`] in frame 0.
/// With `opts.resume`, goes on from the checkpoint in `opts.out_dir`
/// instead ([`RunMachine::resume`]).
pub fn run(system: &System, stepper: &mut dyn Stepper, opts: &RunOptions) -> Result<RunOutcome> {
    let mut m = if opts.resume {
        RunMachine::resume(system, opts, stepper)?
    } else {
        RunMachine::new(system, opts, stepper.describe())?
    };
    let result: Result<()> = (|| {
        let mut pace = Pace::new(opts.piece_seconds);
        while let Some(b) = m.next(stepper.frame()) {
            let done = advance_batch(&mut m, stepper, &b, &mut pace)?;
            m.cut_short(done);
            let obs = stepper.observe(b.sample)?;
            if let Some(shift) = m.complete(&obs, stepper.frame())? {
                stepper.rebase(shift)?;
            }
            m.checkpoint(stepper);
        }
        Ok(())
    })();
    m.finish(result.err())
}

/// How many steps the next piece of a batch takes, so that each takes about
/// the wall time asked for (the steps per second are measured as it goes).
struct Pace {
    seconds: f64,
    steps: f64,
}

impl Pace {
    /// Pieces of about `seconds`; infinite: each batch in one piece.
    fn new(seconds: f64) -> Self {
        let steps = if seconds.is_finite() { 1.0 } else { f64::MAX };
        Pace { seconds, steps }
    }

    /// Books a piece of `steps` steps that took `elapsed` seconds.
    fn took(&mut self, steps: usize, elapsed: f64) {
        if !self.seconds.is_finite() {
            return;
        }
        let rate = steps as f64 / elapsed.max(1e-6);
        // At most 4× more at once: the first pieces run in cold caches.
        self.steps = (rate * self.seconds).clamp(1.0, 4.0 * steps as f64);
    }
}

/// Advances the batch `b` in pieces of about [`Pace`]'s wall time, looking
/// at the Ctrl-C flag between them; returns the steps done (`b.len` unless
/// interrupted). Where an advance ends changes no bit on any backend (the
/// GPU's small-slider rounds keep state and sums in its buffers, exactly),
/// so the results do not depend on the pace: tests/interrupt.rs compares
/// runs in pieces of one step with whole ones byte for byte.
fn advance_batch(
    m: &mut RunMachine,
    stepper: &mut dyn Stepper,
    b: &Batch,
    pace: &mut Pace,
) -> Result<usize> {
    let mut off = 0;
    if b.trajectory {
        let mut st = stepper.read_state()?;
        if m.system.params.scheme == Scheme::VelocityVerlet && b.len > 0 {
            // Velocity Verlet keeps v(t − dt/2) (MODEL §5); the frame's v(t)
            // is the mean of it and the v(t + dt/2) the batch's first step
            // computes from the forces at t, as the kinetic energy of
            // timeseries.csv is.
            stepper.advance(&m.walls(b, 0..1), b.sample)?;
            let next = stepper.read_state()?;
            for (s, n) in st.iter_mut().zip(&next) {
                s[2] = 0.5 * (s[2] + n[2]);
                s[3] = 0.5 * (s[3] + n[3]);
            }
            off = 1;
        }
        m.write_frame(b.frame, &st, stepper.f64_state())?;
    }
    while off < b.len {
        if off > 0 && m.interrupted() {
            break;
        }
        let end = b.len.min(off.saturating_add(pace.steps as usize));
        let t = Instant::now();
        stepper.advance(&m.walls(b, off..end), b.sample && off == 0)?;
        stepper.sync()?;
        pace.took(end - off, t.elapsed().as_secs_f64());
        off = end;
        m.progress(off);
    }
    Ok(off)
}
