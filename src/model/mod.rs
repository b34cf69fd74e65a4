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
    /// highest base sphere, so nothing overlaps (MODEL §1); with
    /// `slider.offset` [ext] the lowest height at which the bottom row
    /// touches the base without overlap (√(1 − ¼) = 0.866 in the gaps of an
    /// aligned flat base).
    pub fn initial_height(&self) -> f64 {
        let Some(offset) = self.params.offset else {
            return self.base.max_height() + 1.0;
        };
        let mut y = f64::NEG_INFINITY;
        for col in 0..self.params.nx {
            let x = col as f64 + offset;
            for (bx, bz) in self.base.near(x) {
                let d = bx - x;
                if d.abs() < 1.0 {
                    y = y.max(bz + (1.0 - d * d).sqrt());
                }
            }
        }
        if y.is_finite() {
            y
        } else {
            self.base.max_height() + 1.0
        }
    }

    /// The bottom row's smallest distance to a base sphere minus l0 at
    /// t = 0: > 0 a gap, 0 touching, < 0 an overlap (`check` prints it).
    pub fn initial_gap(&self) -> f64 {
        let y = self.initial_height();
        let offset = self.params.offset.unwrap_or(0.0);
        let mut gap = f64::INFINITY;
        for col in 0..self.params.nx {
            let x = col as f64 + offset;
            for (bx, bz) in self.base.near(x) {
                gap = gap.min(((bx - x).powi(2) + (bz - y).powi(2)).sqrt() - 1.0);
            }
        }
        gap
    }

    /// Index of sphere (col, row): rows are stored bottom first.
    pub fn index(&self, col: u32, row: u32) -> usize {
        row as usize * self.params.nx as usize + col as usize
    }

    /// The slider at rest and undeformed, trailing edge at x = 0 (the piston
    /// wall x_p + x_p0 = 0 just touching it), or at x = `slider.offset`
    /// (the piston's start shifted with it), frame 0 (MODEL §1).
    pub fn initial_state(&self) -> Vec<ParticleState> {
        let y0 = self.initial_height();
        let (nx, ny) = (self.params.nx, self.params.ny);
        let mut s = Vec::with_capacity(nx as usize * ny as usize);
        for row in 0..ny {
            for _col in 0..nx {
                s.push([self.params.offset.unwrap_or(0.0), y0 + row as f64, 0.0, 0.0]);
            }
        }
        s
    }
}
