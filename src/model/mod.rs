//! Building a system (MODEL §1): the slider lattice, the base chain with its
//! topography, the piston schedule, and the initial state.

mod base;

pub use base::Base;

use crate::config::{Params, PistonSchedule};
use crate::error::Result;

/// Per-particle state as the steppers store it: `[ux, y, vx, vy]`.
///
/// `ux` is the horizontal displacement of the sphere from its lattice column
/// in the current frame (x = frame + col + ux), so spring extensions never
/// subtract two large numbers and f32 keeps its precision however far the
/// slider has slid (MODEL §1, issue 2). `y` is the height of the centre.
/// With velocity Verlet the stored velocity is the half-step velocity
/// v(t − dt/2) (leapfrog form of kick–drift–kick).
pub type ParticleState = [f64; 4];

/// Everything needed to start a run: the resolved parameters and the base.
#[derive(Debug, Clone)]
pub struct System {
    pub params: Params,
    pub base: Base,
    pub schedule: PistonSchedule,
}

impl System {
    /// Builds the base (seeded, reproducible) and the piston schedule.
    pub fn new(params: Params) -> Result<Self> {
        let base = Base::build(&params.base)?;
        let schedule = PistonSchedule::from_params(&params);
        Ok(System {
            params,
            base,
            schedule,
        })
    }

    /// Height of the bottom row's centres at t = 0: one diameter above the
    /// highest base sphere, so nothing overlaps (MODEL §1).
    pub fn initial_height(&self) -> f64 {
        self.base.max_height() + 1.0
    }

    /// Index of sphere (col, row): rows are stored bottom first.
    pub fn index(&self, col: u32, row: u32) -> usize {
        row as usize * self.params.nx as usize + col as usize
    }

    /// The slider at rest and undeformed, trailing edge at x = 0 (the piston
    /// wall x_p + x_p0 = 0 just touching it), frame 0 (MODEL §1).
    pub fn initial_state(&self) -> Vec<ParticleState> {
        let y0 = self.initial_height();
        let (nx, ny) = (self.params.nx, self.params.ny);
        let mut s = Vec::with_capacity(nx as usize * ny as usize);
        for row in 0..ny {
            for _col in 0..nx {
                s.push([0.0, y0 + row as f64, 0.0, 0.0]);
            }
        }
        s
    }
}
