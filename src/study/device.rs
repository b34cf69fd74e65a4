//! Where a run goes: the backend a user names (`--backend`, or `backend=`
//! in Python), opened into a [`Device`] that makes the stepper of each run.
//! `auto` takes a hardware GPU, else the fast CPU stepper, and says which
//! and why on stderr; the command line and the Python module share it.

use super::estimate::Engine;
use super::sweep_exec::Executor;
use crate::cpu::CpuStepper;
use crate::error::Result;
use crate::fast::{self, FastOptions, FastStepper, Level};
use crate::gpu::{Api, GpuContext, GpuOptions, GpuStepper};
use crate::model::{ParticleState, System};
use crate::stepper::Stepper;
use std::sync::Arc;

#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum, Debug)]
pub enum Backend {
    /// A hardware GPU, else the fast CPU stepper (ahead of software GPU
    /// adapters, which it outruns); says which it took and why.
    Auto,
    /// The CPU reference stepper.
    Cpu,
    /// The fast CPU stepper (f32, SIMD, --threads), checked against the
    /// reference; no junction adhesion.
    CpuFast,
    Vulkan,
    Metal,
    Dx12,
    Gl,
}

impl Backend {
    /// The graphics API of a GPU backend (any, for `auto`); `None` for the
    /// CPU ones.
    pub fn api(self) -> Option<Api> {
        match self {
            Backend::Auto => Some(Api::Any),
            Backend::Cpu | Backend::CpuFast => None,
            Backend::Vulkan => Some(Api::Vulkan),
            Backend::Metal => Some(Api::Metal),
            Backend::Dx12 => Some(Api::Dx12),
            Backend::Gl => Some(Api::Gl),
        }
    }
}

/// Float precision of the CPU reference.
#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum, Debug)]
pub enum Precision {
    F32,
    F64,
}

/// The cores this process may use.
pub fn cores() -> usize {
    std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1)
}

/// The device a run uses: a GPU context, the CPU reference, or the fast
/// CPU stepper (`auto`: chosen by `--backend auto`, which falls back to the
/// reference for what cpu-fast lacks, junction adhesion).
pub enum Device {
    Gpu(Arc<GpuContext>),
    Cpu(Precision),
    Fast { auto: bool },
}

impl Device {
    /// Opens `backend` (the adapter whose name contains `adapter`, for a
    /// GPU). The caller has refused the combinations a backend would
    /// ignore (an adapter for the CPU, f64 on a GPU).
    pub fn open(backend: Backend, adapter: Option<&str>, precision: Precision) -> Result<Self> {
        if backend == Backend::CpuFast {
            return Ok(Device::Fast { auto: false });
        }
        let Some(api) = backend.api() else {
            return Ok(Device::Cpu(precision));
        };
        let auto = backend == Backend::Auto && adapter.is_none();
        let fast = || FastStepper::describe_level(Level::best());
        match GpuContext::new(api, adapter) {
            Ok(c) if auto && c.is_software() => {
                eprintln!(
                    "backend auto: {} is a software adapter, which the fast CPU backend outruns at every size (BENCHMARKS.md): using cpu-fast ({})",
                    c.describe(),
                    fast()
                );
                Ok(Device::Fast { auto: true })
            }
            Ok(c) => {
                if auto {
                    eprintln!("backend auto: using the hardware GPU {}", c.describe());
                }
                Ok(Device::Gpu(Arc::new(c)))
            }
            Err(e) if auto => {
                eprintln!(
                    "backend auto: {e}\nbackend auto: no GPU, using cpu-fast ({})",
                    fast()
                );
                Ok(Device::Fast { auto: true })
            }
            Err(e) => Err(e),
        }
    }

    /// What a memory estimate is made for.
    pub fn engine(&self) -> Engine {
        match self {
            Device::Gpu(_) => Engine::Gpu,
            Device::Cpu(Precision::F64) => Engine::CpuF64,
            Device::Cpu(Precision::F32) | Device::Fast { .. } => Engine::CpuF32,
        }
    }

    /// The stepper of one run at `state`; cpu-fast on `threads`, else on
    /// its share of this machine's cores.
    pub fn stepper(
        &self,
        system: &System,
        state: &[ParticleState],
        opts: GpuOptions,
        threads: Option<usize>,
    ) -> Result<Box<dyn Stepper>> {
        Ok(match self {
            Device::Gpu(c) => Box::new(GpuStepper::new(c.clone(), system, state, opts)?),
            Device::Cpu(Precision::F64) => Box::new(CpuStepper::<f64>::new(system, state)),
            Device::Cpu(Precision::F32) => Box::new(CpuStepper::<f32>::new(system, state)),
            Device::Fast { auto: true } if system.params.adhesion.is_some() => {
                eprintln!("backend auto: cpu-fast has no junction adhesion ([adhesion]): using the CPU reference f64");
                Box::new(CpuStepper::<f64>::new(system, state))
            }
            Device::Fast { .. } => {
                let p = &system.params;
                let threads = threads.unwrap_or_else(|| fast::default_threads(p, cores()));
                let opts = FastOptions {
                    threads: Some(threads),
                    level: None,
                };
                Box::new(FastStepper::new(system, state, opts)?)
            }
        })
    }

    /// Where the `runs` runs of a sweep (or its shard) execute: on a GPU
    /// one at a time or batched; on the reference `threads` runs at a time
    /// (default one per core); on cpu-fast `threads` runs at a time
    /// (default one per core as the runs allow), each on its share of the
    /// cores. The reference in f32 runs the f64 one: the caller refuses
    /// f32 for sweeps.
    pub fn executor(self, threads: Option<usize>, runs: usize) -> Executor {
        match self {
            Device::Gpu(c) => Executor::Gpu(c),
            Device::Cpu(_) => Executor::Cpu {
                threads: threads.unwrap_or_else(cores),
            },
            Device::Fast { auto } => Executor::CpuFast {
                runs: threads.unwrap_or_else(|| cores().min(runs.max(1))),
                cores: cores(),
                auto,
            },
        }
    }
}
