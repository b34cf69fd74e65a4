//! The fast CPU stepper (`--backend cpu-fast`, issue 14): the model of the
//! reference (src/cpu/, MODEL §2, §5, §8) in f32 with displacement
//! coordinates, for speed rather than for being obviously right, and
//! checked against the reference by tests/cpu_fast.rs.
//!
//! How: the state in structure of arrays; whole-row loops that the
//! compiler vectorises (kernel.rs), compiled for AVX-512, AVX2 and the
//! baseline and chosen at run time (simd.rs); each bond computed once per
//! step; the rows split into bands, one per thread (band.rs), whose
//! threads live for a whole `advance` and hand each other their edge rows
//! after every step (exchange.rs). Junction adhesion (MODEL §7) is not
//! implemented here: a config with `[adhesion]` is refused.

mod band;
mod exchange;
pub mod kernel;
pub mod simd;

pub use simd::Level;

use crate::cpu::Coeffs;
use crate::error::{Error, Result};
use crate::model::{ParticleState, System};
use crate::stepper::{AccTerms, Observation, SampleTerms, Stepper};
use band::{Band, Env, Soa};

/// How the fast stepper runs.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FastOptions {
    /// Threads for one slider (default 1); at most one per row.
    pub threads: Option<usize>,
    /// Instruction set (default: the widest this CPU has).
    pub level: Option<Level>,
}

/// Threads for one run of `p` on a machine of `cores` cores when the user
/// gives none: one for small sliders, where handing rows over each step
/// costs more than it saves; else every core, at most one per row.
pub fn default_threads(p: &crate::config::Params, cores: usize) -> usize {
    if p.n_particles() < 4096 {
        1
    } else {
        cores.clamp(1, p.ny as usize)
    }
}

/// The fast CPU stepper, f32.
pub struct FastStepper {
    env: Env,
    bands: Vec<Band>,
    level: Level,
    frame: i64,
    /// Steps done, which stamps the rows the bands exchange.
    steps: u64,
}

impl FastStepper {
    /// Heap bytes a stepper for `p` allocates with one band: the state
    /// twice, f64 accumulators per column, bond and contact rows, the base.
    pub fn heap_bytes(p: &crate::config::Params) -> u64 {
        p.n_particles() * 32 + p.nx as u64 * (32 + 4 * 16 + 70 * 4) + p.base.length as u64 * 8
    }

    /// A stepper at `state` (`[ux, y, vx, vy]` per sphere, frame 0).
    pub fn new(system: &System, state: &[ParticleState], opts: FastOptions) -> Result<Self> {
        let p = &system.params;
        if p.adhesion.is_some() {
            return Err(Error::Config {
                key: "adhesion".into(),
                value: "on".into(),
                allowed: "no [adhesion] table with --backend cpu-fast".into(),
                reason: "the fast CPU backend has no junction adhesion (MODEL §7) yet; use --backend cpu (the reference) or a GPU backend for it".into(),
            });
        }
        let (nx, ny) = (p.nx as usize, p.ny as usize);
        let threads = opts.threads.unwrap_or(1);
        if threads == 0 || threads > ny {
            return Err(Error::Config {
                key: "--threads".into(),
                value: threads.to_string(),
                allowed: format!("1 to {ny} (one band of rows per thread, slider.y = {ny})"),
                reason: "each thread steps a band of at least one row".into(),
            });
        }
        let level = opts.level.unwrap_or_else(Level::best).check()?;
        assert_eq!(state.len(), nx * ny, "state has one entry per sphere");
        let mut soa = Soa {
            ux: Vec::with_capacity(nx * ny),
            y: Vec::with_capacity(nx * ny),
            vx: Vec::with_capacity(nx * ny),
            vy: Vec::with_capacity(nx * ny),
        };
        for s in state {
            soa.ux.push(s[0] as f32);
            soa.y.push(s[1] as f32);
            soa.vx.push(s[2] as f32);
            soa.vy.push(s[3] as f32);
        }
        let base = system.base.table(|v| v as f32);
        let z_max = base.iter().map(|b| b[1]).fold(f32::NEG_INFINITY, f32::max);
        let env = Env {
            c: Coeffs::from_params(p),
            base,
            base_origin: -system.base.j_min,
            // One diameter above the highest base sphere, with a margin
            // for rounding.
            z_reach: z_max + 1.001,
        };
        let bands = (0..threads)
            .map(|t| Band::new(nx, ny, (t * ny / threads, (t + 1) * ny / threads), &soa))
            .collect();
        Ok(FastStepper {
            env,
            bands,
            level,
            frame: 0,
            steps: 0,
        })
    }

    /// "f32, avx2": what a stepper with `level` runs, for messages.
    pub fn describe_level(level: Level) -> String {
        format!("f32, {}", level.name())
    }

    /// The instruction set in use.
    pub fn level(&self) -> Level {
        self.level
    }

    /// Threads (bands) in use.
    pub fn threads(&self) -> usize {
        self.bands.len()
    }
}

impl Stepper for FastStepper {
    fn describe(&self) -> String {
        format!(
            "cpu-fast (f32, {}, {} thread{})",
            self.level.name(),
            self.bands.len(),
            if self.bands.len() == 1 { "" } else { "s" }
        )
    }

    fn advance(&mut self, walls: &[f64], sample: bool) -> Result<()> {
        let walls: Vec<f32> = walls.iter().map(|&w| w as f32).collect();
        exchange::advance(
            &mut self.bands,
            &self.env,
            self.level,
            &walls,
            sample,
            self.steps,
        );
        self.steps += walls.len() as u64;
        Ok(())
    }

    fn observe(&mut self, with_sample: bool) -> Result<Observation> {
        let mut acc = AccTerms::<f64>::default();
        let mut sample = SampleTerms::<f64>::default();
        for b in &self.bands {
            acc.piston_work += b.acc.piston_work.iter().sum::<f64>();
            acc.dissipation += b.acc.dissipation.iter().sum::<f64>();
            sample = sample + b.sums;
        }
        let b0 = &self.bands[0];
        let row0: Vec<AccTerms<f64>> = b0
            .acc
            .bottom_work
            .iter()
            .zip(&b0.acc.bottom_dx)
            .map(|(&w, &d)| AccTerms {
                bottom_work: w,
                bottom_dx: d,
                ..Default::default()
            })
            .collect();
        acc.bottom_work = row0.iter().map(|a| a.bottom_work).sum();
        acc.bottom_dx = row0.iter().map(|a| a.bottom_dx).sum();
        let trail: Vec<(f64, f64)> = self
            .bands
            .iter()
            .map(|b| (b.trail[0] as f64, b.trail[1] as f64))
            .collect();
        let o = Observation::from_sums(
            with_sample.then_some(sample),
            acc,
            row0.into_iter(),
            trail.into_iter(),
            Default::default(),
        );
        for b in &mut self.bands {
            b.acc.clear();
            b.trail = [f32::NEG_INFINITY, f32::INFINITY];
        }
        Ok(o)
    }

    fn read_state(&mut self) -> Result<Vec<ParticleState>> {
        let nx = self.env.c.nx;
        let mut out = Vec::with_capacity(nx * self.env.c.ny);
        for b in &self.bands {
            let s = &b.cur;
            for i in b.local(b.a) * nx..b.local(b.b) * nx {
                out.push([
                    s.ux[i] as f64,
                    s.y[i] as f64,
                    s.vx[i] as f64,
                    s.vy[i] as f64,
                ]);
            }
        }
        Ok(out)
    }

    fn rebase(&mut self, shift: i64) -> Result<()> {
        // As src/cpu/rebase.rs: every ux − shift, rounded once.
        let s = shift as f32;
        for b in &mut self.bands {
            b.cur.ux.iter_mut().for_each(|u| *u -= s);
        }
        self.frame += shift;
        self.env.base_origin += shift;
        Ok(())
    }

    fn frame(&self) -> i64 {
        self.frame
    }
}
