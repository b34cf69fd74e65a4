//! Executing a [`SweepPlan`]: each run in its own folder (`runs/run_NNNN/`
//! with its summary.json, timeseries.csv and µ(t) plot), independent runs on
//! all CPU cores or one after another on a GPU, resumable, shardable; then
//! the aggregation over replicas, the fits and the plots.
//!
//! Every run folder records the fingerprint of the config it ran
//! ([`crate::config::Params::fingerprint`]), and so does sweep_plan.json for
//! every run of the plan: `--resume`, `merge` and the aggregation reuse a
//! run only when the two match.

use super::fit::{self, MeanCi};
use super::sweep::{RunSpec, SweepPlan, RESOLUTION_KEY};
use super::{run, start_state, Batch, Progress, RunMachine, RunOptions};
use crate::cpu::CpuStepper;
use crate::error::{Error, Result};
use crate::gpu::{EnsReq, Ensemble, GpuContext, GpuOptions, GpuStepper, BATCH_CAP, WORKGROUP_CAP};
use crate::output::folder::{self, json_diff, Reuse, RUNS_DIR, RUN_FILES};
use crate::output::plot::{self, ErrPoint, Labels};
use crate::output::{csv_error, write_atomic, write_json};
use crate::stepper::Stepper;
use crate::System;
use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

/// Where the runs of a sweep execute.
#[derive(Clone)]
pub enum Executor {
    /// The f64 CPU reference, `threads` runs at a time.
    Cpu { threads: usize },
    /// A GPU, one run at a time.
    Gpu(Arc<GpuContext>),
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

fn read_json(path: &Path) -> Option<Value> {
    serde_json::from_str(&std::fs::read_to_string(path).ok()?).ok()
}

/// A fingerprint as recorded in JSON (null for a run that did not resolve).
fn hash_json(h: Option<String>) -> Value {
    h.map(Value::String).unwrap_or(Value::Null)
}

/// Whether the run folder holds a completed run of the planned config.
fn completed(out: &Path, spec: &RunSpec) -> bool {
    read_json(&run_dir(out, &spec.id).join("summary.json")).is_some_and(|v| {
        v["status"] == "completed" && v["config_hash"] == hash_json(spec.fingerprint())
    })
}

/// The plan as written to `sweep_plan.json` (for resume, merge and plot):
/// the shared config, the swept values, each run's seed and fingerprint,
/// and which shard this folder holds.
fn plan_json(plan: &SweepPlan, shard: (usize, usize)) -> Value {
    json!({
        "base_config": plan.base,
        "keys": plan.keys,
        "replicas": plan.replicas,
        "points": plan.points,
        "shard": [shard.0, shard.1],
        "runs": plan.runs.iter().map(|r| json!({
            "index": r.index, "id": r.id, "point": r.point, "replica": r.replica,
            "seed": r.seed, "values": r.values,
            "config_hash": hash_json(r.fingerprint()),
            "particle_steps": r.config.as_ref().ok().map(|(_, p)| p.particle_steps()),
        })).collect::<Vec<_>>(),
    })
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
        let Some(s) = read_json(&run_dir(out, &name).join("summary.json")) else {
            continue;
        };
        if s["config_hash"] != hash_json(spec.fingerprint()) {
            let planned = spec
                .config
                .as_ref()
                .ok()
                .and_then(|(c, _)| serde_json::to_value(c).ok())
                .unwrap_or(Value::Null);
            let mut d = json_diff(&s["config"], &planned, 3);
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

/// Runs the shard's runs of `plan` into `opts.out`, then aggregates every run
/// of the plan found there.
pub fn run_sweep(plan: &SweepPlan, opts: &SweepOptions) -> Result<SweepOutcome> {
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
    write_json(&opts.out.join("sweep_plan.json"), &plan_json(plan, (k, n)))?;
    let todo: Vec<_> = mine
        .iter()
        .filter(|r| !(opts.resume && completed(&opts.out, r)))
        .copied()
        .collect();
    let mut outcome = SweepOutcome {
        skipped: mine.len() - todo.len(),
        ..Default::default()
    };
    let bar = (opts.progress == Progress::Bar).then(|| {
        let b = indicatif::ProgressBar::new(todo.len() as u64);
        if let Ok(s) = indicatif::ProgressStyle::with_template(
            "{spinner} [{elapsed_precise}] {wide_bar} {pos}/{len} runs  ETA {eta}  {msg}",
        ) {
            b.set_style(s);
        }
        b
    });
    let next = AtomicUsize::new(0);
    let tally = Mutex::new((0usize, 0usize));
    let stop = || {
        opts.interrupt
            .as_ref()
            .is_some_and(|f| f.load(Ordering::Relaxed))
    };
    let count = |ok: bool| {
        let mut t = tally.lock().unwrap_or_else(|p| p.into_inner());
        if ok {
            t.0 += 1;
        } else if !stop() {
            t.1 += 1;
        }
        if let Some(b) = &bar {
            b.inc(1);
            b.set_message(format!("{} failed", t.1));
        } else if opts.progress == Progress::Log {
            eprintln!("  run {}/{} done ({} failed)", t.0 + t.1, todo.len(), t.1);
        }
    };
    let work = |gpu: Option<&Arc<GpuContext>>| loop {
        let i = next.fetch_add(1, Ordering::Relaxed);
        if i >= todo.len() || stop() {
            break;
        }
        count(run_one(todo[i], gpu, opts));
    };
    match &opts.executor {
        Executor::Cpu { threads } => std::thread::scope(|s| {
            for _ in 0..(*threads).max(1).min(todo.len().max(1)) {
                s.spawn(|| work(None));
            }
        }),
        Executor::Gpu(c) => {
            // Small sliders of the same size advance together in the same
            // dispatches (one workgroup each); the rest run one after another.
            let mut groups: std::collections::BTreeMap<(u32, u32), Vec<&RunSpec>> =
                Default::default();
            let mut single = Vec::new();
            for r in &todo {
                match &r.config {
                    Ok((_, p))
                        if opts.batch
                            && p.n_particles() <= WORKGROUP_CAP as u64
                            && p.trajectory_every == 0 =>
                    {
                        groups.entry((p.nx, p.ny)).or_default().push(r)
                    }
                    _ => single.push(*r),
                }
            }
            for group in groups.values() {
                for chunk in group.chunks(ENSEMBLE_CHUNK) {
                    if stop() {
                        break;
                    }
                    match run_ensemble(c, chunk, opts) {
                        Ok(results) => results.into_iter().for_each(&count),
                        // The device failed: fall back to one run at a time.
                        Err(e) => {
                            eprintln!(
                                "ensemble of {} runs failed ({e}); running them one at a time",
                                chunk.len()
                            );
                            chunk.iter().for_each(|r| count(run_one(r, Some(c), opts)))
                        }
                    }
                }
            }
            for r in single {
                if stop() {
                    break;
                }
                count(run_one(r, Some(c), opts));
            }
        }
    }
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let t = tally.into_inner().unwrap_or_else(|p| p.into_inner());
    outcome.completed = t.0;
    outcome.failed = t.1;
    outcome.interrupted = stop();
    aggregate(&opts.out)?;
    Ok(outcome)
}

/// Systems per ensemble dispatch.
const ENSEMBLE_CHUNK: usize = 256;

fn run_options(spec: &RunSpec, opts: &SweepOptions) -> Option<RunOptions> {
    let (cfg, _) = spec.config.as_ref().ok()?;
    Some(RunOptions {
        out_dir: Some(run_dir(&opts.out, &spec.id)),
        progress: Progress::Quiet,
        interrupt: opts.interrupt.clone(),
        config: Some(cfg.clone()),
        keep_rows: false,
        // The sweep decided to (re)run this run: its old files go.
        overwrite: true,
    })
}

/// One run on its own stepper; true when it completed.
fn run_one(spec: &RunSpec, gpu: Option<&Arc<GpuContext>>, opts: &SweepOptions) -> bool {
    let dir = run_dir(&opts.out, &spec.id);
    let (Ok((_, params)), Some(ro)) = (&spec.config, run_options(spec, opts)) else {
        let e = spec.config.as_ref().err().cloned().unwrap_or_default();
        write_failed(&dir, spec, &e);
        return false;
    };
    // Errors before the run starts are recorded here; the run records its
    // own (summary.json with the error, by RunMachine::finish).
    let started = (|| -> Result<(System, Box<dyn Stepper>)> {
        let sys = System::new(params.clone())?;
        let st = start_state(&sys);
        let stepper: Box<dyn Stepper> = match gpu {
            Some(c) => Box::new(GpuStepper::new(
                c.clone(),
                &sys,
                &st,
                GpuOptions::default(),
            )?),
            None => Box::new(CpuStepper::<f64>::new(&sys, &st)),
        };
        Ok((sys, stepper))
    })();
    let (sys, mut stepper) = match started {
        Ok(s) => s,
        Err(e) => {
            write_failed(&dir, spec, &e.to_string());
            return false;
        }
    };
    let Ok(o) = run(&sys, stepper.as_mut(), &ro) else {
        return false;
    };
    let _ = plot_run(&dir);
    o.status == super::Status::Completed
}

/// Records a run that could not start or finish, with its error and the
/// config it was given, so the sweep goes on and runs.csv lists it as
/// failed.
fn write_failed(dir: &Path, spec: &RunSpec, error: &str) {
    if folder::prepare_run(dir, true).is_err() {
        return;
    }
    let config = spec.config.as_ref().ok().map(|(c, _)| c);
    let _ = write_json(
        &dir.join("summary.json"),
        &json!({
            "status": "failed",
            "error": error,
            "config": config,
            "config_hash": hash_json(spec.fingerprint()),
        }),
    );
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
    let ropts: Vec<RunOptions> = specs.iter().filter_map(|r| run_options(r, opts)).collect();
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
                            Ok(o) => o.status == super::Status::Completed,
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
        let reqs: Vec<Option<EnsReq>> = current
            .iter()
            .map(|c| {
                c.as_ref().map(|(b, off)| {
                    let end = (off + BATCH_CAP).min(b.walls.len());
                    EnsReq {
                        walls: &b.walls[*off..end],
                        sample: b.sample && *off == 0,
                        observe: end == b.walls.len(),
                    }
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

/// The µ(t) plot of one finished run, from its timeseries.csv.
pub fn plot_run(dir: &Path) -> Result<()> {
    let path = dir.join("timeseries.csv");
    let mut rdr = csv::Reader::from_path(&path).map_err(|e| Error::Output {
        path: path.clone(),
        message: e.to_string(),
    })?;
    let (mut t, mut a, mut b, mut c) = (vec![], vec![], vec![], vec![]);
    for rec in rdr.deserialize::<crate::observe::Row>() {
        let r = rec.map_err(|e| Error::Output {
            path: path.clone(),
            message: e.to_string(),
        })?;
        t.push(r.t);
        a.push(r.mu_load);
        b.push(r.mu_normal);
        c.push(r.mu_piston);
    }
    let collect =
        read_json(&dir.join("summary.json")).and_then(|v| v["params"]["collect_from"].as_f64());
    plot::plot_mu_t(
        &dir.join("mu_t"),
        &Labels::MU_T,
        &t,
        &[
            ("µ = −F_x/N", &a),
            ("µ = −F_x/F_y", &b),
            ("µ = F_piston/N", &c),
        ],
        collect,
    )
}

fn num(v: &Value) -> Option<f64> {
    v.as_f64()
}

/// Writes runs.csv, sweep.json and the sweep plots from the run folders
/// under `out` and its sweep_plan.json. Deterministic: the same run folders
/// give the same files, however they were produced (sharded or not).
pub fn aggregate(out: &Path) -> Result<()> {
    let plan = read_json(&out.join("sweep_plan.json")).ok_or_else(|| {
        Error::output(
            out.join("sweep_plan.json"),
            "missing or unreadable: not a sweep folder",
        )
    })?;
    let keys: Vec<String> = plan["keys"]
        .as_array()
        .map(|a| {
            a.iter()
                .filter_map(|k| k.as_str().map(String::from))
                .collect()
        })
        .unwrap_or_default();
    let runs = plan["runs"].as_array().cloned().unwrap_or_default();
    let points = plan["points"].as_array().cloned().unwrap_or_default();

    let csv_path = out.join("runs.csv");
    let mut w = csv::Writer::from_writer(vec![]);
    let mut header: Vec<String> = vec![
        "index".into(),
        "id".into(),
        "point".into(),
        "replica".into(),
        "seed".into(),
    ];
    header.extend(keys.iter().cloned());
    header.extend(
        [
            "status",
            "error",
            "mu_d_mean",
            "mu_d_std",
            "mu_d_sem",
            "mu_d_windows",
            "mu_load_mean",
            "mu_normal_mean",
            "mu_piston_mean",
            "epsilon",
            "contact_fraction_mean",
            "junctions_mean",
            "normal_load",
            "steps",
            "wall_time_s",
        ]
        .map(String::from),
    );
    let csv_err = |e: csv::Error| csv_error(&csv_path, e);
    w.write_record(&header).map_err(csv_err)?;
    // Per point: the completed runs' summaries.
    let mut per_point: Vec<Vec<Value>> = vec![vec![]; points.len()];
    let (mut n_completed, mut n_failed) = (0usize, 0usize);
    for r in &runs {
        let id = r["id"].as_str().unwrap_or("");
        let s = read_json(&run_dir(out, id).join("summary.json"));
        let Some(s) = s else { continue };
        if s["config_hash"] != r["config_hash"] {
            return Err(Error::output(
                run_dir(out, id),
                format!(
                    "ran config {} but sweep_plan.json gives this run config {}: a sweep aggregates only runs of its own configs; rerun the sweep with --overwrite, or remove the folder",
                    s["config_hash"], r["config_hash"]
                ),
            ));
        }
        match s["status"].as_str() {
            Some("completed") => n_completed += 1,
            Some("failed") => n_failed += 1,
            _ => {}
        }
        let res = &s["results"];
        let f = |v: &Value| v.as_f64().map(|x| format!("{x:e}")).unwrap_or_default();
        let mut rec: Vec<String> = vec![
            r["index"].to_string(),
            id.into(),
            r["point"].to_string(),
            r["replica"].to_string(),
            r["seed"].to_string(),
        ];
        if let Some(vals) = r["values"].as_array() {
            rec.extend(vals.iter().map(f));
        }
        rec.push(s["status"].as_str().unwrap_or("").into());
        rec.push(s["error"].as_str().unwrap_or("").into());
        for v in [
            &res["mu_d"]["mean"],
            &res["mu_d"]["std"],
            &res["mu_d"]["sem"],
            &res["mu_d"]["n"],
            &res["mu_load"]["mean"],
            &res["mu_normal"]["mean"],
            &res["mu_piston"]["mean"],
            &res["epsilon"],
            &res["contact_fraction"]["mean"],
            &res["junctions"]["mean"],
            &s["derived"]["normal_load"],
            &s["steps_done"],
            &s["timing"]["wall_time_s"],
        ] {
            rec.push(f(v));
        }
        w.write_record(&rec).map_err(csv_err)?;
        if s["status"] == "completed" {
            if let Some(p) = r["point"].as_u64() {
                if let Some(v) = per_point.get_mut(p as usize) {
                    v.push(s);
                }
            }
        }
    }
    let bytes = w
        .into_inner()
        .map_err(|e| Error::output(&csv_path, e.to_string()))?;
    write_atomic(&csv_path, &bytes)?;

    let stat = |list: &[Value], f: &dyn Fn(&Value) -> Option<f64>| -> Option<MeanCi> {
        let v: Vec<f64> = list.iter().filter_map(f).collect();
        fit::mean_ci(&v)
    };
    let mut agg = Vec::new();
    for (pi, list) in per_point.iter().enumerate() {
        let mu = stat(list, &|s| num(&s["results"]["mu_d"]["mean"]));
        // With one replica, the error bar is the run's own µ_d standard error.
        let single_sem = (list.len() == 1)
            .then(|| num(&list[0]["results"]["mu_d"]["sem"]))
            .flatten();
        let n_load = list.first().and_then(|s| num(&s["derived"]["normal_load"]));
        agg.push(json!({
            "values": points.get(pi),
            "runs": list.len(),
            "normal_load": n_load,
            "mu_d": mu,
            "mu_d_single_run_sem": single_sem,
            "mu_load": stat(list, &|s| num(&s["results"]["mu_load"]["mean"])),
            "mu_piston": stat(list, &|s| num(&s["results"]["mu_piston"]["mean"])),
            "friction_force": stat(list, &|s| Some(num(&s["results"]["mu_d"]["mean"])? * num(&s["derived"]["normal_load"])?)),
            "contact_fraction": stat(list, &|s| num(&s["results"]["contact_fraction"]["mean"])),
            "junctions": stat(list, &|s| num(&s["results"]["junctions"]["mean"])),
            "epsilon": stat(list, &|s| num(&s["results"]["epsilon"])),
        }));
    }

    // Fits and plots for one-parameter sweeps.
    let mut fits = json!({});
    if keys.len() == 1 {
        let key = keys[0].as_str();
        let pts: Vec<(f64, &Value)> = agg
            .iter()
            .filter_map(|a| Some((num(&a["values"][0])?, a)))
            .filter(|(_, a)| a["mu_d"]["mean"].is_number())
            .collect();
        let err = |a: &Value, what: &str| -> f64 {
            num(&a[what]["sem"])
                .or_else(|| {
                    (what == "mu_d")
                        .then(|| num(&a["mu_d_single_run_sem"]))
                        .flatten()
                })
                .unwrap_or(0.0)
        };
        let ep = |x: f64, a: &Value, what: &str| -> Option<ErrPoint> {
            let m = num(&a[what]["mean"])?;
            let (lo, hi) = match (num(&a[what]["ci95"][0]), num(&a[what]["ci95"][1])) {
                (Some(l), Some(h)) => (l, h),
                _ => (m - 2.0 * err(a, what), m + 2.0 * err(a, what)),
            };
            Some(ErrPoint { x, y: m, lo, hi })
        };
        let sig = |what: &str| -> Option<Vec<f64>> {
            let s: Vec<f64> = pts.iter().map(|(_, a)| err(a, what)).collect();
            s.iter().all(|v| *v > 0.0).then_some(s)
        };
        let x: Vec<f64> = pts.iter().map(|p| p.0).collect();
        let mu: Vec<f64> = pts
            .iter()
            .filter_map(|(_, a)| num(&a["mu_d"]["mean"]))
            .collect();
        match key {
            "piston.v" => {
                let rf = fit::rate_fit(&x, &mu, sig("mu_d").as_deref(), None);
                let points: Vec<ErrPoint> =
                    pts.iter().filter_map(|(x, a)| ep(*x, a, "mu_d")).collect();
                let _ =
                    plot::plot_mu_v(&out.join("mu_v"), &Labels::MU_V, &points, rf.as_ref().ok());
                fits = json!({"rate_state": rf.as_ref().ok(), "rate_state_error": rf.as_ref().err().map(|e| e.to_string())});
            }
            "load.g" | "load.n" | "load.top_force" => {
                let nl: Vec<f64> = pts
                    .iter()
                    .filter_map(|(_, a)| num(&a["normal_load"]))
                    .collect();
                let ff: Vec<f64> = pts
                    .iter()
                    .filter_map(|(_, a)| num(&a["friction_force"]["mean"]))
                    .collect();
                let ar: Vec<f64> = pts
                    .iter()
                    .filter_map(|(_, a)| num(&a["contact_fraction"]["mean"]))
                    .collect();
                let af = fit::amontons_fit(
                    &nl,
                    &ff,
                    sig("friction_force").as_deref(),
                    Some((&ar, sig("contact_fraction").as_deref())),
                );
                let fpts: Vec<ErrPoint> = pts
                    .iter()
                    .filter_map(|(_, a)| ep(num(&a["normal_load"])?, a, "friction_force"))
                    .collect();
                let apts: Vec<ErrPoint> = pts
                    .iter()
                    .filter_map(|(_, a)| ep(num(&a["normal_load"])?, a, "contact_fraction"))
                    .collect();
                let _ = plot::plot_load(
                    &out.join("load"),
                    &Labels::LOAD,
                    plot::AREA_LABEL,
                    &fpts,
                    &apts,
                    af.as_ref().ok(),
                );
                fits = json!({"amontons": af.as_ref().ok(), "amontons_error": af.as_ref().err().map(|e| e.to_string())});
            }
            RESOLUTION_KEY => {
                let cv = fit::convergence(&x, &mu);
                let points: Vec<ErrPoint> =
                    pts.iter().filter_map(|(x, a)| ep(*x, a, "mu_d")).collect();
                let _ = plot::plot_mu_l0(&out.join("mu_l0"), &Labels::MU_L0, &points);
                fits = json!({"convergence": cv.as_ref().ok(), "convergence_error": cv.as_ref().err().map(|e| e.to_string())});
            }
            _ => {}
        }
    }
    let missing = runs.len() - n_completed - n_failed;
    write_json(
        &out.join("sweep.json"),
        &json!({
            "keys": keys, "replicas": plan["replicas"],
            "runs_planned": runs.len(), "runs_completed": n_completed,
            "runs_failed": n_failed, "runs_missing": missing, "complete": missing == 0,
            "points": agg, "fits": fits,
        }),
    )
}

/// Options of [`merge`].
#[derive(Debug, Clone, Copy, Default)]
pub struct MergeOptions {
    /// Merge even when shards or runs are missing (sweep.json then says
    /// `"complete": false`).
    pub partial: bool,
    /// Replace the results of an earlier merge or sweep in the output folder.
    pub overwrite: bool,
}

/// What a merge found.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct MergeOutcome {
    /// Runs of the plan with a result (completed or failed).
    pub runs: usize,
    /// Runs of the plan without one.
    pub missing: usize,
}

/// The shard `[k, n]` that a sweep_plan.json says its folder holds.
fn shard_of(plan: &Value, dir: &Path) -> Result<(u64, u64)> {
    match (plan["shard"][0].as_u64(), plan["shard"][1].as_u64()) {
        (Some(k), Some(n)) if k >= 1 && k <= n => Ok((k, n)),
        _ => Err(Error::output(
            dir.join("sweep_plan.json"),
            "does not say which shard it holds (an older slidefric-gpu made it, or it was edited); rerun that shard with `sweep --shard K/N --resume`",
        )),
    }
}

/// Combines shard folders (each from `sweep --shard K/N`) into `out`, then
/// aggregates: the result equals that of the unsharded sweep. Refuses an
/// `out` that is one of the shards or inside one (a merge never writes into
/// its inputs), shards of different sweeps (any key of the config, not only
/// the swept ones), a shard given twice, and an incomplete set of shards or
/// runs unless `opts.partial`.
pub fn merge(out: &Path, shards: &[PathBuf], opts: MergeOptions) -> Result<MergeOutcome> {
    if shards.is_empty() {
        return Err(Error::config(
            "merge",
            "(no folders)",
            "one or more shard folders",
            "nothing to merge",
        ));
    }
    let out_abs = folder::absolute(out);
    let mut seen: Vec<PathBuf> = vec![];
    for d in shards {
        let a = folder::absolute(d);
        if out_abs == a || out_abs.starts_with(&a) {
            return Err(Error::output(
                out,
                format!(
                    "is the shard folder {} or inside it: a merge never writes into its inputs; choose an --out outside every shard",
                    d.display()
                ),
            ));
        }
        if a.starts_with(out_abs.join(RUNS_DIR)) {
            return Err(Error::output(
                d,
                format!("lies inside {}/runs, which the merge writes", out.display()),
            ));
        }
        if seen.contains(&a) {
            return Err(Error::output(d, "is given twice"));
        }
        seen.push(a);
    }
    // One sweep: every plan equal but for the shard it holds.
    let mut plans = vec![];
    for d in shards {
        let p = read_json(&d.join("sweep_plan.json")).ok_or_else(|| {
            Error::output(
                d.join("sweep_plan.json"),
                "missing or unreadable: not a sweep folder",
            )
        })?;
        plans.push((shard_of(&p, d)?, p));
    }
    let strip = |p: &Value| {
        let mut p = p.clone();
        if let Some(o) = p.as_object_mut() {
            o.remove("shard");
        }
        p
    };
    let first = strip(&plans[0].1);
    for (d, (_, p)) in shards.iter().zip(&plans).skip(1) {
        let diff = json_diff(&first, &strip(p), 4);
        if !diff.is_empty() {
            return Err(Error::output(
                d,
                format!(
                    "is a shard of another sweep than {} ({}): shards of different sweeps cannot be merged",
                    shards[0].display(),
                    diff.join("; ")
                ),
            ));
        }
    }
    let n = plans[0].0 .1;
    let mut by_k: Vec<Option<&PathBuf>> = vec![None; n as usize];
    for (d, ((k, nn), _)) in shards.iter().zip(&plans) {
        if *nn != n {
            return Err(Error::output(
                d,
                format!(
                    "holds shard {k}/{nn}, but {} holds one of {n}",
                    shards[0].display()
                ),
            ));
        }
        if let Some(other) = by_k[*k as usize - 1] {
            return Err(Error::output(
                d,
                format!("holds shard {k}/{n}, as {} does", other.display()),
            ));
        }
        by_k[*k as usize - 1] = Some(d);
    }
    // Each run's result: a completed copy over a failed one, of the
    // planned config only.
    let runs = first["runs"].as_array().cloned().unwrap_or_default();
    let mut chosen: Vec<(String, PathBuf)> = vec![];
    let mut missing = vec![];
    for r in &runs {
        let id = r["id"].as_str().unwrap_or_default().to_string();
        let mut best: Option<(bool, PathBuf)> = None;
        for d in shards {
            let src = run_dir(d, &id);
            let Some(s) = read_json(&src.join("summary.json")) else {
                continue;
            };
            if s["config_hash"] != r["config_hash"] {
                return Err(Error::output(
                    &src,
                    "ran another config than its sweep_plan.json gives it: that shard folder mixes sweeps; rerun it with --overwrite",
                ));
            }
            let done = s["status"] == "completed";
            if (done || s["status"] == "failed") && best.as_ref().is_none_or(|b| done && !b.0) {
                best = Some((done, src));
            }
        }
        match best {
            Some((_, src)) => chosen.push((id, src)),
            None => missing.push(id),
        }
    }
    let absent: Vec<String> = (1..=n)
        .filter(|k| by_k[*k as usize - 1].is_none())
        .map(|k| format!("{k}/{n}"))
        .collect();
    if (!absent.is_empty() || !missing.is_empty()) && !opts.partial {
        let mut why = vec![];
        if !absent.is_empty() {
            why.push(format!("shard(s) {} not given", absent.join(", ")));
        }
        if !missing.is_empty() {
            let shown: Vec<&str> = missing.iter().take(4).map(String::as_str).collect();
            why.push(format!(
                "{} of {} runs have no result ({}{})",
                missing.len(),
                runs.len(),
                shown.join(", "),
                if missing.len() > 4 { ", …" } else { "" }
            ));
        }
        return Err(Error::output(
            out,
            format!(
                "the shards are incomplete: {}; merging them would give part of a sweep. Give every shard (after `sweep --resume` of the unfinished ones), or pass --partial",
                why.join("; ")
            ),
        ));
    }
    folder::prepare_merge(out, opts.overwrite)?;
    let mut plan = plans[0].1.clone();
    plan["shard"] = json!([1, 1]);
    write_json(&out.join("sweep_plan.json"), &plan)?;
    for (id, src) in &chosen {
        let dst = run_dir(out, id);
        folder::prepare_run(&dst, false)?;
        for f in RUN_FILES {
            let from = src.join(f);
            if from.exists() {
                let bytes = std::fs::read(&from).map_err(|e| Error::read(&from, e))?;
                write_atomic(&dst.join(f), &bytes)?;
            }
        }
    }
    aggregate(out)?;
    Ok(MergeOutcome {
        runs: chosen.len(),
        missing: missing.len(),
    })
}
