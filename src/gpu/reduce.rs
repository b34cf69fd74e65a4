//! The reduction's host side (shaders/reduce.wgsl): the pairwise sums of
//! the per-sphere terms of a large slider (the sample terms obs0–2 and the
//! accumulators), level by level through two scratch buffers until one
//! value per segment is left. Mirrors src/cpu/reduce.rs.

use super::layout::ReduceParams;
use super::{bind_group, bind_layout, compute_pipeline, grid, shaders, sized, storage_entry};
use super::{init_buffer, uniform_entry, whole, GpuContext, Needs};
use crate::stepper::{AccTerms, Observation, SampleTerms};

/// One dispatch of the plan.
#[derive(Debug, Clone, Copy)]
struct Dispatch {
    bind_group: usize,
    param_entry: u32,
    groups: (u32, u32),
}

/// The dispatches of one observation and where each segment's sum lands
/// (scratch buffer, element).
struct Plan {
    dispatches: Vec<Dispatch>,
    finals: Vec<(usize, u32)>,
}

/// Invocations per workgroup of reduce.wgsl (and elements each sums).
const WORKGROUP: u64 = 256;

/// Segments summed at most: obs0–2 and the accumulators' two halves.
const SLOTS: u64 = 5;

/// What the reduction needs: workgroups of 256 with 4 KiB of workgroup
/// memory, 2 storage buffers and a dynamic uniform offset.
pub(crate) fn needs(n: u64, max_dim: u32) -> Needs {
    let (gx, gy) = grid(n, WORKGROUP, max_dim);
    Needs {
        invocations: WORKGROUP as u32,
        workgroup_bytes: WORKGROUP * 16,
        storage_buffers: 2,
        uniform_buffers: 1,
        dynamic_uniforms: 1,
        storage: vec![("reduction scratch", SLOTS * n.div_ceil(WORKGROUP) * 16)],
        workgroups: (gx as u64).max(gy),
        ..Default::default()
    }
}

/// The reduction of `obs0`–`obs2` (n elements each) and `acc` (n_acc
/// AccTerms, each two vec4: its work terms and its impulses, two segments).
pub(crate) struct ReduceStage {
    pipe: wgpu::ComputePipeline,
    bind_groups: Vec<wgpu::BindGroup>,
    stride: u64,
    full: Plan,
    acc_only: Plan,
    scratch: [wgpu::Buffer; 2],
    params: wgpu::Buffer,
}

impl ReduceStage {
    pub fn new(
        ctx: &GpuContext,
        obs: &[wgpu::Buffer; 3],
        acc: &wgpu::Buffer,
        (n, n_acc): (u64, u64),
        stride: u64,
    ) -> Self {
        let dev = &ctx.device;
        let max_dim = ctx.limits.max_compute_workgroups_per_dimension;
        // Segments obs0, obs1, obs2, acc's work terms (seg 4), acc's
        // impulses (seg 7); each level's partials go to the segment's slot
        // of the other scratch buffer.
        let p1 = n.max(n_acc).div_ceil(WORKGROUP).max(1);
        let scratch = [0, 1].map(|k| {
            dev.create_buffer(&wgpu::BufferDescriptor {
                label: Some(["reduce scratch 0", "reduce scratch 1"][k]),
                size: SLOTS * p1 * 16,
                usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
                mapped_at_creation: false,
            })
        });
        let mut params: Vec<ReduceParams> = Vec::new();
        // Bind groups: 0..3 = obs0..2 → scratch0, 4 = acc → scratch0,
        // 5 = scratch0 → scratch1, 6 = scratch1 → scratch0; segment 7 is
        // bind group 4 read from the second vec4 of each AccTerms.
        let mut plan = |segments: &[usize]| {
            let mut dispatches = Vec::new();
            let mut finals = Vec::new();
            for (slot, &seg) in segments.iter().enumerate() {
                let (mut count, mut src, mut in_off, mut in_stride) = match seg {
                    4 => (n_acc, 4, 0, 2),
                    7 => (n_acc, 4, 1, 2),
                    _ => (n, seg, 0, 1),
                };
                for level in 0.. {
                    let out_buf = level % 2;
                    let out_off = slot as u64 * p1;
                    let (gx, gy) = grid(count, WORKGROUP, max_dim);
                    params.push(ReduceParams {
                        count: count as u32,
                        in_offset: in_off as u32,
                        out_offset: out_off as u32,
                        grid_x: gx,
                        in_stride,
                        ..Default::default()
                    });
                    dispatches.push(Dispatch {
                        bind_group: src,
                        param_entry: params.len() as u32 - 1,
                        groups: (gx, gy as u32),
                    });
                    let groups = count.div_ceil(WORKGROUP).max(1);
                    if groups == 1 {
                        finals.push((out_buf, out_off as u32));
                        break;
                    }
                    (count, in_off, src, in_stride) = (groups, out_off, 5 + out_buf, 1);
                }
            }
            Plan { dispatches, finals }
        };
        let full = plan(&[0, 1, 2, 4, 7]);
        let acc_only = plan(&[4, 7]);
        let size = std::mem::size_of::<ReduceParams>();
        let mut bytes = vec![0u8; stride as usize * params.len().max(1)];
        for (k, rp) in params.iter().enumerate() {
            let o = k * stride as usize;
            bytes[o..o + size].copy_from_slice(bytemuck::bytes_of(rp));
        }
        let params = init_buffer(dev, "reduce params", &bytes, wgpu::BufferUsages::UNIFORM);
        let layout = bind_layout(
            dev,
            "reduce layout",
            &[
                uniform_entry(0, Some(size as u64)),
                storage_entry(1, true),
                storage_entry(2, false),
            ],
        );
        let pairs: [(&wgpu::Buffer, &wgpu::Buffer); 7] = [
            (&obs[0], &scratch[0]),
            (&obs[1], &scratch[0]),
            (&obs[2], &scratch[0]),
            (&obs[0], &scratch[0]),
            (acc, &scratch[0]),
            (&scratch[0], &scratch[1]),
            (&scratch[1], &scratch[0]),
        ];
        let bind_groups = pairs
            .iter()
            .map(|(src, dst)| {
                bind_group(
                    dev,
                    "reduce bind group",
                    &layout,
                    &[sized(0, &params, size as u64), whole(1, src), whole(2, dst)],
                )
            })
            .collect();
        let pipe = compute_pipeline(
            dev,
            "reduce.wgsl",
            &shaders::reduce(),
            &layout,
            "reduce",
            &[],
        );
        ReduceStage {
            pipe,
            bind_groups,
            stride,
            full,
            acc_only,
            scratch,
            params,
        }
    }

    /// Encodes the sums (all four segments `with_sample`, else the
    /// accumulators only) and copies each segment's sum, a vec4, to
    /// `staging` at 16 B × its slot.
    pub fn encode(
        &self,
        enc: &mut wgpu::CommandEncoder,
        with_sample: bool,
        staging: &wgpu::Buffer,
    ) {
        let plan = if with_sample {
            &self.full
        } else {
            &self.acc_only
        };
        {
            let mut pass = super::compute_pass(enc, "reduce");
            pass.set_pipeline(&self.pipe);
            for d in &plan.dispatches {
                let off = (d.param_entry as u64 * self.stride) as u32;
                pass.set_bind_group(0, &self.bind_groups[d.bind_group], &[off]);
                pass.dispatch_workgroups(d.groups.0, d.groups.1, 1);
            }
        }
        for (slot, &(buf, el)) in plan.finals.iter().enumerate() {
            let at = el as u64 * 16;
            enc.copy_buffer_to_buffer(&self.scratch[buf], at, staging, slot as u64 * 16, 16);
        }
    }

    /// Device bytes of the scratch and parameter buffers.
    pub fn bytes(&self) -> u64 {
        self.scratch[0].size() + self.scratch[1].size() + self.params.size()
    }
}

/// Bytes of the reduced segments obs0, obs1, obs2 and acc's two halves: a
/// SampleTerms and an AccTerms.
pub(crate) const SUMS_BYTES: u64 = 80;

/// Bytes of one AccTerms (two vec4).
pub(crate) const ACC_BYTES: u64 = 32;

/// An observation from the device's bytes: `sums` the reduced segments
/// ([`SUMS_BYTES`]), `row0` the bottom row's work terms (the first vec4 of
/// its AccTerms: piston work, dissipation, base work, displacement),
/// `trail` each row's (max, min) of x − wall.
pub(crate) fn observation(
    sums: &[u8],
    row0: &[[f32; 4]],
    trail: &[[f32; 2]],
    with_sample: bool,
) -> Observation {
    let terms: SampleTerms<f32> = bytemuck::pod_read_unaligned(&sums[..48]);
    let acc: AccTerms<f32> = bytemuck::pod_read_unaligned(&sums[48..80]);
    Observation::from_sums(
        with_sample.then(|| terms.map(f64::from)),
        acc.map(f64::from),
        row0.iter().map(|a| AccTerms {
            piston_work: a[0] as f64,
            dissipation: a[1] as f64,
            bottom_work: a[2] as f64,
            bottom_dx: a[3] as f64,
            ..Default::default()
        }),
        trail.iter().map(|t| (t[0] as f64, t[1] as f64)),
        Default::default(),
    )
}
