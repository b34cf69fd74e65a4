//! The GPU backend: the same stepper as `crate::cpu` in WGSL through wgpu.
//! Each kernel has its CPU twin (STYLE.md): shaders/common.wgsl ↔
//! src/cpu/laws.rs + step.rs; every step kernel (step.wgsl, step_loop.wgsl,
//! step_columns.wgsl, step_ensemble.wgsl, step_ensemble_columns.wgsl) ↔
//! src/cpu/step.rs; reduce.wgsl ↔ src/cpu/reduce.rs; rebase.wgsl ↔
//! src/cpu/rebase.rs (src/cpu/mod.rs has the full map).

mod context;
mod ensemble;
pub mod layout;
mod stepper;

pub use context::{
    list_adapters, no_adapter_hint, AdapterReport, Api, GpuContext, NO_ADAPTER_HINT,
};
pub use ensemble::{EnsReq, Ensemble, ENSEMBLE_MAX_SPHERES, WALLS_CAP};
pub use stepper::{GpuOptions, GpuStepper, Mode, DEFAULT_STRIP_ROWS, MAX_STRIP_ROWS};

// Bind-group and buffer helpers shared by the GPU stepper and the ensemble.

pub(crate) fn storage_entry(binding: u32, read_only: bool) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Storage { read_only },
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    }
}

pub(crate) fn uniform_entry(binding: u32, dynamic: Option<u64>) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Uniform,
            has_dynamic_offset: dynamic.is_some(),
            min_binding_size: dynamic.and_then(wgpu::BufferSize::new),
        },
        count: None,
    }
}

pub(crate) fn whole(binding: u32, buf: &wgpu::Buffer) -> wgpu::BindGroupEntry<'_> {
    wgpu::BindGroupEntry {
        binding,
        resource: buf.as_entire_binding(),
    }
}

pub(crate) fn sized(binding: u32, buf: &wgpu::Buffer, size: u64) -> wgpu::BindGroupEntry<'_> {
    wgpu::BindGroupEntry {
        binding,
        resource: wgpu::BindingResource::Buffer(wgpu::BufferBinding {
            buffer: buf,
            offset: 0,
            size: wgpu::BufferSize::new(size),
        }),
    }
}

/// Fails, naming the limit, when a storage buffer of `bytes` (the `what` of
/// `subject`) would exceed what the device binds or allocates.
pub(crate) fn check_storage(
    lim: &wgpu::Limits,
    subject: &str,
    what: &str,
    bytes: u64,
) -> crate::error::Result<()> {
    if bytes > lim.max_storage_buffer_binding_size || bytes > lim.max_buffer_size {
        return Err(crate::error::Error::Gpu(format!(
            "{subject}: the {what} needs {bytes} bytes, above max_storage_buffer_binding_size = {} (max_buffer_size = {}); use a smaller slider or --backend cpu",
            lim.max_storage_buffer_binding_size, lim.max_buffer_size
        )));
    }
    Ok(())
}

/// The pipeline constants of walk_wg.wgsl's column walkers for `nx` × `ny`
/// sliders: invocations per workgroup (`nx` rounded up to the 8 lanes of
/// llvmpipe's SIMD), sizes, and whether rows above 0 meet the base.
pub(crate) fn columns_constants(nx: u32, ny: u32, rest_contacts: bool) -> [(&'static str, f64); 6] {
    let n = (nx * ny) as f64;
    [
        ("WG", columns_workgroup(nx) as f64),
        ("CAP", n),
        ("CAP2", 2.0 * n),
        ("ROWS", ny as f64),
        ("NX", nx as f64),
        ("REST_CONTACTS", rest_contacts as u8 as f64),
    ]
}

/// Invocations per workgroup of a column walker: a column each, rounded up
/// to 8.
pub(crate) fn columns_workgroup(nx: u32) -> u32 {
    nx.div_ceil(8) * 8
}

/// Whether a column walker for `nx` × `ny` sliders fits the device: the
/// state twice, the accumulators once and a trail entry per row in
/// workgroup memory, and an invocation per column.
pub(crate) fn columns_fit(lim: &wgpu::Limits, nx: u32, ny: u32) -> bool {
    let wg = columns_workgroup(nx);
    48 * (nx as u64 * ny as u64) + 8 * ny as u64 <= lim.max_compute_workgroup_storage_size as u64
        && wg <= lim.max_compute_workgroup_size_x
        && wg <= lim.max_compute_invocations_per_workgroup
}

/// A compute pipeline of entry point `entry` in WGSL `source`, with one
/// bind-group layout and the given pipeline-overridable constants.
pub(crate) fn compute_pipeline(
    dev: &wgpu::Device,
    label: &str,
    source: &str,
    layout: &wgpu::BindGroupLayout,
    entry: &str,
    constants: &[(&str, f64)],
) -> wgpu::ComputePipeline {
    let module = dev.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some(label),
        source: wgpu::ShaderSource::Wgsl(source.into()),
    });
    let pl = dev.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some(label),
        bind_group_layouts: &[Some(layout)],
        immediate_size: 0,
    });
    dev.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
        label: Some(label),
        layout: Some(&pl),
        module: &module,
        entry_point: Some(entry),
        compilation_options: wgpu::PipelineCompilationOptions {
            constants,
            ..Default::default()
        },
        cache: None,
    })
}

/// A MAP_READ buffer that results are copied into for reading back.
pub(crate) fn staging_buffer(dev: &wgpu::Device, label: &str, size: u64) -> wgpu::Buffer {
    dev.create_buffer(&wgpu::BufferDescriptor {
        label: Some(label),
        size,
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    })
}

/// WGSL sources, composed by plain concatenation of the shared pieces
/// (common.wgsl, step_bindings.wgsl, ensemble_bindings.wgsl, gather_wg.wgsl,
/// walk_wg.wgsl, tree.wgsl) and the stage file (STYLE.md: no preprocessor).
pub mod shaders {
    pub const COMMON: &str = include_str!("../../shaders/common.wgsl");
    pub const STEP: &str = include_str!("../../shaders/step.wgsl");
    pub const STEP_LOOP: &str = include_str!("../../shaders/step_loop.wgsl");
    pub const STEP_COLUMNS: &str = include_str!("../../shaders/step_columns.wgsl");
    pub const WALK_WG: &str = include_str!("../../shaders/walk_wg.wgsl");
    pub const ENSEMBLE_BINDINGS: &str = include_str!("../../shaders/ensemble_bindings.wgsl");
    pub const STEP_ENSEMBLE_COLUMNS: &str =
        include_str!("../../shaders/step_ensemble_columns.wgsl");
    pub const GATHER_WG: &str = include_str!("../../shaders/gather_wg.wgsl");
    pub const STEP_BINDINGS: &str = include_str!("../../shaders/step_bindings.wgsl");
    pub const TREE: &str = include_str!("../../shaders/tree.wgsl");
    pub const REDUCE: &str = include_str!("../../shaders/reduce.wgsl");
    pub const REBASE: &str = include_str!("../../shaders/rebase.wgsl");
    pub const STEP_ENSEMBLE: &str = include_str!("../../shaders/step_ensemble.wgsl");

    /// The full source of the ensemble kernels.
    pub fn step_ensemble() -> String {
        format!("{COMMON}\n{GATHER_WG}\n{TREE}\n{ENSEMBLE_BINDINGS}\n{STEP_ENSEMBLE}")
    }

    /// The full source of the ensemble's column-walking step loop.
    pub fn step_ensemble_columns() -> String {
        format!("{COMMON}\n{ENSEMBLE_BINDINGS}\n{WALK_WG}\n{STEP_ENSEMBLE_COLUMNS}")
    }

    /// The full source of the per-step kernel.
    pub fn step() -> String {
        format!("{COMMON}\n{STEP_BINDINGS}\n{STEP}")
    }

    /// The full source of the reduction kernel.
    pub fn reduce() -> String {
        format!("{TREE}\n{REDUCE}")
    }

    /// The full source of the one-workgroup step loop.
    pub fn step_loop() -> String {
        format!("{COMMON}\n{STEP_BINDINGS}\n{GATHER_WG}\n{STEP_LOOP}")
    }

    /// The full source of the one-workgroup step loop, a column per
    /// invocation (software adapters).
    pub fn step_columns() -> String {
        format!("{COMMON}\n{STEP_BINDINGS}\n{WALK_WG}\n{STEP_COLUMNS}")
    }
}
