//! Where a run goes: the backend a user names (`--backend`, or `backend=`
//! in Python), opened into a [`Device`] that makes the stepper of each run.
//! `auto` takes a hardware GPU, else the fast CPU stepper, and says which
//! and why on stderr; the command line and the Python module share it.

use super::estimate::Engine;
use super::sweep::RunSpec;
use super::sweep_exec::Executor;
use crate::config::Params;
use crate::cpu::CpuStepper;
use crate::error::Result;
use crate::fast::{self, FastOptions, FastStepper, Level};
use crate::gpu::{Api, GpuContext, GpuOptions, GpuStepper};
use crate::model::{ParticleState, System};
use crate::stepper::Stepper;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// Where a run steps. The front ends parse it from its name
/// ([`Backend::name`], any case) and say what each is in their own words.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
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
    /// Every backend, in the order the front ends list them.
    pub const ALL: [Backend; 7] = [
        Backend::Auto,
        Backend::Cpu,
        Backend::CpuFast,
        Backend::Vulkan,
        Backend::Metal,
        Backend::Dx12,
        Backend::Gl,
    ];

    /// The name a front end takes it by ("cpu-fast").
    pub fn name(self) -> &'static str {
        match self {
            Backend::Auto => "auto",
            Backend::Cpu => "cpu",
            Backend::CpuFast => "cpu-fast",
            Backend::Vulkan => "vulkan",
            Backend::Metal => "metal",
            Backend::Dx12 => "dx12",
            Backend::Gl => "gl",
        }
    }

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

/// The value of `all` whose `name_of` is `name`, in any case; the error
/// is the name back, for the front end to say what to use instead.
fn by_name<T: Copy>(
    all: &[T],
    name_of: fn(T) -> &'static str,
    name: &str,
) -> std::result::Result<T, String> {
    all.iter()
        .copied()
        .find(|&v| name_of(v).eq_ignore_ascii_case(name))
        .ok_or_else(|| name.to_string())
}

/// The backend named `name` ([`Backend::name`], any case).
impl std::str::FromStr for Backend {
    type Err = String;
    fn from_str(name: &str) -> std::result::Result<Self, String> {
        by_name(&Backend::ALL, Backend::name, name)
    }
}

/// Float precision of the CPU reference.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub enum Precision {
    F32,
    F64,
}

impl Precision {
    /// Both, in the order the front ends list them.
    pub const ALL: [Precision; 2] = [Precision::F32, Precision::F64];

    /// The name a front end takes it by ("f64").
    pub fn name(self) -> &'static str {
        match self {
            Precision::F32 => "f32",
            Precision::F64 => "f64",
        }
    }
}

/// The precision named `name` ("f32", "f64", any case).
impl std::str::FromStr for Precision {
    type Err = String;
    fn from_str(name: &str) -> std::result::Result<Self, String> {
        by_name(&Precision::ALL, Precision::name, name)
    }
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
    Fast { auto: Option<Auto> },
}

/// Why `--backend auto` took the CPU. Its choice is said once, when it is
/// known whether the runs need the reference (junction adhesion, which
/// cpu-fast lacks), so that one line says where the runs go.
pub struct Auto {
    /// No GPU adapter at all (else a software one, which cpu-fast outruns).
    no_gpu: bool,
    why: String,
    said: AtomicBool,
}

impl Auto {
    fn new(no_gpu: bool, why: impl Into<String>) -> Self {
        Auto {
            no_gpu,
            why: why.into(),
            said: AtomicBool::new(false),
        }
    }

    /// Says where the runs go, once: `adhesion` of the `runs` ahead have
    /// junction adhesion (None: not known).
    fn say(&self, adhesion: Option<usize>, runs: usize) {
        if self.said.swap(true, Ordering::Relaxed) {
            return;
        }
        let fast = FastStepper::describe_level(Level::best());
        let reference = "the CPU reference (f64)";
        let lacks = "junction adhesion ([adhesion]), which cpu-fast lacks";
        let why = &self.why;
        let line = match adhesion {
            Some(0) => format!("using cpu-fast ({fast}): {why}"),
            Some(n) if n >= runs => {
                let have = if runs == 1 { "the run has" } else { "the runs have" };
                format!("using {reference}: {why}, and {have} {lacks}")
            }
            Some(n) => format!(
                "using cpu-fast ({fast}), and {reference} for the {n} of {runs} runs with {lacks}: {why}"
            ),
            None => format!(
                "using cpu-fast ({fast}), and {reference} for runs with {lacks}: {why}"
            ),
        };
        let no_gpu = if self.no_gpu { "no GPU, " } else { "" };
        eprintln!("backend auto: {no_gpu}{line}");
    }
}

impl Device {
    /// Opens `backend` (the adapter whose name contains `adapter`, for a
    /// GPU). The caller has refused the combinations a backend would
    /// ignore (an adapter for the CPU, f64 on a GPU).
    pub fn open(backend: Backend, adapter: Option<&str>, precision: Precision) -> Result<Self> {
        if backend == Backend::CpuFast {
            return Ok(Device::Fast { auto: None });
        }
        let Some(api) = backend.api() else {
            return Ok(Device::Cpu(precision));
        };
        let auto = backend == Backend::Auto && adapter.is_none();
        match GpuContext::new(api, adapter) {
            Ok(c) if auto && c.is_software() => {
                let why = format!(
                    "{} is a software adapter, which cpu-fast outruns at every size (BENCHMARKS.md)",
                    c.describe()
                );
                Ok(Device::Fast {
                    auto: Some(Auto::new(false, why)),
                })
            }
            Ok(c) => {
                if auto {
                    eprintln!("backend auto: using the hardware GPU {}", c.describe());
                }
                Ok(Device::Gpu(Arc::new(c)))
            }
            Err(e) if auto => {
                // The hint for installing a software adapter is of no use
                // here: auto would not take one.
                let e = e.to_string();
                let why = match e.split_once("; ") {
                    Some((head, _)) if head.starts_with("no ") => head,
                    _ => &e,
                };
                Ok(Device::Fast {
                    auto: Some(Auto::new(true, why)),
                })
            }
            Err(e) => Err(e),
        }
    }

    /// With `--backend auto` on the CPU, says once where the runs go:
    /// `adhesion` of the `runs` ahead have junction adhesion, which sends
    /// them to the reference (None: not known). [`Self::stepper`] and
    /// [`Self::executor`] say it if no one has; a sweep that knows its runs
    /// says it first.
    pub fn announce(&self, adhesion: Option<usize>, runs: usize) {
        if let Device::Fast { auto: Some(a) } = self {
            a.say(adhesion, runs);
        }
    }

    /// [`Self::announce`] for the runs of a sweep (or of its shard).
    pub fn announce_sweep(&self, runs: &[&RunSpec]) {
        let resolved: Vec<&Params> = runs
            .iter()
            .filter_map(|r| r.config.as_ref().ok().map(|(_, p)| p))
            .collect();
        let adhesion = resolved.iter().filter(|p| crate::fast::lacks(p)).count();
        self.announce(Some(adhesion), resolved.len());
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
            Device::Fast { auto: Some(a) } if crate::fast::lacks(&system.params) => {
                a.say(Some(1), 1);
                Box::new(CpuStepper::<f64>::new(system, state))
            }
            Device::Fast { auto } => {
                if let Some(a) = auto {
                    a.say(Some(0), 1);
                }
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
        self.announce(None, runs);
        match self {
            Device::Gpu(c) => Executor::Gpu(c),
            Device::Cpu(_) => Executor::Cpu {
                threads: threads.unwrap_or_else(cores),
            },
            Device::Fast { auto } => Executor::CpuFast {
                runs: threads.unwrap_or_else(|| cores().min(runs.max(1))),
                cores: cores(),
                auto: auto.is_some(),
            },
        }
    }
}
