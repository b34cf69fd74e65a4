//! The GPU backend: the same stepper as `crate::cpu` in WGSL through wgpu.
//! One host wrapper per stage, beside the shader of the same name (vello's
//! layout): `step.rs` ↔ shaders/step.wgsl (the per-step kernel of large
//! sliders), `ensemble.rs` ↔ step_ensemble.wgsl and
//! step_ensemble_columns.wgsl (small sliders, one workgroup each, also the
//! single small slider), `reduce.rs` ↔ reduce.wgsl, `rebase.rs` ↔
//! rebase.wgsl; `stepper.rs` composes them into [`GpuStepper`]. Each kernel
//! has its CPU twin (STYLE.md; src/cpu/mod.rs has the map).

mod context;
mod ensemble;
mod junctions;
pub mod layout;
mod rebase;
mod reduce;
mod step;
mod stepper;

pub use context::{
    list_adapters, no_adapter_hint, AdapterReport, Api, GpuContext, NO_ADAPTER_HINT,
};
pub use ensemble::{EnsReq, Ensemble};
pub use step::{acc_len, default_strip, DEFAULT_STRIP_ROWS, MAX_STRIP_ROWS};
pub use stepper::{GpuOptions, GpuStepper};

/// How the step loop runs on the device.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// The whole batch inside one workgroup (sliders of ≤ 1024 spheres),
    /// an invocation per sphere (step_ensemble.wgsl).
    Loop { workgroup: u32 },
    /// The whole batch inside one workgroup, an invocation per column
    /// walking it upwards (step_ensemble_columns.wgsl; software adapters,
    /// sliders whose state fits the workgroup memory three times over).
    Columns { workgroup: u32 },
    /// A dispatch per step for row 0 and one for the rows above it, one
    /// invocation per strip of `strip` columns × `rows` rows (row 0's pass:
    /// × 1 row).
    PerStep { strip: u32, rows: u32 },
}

use crate::error::{Error, Result};

/// Spheres one workgroup holds: a small slider runs its whole step loop in
/// one workgroup with its state in workgroup memory (the ensemble kernels),
/// up to this many spheres. Fed to the WGSL as the pipeline constant `CAP`
/// (the size of the workgroup arrays).
pub const WORKGROUP_CAP: u32 = 1024;

/// Steps of one batch on the device: the piston walls of step.wgsl's
/// `Walls` uniform and of each system's slice of the ensemble's walls
/// (`WALLS_CAP` in WGSL).
pub const BATCH_CAP: usize = layout::BATCH_CAP;

// Bind-group and buffer helpers shared by the stages.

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

/// What a stage (or a stepper's set of stages) needs of the device: checked
/// by [`check`] before any wgpu object is made, so that a device too small
/// gives an error naming the limit, never a wgpu validation panic.
#[derive(Debug, Clone, Default)]
pub(crate) struct Needs {
    /// Invocations of the largest workgroup (all along x).
    pub invocations: u32,
    /// Workgroup memory of the largest pipeline [B].
    pub workgroup_bytes: u64,
    /// Storage buffers and uniform buffers bound in one stage, and dynamic
    /// uniform offsets in one pipeline layout.
    pub storage_buffers: u32,
    pub uniform_buffers: u32,
    pub dynamic_uniforms: u32,
    /// Each storage and uniform binding: what it holds and its bytes.
    pub storage: Vec<(&'static str, u64)>,
    pub uniform: Vec<(&'static str, u64)>,
    /// Workgroups of the largest dispatch, per dimension.
    pub workgroups: u64,
}

/// Refuses `needs` on a device with limits `lim`, naming the first limit
/// they pass; `subject` says what was being built ("a 96 × 24 slider on …").
pub(crate) fn check(lim: &wgpu::Limits, subject: &str, needs: &Needs) -> Result<()> {
    let over = |what: String, need: u64, name: &str, have: u64| -> Result<()> {
        if need > have {
            return Err(Error::Gpu(format!(
                "{subject}: {what} needs {need}, above {name} = {have}; use a smaller slider or --backend cpu"
            )));
        }
        Ok(())
    };
    let inv = needs.invocations as u64;
    over(
        "a workgroup".into(),
        inv,
        "max_compute_invocations_per_workgroup",
        lim.max_compute_invocations_per_workgroup as u64,
    )?;
    over(
        "a workgroup".into(),
        inv,
        "max_compute_workgroup_size_x",
        lim.max_compute_workgroup_size_x as u64,
    )?;
    over(
        "the workgroup memory".into(),
        needs.workgroup_bytes,
        "max_compute_workgroup_storage_size",
        lim.max_compute_workgroup_storage_size as u64,
    )?;
    over(
        "a stage's storage buffers".into(),
        needs.storage_buffers as u64,
        "max_storage_buffers_per_shader_stage",
        lim.max_storage_buffers_per_shader_stage as u64,
    )?;
    over(
        "a stage's uniform buffers".into(),
        needs.uniform_buffers as u64,
        "max_uniform_buffers_per_shader_stage",
        lim.max_uniform_buffers_per_shader_stage as u64,
    )?;
    over(
        "a pipeline's dynamic uniform offsets".into(),
        needs.dynamic_uniforms as u64,
        "max_dynamic_uniform_buffers_per_pipeline_layout",
        lim.max_dynamic_uniform_buffers_per_pipeline_layout as u64,
    )?;
    for (what, bytes) in &needs.storage {
        let binding = lim.max_storage_buffer_binding_size.min(lim.max_buffer_size);
        over(
            format!("the {what} (bytes)"),
            *bytes,
            "max_storage_buffer_binding_size",
            binding,
        )?;
    }
    for (what, bytes) in &needs.uniform {
        over(
            format!("the {what} (bytes)"),
            *bytes,
            "max_uniform_buffer_binding_size",
            lim.max_uniform_buffer_binding_size,
        )?;
    }
    over(
        "a dispatch (workgroups per dimension)".into(),
        needs.workgroups,
        "max_compute_workgroups_per_dimension",
        lim.max_compute_workgroups_per_dimension as u64,
    )
}

/// Workgroups for `invocations` at `wg` per group: 1-D up to the limit,
/// then 2-D (x = the limit). The y count is checked by [`check`].
pub(crate) fn grid(invocations: u64, wg: u64, max_dim: u32) -> (u32, u64) {
    let groups = invocations.div_ceil(wg).max(1);
    if groups <= max_dim as u64 {
        (groups as u32, 1)
    } else {
        (max_dim, groups.div_ceil(max_dim as u64))
    }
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

/// A compute pass on `enc`, without timestamps.
pub(crate) fn compute_pass<'a>(
    enc: &'a mut wgpu::CommandEncoder,
    label: &str,
) -> wgpu::ComputePass<'a> {
    enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
        label: Some(label),
        timestamp_writes: None,
    })
}

/// A bind-group layout of `entries`.
pub(crate) fn bind_layout(
    dev: &wgpu::Device,
    label: &str,
    entries: &[wgpu::BindGroupLayoutEntry],
) -> wgpu::BindGroupLayout {
    dev.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some(label),
        entries,
    })
}

/// A bind group of `layout` with `entries`.
pub(crate) fn bind_group(
    dev: &wgpu::Device,
    label: &str,
    layout: &wgpu::BindGroupLayout,
    entries: &[wgpu::BindGroupEntry],
) -> wgpu::BindGroup {
    dev.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some(label),
        layout,
        entries,
    })
}

/// A buffer holding `contents`.
pub(crate) fn init_buffer(
    dev: &wgpu::Device,
    label: &str,
    contents: &[u8],
    usage: wgpu::BufferUsages,
) -> wgpu::Buffer {
    use wgpu::util::DeviceExt;
    dev.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some(label),
        contents,
        usage,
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

/// States as the shaders hold them.
pub(crate) fn to_f32(state: &[crate::model::ParticleState]) -> Vec<[f32; 4]> {
    state
        .iter()
        .map(|s| [s[0] as f32, s[1] as f32, s[2] as f32, s[3] as f32])
        .collect()
}

/// WGSL sources, composed by plain concatenation of the shared pieces
/// (common.wgsl, step_bindings.wgsl, ensemble_bindings.wgsl, gather_wg.wgsl,
/// walk_wg.wgsl, tree.wgsl) and the stage file (STYLE.md: no preprocessor).
pub mod shaders {
    pub const COMMON: &str = include_str!("../../shaders/common.wgsl");
    pub const STEP: &str = include_str!("../../shaders/step.wgsl");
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
    pub const JUNCTIONS: &str = include_str!("../../shaders/junctions.wgsl");

    /// The ensemble kernels, an invocation per sphere, and their reduction.
    pub fn step_ensemble() -> String {
        format!("{COMMON}\n{GATHER_WG}\n{TREE}\n{ENSEMBLE_BINDINGS}\n{JUNCTIONS}\n{STEP_ENSEMBLE}")
    }

    /// The ensemble's column-walking step loop.
    pub fn step_ensemble_columns() -> String {
        format!("{COMMON}\n{ENSEMBLE_BINDINGS}\n{JUNCTIONS}\n{WALK_WG}\n{STEP_ENSEMBLE_COLUMNS}")
    }

    /// The per-step kernel.
    pub fn step() -> String {
        format!("{COMMON}\n{STEP_BINDINGS}\n{JUNCTIONS}\n{STEP}")
    }

    /// The reduction kernel.
    pub fn reduce() -> String {
        format!("{TREE}\n{REDUCE}")
    }
}
