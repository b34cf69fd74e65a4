//! Merging the shard folders of one sweep (`sweep --shard K/N` each) into
//! one folder whose results equal those of the unsharded sweep. A merge
//! never writes into its inputs, and refuses shards of different sweeps, a
//! shard given twice and an incomplete set unless asked (`--partial`).

use super::aggregate::aggregate;
use super::summary::Summary;
use super::sweep::PlanFile;
use super::Status;
use crate::error::{Error, Result};
use crate::output::folder::{self, json_diff, RUNS_DIR, RUN_FILES};
use crate::output::write_atomic;
use std::path::{Path, PathBuf};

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

/// The plan of the shard folder `d`, with an error naming it as an input.
fn read_plan(d: &Path) -> Result<PlanFile> {
    if !d.join("sweep_plan.json").is_file() {
        return Err(Error::Merge(format!(
            "the shard folder {} has no sweep_plan.json: it is not a sweep folder; give the folders that `sweep --shard K/N` wrote",
            d.display()
        )));
    }
    PlanFile::read(d).map_err(|e| match e {
        Error::Output { message, .. } => Error::Merge(format!(
            "the shard folder {}: its sweep_plan.json is {message}",
            d.display()
        )),
        e => e,
    })
}

/// Refuses an `out` that is a shard or inside one, a shard inside
/// `out/runs` (which the merge writes), and a shard given twice.
fn check_paths(out: &Path, shards: &[PathBuf]) -> Result<()> {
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
            return Err(Error::Merge(format!(
                "the shard folder {} lies inside {}/runs, which the merge writes; choose another --out",
                d.display(),
                out.display()
            )));
        }
        if seen.contains(&a) {
            return Err(Error::Merge(format!(
                "the shard folder {} is given twice; give each shard folder once",
                d.display()
            )));
        }
        seen.push(a);
    }
    Ok(())
}

/// The shards' plans, which must be one sweep's (equal but for the shard
/// each holds), each shard number once.
fn read_plans(shards: &[PathBuf]) -> Result<Vec<PlanFile>> {
    let plans = shards
        .iter()
        .map(|d| read_plan(d))
        .collect::<Result<Vec<_>>>()?;
    let strip = |p: &PlanFile| {
        let mut p = p.clone();
        p.shard = [0, 0];
        serde_json::to_value(p).unwrap_or_default()
    };
    let first = strip(&plans[0]);
    let n = plans[0].shard[1];
    let mut by_k: Vec<Option<&PathBuf>> = vec![None; n];
    for (d, p) in shards.iter().zip(&plans) {
        let diff = json_diff(&first, &strip(p), 4);
        if !diff.is_empty() {
            return Err(Error::Merge(format!(
                "the shard folder {} holds a shard of another sweep than {} ({}): shards of different sweeps cannot be merged; give the shard folders of one sweep",
                d.display(),
                shards[0].display(),
                diff.join("; ")
            )));
        }
        let [k, nn] = p.shard;
        if !(1..=nn).contains(&k) || nn != n {
            return Err(Error::Merge(format!(
                "the shard folder {} holds shard {k}/{nn}, but {} holds one of {n}: shards of one split (--shard K/{n}) are merged together; give the shard folders of one split",
                d.display(),
                shards[0].display()
            )));
        }
        if let Some(other) = by_k[k - 1] {
            return Err(Error::Merge(format!(
                "the shard folders {} and {} both hold shard {k}/{n}; give each shard once",
                other.display(),
                d.display()
            )));
        }
        by_k[k - 1] = Some(d);
    }
    Ok(plans)
}

/// The runs a merge copies, (id, source folder), and the ids it lacks.
type Chosen = (Vec<(String, PathBuf)>, Vec<String>);

/// For each run of the plan, the shard folder with its result: a completed
/// copy over a failed one, of the planned config only. Returns those found
/// and the ids of those missing.
fn choose_runs(plan: &PlanFile, shards: &[PathBuf]) -> Result<Chosen> {
    let (mut chosen, mut missing) = (vec![], vec![]);
    for r in &plan.runs {
        let mut best: Option<(bool, PathBuf)> = None;
        for d in shards {
            let src = d.join(RUNS_DIR).join(&r.id);
            let Some(s) = Summary::read(&src.join("summary.json")) else {
                continue;
            };
            if s.config_hash != r.config_hash {
                return Err(Error::Merge(format!(
                    "in the shard folder {}, runs/{} ran another config than its sweep_plan.json gives it: that shard folder mixes sweeps; run its shard again with `sweep --shard K/N --overwrite --out {}`",
                    d.display(),
                    r.id,
                    d.display()
                )));
            }
            let done = s.status == Status::Completed;
            if s.ended() && best.as_ref().is_none_or(|b| done && !b.0) {
                best = Some((done, src));
            }
        }
        match best {
            Some((_, src)) => chosen.push((r.id.clone(), src)),
            None => missing.push(r.id.clone()),
        }
    }
    Ok((chosen, missing))
}

/// Combines shard folders into `out`, then aggregates.
pub fn merge(out: &Path, shards: &[PathBuf], opts: MergeOptions) -> Result<MergeOutcome> {
    check_paths(out, shards)?;
    let plans = read_plans(shards)?;
    let n = plans[0].shard[1];
    let (chosen, missing) = choose_runs(&plans[0], shards)?;
    let absent: Vec<String> = (1..=n)
        .filter(|k| !plans.iter().any(|p| p.shard[0] == *k))
        .map(|k| format!("{k}/{n}"))
        .collect();
    if (!absent.is_empty() || !missing.is_empty()) && !opts.partial {
        let mut why = vec![];
        if !absent.is_empty() {
            why.push(format!("shard(s) {} not given", absent.join(", ")));
        }
        if !missing.is_empty() {
            let shown: Vec<&str> = missing.iter().take(4).map(String::as_str).collect();
            let more = if missing.len() > 4 { ", …" } else { "" };
            let runs = plans[0].runs.len();
            why.push(format!(
                "{} of {runs} runs have no result ({}{more})",
                missing.len(),
                shown.join(", ")
            ));
        }
        return Err(Error::Merge(format!(
            "the shard folders given are incomplete: {}; merging them would give part of a sweep. Give every shard (after `sweep --resume` of the unfinished ones), or pass --partial",
            why.join("; ")
        )));
    }
    folder::prepare_merge(out, opts.overwrite)?;
    let mut plan = plans[0].clone();
    plan.shard = [1, 1];
    plan.write(out)?;
    for (id, src) in &chosen {
        let dst = out.join(RUNS_DIR).join(id);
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
