//! The interface between the run driver and a backend (CPU reference or GPU).
//! Everything above it (measurements, outputs, studies) is backend-agnostic.

use crate::error::Result;
use crate::model::ParticleState;

/// Instantaneous observables of one step (the first step of a sampling
/// advance), summed over the slider (MODEL §8). Reduced units.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Sample {
    /// Total base force on the slider (x, y).
    pub base_fx: f64,
    pub base_fy: f64,
    /// Total piston force (along +x).
    pub piston_f: f64,
    /// Number of slider–base junctions.
    pub junctions: f64,
    /// Bottom-row spheres with at least one junction.
    pub bottom_in_contact: f64,
    pub kinetic: f64,
    pub lattice: f64,
    pub contact: f64,
    /// Potential of gravity and of the top load, Σ (−g y) + F_top y.
    pub gravity: f64,
    /// Σ ux (horizontal displacement from lattice columns in the frame).
    pub sum_ux: f64,
    /// Σ vx (synchronous velocity).
    pub sum_vx: f64,
}

/// Quantities accumulated step by step since the previous observation, after
/// which the backend resets them (MODEL §8).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Flush {
    /// Work done by the piston on the slider, Σ F_p Δx.
    pub piston_work: f64,
    /// Energy dissipated by lattice damping, −Σ F_damp · Δr.
    pub dissipation: f64,
    /// Per bottom-row sphere: work of the base's horizontal force Σ F_x Δx,
    /// and horizontal displacement Σ Δx (for µ_d, MODEL §8).
    pub bottom_work: Vec<f64>,
    pub bottom_dx: Vec<f64>,
    /// Extremes over the steps and over column 0 of x_i − (x_p + x_p0).
    pub trail_max: f64,
    pub trail_min: f64,
}

/// What one observation returns.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Observation {
    pub sample: Option<Sample>,
    pub flush: Flush,
}

/// A backend that advances the slider.
pub trait Stepper {
    /// Human-readable backend and device, e.g. "cpu (f64 reference)".
    fn describe(&self) -> String;

    /// Advances `walls.len()` steps. `walls[k]` is the piston wall position
    /// x_p(t) + x_p0 at the k-th step, relative to the current frame. With
    /// `sample`, the first step's instantaneous observables are kept.
    fn advance(&mut self, walls: &[f64], sample: bool) -> Result<()>;

    /// Reads the kept sample (if `with_sample`) and the accumulators, and
    /// resets the accumulators.
    fn observe(&mut self, with_sample: bool) -> Result<Observation>;

    /// The whole state, `[ux, y, vx, vy]` per sphere, rows bottom first.
    fn read_state(&mut self) -> Result<Vec<ParticleState>>;

    /// Moves the frame by `shift` columns (x = frame + col + ux): every ux
    /// drops by `shift`. Keeps ux small so f32 keeps its precision.
    fn rebase(&mut self, shift: i64) -> Result<()>;

    /// The current frame offset.
    fn frame(&self) -> i64;
}
