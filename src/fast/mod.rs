//! The fast CPU stepper (`--backend cpu-fast`, issue 14): the model of the
//! reference (src/cpu/, MODEL §2, §5, §8) in f32 with displacement
//! coordinates, for speed rather than for being obviously right, and
//! checked against the reference by tests/cpu_fast.rs.
//!
//! How: the state in structure of arrays; two passes per row in
//! explicit vectors (kernel.rs, lanes.rs), for AVX-512, AVX2 and the
//! baseline, chosen at run time (simd.rs); each bond computed once per
//! step; the rows split into bands, one per thread (band.rs), whose
//! threads live for a whole `advance` and hand each other their edge rows
//! after every step (exchange.rs). Junction adhesion (MODEL §7) is not
//! implemented here: a config with `[adhesion]` is refused.

mod band;
mod exchange;
pub mod kernel;
pub mod lanes;
pub mod simd;

pub use simd::Level;

use crate::cpu::Coeffs;
use crate::error::{Error, Result};
use crate::model::{ParticleState, System};
use crate::stepper::{AccTerms, Observation, SampleTerms, Snapshot, Stepper};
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

/// Whether cpu-fast lacks a feature these parameters need (junction
/// adhesion, MODEL §7), so `--backend auto` sends them to the reference.
pub fn lacks(p: &crate::config::Params) -> bool {
    p.adhesion.is_some()
}

impl FastStepper {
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
        // The padding columns past nx (kernel.rs) copy the row's last
        // sphere at rest: finite, and never updated.
        let mut soa = Soa::zeros(ny, nx);
        for (i, st) in state.iter().enumerate() {
            let (r, c) = (i / nx, i % nx);
            soa.set(r, c, st.map(|v| v as f32));
            if c == nx - 1 {
                for pad in nx..soa.w {
                    soa.set(r, pad, [0.0, st[1] as f32, 0.0, 0.0]);
                }
            }
        }
        let base = system.base.table(|v| v as f32);
        let z_max = base.iter().map(|b| b[1]).fold(f32::NEG_INFINITY, f32::max);
        let base = kernel::Base::new(base);
        let env = Env {
            c: Coeffs::from_params(p),
            cols: kernel::Columns::new(nx),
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

    fn identity(&self) -> String {
        let n = self.bands.len();
        format!(
            "cpu-fast (f32, {n} thread{})",
            if n == 1 { "" } else { "s" }
        )
    }

    /// Its advance returns when the steps are done.
    fn sync(&mut self) -> Result<()> {
        Ok(())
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
        let nx = self.env.c.nx;
        let mut acc = AccTerms::<f64>::default();
        let mut sample = SampleTerms::<f64>::default();
        for b in &self.bands {
            acc.piston_work += b.acc.piston_work[..nx].iter().sum::<f64>();
            acc.dissipation += b.acc.dissipation[..nx].iter().sum::<f64>();
            acc.piston_impulse += b.acc.piston_impulse[..nx].iter().sum::<f64>();
            acc.base_impulse_x += b.acc.base_impulse_x[..nx].iter().sum::<f64>();
            acc.base_impulse_y += b.acc.base_impulse_y[..nx].iter().sum::<f64>();
            sample = sample + b.sums;
        }
        let b0 = &self.bands[0];
        let row0: Vec<AccTerms<f64>> = b0.acc.bottom_work[..nx]
            .iter()
            .zip(&b0.acc.bottom_dx[..nx])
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
            for r in b.local(b.a)..b.local(b.b) {
                out.extend((0..nx).map(|c| b.cur.get(r, c).map(|v| v as f64)));
            }
        }
        Ok(out)
    }

    fn rebase(&mut self, shift: i64) -> Result<()> {
        // As src/cpu/rebase.rs: every ux − shift, rounded once.
        let (s, nx) = (shift as f32, self.env.c.nx);
        for b in &mut self.bands {
            for r in 0..b.rows {
                for c in 0..nx {
                    let mut v = b.cur.get(r, c);
                    v[0] -= s;
                    b.cur.set(r, c, v);
                }
            }
        }
        self.frame += shift;
        self.env.base_origin += shift;
        Ok(())
    }

    fn frame(&self) -> i64 {
        self.frame
    }

    fn snapshot(&mut self) -> Result<Snapshot> {
        Ok(Snapshot {
            frame: self.frame,
            state: self.read_state()?,
            junctions: None,
            threads: Some(self.bands.len()),
        })
    }

    /// Every band's rows, its ghost rows included (which hold the
    /// neighbours' rows between steps), from the snapshot; the padding
    /// columns keep the start state's, as in the run it came from.
    fn restore(&mut self, s: &Snapshot, steps: u64) -> Result<()> {
        let nx = self.env.c.nx;
        s.check_fits(nx * self.env.c.ny, 0)?;
        for b in &mut self.bands {
            for r in 0..b.rows {
                for c in 0..nx {
                    b.cur
                        .set(r, c, s.state[(b.lo + r) * nx + c].map(|v| v as f32));
                }
            }
        }
        self.env.base_origin += s.frame - self.frame;
        self.frame = s.frame;
        self.steps = steps;
        Ok(())
    }
}
