//! The GPU backend: the same stepper as `crate::cpu` in WGSL through wgpu.
//! Each kernel has its CPU twin (STYLE.md): shaders/common.wgsl ↔
//! src/cpu/laws.rs + step.rs, step.wgsl and step_loop.wgsl ↔ src/cpu/step.rs,
//! reduce.wgsl ↔ src/cpu/reduce.rs, rebase.wgsl ↔ src/cpu/rebase.rs.

mod context;
mod ensemble;
pub mod layout;
mod stepper;

pub use context::{list_adapters, AdapterReport, Api, GpuContext, NO_ADAPTER_HINT};
pub use ensemble::{EnsReq, Ensemble, ENSEMBLE_MAX_SPHERES, WALLS_CAP};
pub use stepper::{GpuOptions, GpuStepper, Mode};

/// WGSL sources, composed by plain concatenation of common.wgsl and the
/// stage file (STYLE.md: no preprocessor).
pub mod shaders {
    pub const COMMON: &str = include_str!("../../shaders/common.wgsl");
    pub const STEP: &str = include_str!("../../shaders/step.wgsl");
    pub const STEP_LOOP: &str = include_str!("../../shaders/step_loop.wgsl");
    pub const REDUCE: &str = include_str!("../../shaders/reduce.wgsl");
    pub const REBASE: &str = include_str!("../../shaders/rebase.wgsl");
    pub const STEP_ENSEMBLE: &str = include_str!("../../shaders/step_ensemble.wgsl");

    /// The full source of the ensemble kernels.
    pub fn step_ensemble() -> String {
        format!("{COMMON}\n{STEP_ENSEMBLE}")
    }

    /// The full source of the per-step kernel.
    pub fn step() -> String {
        format!("{COMMON}\n{STEP}")
    }

    /// The full source of the one-workgroup step loop.
    pub fn step_loop() -> String {
        format!("{COMMON}\n{STEP_LOOP}")
    }
}
