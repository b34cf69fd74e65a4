//! A protocol run's series in a friction laboratory's conventions
//! (issue 22, ../RSF-NOTES of the project's founding): `rsf.csv`, what
//! rate-and-state fitting programs read — time, load-point displacement
//! and velocity, µ as the load cell reads it, normal stress, slip and slip
//! velocity — in SI where the config gave physical scales, else in the
//! reduced units, each column's unit in its name.

use super::write_atomic;
use crate::config::{Params, PistonSchedule};
use crate::error::Result;
use crate::observe::Row;
use std::fmt::Write;
use std::path::Path;

/// The file's name in the run folder.
pub const RSF_CSV: &str = "rsf.csv";

/// The column names in reduced units and in SI.
const REDUCED: &str = "time_t0,load_point_displacement_l0,load_point_velocity_l0_per_t0,mu,normal_stress_m0_per_l0_t0sq,slip_l0,slip_velocity_l0_per_t0";
const SI: &str = "time_s,load_point_displacement_m,load_point_velocity_m_per_s,mu,normal_stress_pa,slip_m,slip_velocity_m_per_s";

/// Writes `rsf.csv` into `dir` from the run's sampled `rows` (through a
/// temporary file, renamed when complete). µ is F_piston / N (the load
/// cell, MODEL §8); the normal stress N / (X l0 · l0), the sheet being one
/// sphere thick; displacements from the first row; velocities the load
/// point's (its schedule, MODEL §4) and the slider's centre of mass.
pub fn write_rsf_csv(dir: &Path, rows: &[Row], p: &Params) -> Result<()> {
    let schedule = PistonSchedule::from_params(p);
    let (t_s, l_s, f_s) = match p.scales {
        Some(s) => (s.time(), s.length(), s.force()),
        None => (1.0, 1.0, 1.0),
    };
    let (v_s, stress_s) = (l_s / t_s, f_s / (l_s * l_s));
    let sigma = p.normal_load / p.nx as f64 * stress_s;
    let mut out = String::with_capacity(64 * (rows.len() + 1));
    out.push_str(if p.scales.is_some() { SI } else { REDUCED });
    out.push('\n');
    let (x0, c0) = rows.first().map_or((0.0, 0.0), |r| (r.x_p, r.x_cm));
    for r in rows {
        let _ = writeln!(
            out,
            "{:e},{:e},{:e},{:e},{:e},{:e},{:e}",
            r.t * t_s,
            (r.x_p - x0) * l_s,
            schedule.velocity(r.t) * v_s,
            r.mu_piston,
            sigma,
            (r.x_cm - c0) * l_s,
            r.v_cm * v_s
        );
    }
    write_atomic(&dir.join(RSF_CSV), out.as_bytes())
}
