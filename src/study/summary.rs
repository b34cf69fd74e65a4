//! `summary.json`, typed: written by a run (and for a run that could not
//! start), read back by the sweep's aggregation and merge and by `plot`.
//! Written through `serde_json::Value`, whose maps keep keys sorted, so the
//! file's layout does not depend on the order of the fields here.

use super::Status;
use crate::config::{Config, Params};
use crate::error::{Error, Result};
use crate::model::System;
use crate::observe::Results;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The whole `summary.json` of one run.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Summary {
    pub program: String,
    pub version: String,
    #[serde(default)]
    pub backend: String,
    pub status: Status,
    /// The error that stopped the run.
    #[serde(default)]
    pub error: Option<String>,
    /// The config as given (overrides applied).
    #[serde(default)]
    pub config: Option<Config>,
    /// [`Params::fingerprint`]; None for a config that did not resolve.
    #[serde(default)]
    pub config_hash: Option<String>,
    #[serde(default)]
    pub params: Option<Params>,
    /// The parameters in SI units, when the config gave physical scales.
    #[serde(default)]
    pub physical_params: Option<PhysicalParams>,
    #[serde(default)]
    pub derived: Option<Derived>,
    #[serde(default)]
    pub results: Option<Results>,
    #[serde(default)]
    pub physical_results: Option<PhysicalResults>,
    #[serde(default)]
    pub steps_done: u64,
    #[serde(default)]
    pub simulated_time: f64,
    #[serde(default)]
    pub timing: Timing,
    /// The config's warnings, then the run's (study::run_warnings).
    #[serde(default)]
    pub warnings: Vec<String>,
}

/// Numbers derived from the parameters.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub struct Derived {
    pub n_particles: u64,
    pub normal_load: f64,
    pub steps: u64,
    pub particle_steps: u64,
    pub base_length: usize,
    /// The loading system (MODEL §2 [ext]), with an attached load point.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub loading: Option<crate::config::Loading>,
}

#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize)]
pub struct Timing {
    pub wall_time_s: f64,
    pub particle_steps_per_s: f64,
}

/// The resolved parameters in SI units (MODEL §3).
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub struct PhysicalParams {
    pub l0_m: f64,
    pub t0_s: f64,
    pub m0_kg: f64,
    pub e_pa: f64,
    pub rho_kg_m3: f64,
    pub k1_n_m: f64,
    pub k2_n_m: f64,
    pub eta1_kg_s: f64,
    pub eta2_kg_s: f64,
    pub k_sb_n_m: f64,
    pub k_p_n_m: f64,
    pub g_m_s2: f64,
    pub top_force_n: f64,
    pub normal_load_n: f64,
    pub v_m_s: f64,
    pub t_a_s: f64,
    pub dt_s: f64,
    pub dt_max_s: f64,
    pub total_time_s: f64,
    pub travel_m: f64,
    pub window_m: f64,
}

impl PhysicalParams {
    /// The parameters in SI units, when the config gave physical scales.
    pub fn of(p: &Params) -> Option<Self> {
        let s = p.scales?;
        Some(PhysicalParams {
            l0_m: s.l0,
            t0_s: s.t0,
            m0_kg: s.m0,
            e_pa: s.e,
            rho_kg_m3: s.rho,
            k1_n_m: p.k1 * s.stiffness(),
            k2_n_m: p.k2 * s.stiffness(),
            eta1_kg_s: p.eta1 * s.damping(),
            eta2_kg_s: p.eta2 * s.damping(),
            k_sb_n_m: p.k_sb * s.stiffness(),
            k_p_n_m: p.k_p * s.stiffness(),
            g_m_s2: p.g * s.acceleration(),
            top_force_n: p.top_force * s.force(),
            normal_load_n: p.normal_load * s.force(),
            v_m_s: p.v * s.velocity(),
            t_a_s: p.t_a * s.time(),
            dt_s: p.dt * s.time(),
            dt_max_s: p.dt_max * s.time(),
            total_time_s: p.total_time * s.time(),
            travel_m: p.travel * s.length(),
            window_m: p.window * s.length(),
        })
    }
}

/// Results in SI units.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub struct PhysicalResults {
    pub epsilon_m: Option<f64>,
    pub epsilon_over_v_s: Option<f64>,
    pub v_cm_mean_m_s: Option<f64>,
    pub piston_work_j: f64,
    pub dissipation_j: f64,
}

/// What a run's summary is made of.
pub(crate) struct RunState<'a> {
    pub backend: &'a str,
    pub status: Status,
    pub failure: Option<&'a Error>,
    pub results: &'a Results,
    pub run_warnings: &'a [String],
    pub steps_done: u64,
    pub wall_time: f64,
}

impl Summary {
    /// The summary of a run of `system` with the config `config`.
    pub(crate) fn of_run(system: &System, config: Option<&Config>, r: &RunState) -> Self {
        let p = &system.params;
        let ps = p.n_particles() as f64 * r.steps_done as f64;
        let physical_results = p.scales.map(|s| PhysicalResults {
            epsilon_m: r.results.epsilon.map(|e| e * s.length()),
            epsilon_over_v_s: r.results.epsilon_over_v.map(|e| e * s.time()),
            v_cm_mean_m_s: r.results.v_cm.mean.map(|v| v * s.velocity()),
            piston_work_j: r.results.energy.piston_work * s.energy(),
            dissipation_j: r.results.energy.dissipation * s.energy(),
        });
        Summary {
            program: "slidefric-gpu".into(),
            version: env!("CARGO_PKG_VERSION").into(),
            backend: r.backend.into(),
            status: r.status,
            error: r.failure.map(|e| e.to_string()),
            config: config.cloned(),
            config_hash: Some(p.fingerprint()),
            params: Some(p.clone()),
            physical_params: PhysicalParams::of(p),
            derived: Some(Derived {
                n_particles: p.n_particles(),
                normal_load: p.normal_load,
                steps: p.steps,
                particle_steps: p.particle_steps(),
                base_length: system.base.len(),
                loading: p.load_point.map(|_| p.loading()),
            }),
            results: Some(r.results.clone()),
            physical_results,
            steps_done: r.steps_done,
            simulated_time: r.steps_done as f64 * p.dt,
            timing: Timing {
                wall_time_s: r.wall_time,
                particle_steps_per_s: if r.wall_time > 0.0 {
                    ps / r.wall_time
                } else {
                    0.0
                },
            },
            warnings: p.warnings.iter().chain(r.run_warnings).cloned().collect(),
        }
    }

    /// The summary of a run that could not start or finish, with its error.
    pub fn failed(config: Option<&Config>, config_hash: Option<String>, error: &str) -> Self {
        Summary {
            program: "slidefric-gpu".into(),
            version: env!("CARGO_PKG_VERSION").into(),
            backend: String::new(),
            status: Status::Failed,
            error: Some(error.into()),
            config: config.cloned(),
            config_hash,
            params: None,
            physical_params: None,
            derived: None,
            results: None,
            physical_results: None,
            steps_done: 0,
            simulated_time: 0.0,
            timing: Timing::default(),
            warnings: vec![],
        }
    }

    /// Writes it to `path` (atomically). Where that fails for want of room
    /// for the temporary (a full disk or a file-size limit), the summary goes over the old one
    /// in place, into the room the old one took: whole but compact when it
    /// fits there, else its status, error and step count alone, so that a
    /// folder never says "running" for a run that ended. The error is
    /// returned only when that fails too.
    pub fn write(&self, path: &Path) -> Result<()> {
        let v = serde_json::to_value(self).map_err(|e| Error::output(path, e.to_string()))?;
        let e = match crate::output::write_json(path, &v) {
            Ok(()) => return Ok(()),
            Err(e) if !e.is_disk_full() => return Err(e),
            Err(e) => e,
        };
        let room = std::fs::metadata(path).map_or(0, |m| m.len());
        let compact = v.to_string().into_bytes();
        let short = serde_json::json!({
            "program": self.program,
            "version": self.version,
            "status": self.status,
            "error": self.error,
            "steps_done": self.steps_done,
            "note": "written in place on a full disk: the rest of the summary did not fit",
        })
        .to_string()
        .into_bytes();
        let text = if (compact.len() as u64) <= room {
            compact
        } else {
            short
        };
        crate::output::write_in_place(path, &text).map_err(|_| e)
    }

    /// Reads `path`; None when it is missing or not a summary.
    pub fn read(path: &Path) -> Option<Self> {
        serde_json::from_str(&std::fs::read_to_string(path).ok()?).ok()
    }

    /// Whether the run ended (completed, or failed with an error).
    pub fn ended(&self) -> bool {
        matches!(self.status, Status::Completed | Status::Failed)
    }
}
