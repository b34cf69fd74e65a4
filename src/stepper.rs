//! The interface between the run driver and a backend (CPU reference or GPU).
//! Everything above it (measurements, outputs, studies) is backend-agnostic.

use crate::error::{Error, Result};
use crate::model::ParticleState;
use serde::{Deserialize, Serialize};

/// One junction slot of a sphere (MODEL §7): the base sphere's index in the
/// base table (−1: empty) and the step the junction formed. Mirrors the
/// slots of shaders/junctions.wgsl.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Slot {
    pub b: i32,
    pub formed: u32,
}

impl Slot {
    pub const EMPTY: Slot = Slot { b: -1, formed: 0 };
}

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
    /// Impulses Σ F dt of the piston (along +x) and of the base (x, y) on
    /// the slider: over the batch, the time integral of the forces that
    /// the samples see at one step only (MODEL §8).
    pub piston_impulse: f64,
    pub base_impulse_x: f64,
    pub base_impulse_y: f64,
    /// Per bottom-row sphere: work of the base's horizontal force Σ F_x Δx,
    /// and horizontal displacement Σ Δx (for µ_d, MODEL §8).
    pub bottom_work: Vec<f64>,
    pub bottom_dx: Vec<f64>,
    /// Extremes over the steps and over column 0 of x_i − (x_p + x_p0).
    pub trail_max: f64,
    pub trail_min: f64,
    /// Junctions formed and broken (with adhesion, MODEL §7).
    pub junctions: JunctionCounts,
}

/// Bins of junction lifetimes: bin k counts junctions that broke at an age
/// of 2^k to 2^(k+1) − 1 steps (bin 0 also age 0).
pub const LIFETIME_BINS: usize = 32;

/// Junctions formed and broken since the last observation, and the
/// lifetimes of those that broke (MODEL §7).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct JunctionCounts {
    pub formed: u64,
    pub broken: u64,
    pub lifetimes: [u64; LIFETIME_BINS],
}

impl JunctionCounts {
    /// The lifetime bin of a junction that broke `age` steps after forming.
    pub fn bin(age: u32) -> usize {
        (31 - age.max(1).leading_zeros()) as usize
    }

    pub fn add(&mut self, o: &JunctionCounts) {
        self.formed += o.formed;
        self.broken += o.broken;
        for (a, b) in self.lifetimes.iter_mut().zip(&o.lifetimes) {
            *a += b;
        }
    }
}

/// A `#[repr(C)]` group of per-sphere terms with named fields (four, or
/// eight for the accumulators), generic over the precision (the CPU twin's
/// f64 or f32; the f32 instance is the element of a GPU buffer, Pod, with a
/// WGSL twin of the same name in shaders/common.wgsl whose field offsets
/// tests/shaders.rs checks).
macro_rules! terms {
    ($(#[$doc:meta])* $name:ident { $($f:ident),+ $(,)? } = $bytes:expr) => {
        $(#[$doc])*
        #[repr(C)]
        #[derive(Debug, Clone, Copy, Default, PartialEq)]
        pub struct $name<T> {
            $(pub $f: T,)+
        }

        impl<T: Copy> $name<T> {
            /// Each field converted by `f`.
            pub fn map<U>(self, f: impl Fn(T) -> U) -> $name<U> {
                $name { $($f: f(self.$f),)+ }
            }

            /// The fields in order, as the kernels' vec4s.
            pub fn to_array(self) -> [T; $bytes / 4] {
                [$(self.$f,)+]
            }
        }

        /// Field by field, one addition each.
        impl<T: std::ops::Add<Output = T>> std::ops::Add for $name<T> {
            type Output = Self;
            fn add(self, o: Self) -> Self {
                $name { $($f: self.$f + o.$f,)+ }
            }
        }

        // SAFETY: repr(C), f32 fields only, no padding (asserted).
        unsafe impl bytemuck::Zeroable for $name<f32> {}
        unsafe impl bytemuck::Pod for $name<f32> {}
        const _: () = assert!(std::mem::size_of::<$name<f32>>() == $bytes);
    };
}

terms!(
    /// A sphere's forces at a sampled step (MODEL §8; buffer obs0): base
    /// force, piston force, junctions.
    ForceTerms { base_fx, base_fy, piston_f, junctions } = 16
);
terms!(
    /// A sphere's energies at a sampled step (obs1): kinetic, its half of its
    /// bonds', its junctions', gravity's and the top load's potential.
    EnergyTerms { kinetic, lattice, contact, gravity } = 16
);
terms!(
    /// A sphere's motion at a sampled step (obs2): ux, vx (synchronous),
    /// whether it is a bottom sphere in contact; `pad` is 0.
    MotionTerms { ux, vx, bottom_contact, pad } = 16
);
terms!(
    /// What a sphere adds to the accumulators each step (MODEL §8): piston
    /// work F_p w_x, damping dissipation −F_d·w, base work F_bx w_x and
    /// displacement w_x, with w the displacement the step's force acts over;
    /// and the impulses F dt of the piston and of the base (x, y), whose
    /// sums over a sample interval give the forces' exact time means
    /// (`impulse_pad` is 0). Two vec4s in the kernels: the work terms, then
    /// the impulses.
    AccTerms {
        piston_work,
        dissipation,
        bottom_work,
        bottom_dx,
        piston_impulse,
        base_impulse_x,
        base_impulse_y,
        impulse_pad,
    } = 32
);

/// A sphere's sample terms, the three groups; summed over the slider they
/// make a [`Sample`].
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SampleTerms<T> {
    pub forces: ForceTerms<T>,
    pub energies: EnergyTerms<T>,
    pub motion: MotionTerms<T>,
}

// SAFETY: repr(C) of three Pod groups of 16 B, no padding (asserted).
unsafe impl bytemuck::Zeroable for SampleTerms<f32> {}
unsafe impl bytemuck::Pod for SampleTerms<f32> {}
const _: () = assert!(std::mem::size_of::<SampleTerms<f32>>() == 48);

impl<T: Copy> SampleTerms<T> {
    pub fn map<U>(self, f: impl Fn(T) -> U + Copy) -> SampleTerms<U> {
        SampleTerms {
            forces: self.forces.map(f),
            energies: self.energies.map(f),
            motion: self.motion.map(f),
        }
    }
}

impl<T: std::ops::Add<Output = T>> std::ops::Add for SampleTerms<T> {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        SampleTerms {
            forces: self.forces + o.forces,
            energies: self.energies + o.energies,
            motion: self.motion + o.motion,
        }
    }
}

/// What one observation returns.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Observation {
    pub sample: Option<Sample>,
    pub flush: Flush,
}

impl Observation {
    /// The observation of every backend from its sums over the slider: of
    /// the sample terms (when sampled) and the accumulators, the bottom
    /// row's accumulators and each row's (max, min) of x − wall.
    pub fn from_sums(
        sample: Option<SampleTerms<f64>>,
        acc: AccTerms<f64>,
        row0: impl Iterator<Item = AccTerms<f64>>,
        trail: impl Iterator<Item = (f64, f64)>,
        junctions: JunctionCounts,
    ) -> Self {
        let (bottom_work, bottom_dx) = row0.map(|a| (a.bottom_work, a.bottom_dx)).unzip();
        let (mut trail_max, mut trail_min) = (f64::NEG_INFINITY, f64::INFINITY);
        for (hi, lo) in trail {
            trail_max = trail_max.max(hi);
            trail_min = trail_min.min(lo);
        }
        Observation {
            sample: sample.map(|s| Sample {
                base_fx: s.forces.base_fx,
                base_fy: s.forces.base_fy,
                piston_f: s.forces.piston_f,
                junctions: s.forces.junctions,
                bottom_in_contact: s.motion.bottom_contact,
                kinetic: s.energies.kinetic,
                lattice: s.energies.lattice,
                contact: s.energies.contact,
                gravity: s.energies.gravity,
                sum_ux: s.motion.ux,
                sum_vx: s.motion.vx,
            }),
            flush: Flush {
                piston_work: acc.piston_work,
                dissipation: acc.dissipation,
                piston_impulse: acc.piston_impulse,
                base_impulse_x: acc.base_impulse_x,
                base_impulse_y: acc.base_impulse_y,
                bottom_work,
                bottom_dx,
                trail_max,
                trail_min,
                junctions,
            },
        }
    }
}

/// A stepper's whole state between two batches, right after an
/// observation (the accumulators then hold nothing): what a checkpoint
/// keeps so that a run continues bit for bit (MODEL §5).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Snapshot {
    /// The frame the state is relative to (x = frame + col + ux).
    pub frame: i64,
    /// `[ux, y, vx, vy]` per sphere, rows bottom first, in the stepper's
    /// precision (an f32 state is exact in f64).
    pub state: Vec<ParticleState>,
    /// With adhesion: the junction slots and their clock (MODEL §7).
    pub junctions: Option<(Vec<Slot>, u32)>,
    /// cpu-fast's threads: the order of its sums, hence the last bits of
    /// its measurements, depends on them, so a resumed run keeps them.
    #[serde(default)]
    pub threads: Option<usize>,
}

impl Snapshot {
    /// Refuses a snapshot that is not of a slider of `n` spheres with
    /// `slots` junction slots (0 without adhesion).
    pub fn check_fits(&self, n: usize, slots: usize) -> Result<()> {
        let have = self.junctions.as_ref().map_or(0, |j| j.0.len());
        if self.state.len() != n || have != slots {
            return Err(Error::checkpoint(
                "",
                format!(
                    "holds {} spheres and {have} junction slots, the stepper {n} and {slots}",
                    self.state.len()
                ),
            ));
        }
        Ok(())
    }
}

/// The error of a backend that cannot take or restore a [`Snapshot`].
pub fn no_snapshot(backend: &str) -> Error {
    Error::checkpoint(
        "",
        format!("{backend} cannot save or restore its state; use --backend cpu, cpu-fast or a GPU"),
    )
}

/// A backend that advances the slider.
pub trait Stepper {
    /// Human-readable backend and device, e.g. "cpu (f64 reference)".
    fn describe(&self) -> String;

    /// What a run's numbers depend on, of [`Self::describe`]: a checkpoint
    /// goes on only on a stepper of the same identity. cpu-fast leaves out
    /// its instruction set, which changes no bit (tests/cpu_fast.rs). No
    /// default, so that a stepper wrapping another must pass it on.
    fn identity(&self) -> String;

    /// Advances `walls.len()` steps. `walls[k]` is the piston wall position
    /// x_p(t) + x_p0 at the k-th step, relative to the current frame. With
    /// `sample`, the first step's instantaneous observables are kept.
    fn advance(&mut self, walls: &[f64], sample: bool) -> Result<()>;

    /// Waits until the steps advanced so far are done (a GPU queues them),
    /// so that the run driver's pieces take the wall time it measures. A
    /// batch advanced in several calls gives the bits of one call
    /// (tests/interrupt.rs). No default, so that a wrapper passes it on.
    fn sync(&mut self) -> Result<()>;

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

    /// Whether the state is kept in f64 (else f32): the trajectory writes
    /// the digits that round-trip it.
    fn f64_state(&self) -> bool {
        false
    }

    /// The state a checkpoint keeps, taken between batches (after
    /// [`Self::observe`]).
    fn snapshot(&mut self) -> Result<Snapshot> {
        Err(no_snapshot(&self.describe()))
    }

    /// Continues from `s`, taken by [`Self::snapshot`] of a stepper of the
    /// same backend and system after `steps` steps. The stepper must be new
    /// (built at the system's start state): what it holds besides the
    /// state, such as cpu-fast's padding columns, is then that of the run
    /// `s` came from.
    fn restore(&mut self, s: &Snapshot, steps: u64) -> Result<()> {
        let _ = (s, steps);
        Err(no_snapshot(&self.describe()))
    }
}
