//! The piston's prescribed motion (MODEL §4), applied as a position so no
//! piston velocity is integrated: the only place the schedule is written
//! (the run length and the base length are resolved with it too). Later
//! protocols (velocity steps, slide–hold–slide) are further schedules with
//! the same `position(t)`.

use super::Params;
use serde::Serialize;

/// Linear acceleration to v over t_a, then constant velocity.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct PistonSchedule {
    pub x_init: f64,
    pub v: f64,
    pub t_a: f64,
}

impl PistonSchedule {
    pub fn from_params(p: &Params) -> Self {
        PistonSchedule {
            x_init: p.x_p_init,
            v: p.v,
            t_a: p.t_a,
        }
    }

    /// Distance the piston has travelled at time t (the same terms as
    /// `position` without x_init).
    pub fn travel(&self, t: f64) -> f64 {
        if t < self.t_a {
            0.5 * (self.v / self.t_a) * t * t
        } else {
            0.5 * self.v * self.t_a + self.v * (t - self.t_a)
        }
    }

    /// MODEL §4: x_p = x_init + a_p t²/2 for t < t_a, then
    /// x_init + a_p t_a²/2 + v (t − t_a), with a_p = v / t_a.
    pub fn position(&self, t: f64) -> f64 {
        if t < self.t_a {
            self.x_init + 0.5 * (self.v / self.t_a) * t * t
        } else {
            self.x_init + 0.5 * self.v * self.t_a + self.v * (t - self.t_a)
        }
    }
}
