//! The piston's prescribed motion (MODEL §4), applied as a position so no
//! piston velocity is integrated: the only place the schedule is written
//! (the run length and the base length are resolved with it too). The ramp
//! to v and constant velocity, then optionally a laboratory protocol
//! (MODEL §4 [ext]): velocity steps, or slide–hold–slide. A protocol is a
//! list of segments after the ramp, each starting at a time and a travel
//! with its own velocity, so the position stays continuous.

use super::Params;
use serde::{Deserialize, Serialize};

/// A resolved protocol (reduced units), recorded in the parameters.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum Protocol {
    /// The piston velocity changes at each step.
    VelocitySteps { steps: Vec<VelocityStep> },
    /// The piston stops for each hold, then reloads at v.
    SlideHoldSlide { slide: f64, holds: Vec<Hold> },
}

/// A velocity step at time `t` and piston travel `travel`, from `v_before`
/// to `v`.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub struct VelocityStep {
    pub t: f64,
    pub travel: f64,
    pub v_before: f64,
    pub v: f64,
}

/// A hold of `duration` from time `t` at piston travel `travel`.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub struct Hold {
    pub t: f64,
    pub travel: f64,
    pub duration: f64,
}

impl Protocol {
    /// The piston's segments after the ramp (t_a, its travel, v): (start
    /// time, start travel, velocity), in time order.
    fn segments(&self, v: f64) -> Vec<Segment> {
        match self {
            Protocol::VelocitySteps { steps } => steps
                .iter()
                .map(|s| Segment {
                    t: s.t,
                    travel: s.travel,
                    v: s.v,
                })
                .collect(),
            Protocol::SlideHoldSlide { holds, .. } => holds
                .iter()
                .flat_map(|h| {
                    [
                        Segment {
                            t: h.t,
                            travel: h.travel,
                            v: 0.0,
                        },
                        Segment {
                            t: h.t + h.duration,
                            travel: h.travel,
                            v,
                        },
                    ]
                })
                .collect(),
        }
    }

    /// The largest piston velocity of the protocol.
    pub fn v_max(&self, v: f64) -> f64 {
        match self {
            Protocol::VelocitySteps { steps } => steps.iter().fold(v, |m, s| m.max(s.v)),
            Protocol::SlideHoldSlide { .. } => v,
        }
    }
}

#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
struct Segment {
    t: f64,
    travel: f64,
    v: f64,
}

/// Linear acceleration to v over t_a, then constant velocity, then the
/// protocol's segments.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct PistonSchedule {
    pub x_init: f64,
    pub v: f64,
    pub t_a: f64,
    segments: Vec<Segment>,
}

impl PistonSchedule {
    pub fn from_params(p: &Params) -> Self {
        Self::new(p.x_p_init, p.v, p.t_a, p.protocol.as_ref())
    }

    pub fn new(x_init: f64, v: f64, t_a: f64, protocol: Option<&Protocol>) -> Self {
        PistonSchedule {
            x_init,
            v,
            t_a,
            segments: protocol.map(|p| p.segments(v)).unwrap_or_default(),
        }
    }

    /// The protocol segment in force at time t, if any.
    fn segment(&self, t: f64) -> Option<&Segment> {
        let k = self.segments.partition_point(|s| s.t <= t);
        k.checked_sub(1).map(|k| &self.segments[k])
    }

    /// Distance the piston has travelled at time t (the same terms as
    /// `position` without x_init).
    pub fn travel(&self, t: f64) -> f64 {
        if let Some(s) = self.segment(t) {
            return s.travel + s.v * (t - s.t);
        }
        if t < self.t_a {
            0.5 * (self.v / self.t_a) * t * t
        } else {
            0.5 * self.v * self.t_a + self.v * (t - self.t_a)
        }
    }

    /// MODEL §4: x_p = x_init + a_p t²/2 for t < t_a, then
    /// x_init + a_p t_a²/2 + v (t − t_a), with a_p = v / t_a; then each
    /// protocol segment's x_init + travel + v_k (t − t_k).
    pub fn position(&self, t: f64) -> f64 {
        if let Some(s) = self.segment(t) {
            return self.x_init + (s.travel + s.v * (t - s.t));
        }
        if t < self.t_a {
            self.x_init + 0.5 * (self.v / self.t_a) * t * t
        } else {
            self.x_init + 0.5 * self.v * self.t_a + self.v * (t - self.t_a)
        }
    }

    /// The piston velocity at time t.
    pub fn velocity(&self, t: f64) -> f64 {
        match self.segment(t) {
            Some(s) => s.v,
            None if t < self.t_a => self.v * t / self.t_a,
            None => self.v,
        }
    }

    /// The first time the piston has travelled `d` (≥ 0); infinite when it
    /// never does.
    pub fn time_at_travel(&self, d: f64) -> f64 {
        let (v, t_a) = (self.v, self.t_a);
        let ramp = if d <= 0.5 * v * t_a {
            (2.0 * d * t_a / v).sqrt()
        } else {
            t_a + (d - 0.5 * v * t_a) / v
        };
        let ends = self
            .segments
            .iter()
            .map(|s| s.t)
            .skip(1)
            .chain([f64::INFINITY]);
        match self.segments.first() {
            Some(first) if ramp > first.t => {}
            _ => return ramp,
        }
        for (s, end) in self.segments.iter().zip(ends) {
            if d <= s.travel {
                return s.t;
            }
            if s.v > 0.0 {
                let t = s.t + (d - s.travel) / s.v;
                if t <= end {
                    return t;
                }
            }
        }
        f64::INFINITY
    }

    /// The schedule as lines for `check`: the ramp, then each stretch of
    /// constant velocity (a hold where it is 0).
    pub fn describe(&self) -> Vec<String> {
        let mut out = vec![format!(
            "t = 0 … {:.4}: ramp to v = {:.4e} (travel 0 → {:.4} l0)",
            self.t_a,
            self.v,
            self.travel(self.t_a)
        )];
        let stretch = |t0: f64, t1: Option<f64>, v: f64| {
            let when = match t1 {
                Some(t) => format!("t = {t0:.4} … {t:.4}"),
                None => format!("t ≥ {t0:.4}"),
            };
            let travel = match t1 {
                Some(t) if v > 0.0 => format!(
                    " (travel {:.4} → {:.4} l0)",
                    self.travel(t0),
                    self.travel(t)
                ),
                Some(t) => format!(" (hold of {:.4} t0 at {:.4} l0)", t - t0, self.travel(t0)),
                None => format!(" (travel from {:.4} l0)", self.travel(t0)),
            };
            let v = if v > 0.0 {
                format!("v = {v:.4e}")
            } else {
                "v = 0".to_string()
            };
            format!("{when}: {v}{travel}")
        };
        let mut t0 = self.t_a;
        let mut v0 = self.v;
        for s in &self.segments {
            out.push(stretch(t0, Some(s.t), v0));
            (t0, v0) = (s.t, s.v);
        }
        out.push(stretch(t0, None, v0));
        out
    }
}
