//! The measurements of MODEL §8, fed by the backend's samples and
//! accumulator flushes: the headline µ (the piston force over N, what a
//! force gauge reads), µ(t) three ways, the dissipation rate over N v, µ_d
//! over slid-distance windows, ε, v_cm, A_r and the energy balance. MODEL
//! §8 is read this way: its µ_d is the displacement-weighted tangential
//! force (below the force gauge in stick–slip), reported beside µ but not
//! the headline. Every mean of a series carries its blocking standard error
//! ([`stats`]).

pub mod fit;
pub mod protocol;
pub mod stats;

pub use stats::{MeanStd, Stats};

use crate::config::{Params, Protocol};
use crate::stepper::{Flush, Sample};
use protocol::{ProtocolResults, Trace};
use serde::{Deserialize, Serialize};

/// One row of `timeseries.csv` (reduced units); read back for the plots.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub struct Row {
    /// Time t.
    pub t: f64,
    /// Piston position x_p(t).
    pub x_p: f64,
    /// µ = −F_x^base / N with N the applied normal load.
    pub mu_load: f64,
    /// µ = −F_x^base / F_y^base, the instantaneous normal force.
    pub mu_normal: f64,
    /// µ = F_piston / N.
    pub mu_piston: f64,
    pub f_piston: f64,
    pub f_base_x: f64,
    pub f_base_y: f64,
    /// Centre-of-mass position and velocity.
    pub x_cm: f64,
    pub v_cm: f64,
    /// Number of junctions and fraction of the bottom row in contact (A_r).
    pub junctions: f64,
    pub contact_fraction: f64,
    pub e_kinetic: f64,
    pub e_lattice: f64,
    pub e_contact: f64,
    pub e_gravity: f64,
    pub e_total: f64,
    /// Work of the piston on the slider and damping dissipation since t = 0.
    pub w_piston: f64,
    pub dissipation: f64,
    /// Whether the row lies in the data-collection phase.
    pub collecting: bool,
}

/// Accumulates the measurements of one run (serde: for a checkpoint).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Measurements {
    nx: usize,
    n: f64,
    normal_load: f64,
    /// An attached load point's stiffness K (for K / K_c after a
    /// rate-and-state fit and the share of samples it pulls); absent in
    /// checkpoints written before it existed, which never had one.
    #[serde(default)]
    load_point_k: Option<f64>,
    window: f64,
    collect_from: f64,
    /// Σ of lattice columns over all spheres, to turn Σ ux into x_cm.
    sum_col: f64,
    w_cum: f64,
    d_cum: f64,
    /// Impulses since t = 0 of the piston and of the base (x, y).
    imp_cum: Impulses,
    e0: Option<f64>,
    collecting: bool,
    window_start: f64,
    win_work: Vec<f64>,
    win_dx: Vec<f64>,
    /// µ_d of each closed window.
    pub mu_d: Vec<f64>,
    trail_max: f64,
    trail_min: f64,
    /// Between neighbouring collected samples, the time means of the
    /// forces from their impulses: F_piston / N (the headline µ), −F_x^base
    /// / N and −F_x^base / F_y^base.
    pub mu_gauge: Stats,
    pub mu_load: Stats,
    pub mu_normal: Stats,
    /// F_piston / N at the sampled steps themselves (timeseries.csv).
    pub mu_piston: Stats,
    /// (ΔD + ΔE) / Δt between neighbouring collected samples.
    pub dissipation_rate: Stats,
    /// (t, x_p, D, E, W_p) at the previous collected sample and at the
    /// first.
    prev: Option<Mark>,
    first_collected: Option<Mark>,
    /// Collected samples at which the piston did not touch the slider.
    #[serde(default)]
    piston_off: u64,
    /// Samples at which the piston force was negative (an attached load
    /// point pulling).
    #[serde(default)]
    piston_pull: u64,
    pub v_cm: Stats,
    pub junctions: Stats,
    pub contact_fraction: Stats,
    pub last: Option<Row>,
    /// With adhesion: junctions formed and broken over the whole run, and
    /// the time step (for the lifetimes).
    junction_events: Option<(crate::stepper::JunctionCounts, f64)>,
    /// With a piston protocol: the protocol and the series it is measured on.
    trace: Option<(Protocol, Trace)>,
}

/// The cumulative terms at a sample, for the rates over the collection.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
struct Mark {
    t: f64,
    x_p: f64,
    d: f64,
    e: f64,
    w: f64,
    imp: Impulses,
}

/// Impulses ∫ F dt of the piston and of the base (x, y) on the slider.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize)]
struct Impulses {
    piston: f64,
    base_x: f64,
    base_y: f64,
}

/// The run's summary numbers (MODEL §8), reduced units.
#[derive(Debug, Clone, Serialize, PartialEq, Deserialize)]
pub struct Results {
    /// The headline friction coefficient: the time mean over the
    /// collection phase of F_piston / N, what a force gauge on the pusher
    /// reads, with its blocking standard error. Exact: the piston's impulse
    /// accumulated every step, over each interval between samples (the
    /// series blocked), not the force at the sampled steps.
    #[serde(default)]
    pub mu: MeanStd,
    /// The dissipation rate over N v̄: (ΔD + ΔE) / Δt between samples (D
    /// the damping and broken junctions, E the energy, as in the energy
    /// balance), averaged over the collection phase and divided by N and
    /// the piston's mean velocity over it; absent when the piston did not
    /// move. In steady sliding at constant v it equals µ.
    #[serde(default)]
    pub mu_dissipation: MeanStd,
    /// (ΔE + ΔD − ΔW_p) / (N Δx_p) over the collection phase: the part of
    /// µ_dissipation that is the integrator's energy error rather than
    /// friction (euler-trapezoid creates energy, a few per cent of W_p;
    /// velocity Verlet ~10⁻⁴). µ_dissipation agrees with µ within the
    /// combined standard errors plus its magnitude.
    #[serde(default)]
    pub mu_dissipation_integrator_error: Option<f64>,
    /// The fraction of the collected samples at which the piston force was
    /// zero (the push-only piston off the slider, MODEL §2.4): in stick–slip
    /// the slider slips ahead of the piston and waits for it. The time mean
    /// of the force still balances friction; the fraction says how jerky
    /// the loading was.
    #[serde(default)]
    pub piston_off_fraction: Option<f64>,
    /// With an attached load point (MODEL §2 [ext]): the fraction of the
    /// collected samples at which it pulled the slider back (F < 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub load_point_pull_fraction: Option<f64>,
    /// µ_d windows: mean, standard deviation, standard error, count, values.
    pub mu_d: MeanStd,
    pub mu_d_windows: Vec<f64>,
    /// Time means over the collection phase, from the base's impulses over
    /// the intervals between samples as `mu`: −F_x^base / N, and the ratio
    /// of the base's impulses −I_x / I_y per interval.
    pub mu_load: MeanStd,
    pub mu_normal: MeanStd,
    /// The mean of F_piston / N at the sampled steps (timeseries.csv's
    /// mu_piston): the same quantity as `mu` seen at single steps, with the
    /// sampling's own noise and, where the sampling keeps step with the
    /// base's period, its aliasing.
    pub mu_piston: MeanStd,
    /// Peak displacement of the piston–slider interface and ε / v.
    pub epsilon: Option<f64>,
    pub epsilon_over_v: Option<f64>,
    pub v_cm: MeanStd,
    pub junctions: MeanStd,
    pub contact_fraction: MeanStd,
    pub energy: EnergyBalance,
    /// With adhesion (MODEL §7): junctions formed and broken over the run,
    /// and the lifetimes of those that broke.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub junction_stats: Option<JunctionStats>,
    /// With a piston protocol (MODEL §4 [ext]): its measurements.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub protocol: Option<ProtocolResults>,
}

/// Junction statistics of a run with adhesion.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct JunctionStats {
    pub formed: u64,
    pub broken: u64,
    /// Histogram of the lifetimes of the junctions that broke, in bins
    /// doubling in width: [from, to) in t0 and the count; up to the last
    /// bin with a count.
    pub lifetimes: Vec<LifetimeBin>,
}

#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub struct LifetimeBin {
    pub from: f64,
    pub to: f64,
    pub count: u64,
}

/// Energy terms from the first to the last sample.
#[derive(Debug, Clone, Serialize, PartialEq, Deserialize)]
pub struct EnergyBalance {
    pub initial: Option<f64>,
    #[serde(rename = "final")]
    pub last: Option<f64>,
    pub piston_work: f64,
    pub dissipation: f64,
    /// |ΔE − W_piston + D| / W_piston.
    pub balance_error: Option<f64>,
}

fn finite(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

impl Measurements {
    pub fn new(p: &Params) -> Self {
        let nx = p.nx as usize;
        Measurements {
            nx,
            n: p.n_particles() as f64,
            normal_load: p.normal_load,
            load_point_k: p.load_point.map(|l| l.stiffness),
            window: p.window,
            collect_from: p.collect_from,
            sum_col: p.ny as f64 * (nx as f64 * (nx as f64 - 1.0) / 2.0),
            w_cum: 0.0,
            d_cum: 0.0,
            imp_cum: Impulses::default(),
            e0: None,
            collecting: false,
            window_start: 0.0,
            win_work: vec![0.0; nx],
            win_dx: vec![0.0; nx],
            mu_d: Vec::new(),
            trail_max: f64::NEG_INFINITY,
            trail_min: f64::INFINITY,
            mu_gauge: Stats::default(),
            mu_load: Stats::default(),
            mu_normal: Stats::default(),
            mu_piston: Stats::default(),
            dissipation_rate: Stats::default(),
            prev: None,
            first_collected: None,
            piston_off: 0,
            piston_pull: 0,
            v_cm: Stats::default(),
            junctions: Stats::default(),
            contact_fraction: Stats::default(),
            last: None,
            junction_events: p.adhesion.map(|_| (Default::default(), p.dt)),
            trace: p.protocol.clone().map(|pr| (pr, Trace::default())),
        }
    }

    /// Centre-of-mass x of a sample in frame `frame`.
    pub fn x_cm(&self, frame: i64, s: &Sample) -> f64 {
        frame as f64 + (self.sum_col + s.sum_ux) / self.n
    }

    /// Records the sample taken at time t (before this batch's flush is
    /// absorbed, so the cumulative work is that up to t).
    pub fn record(&mut self, t: f64, x_p: f64, frame: i64, s: &Sample) -> Row {
        let x_cm = self.x_cm(frame, s);
        let e_total = s.kinetic + s.lattice + s.contact + s.gravity;
        self.e0.get_or_insert(e_total);
        if !self.collecting && t >= self.collect_from {
            self.collecting = true;
            self.window_start = x_cm;
            self.win_work.iter_mut().for_each(|w| *w = 0.0);
            self.win_dx.iter_mut().for_each(|w| *w = 0.0);
        } else if self.collecting && x_cm - self.window_start >= self.window {
            self.close_window();
            self.window_start = x_cm;
        }
        let mu_normal = if s.base_fy > 0.0 {
            -s.base_fx / s.base_fy
        } else {
            0.0
        };
        let row = Row {
            t,
            x_p,
            mu_load: -s.base_fx / self.normal_load,
            mu_normal,
            mu_piston: s.piston_f / self.normal_load,
            f_piston: s.piston_f,
            f_base_x: s.base_fx,
            f_base_y: s.base_fy,
            x_cm,
            v_cm: s.sum_vx / self.n,
            junctions: s.junctions,
            contact_fraction: s.bottom_in_contact / self.nx as f64,
            e_kinetic: s.kinetic,
            e_lattice: s.lattice,
            e_contact: s.contact,
            e_gravity: s.gravity,
            e_total,
            w_piston: self.w_cum,
            dissipation: self.d_cum,
            collecting: self.collecting,
        };
        if self.collecting {
            self.mu_piston.push(row.mu_piston);
            self.piston_off += u64::from(s.piston_f == 0.0);
            self.piston_pull += u64::from(s.piston_f < 0.0);
            let mark = Mark {
                t,
                x_p,
                d: self.d_cum,
                e: e_total,
                w: self.w_cum,
                imp: self.imp_cum,
            };
            if let Some(p) = self.prev {
                if t > p.t {
                    let dt = t - p.t;
                    self.dissipation_rate
                        .push((mark.d - p.d + mark.e - p.e) / dt);
                    let (ip, ix, iy) = (
                        mark.imp.piston - p.imp.piston,
                        mark.imp.base_x - p.imp.base_x,
                        mark.imp.base_y - p.imp.base_y,
                    );
                    self.mu_gauge.push(ip / dt / self.normal_load);
                    self.mu_load.push(-ix / dt / self.normal_load);
                    if iy > 0.0 {
                        self.mu_normal.push(-ix / iy);
                    }
                }
            }
            self.prev = Some(mark);
            self.first_collected.get_or_insert(mark);
            self.v_cm.push(row.v_cm);
            self.junctions.push(row.junctions);
            self.contact_fraction.push(row.contact_fraction);
        }
        if let Some((pr, tr)) = self.trace.as_mut() {
            let mu = match pr {
                Protocol::VelocitySteps { .. } => row.mu_load,
                Protocol::SlideHoldSlide { .. } => row.mu_piston,
            };
            tr.push(t, x_cm, mu);
        }
        self.last = Some(row);
        row
    }

    /// MODEL §8: µ_d = Σ_i (−W_i / D_i) / N over the bottom row. Spheres that
    /// did not move (|D_i| below 1e-9 of the window) are left out of the sum
    /// rather than dividing by zero.
    fn close_window(&mut self) {
        let mut f = 0.0;
        for (w, d) in self.win_work.iter().zip(&self.win_dx) {
            if d.abs() > 1e-9 * self.window {
                f += -w / d;
            }
        }
        self.mu_d.push(f / self.normal_load);
        self.win_work.iter_mut().for_each(|w| *w = 0.0);
        self.win_dx.iter_mut().for_each(|w| *w = 0.0);
    }

    /// Adds the accumulators of the batch that followed the last sample.
    pub fn absorb(&mut self, f: &Flush) {
        if let Some((j, _)) = self.junction_events.as_mut() {
            j.add(&f.junctions);
        }
        self.w_cum += f.piston_work;
        self.d_cum += f.dissipation;
        self.imp_cum.piston += f.piston_impulse;
        self.imp_cum.base_x += f.base_impulse_x;
        self.imp_cum.base_y += f.base_impulse_y;
        if self.collecting {
            for (w, x) in self.win_work.iter_mut().zip(&f.bottom_work) {
                *w += x;
            }
            for (w, x) in self.win_dx.iter_mut().zip(&f.bottom_dx) {
                *w += x;
            }
            self.trail_max = self.trail_max.max(f.trail_max);
            self.trail_min = self.trail_min.min(f.trail_min);
        }
    }

    /// The dissipation rate's mean and error over N v̄ (see
    /// [`Results::mu_dissipation`]).
    fn mu_dissipation(&self) -> MeanStd {
        let mut m = self.dissipation_rate.summary();
        match self.first_collected.zip(self.prev) {
            Some((a, b)) if b.x_p > a.x_p && b.t > a.t => {
                let scale = 1.0 / (self.normal_load * (b.x_p - a.x_p) / (b.t - a.t));
                m.mean = m.mean.map(|x| x * scale);
                m.std = m.std.map(|x| x * scale);
                m.sem = m.sem.map(|x| x * scale);
            }
            _ => {
                m.mean = None;
                m.std = None;
                m.sem = None;
                m.note = Some("the piston did not move over the collection phase".into());
            }
        }
        m
    }

    /// (ΔE + ΔD − ΔW_p) / (N Δx_p) over the collection: what the
    /// integrator's energy error adds to µ_dissipation.
    fn integrator_error(&self) -> Option<f64> {
        let (a, b) = self.first_collected.zip(self.prev)?;
        (b.x_p > a.x_p).then(|| {
            ((b.e - a.e) + (b.d - a.d) - (b.w - a.w)) / (self.normal_load * (b.x_p - a.x_p))
        })
    }

    /// The summary numbers so far.
    pub fn results(&self, v: f64) -> Results {
        let epsilon = finite(self.trail_max - self.trail_min);
        let last = self.last.map(|r| r.e_total);
        let balance_error = match (self.e0, last) {
            (Some(e0), Some(e1)) if self.w_cum > 0.0 => {
                finite(((e1 - e0) - self.w_cum + self.d_cum).abs() / self.w_cum)
            }
            _ => None,
        };
        Results {
            mu: self.mu_gauge.summary(),
            mu_dissipation: self.mu_dissipation(),
            mu_dissipation_integrator_error: self.integrator_error(),
            piston_off_fraction: (self.mu_piston.count() > 0)
                .then(|| self.piston_off as f64 / self.mu_piston.count() as f64),
            load_point_pull_fraction: (self.load_point_k.is_some() && self.mu_piston.count() > 0)
                .then(|| self.piston_pull as f64 / self.mu_piston.count() as f64),
            mu_d: MeanStd::of(&self.mu_d),
            mu_d_windows: self.mu_d.clone(),
            mu_load: self.mu_load.summary(),
            mu_normal: self.mu_normal.summary(),
            mu_piston: self.mu_piston.summary(),
            epsilon,
            epsilon_over_v: epsilon.map(|e| e / v),
            v_cm: self.v_cm.summary(),
            junctions: self.junctions.summary(),
            contact_fraction: self.contact_fraction.summary(),
            energy: EnergyBalance {
                initial: self.e0,
                last,
                piston_work: self.w_cum,
                dissipation: self.d_cum,
                balance_error,
            },
            protocol: self.trace.as_ref().and_then(|(pr, tr)| {
                let end = *tr.t.last()?;
                let mut r =
                    protocol::analyse(pr, tr, self.collect_from, end + f64::EPSILON * end.abs());
                r.set_critical_stiffness(self.load_point_k, self.normal_load);
                if self.load_point_k.is_some() {
                    r.leave_out_short_holds();
                }
                Some(r)
            }),
            junction_stats: self.junction_events.map(|(j, dt)| {
                let last = j
                    .lifetimes
                    .iter()
                    .rposition(|&n| n > 0)
                    .map_or(0, |k| k + 1);
                JunctionStats {
                    formed: j.formed,
                    broken: j.broken,
                    lifetimes: (0..last)
                        .map(|k| LifetimeBin {
                            from: if k == 0 { 0.0 } else { (1u64 << k) as f64 * dt },
                            to: (1u64 << (k + 1)) as f64 * dt,
                            count: j.lifetimes[k],
                        })
                        .collect(),
                }
            }),
        }
    }
}
