//! The per-step kernel's host side (shaders/step.wgsl): its pipelines, its
//! bind groups (ping-pong A→B and B→A) and one step's dispatches. Large
//! sliders run it; small ones run the ensemble kernels (ensemble.rs).
//! Mirrors CpuStepper::step_once (src/cpu/mod.rs).

use super::{
    bind_group, bind_layout, compute_pipeline, shaders, sized, storage_entry, uniform_entry, whole,
    Needs,
};

/// Columns each step.wgsl invocation walks by default. Software adapters
/// (llvmpipe) load storage one lane and one component at a time, so long
/// strips that load each sphere's state ~1.9 times instead of nine times
/// win there (BENCHMARKS.md); hardware GPUs want many invocations, so one
/// column (of [`DEFAULT_STRIP_ROWS`] spheres) each.
pub fn default_strip(device_type: wgpu::DeviceType) -> u32 {
    if device_type == wgpu::DeviceType::Cpu {
        8
    } else {
        1
    }
}

/// Rows per step.wgsl invocation by default: a strip of s columns × r rows
/// loads (s + 2)(r + 2) states for its s·r spheres, and its accumulator
/// terms go to one vec4 (step.wgsl).
pub const DEFAULT_STRIP_ROWS: u32 = 4;

/// The most rows a step.wgsl invocation holds (its written-out rows).
pub const MAX_STRIP_ROWS: u32 = 4;

/// Invocations per workgroup of step.wgsl.
const WORKGROUP: u64 = 64;

/// Entries of the accumulator buffer the per-step kernel uses for an
/// `nx` × `ny` slider: one per sphere of row 0, then one per strip of
/// `strip` × `rows` spheres above it (step.wgsl).
pub fn acc_len(nx: u64, ny: u64, strip: u32, rows: u32) -> u64 {
    nx + nx.div_ceil(strip as u64) * (ny - 1).div_ceil(rows as u64)
}

/// The workgroups of step.wgsl for an `nx` × `ny` slider: x = strips of
/// `strip` columns in workgroups of 64, y = bands of `rows` rows above row 0.
pub(crate) fn grid(nx: u64, ny: u64, strip: u32, rows: u32) -> (u64, u64) {
    (
        nx.div_ceil(strip as u64).div_ceil(WORKGROUP),
        (ny - 1).div_ceil(rows as u64).max(1),
    )
}

/// What the per-step kernel needs beyond its buffers (which the stepper
/// lists): 10 storage and 3 uniform buffers, one dynamic offset, workgroups
/// of 64.
pub(crate) fn needs(nx: u64, ny: u64, strip: u32, rows: u32) -> Needs {
    let (gx, gy) = grid(nx, ny, strip, rows);
    Needs {
        invocations: WORKGROUP as u32,
        storage_buffers: 10,
        uniform_buffers: 3,
        dynamic_uniforms: 1,
        uniform: vec![
            (
                "step parameters",
                std::mem::size_of::<super::layout::StepParams>() as u64,
            ),
            (
                "piston walls",
                std::mem::size_of::<super::layout::Walls>() as u64,
            ),
        ],
        workgroups: gx.max(gy),
        ..Default::default()
    }
}

/// The buffers step.wgsl binds (step_bindings.wgsl).
pub(crate) struct StepBindings<'a> {
    pub params: &'a wgpu::Buffer,
    pub base: &'a wgpu::Buffer,
    pub state: &'a [wgpu::Buffer; 2],
    pub acc: &'a wgpu::Buffer,
    pub obs: &'a [wgpu::Buffer; 3],
    pub trail: &'a wgpu::Buffer,
    pub walls: &'a wgpu::Buffer,
    pub index: &'a wgpu::Buffer,
    pub junctions: &'a super::junctions::JunctionBuffers,
}

/// One dispatch of a step: the pipeline for steps that sample and the one
/// for steps that do not, and the grid.
struct Pass {
    plain: wgpu::ComputePipeline,
    sampling: wgpu::ComputePipeline,
    grid: (u32, u32),
}

/// The per-step kernel: row 0 with the base contacts, then the rows above
/// it (without them unless every row meets the base), each pass with and
/// without the sample terms. On software adapters code costs every sphere
/// that runs it, masked or not (common.wgsl, finish_particle).
pub(crate) struct StepStage {
    passes: Vec<Pass>,
    bind_groups: [wgpu::BindGroup; 2],
    index_stride: u64,
}

impl StepStage {
    /// Pipelines and bind groups for an `nx` × `ny` slider in strips of
    /// `strip` × `rows`; `all_rows` when every row meets the base.
    pub fn new(
        ctx: &super::GpuContext,
        b: &StepBindings,
        (nx, ny): (u64, u64),
        (strip, rows): (u32, u32),
        all_rows: bool,
        index_stride: u64,
    ) -> Self {
        let dev = &ctx.device;
        let mut entries = vec![
            uniform_entry(0, None),
            storage_entry(1, true),
            storage_entry(2, true),
        ];
        entries.extend((3..=8).map(|b| storage_entry(b, false)));
        entries.extend([uniform_entry(9, None), uniform_entry(10, Some(16))]);
        entries.extend([storage_entry(11, false), storage_entry(12, false)]);
        let layout = bind_layout(dev, "step layout", &entries);
        let bind_groups = [0usize, 1].map(|c| {
            bind_group(
                dev,
                if c == 0 { "step A→B" } else { "step B→A" },
                &layout,
                &[
                    whole(0, b.params),
                    whole(1, b.base),
                    whole(2, &b.state[c]),
                    whole(3, &b.state[1 - c]),
                    whole(4, b.acc),
                    whole(5, &b.obs[0]),
                    whole(6, &b.obs[1]),
                    whole(7, &b.obs[2]),
                    whole(8, b.trail),
                    whole(9, b.walls),
                    sized(10, b.index, 16),
                    whole(11, &b.junctions.slots),
                    whole(12, &b.junctions.stats),
                ],
            )
        });
        let source = shaders::step();
        let (gx, gy) = grid(nx, ny, strip, rows);
        let pass = |contacts: bool, first: u32, rows: u32, bands: u64| {
            let pipe = |sample: bool| {
                compute_pipeline(
                    dev,
                    "step.wgsl",
                    &source,
                    &layout,
                    "step",
                    &[
                        ("STRIP", strip as f64),
                        ("ROWS", rows as f64),
                        ("CONTACTS", contacts as u8 as f64),
                        ("FIRST_ROW", first as f64),
                        ("SAMPLE", sample as u8 as f64),
                        b.junctions.pipeline_constants()[0],
                        b.junctions.pipeline_constants()[1],
                        b.junctions.pipeline_constants()[2],
                    ],
                )
            };
            Pass {
                plain: pipe(false),
                sampling: pipe(true),
                grid: (gx as u32, bands as u32),
            }
        };
        let mut passes = vec![pass(true, 0, 1, 1)];
        if ny > 1 {
            passes.push(pass(all_rows, 1, rows, gy));
        }
        StepStage {
            passes,
            bind_groups,
            index_stride,
        }
    }

    /// The dispatches of step `k` of a batch, from state buffer `cur`.
    pub fn encode(&self, pass: &mut wgpu::ComputePass, k: usize, cur: usize, sampling: bool) {
        let off = (k as u64 * self.index_stride) as u32;
        pass.set_bind_group(0, &self.bind_groups[cur], &[off]);
        for p in &self.passes {
            pass.set_pipeline(if sampling { &p.sampling } else { &p.plain });
            pass.dispatch_workgroups(p.grid.0, p.grid.1, 1);
        }
    }
}
