//! The instruction set the fast stepper's row pass runs with, chosen at run
//! time from one binary built for the baseline target: the same generic
//! pass (kernel.rs, band.rs) is compiled once per vector type of lanes.rs,
//! under `#[target_feature]` for AVX-512 (16 lanes) and AVX2 (8), and for
//! the baseline (SSE2's 4 lanes on x86-64; elsewhere plain arrays of 4,
//! which the compiler maps to NEON on aarch64). No operation is fused or
//! reassociated, so every level gives the same bits (tests/cpu_fast.rs).

use super::band::{Band, Env};
use super::lanes;
use crate::error::{Error, Result};

/// A vector instruction set of the row loops.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Level {
    /// What the target guarantees: SSE2 on x86-64, NEON on aarch64.
    Baseline,
    /// x86-64 AVX2 (256-bit).
    Avx2,
    /// x86-64 AVX-512 F/VL/DQ/BW (512-bit).
    Avx512,
}

impl Level {
    /// Every level, lowest first.
    pub const ALL: [Level; 3] = [Level::Baseline, Level::Avx2, Level::Avx512];

    pub fn name(self) -> &'static str {
        match self {
            Level::Baseline => {
                if cfg!(target_arch = "x86_64") {
                    "sse2"
                } else if cfg!(target_arch = "aarch64") {
                    "neon"
                } else {
                    "scalar"
                }
            }
            Level::Avx2 => "avx2",
            Level::Avx512 => "avx512",
        }
    }

    /// Whether this CPU can run the level.
    pub fn supported(self) -> bool {
        match self {
            Level::Baseline => true,
            #[cfg(target_arch = "x86_64")]
            Level::Avx2 => std::arch::is_x86_feature_detected!("avx2"),
            #[cfg(target_arch = "x86_64")]
            Level::Avx512 => {
                std::arch::is_x86_feature_detected!("avx512f")
                    && std::arch::is_x86_feature_detected!("avx512vl")
                    && std::arch::is_x86_feature_detected!("avx512dq")
                    && std::arch::is_x86_feature_detected!("avx512bw")
            }
            #[cfg(not(target_arch = "x86_64"))]
            _ => false,
        }
    }

    /// The widest level this CPU runs.
    pub fn best() -> Level {
        Level::ALL
            .into_iter()
            .rev()
            .find(|l| l.supported())
            .unwrap_or(Level::Baseline)
    }

    /// `level` if this CPU runs it, else an error naming what it has.
    pub fn check(self) -> Result<Level> {
        if self.supported() {
            Ok(self)
        } else {
            Err(Error::Config {
                key: "cpu-fast instruction set".into(),
                value: self.name().into(),
                allowed: Level::ALL
                    .iter()
                    .filter(|l| l.supported())
                    .map(|l| l.name())
                    .collect::<Vec<_>>()
                    .join(", "),
                reason: "this CPU does not have it".into(),
            })
        }
    }
}

/// One step of `band` (band.rs) with the vectors of `level`, which must
/// be supported (checked when the stepper is made).
pub fn step(level: Level, band: &mut Band, env: &Env, wall: f32, sample: bool) {
    match level {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: SSE2 is part of x86-64.
        Level::Baseline => unsafe { band.step::<lanes::Sse2>(env, wall, sample) },
        #[cfg(not(target_arch = "x86_64"))]
        // SAFETY: Plain4 needs no instruction set.
        Level::Baseline => unsafe { band.step::<lanes::Plain4>(env, wall, sample) },
        #[cfg(target_arch = "x86_64")]
        // SAFETY: the stepper is made only with a level its CPU supports
        // (Level::check), so the features these functions enable exist.
        Level::Avx2 => unsafe { step_avx2(band, env, wall, sample) },
        #[cfg(target_arch = "x86_64")]
        // SAFETY: as above.
        Level::Avx512 => unsafe { step_avx512(band, env, wall, sample) },
        #[cfg(not(target_arch = "x86_64"))]
        // SAFETY: as above.
        _ => unsafe { band.step::<lanes::Plain4>(env, wall, sample) },
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn step_avx2(band: &mut Band, env: &Env, wall: f32, sample: bool) {
    band.step::<lanes::Avx2>(env, wall, sample)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vl,avx512dq,avx512bw")]
unsafe fn step_avx512(band: &mut Band, env: &Env, wall: f32, sample: bool) {
    band.step::<lanes::Avx512>(env, wall, sample)
}
