//! Parameter sweeps (MODEL §9, issue 4): a `[sweep]` table names the swept
//! config keys and their values; each point runs `replicas` times with
//! independent base seeds. Runs are written one folder each, aggregated
//! over replicas into `runs.csv` and `sweep.json` with the fits, and can be
//! split into shards and merged back.
//!
//! ```toml
//! [sweep]
//! replicas = 3                         # base.seed, base.seed + 1, …
//! [[sweep.param]]
//! key = "piston.v"                     # any config key, or "resolution.l0"
//! log = { from = 0.001, to = 1.0, points = 4 }   # or lin = {…}, or values = […]
//! ```
//!
//! `resolution.l0` (SI configs only) changes the sphere diameter with the
//! slider's physical size fixed: X and Y follow as round(X₀ l0₀ / l0), and
//! the non-dimensional parameters are recomputed for each point.

use crate::config::sweep::{MAX_RUNS, RESOLUTION_KEY};
use crate::config::{resolve, set_value, Config, Params, UnitSystem};
use crate::error::{Error, Result};
use std::path::Path;

/// One run of a sweep.
#[derive(Debug, Clone)]
pub struct RunSpec {
    /// Position in the whole sweep (shards keep it).
    pub index: usize,
    pub point: usize,
    pub replica: u32,
    pub seed: u64,
    /// Folder name under `runs/`.
    pub id: String,
    /// The swept values of this run, in the order of `[[sweep.param]]`.
    pub values: Vec<f64>,
    /// The config of this run, or why it could not be resolved.
    pub config: std::result::Result<(Config, Params), String>,
}

impl RunSpec {
    /// [`Params::fingerprint`] of the run's config, None when it did not
    /// resolve. Each run folder records it; resume and merge reuse only
    /// runs whose fingerprint matches.
    pub fn fingerprint(&self) -> Option<String> {
        self.config.as_ref().ok().map(|(_, p)| p.fingerprint())
    }
}

/// A whole sweep, expanded.
#[derive(Debug, Clone)]
pub struct SweepPlan {
    /// The config without its `[sweep]` table, overrides applied: what every
    /// run shares (recorded in sweep_plan.json, compared by merge).
    pub base: serde_json::Value,
    pub keys: Vec<String>,
    pub points: Vec<Vec<f64>>,
    pub replicas: u32,
    pub runs: Vec<RunSpec>,
}

impl SweepPlan {
    /// Expands a sweep config (TOML text with `--set` overrides applied).
    pub fn from_text(
        text: &str,
        origin: &str,
        overrides: &[String],
        config_dir: Option<&Path>,
    ) -> Result<Self> {
        let (mut table, cfg) = crate::config::load_table(text, origin, overrides)?;
        let Some(sweep) = cfg.sweep.clone() else {
            return Err(Error::config(
                "sweep",
                "(missing)",
                "a [sweep] table with [[sweep.param]] entries",
                "this config has no sweep; use `slidefric-gpu run`",
            ));
        };
        table.remove("sweep");
        let replicas = sweep.replicas.unwrap_or(crate::config::defaults::REPLICAS);
        if replicas < 1 {
            return Err(Error::config(
                "sweep.replicas",
                replicas,
                "≥ 1",
                "each point needs a run",
            ));
        }
        // No swept key: one point, its replicas an ensemble over base seeds.
        if sweep.param.is_empty() && replicas < 2 {
            return Err(Error::config(
                "sweep.param",
                "[]",
                "at least one [[sweep.param]], or sweep.replicas ≥ 2 for an ensemble over base seeds",
                "nothing to sweep",
            ));
        }
        let keys: Vec<String> = sweep.param.iter().map(|p| p.key.clone()).collect();
        let lists = sweep
            .param
            .iter()
            .map(|p| p.expand())
            .collect::<Result<Vec<_>>>()?;
        let runs_total = lists
            .iter()
            .fold(replicas as u64, |n, l| n.saturating_mul(l.len() as u64));
        if runs_total > MAX_RUNS {
            return Err(Error::config(
                "sweep",
                format!("{runs_total} runs"),
                format!("at most {MAX_RUNS} runs (points × replicas)"),
                "split the sweep into several configs",
            ));
        }
        for (i, (k, list)) in keys.iter().zip(&lists).enumerate() {
            if keys[..i].contains(k) {
                return Err(Error::config(
                    "sweep.param.key",
                    format!("{k:?}"),
                    "each key once",
                    "the key is swept twice; give all its values in one [[sweep.param]]",
                ));
            }
            check_key(&table, k, list[0], origin)?;
        }
        if keys.iter().any(|k| k == RESOLUTION_KEY) {
            if cfg.units != UnitSystem::Si {
                return Err(Error::config("sweep.param.key", RESOLUTION_KEY, "a config with units = \"si\"", "a resolution sweep keeps the physical size fixed, so it needs physical units (material.l0 in m)"));
            }
            if cfg.material.l0.is_none() {
                return Err(Error::config(
                    "material.l0",
                    "(missing)",
                    "the l0 [m] at which slider.x and slider.y are given",
                    "a resolution.l0 sweep scales X and Y from it to keep the slider's physical size",
                ));
            }
        }
        // Cartesian product, the first key varying slowest.
        let mut points: Vec<Vec<f64>> = vec![vec![]];
        for list in &lists {
            points = points
                .iter()
                .flat_map(|p| {
                    list.iter()
                        .map(move |v| p.iter().copied().chain([*v]).collect())
                })
                .collect();
        }
        let seed0 = cfg.base.seed.unwrap_or(crate::config::defaults::SEED);
        let mut runs = Vec::new();
        for (pi, values) in points.iter().enumerate() {
            for r in 0..replicas {
                let index = runs.len();
                let seed = seed0 + r as u64;
                let config = point_config(&table, &cfg, &keys, values, seed, origin, config_dir)
                    .map_err(|e| e.to_string());
                runs.push(RunSpec {
                    index,
                    point: pi,
                    replica: r,
                    seed,
                    id: format!("run_{index:04}"),
                    values: values.clone(),
                    config,
                });
            }
        }
        Ok(SweepPlan {
            base: serde_json::to_value(&table).unwrap_or_default(),
            keys,
            points,
            replicas,
            runs,
        })
    }

    /// Loads and expands a sweep config file.
    pub fn load(path: &Path, overrides: &[String]) -> Result<Self> {
        let text = crate::config::read_config_text(path)?;
        Self::from_text(&text, &path.display().to_string(), overrides, path.parent())
    }

    /// Particle-steps of every run that resolves.
    pub fn particle_steps(&self) -> u64 {
        self.runs
            .iter()
            .filter_map(|r| r.config.as_ref().ok())
            .map(|(_, p)| p.particle_steps())
            .sum()
    }

    /// The runs of shard `k` of `n` (1-based): every n-th run from the k-th.
    /// Fails naming `--shard` unless 1 ≤ k ≤ n.
    pub fn shard(&self, k: usize, n: usize) -> Result<Vec<&RunSpec>> {
        if n == 0 || k == 0 || k > n {
            return Err(Error::config(
                "--shard",
                format!("{k}/{n}"),
                "K/N with 1 ≤ K ≤ N",
                "no such shard",
            ));
        }
        Ok(self.runs.iter().filter(|r| r.index % n == k - 1).collect())
    }
}

fn point_config(
    base: &toml::Table,
    cfg: &Config,
    keys: &[String],
    values: &[f64],
    seed: u64,
    origin: &str,
    config_dir: Option<&Path>,
) -> Result<(Config, Params)> {
    let mut t = base.clone();
    for (k, v) in keys.iter().zip(values) {
        if k == RESOLUTION_KEY {
            let l0_0 = cfg.material.l0.unwrap_or(*v);
            let scale = l0_0 / v;
            let side = |key: &str, n: u32| -> Result<i64> {
                let x = n as f64 * scale;
                let r = x.round();
                if !(r >= 1.0 && r <= (1u64 << 24) as f64) {
                    return Err(Error::config(
                        RESOLUTION_KEY,
                        format!("{v:e} m"),
                        format!(
                            "l0 ≤ {:e} m, so that {key} ≥ 1",
                            l0_0 * n as f64 / 0.5
                        ),
                        format!(
                            "{key} = {n} at material.l0 = {l0_0:e} m becomes {x:.3} spheres at this l0"
                        ),
                    ));
                }
                Ok(r as i64)
            };
            let nx = side("slider.x", cfg.slider.x)?;
            let ny = side("slider.y", cfg.slider.y)?;
            set_value(&mut t, "material.l0", toml::Value::Float(*v))?;
            set_value(&mut t, "slider.x", toml::Value::Integer(nx))?;
            set_value(&mut t, "slider.y", toml::Value::Integer(ny))?;
        } else {
            // Integer-valued keys (slider.x, run.sample_every, …) take integers.
            let value = match crate::config::Config::from_table(
                {
                    let mut probe = t.clone();
                    set_value(&mut probe, k, toml::Value::Float(*v))?;
                    probe
                },
                origin,
            ) {
                Ok(_) => toml::Value::Float(*v),
                Err(_) if v.fract() == 0.0 => toml::Value::Integer(*v as i64),
                Err(e) => return Err(e),
            };
            set_value(&mut t, k, value)?;
        }
    }
    set_value(&mut t, "base.seed", toml::Value::Integer(seed as i64))?;
    let c = Config::from_table(t, origin)?;
    let p = resolve(&c, config_dir)?;
    Ok((c, p))
}

/// Checks before any run that `key` names a config field that takes a
/// number (as a float, or an integer for integer fields such as slider.x),
/// so that a typo fails the whole sweep at once instead of every run.
fn check_key(table: &toml::Table, key: &str, value: f64, origin: &str) -> Result<()> {
    if key == RESOLUTION_KEY {
        return Ok(());
    }
    let refuse = |why: String| {
        Err(Error::config(
            "sweep.param.key",
            format!("{key:?}"),
            "a numeric config key such as piston.v, load.g, material.q or resolution.l0 (docs/config.md)",
            why,
        ))
    };
    if key == "base.seed" {
        return refuse(
            "the base seed is set per replica (base.seed + r); use sweep.replicas".into(),
        );
    }
    if key == "sweep" || key.starts_with("sweep.") {
        return refuse("the [sweep] table itself cannot be swept".into());
    }
    let probe = |v: toml::Value| -> Result<()> {
        let mut t = table.clone();
        set_value(&mut t, key, v)?;
        Config::from_table(t, origin).map(|_| ())
    };
    let as_float = probe(toml::Value::Float(value));
    let as_int = (value.fract() == 0.0 && value.abs() < 9.0e15)
        .then(|| probe(toml::Value::Integer(value as i64)));
    match (as_float, as_int) {
        (Ok(()), _) | (_, Some(Ok(()))) => Ok(()),
        (Err(e), _) => refuse(match e {
            Error::Parse { message, .. } => message,
            other => other.to_string(),
        }),
    }
}

/// `sweep_plan.json`: the plan as a sweep folder records it (for resume,
/// merge, aggregation and plot): the shared config, the swept values, each
/// run's seed and fingerprint, and which shard the folder holds.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PlanFile {
    pub base_config: serde_json::Value,
    pub keys: Vec<String>,
    pub replicas: u32,
    pub points: Vec<Vec<f64>>,
    /// `[k, n]`: shard k of n; a merge writes `[1, 1]`.
    pub shard: [usize; 2],
    pub runs: Vec<PlanRun>,
}

/// One run of a [`PlanFile`].
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PlanRun {
    pub index: usize,
    pub id: String,
    pub point: usize,
    pub replica: u32,
    pub seed: u64,
    pub values: Vec<f64>,
    /// [`Params::fingerprint`] of the run's config; None when it did not
    /// resolve.
    pub config_hash: Option<String>,
    pub particle_steps: Option<u64>,
}

impl PlanFile {
    /// The file of `plan` for the folder of shard `(k, n)`.
    pub fn of(plan: &SweepPlan, shard: (usize, usize)) -> Self {
        PlanFile {
            base_config: plan.base.clone(),
            keys: plan.keys.clone(),
            replicas: plan.replicas,
            points: plan.points.clone(),
            shard: [shard.0, shard.1],
            runs: plan
                .runs
                .iter()
                .map(|r| PlanRun {
                    index: r.index,
                    id: r.id.clone(),
                    point: r.point,
                    replica: r.replica,
                    seed: r.seed,
                    values: r.values.clone(),
                    config_hash: r.fingerprint(),
                    particle_steps: r.config.as_ref().ok().map(|(_, p)| p.particle_steps()),
                })
                .collect(),
        }
    }

    /// Reads `dir/sweep_plan.json`, with an error naming it.
    pub fn read(dir: &Path) -> Result<Self> {
        let path = dir.join("sweep_plan.json");
        let text = std::fs::read_to_string(&path)
            .map_err(|_| Error::output(&path, "missing or unreadable: not a sweep folder"))?;
        serde_json::from_str(&text).map_err(|e| {
            Error::output(
                &path,
                format!("not a sweep plan of this version ({e}); rerun the sweep with --overwrite"),
            )
        })
    }

    /// Writes it into `dir` (atomically).
    pub fn write(&self, dir: &Path) -> Result<()> {
        let path = dir.join("sweep_plan.json");
        let v = serde_json::to_value(self).map_err(|e| Error::output(&path, e.to_string()))?;
        crate::output::write_json(&path, &v)
    }
}
