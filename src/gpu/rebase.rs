//! The rebase's host side (shaders/rebase.wgsl): ux −= shift for every
//! sphere of a large slider, so displacements stay small and f32 keeps its
//! precision. Mirrors src/cpu/rebase.rs. (The ensemble applies its shifts
//! as it loads a round's state.)

use super::layout::RebaseParams;
use super::{bind_group, bind_layout, compute_pipeline, grid, shaders, storage_entry};
use super::{init_buffer, uniform_entry, whole, GpuContext, Needs};

const WORKGROUP: u64 = 64;

/// What the rebase needs: workgroups of 64, one storage buffer.
pub(crate) fn needs(n: u64, max_dim: u32) -> Needs {
    let (gx, gy) = grid(n, WORKGROUP, max_dim);
    Needs {
        invocations: WORKGROUP as u32,
        storage_buffers: 1,
        uniform_buffers: 1,
        workgroups: (gx as u64).max(gy),
        ..Default::default()
    }
}

pub(crate) struct RebaseStage {
    pipe: wgpu::ComputePipeline,
    bind_groups: [wgpu::BindGroup; 2],
    params: wgpu::Buffer,
    n: u32,
    grid: (u32, u32),
}

impl RebaseStage {
    /// The rebase of either state buffer of a slider of `n` spheres.
    pub fn new(ctx: &GpuContext, state: &[wgpu::Buffer; 2], n: u64) -> Self {
        let dev = &ctx.device;
        let (gx, gy) = grid(
            n,
            WORKGROUP,
            ctx.limits.max_compute_workgroups_per_dimension,
        );
        let p = RebaseParams {
            n: n as u32,
            grid_x: gx,
            shift: 0.0,
            pad: 0,
        };
        let usage = wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST;
        let params = init_buffer(dev, "rebase params", bytemuck::bytes_of(&p), usage);
        let layout = bind_layout(
            dev,
            "rebase layout",
            &[uniform_entry(0, None), storage_entry(1, false)],
        );
        let bind_groups = [0usize, 1].map(|c| {
            bind_group(
                dev,
                "rebase bind group",
                &layout,
                &[whole(0, &params), whole(1, &state[c])],
            )
        });
        let pipe = compute_pipeline(dev, "rebase.wgsl", shaders::REBASE, &layout, "rebase", &[]);
        RebaseStage {
            pipe,
            bind_groups,
            params,
            n: n as u32,
            grid: (gx, gy as u32),
        }
    }

    /// Shifts state buffer `cur` by `shift` columns.
    pub fn run(&self, ctx: &GpuContext, cur: usize, shift: i64) {
        let p = RebaseParams {
            n: self.n,
            grid_x: self.grid.0,
            shift: shift as f32,
            pad: 0,
        };
        ctx.queue
            .write_buffer(&self.params, 0, bytemuck::bytes_of(&p));
        ctx.submit("rebase", |enc| {
            let mut pass = super::compute_pass(enc, "rebase");
            pass.set_pipeline(&self.pipe);
            pass.set_bind_group(0, &self.bind_groups[cur], &[]);
            pass.dispatch_workgroups(self.grid.0, self.grid.1, 1);
        });
    }

    /// Device bytes of its parameter buffer.
    pub fn bytes(&self) -> u64 {
        self.params.size()
    }
}
