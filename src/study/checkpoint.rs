//! Checkpoints of one run (`run --resume`): between two batches, right
//! after an observation, the stepper's [`Snapshot`], the measurements so
//! far and how long the output files were, in `checkpoint.cbor` (CBOR,
//! so that every f64 — infinities included — reads back to the bit). A
//! resumed run truncates its files to those lengths and goes on, so its
//! outputs are byte for byte those of a run that was never stopped
//! (tests/checkpoint.rs), on the backend it ran on.

use crate::config::Params;
use crate::error::{Error, Result};
use crate::observe::Measurements;
use crate::output::write_durable;
use crate::stepper::Snapshot;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

pub use crate::output::folder::CHECKPOINT_FILE;

/// The layout version; a checkpoint of another is refused.
const FORMAT: u32 = 3;

/// Everything a run needs to go on where it stopped.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Checkpoint {
    pub format: u32,
    /// [`Params::fingerprint`] of the run, and its parameters (to name
    /// what differs when another config asks to resume it).
    pub fingerprint: String,
    pub params: serde_json::Value,
    /// The stepper's [`crate::Stepper::identity`]: a run goes on on the
    /// backend, device, precision and thread count it started on.
    pub backend: String,
    pub steps_done: u64,
    /// Wall time of the run before this checkpoint [s].
    pub wall_time: f64,
    /// Lengths of timeseries.csv and trajectory.xyz when it was taken.
    pub timeseries_bytes: u64,
    pub trajectory_bytes: Option<u64>,
    pub snapshot: Snapshot,
    pub measurements: Measurements,
}

/// The checkpoint file of the run folder `dir`.
pub fn path(dir: &Path) -> PathBuf {
    dir.join(CHECKPOINT_FILE)
}

impl Checkpoint {
    /// A checkpoint of the run of `p`; the caller fills in the rest.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        p: &Params,
        backend: String,
        steps_done: u64,
        wall_time: f64,
        (timeseries_bytes, trajectory_bytes): (u64, Option<u64>),
        snapshot: Snapshot,
        measurements: Measurements,
    ) -> Self {
        Checkpoint {
            format: FORMAT,
            fingerprint: p.fingerprint(),
            params: serde_json::to_value(p).unwrap_or_default(),
            backend,
            steps_done,
            wall_time,
            timeseries_bytes,
            trajectory_bytes,
            snapshot,
            measurements,
        }
    }

    /// Writes it into `dir`, atomically and durably (the previous
    /// checkpoint stays valid until the new one is on the disk).
    pub fn write(&self, dir: &Path) -> Result<()> {
        let path = path(dir);
        let mut bytes = Vec::new();
        ciborium::into_writer(self, &mut bytes)
            .map_err(|e| Error::output(&path, format!("cannot encode the checkpoint: {e}")))?;
        write_durable(&path, &bytes)
    }

    /// Reads the checkpoint of the run folder `dir`.
    pub fn read(dir: &Path) -> Result<Self> {
        let path = path(dir);
        let bytes = match std::fs::read(&path) {
            Ok(b) => b,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                return Err(Error::checkpoint(
                    &path,
                    "not found: the run left no checkpoint (it completed, or was killed before its first), so there is nothing to resume; run without --resume and with --overwrite to start it again",
                ))
            }
            Err(e) => return Err(Error::read(&path, e)),
        };
        let c: Checkpoint = ciborium::from_reader(bytes.as_slice())
            .map_err(|e| Error::checkpoint(&path, unreadable(bytes.len(), e)))?;
        if c.format != FORMAT {
            return Err(Error::checkpoint(
                &path,
                format!(
                    "has layout {} and this program reads {FORMAT}; finish the run with the version that started it, or pass --overwrite instead of --resume to start again",
                    c.format
                ),
            ));
        }
        Ok(c)
    }

    /// Refuses to continue the run of another config or on another
    /// backend: a folder's files come from one run.
    pub fn check_matches(&self, dir: &Path, p: &Params, backend: &str) -> Result<()> {
        let path = path(dir);
        if self.fingerprint != p.fingerprint() {
            let now = serde_json::to_value(p).unwrap_or_default();
            return Err(Error::checkpoint(
                &path,
                format!(
                    "the config differs from the one the run in {} was started with ({}); a resumed run goes on with the config it started with: give the config and --set it ran with, or, for another config, pass --overwrite instead of --resume (or choose another --out)",
                    dir.display(),
                    differences(&self.params, &now, p.scales.is_some())
                ),
            ));
        }
        if self.backend != backend {
            return Err(Error::checkpoint(
                &path,
                format!(
                    "was written on {}, and this run is on {backend}: one run's numbers come from one backend; resume with the --backend, --adapter, --precision and --threads it ran with, or pass --overwrite instead of --resume to start again",
                    self.backend
                ),
            ));
        }
        Ok(())
    }
}

/// Why a checkpoint's bytes do not read back, in words (ciborium's own
/// are its Debug text), and what to do.
fn unreadable(len: usize, e: ciborium::de::Error<std::io::Error>) -> String {
    use ciborium::de::Error as De;
    let what = match e {
        _ if len == 0 => "it is empty".to_string(),
        De::Io(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => {
            format!("it is damaged: cut short, its {len} bytes end inside the checkpoint")
        }
        De::Io(e) => format!("it is damaged ({e})"),
        De::Syntax(at) => format!("it is damaged: not CBOR from byte {at} on"),
        De::Semantic(_, why) => {
            format!("it is damaged or not a checkpoint of slidefric-gpu ({why})")
        }
        De::RecursionLimitExceeded => {
            "it is damaged or not a checkpoint of slidefric-gpu (nested too deep)".to_string()
        }
    };
    format!("cannot be read: {what}, so the run cannot go on from it; pass --overwrite instead of --resume to start the run again")
}

/// Resolved parameters that are the config's own values (in reduced
/// units), with the config key that gives them; the others (dt, η, the
/// number of steps, …) follow from these.
const CONFIG_KEYS: &[(&str, &str)] = &[
    ("nx", "slider.x"),
    ("ny", "slider.y"),
    ("offset", "slider.offset"),
    ("k1", "material.k1"),
    ("q", "material.q"),
    ("contact_rows", "contact.rows"),
    ("g", "load.g"),
    ("top_force", "load.top_force"),
    ("v", "piston.v"),
    ("t_a", "piston.t_a"),
    ("scheme", "integrator.scheme"),
    ("settle_distance", "run.settle_distance"),
    ("window", "run.window"),
    ("base.jitter", "base.jitter"),
    ("base.seed", "base.seed"),
    ("base.topography", "base.topography"),
    ("adhesion", "adhesion"),
    ("protocol", "piston"),
    ("scales.e", "material.e"),
    ("scales.rho", "material.rho"),
    ("scales.l0", "material.l0"),
    ("scales.t0", "material.t0"),
];

/// How many differences a message shows.
const SHOWN: usize = 3;

/// The resolved parameters that differ, "key: then → now": the config's
/// own values first (under their config keys, in reduced units), then
/// what follows from them, [`SHOWN`] of them and how many more.
fn differences(then: &serde_json::Value, now: &serde_json::Value, si: bool) -> String {
    let mut out = Vec::new();
    diff_into("", then, now, &mut out);
    // The warnings are no part of the run (Params::fingerprint).
    out.retain(|(k, _)| !k.starts_with("warnings"));
    let config_key = |k: &str| {
        CONFIG_KEYS.iter().find_map(|&(param, key)| {
            let rest = k.strip_prefix(param)?;
            (rest.is_empty() || rest.starts_with(['.', '['])).then(|| format!("{key}{rest}"))
        })
    };
    let mut named: Vec<(bool, String)> = out
        .into_iter()
        .map(|(k, change)| match config_key(&k) {
            // In SI units the config gives other numbers than these.
            Some(key) if !si || k.starts_with("scales") => (false, format!("{key}: {change}")),
            Some(_) => (false, format!("{k}: {change}")),
            None => (true, format!("{k}: {change}")),
        })
        .collect();
    named.sort_by_key(|(derived, _)| *derived);
    let n = named.len();
    let shown: Vec<String> = named.into_iter().take(SHOWN).map(|(_, s)| s).collect();
    let units = if si { ", in reduced units" } else { "" };
    match n {
        0 => "the same parameters, another base or height file".into(),
        n if n > SHOWN => format!("{}{units} and {} more", shown.join(", "), n - SHOWN),
        _ => format!("{}{units}", shown.join(", ")),
    }
}

fn diff_into(
    key: &str,
    a: &serde_json::Value,
    b: &serde_json::Value,
    out: &mut Vec<(String, String)>,
) {
    use serde_json::Value;
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => {
            let mut keys: Vec<&String> = x.keys().chain(y.keys()).collect();
            keys.sort();
            keys.dedup();
            for k in keys {
                let sub = if key.is_empty() {
                    k.clone()
                } else {
                    format!("{key}.{k}")
                };
                let null = Value::Null;
                diff_into(
                    &sub,
                    x.get(k).unwrap_or(&null),
                    y.get(k).unwrap_or(&null),
                    out,
                );
            }
        }
        _ if a != b => out.push((key.to_string(), format!("{a} → {b}"))),
        _ => {}
    }
}
