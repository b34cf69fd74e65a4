//! The `[sweep]` table of a config (MODEL §9): the swept keys, their
//! values and the replicas; expanded into runs by `study::sweep`.

use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};

/// The `[sweep]` table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepCfg {
    /// Independent base seeds per point (base.seed + r). Default
    /// [`super::defaults::REPLICAS`].
    pub replicas: Option<u32>,
    /// The swept parameters; several give their Cartesian product. None
    /// (with replicas ≥ 2): one point, an ensemble over base seeds.
    #[serde(default)]
    pub param: Vec<SweepParam>,
}

/// One swept key with its values.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepParam {
    /// A config key such as "piston.v", "load.g", "load.n", or "resolution.l0".
    pub key: String,
    /// Explicit values.
    pub values: Option<Vec<f64>>,
    /// `points` values evenly spaced in log from `from` to `to` (both > 0).
    pub log: Option<Range>,
    /// `points` values evenly spaced from `from` to `to`.
    pub lin: Option<Range>,
}

/// A range of values for a swept key.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Range {
    pub from: f64,
    pub to: f64,
    pub points: u32,
}

/// The key that sweeps the resolution l0 at fixed physical size.
pub const RESOLUTION_KEY: &str = "resolution.l0";

/// The most runs one sweep may have (points × replicas). Each run is a
/// folder and a row; beyond this a plan is almost surely a typo, and its
/// expansion alone would take seconds.
pub const MAX_RUNS: u64 = 10_000;

impl SweepParam {
    /// The values this parameter takes, validated.
    pub fn expand(&self) -> Result<Vec<f64>> {
        let key = format!("sweep.param[{}]", self.key);
        let range = |r: &Range, log: bool| -> Result<Vec<f64>> {
            if r.points < 1 || r.points as u64 > MAX_RUNS {
                return Err(Error::config(
                    format!("{key}.points"),
                    r.points,
                    format!("[1, {MAX_RUNS}]"),
                    "a range needs at least one point, and a sweep at most MAX_RUNS runs",
                ));
            }
            if !(r.from.is_finite() && r.to.is_finite()) {
                return Err(Error::config(
                    format!("{key}.from / to"),
                    format!("{} / {}", r.from, r.to),
                    "finite numbers",
                    "a range needs finite ends",
                ));
            }
            if log && !(r.from > 0.0 && r.to > 0.0) {
                return Err(Error::config(
                    format!("{key}.log"),
                    format!("from = {}, to = {}", r.from, r.to),
                    "both > 0",
                    "a log range needs positive ends",
                ));
            }
            Ok((0..r.points)
                .map(|k| {
                    // Ends exactly as written; in between evenly spaced.
                    let f = if r.points == 1 {
                        0.0
                    } else {
                        k as f64 / (r.points - 1) as f64
                    };
                    if k == 0 {
                        r.from
                    } else if k + 1 == r.points {
                        r.to
                    } else if log {
                        r.from * (r.to / r.from).powf(f)
                    } else {
                        r.from + f * (r.to - r.from)
                    }
                })
                .collect())
        };
        let vals = match (&self.values, &self.log, &self.lin) {
            (Some(v), None, None) => v.clone(),
            (None, Some(r), None) => range(r, true)?,
            (None, None, Some(r)) => range(r, false)?,
            _ => {
                return Err(Error::config(
                    &key,
                    "values / log / lin",
                    "exactly one of values, log, lin",
                    "a swept key needs one list or range of values",
                ))
            }
        };
        if vals.is_empty() {
            return Err(Error::config(
                &key,
                "[]",
                "at least one value",
                "nothing to sweep",
            ));
        }
        if let Some(v) = vals.iter().find(|v| !v.is_finite()) {
            return Err(Error::config(&key, v, "finite numbers", "not finite"));
        }
        Ok(vals)
    }
}
