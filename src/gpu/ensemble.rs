//! `Ensemble`: many independent small systems (same X × Y ≤ 1024 spheres,
//! their own parameters, bases and piston schedules) in the same dispatches
//! (issue 4: a sweep of 64 small sliders runs as one batch). Each system's
//! arithmetic is that of the one-workgroup loop, so its results equal a
//! [`super::GpuStepper`] run bit for bit. Rounds: every system advances its
//! own number of steps (0 … WALLS_CAP) in one dispatch; observed systems are
//! reduced and read back together.

use super::context::GpuContext;
use super::layout::StepParams;
use super::shaders;
use super::stepper::observation;
use super::{
    check_storage, columns_constants, columns_fit, compute_pipeline, staging_buffer, storage_entry,
    whole,
};
use crate::error::{Error, Result};
use crate::model::{ParticleState, System};
use crate::stepper::Observation;
use std::sync::Arc;
use wgpu::util::DeviceExt;

/// Most steps of one system in one round.
pub const WALLS_CAP: usize = 1024;
/// Largest system the ensemble kernel holds in one workgroup.
pub const ENSEMBLE_MAX_SPHERES: u64 = 1024;

/// What one system does in a round.
#[derive(Debug, Clone, Copy)]
pub struct EnsReq<'a> {
    /// Piston walls (relative to the system's frame), at most WALLS_CAP.
    pub walls: &'a [f64],
    /// Keep the sample terms of the first step.
    pub sample: bool,
    /// Reduce, read back and reset the accumulators after the steps.
    pub observe: bool,
}

/// A batch of systems on one device.
pub struct Ensemble {
    ctx: Arc<GpuContext>,
    params: Vec<StepParams>,
    frames: Vec<i64>,
    shifts: Vec<i64>,
    /// Whether a system's pending observation holds a sample: a batch may
    /// sample in one round and be observed in a later one.
    sampled: Vec<bool>,
    nx: u32,
    ny: u32,
    params_buf: wgpu::Buffer,
    walls_buf: wgpu::Buffer,
    state: wgpu::Buffer,
    out: wgpu::Buffer,
    staging: wgpu::Buffer,
    state_staging: wgpu::Buffer,
    step_pipe: wgpu::ComputePipeline,
    reduce_pipe: wgpu::ComputePipeline,
    bind_group: wgpu::BindGroup,
}

impl Ensemble {
    /// Uploads the systems (all of the same X × Y, at most 1024 spheres) at
    /// their states (frame 0).
    pub fn new(
        ctx: Arc<GpuContext>,
        systems: &[&System],
        states: &[Vec<ParticleState>],
    ) -> Result<Self> {
        Self::with_kernel(ctx, systems, states, false)
    }

    /// As [`Ensemble::new`]; `per_sphere_loop` keeps step_ensemble.wgsl (an
    /// invocation per sphere) on software adapters, which otherwise run
    /// step_ensemble_columns.wgsl (an invocation per column) where it fits.
    pub fn with_kernel(
        ctx: Arc<GpuContext>,
        systems: &[&System],
        states: &[Vec<ParticleState>],
        per_sphere_loop: bool,
    ) -> Result<Self> {
        let Some(first) = systems.first() else {
            return Err(Error::Gpu("an ensemble needs at least one system".into()));
        };
        let (nx, ny) = (first.params.nx, first.params.ny);
        let n = nx * ny;
        if systems
            .iter()
            .any(|s| s.params.nx != nx || s.params.ny != ny)
        {
            return Err(Error::Gpu(
                "an ensemble's systems must all have the same X × Y".into(),
            ));
        }
        let lim = &ctx.limits;
        if n as u64 > ENSEMBLE_MAX_SPHERES
            || n > lim.max_compute_invocations_per_workgroup
            || lim.max_compute_workgroup_storage_size < 16 * 1024 + 16 * 260
        {
            return Err(Error::Gpu(format!(
                "{nx} × {ny} sliders do not fit one workgroup on {} (max_compute_invocations_per_workgroup = {}, at most {ENSEMBLE_MAX_SPHERES} spheres)",
                ctx.info.name, lim.max_compute_invocations_per_workgroup
            )));
        }
        let count = systems.len() as u32;
        if count > lim.max_compute_workgroups_per_dimension {
            return Err(Error::Gpu(format!(
                "{count} systems exceed max_compute_workgroups_per_dimension = {}",
                lim.max_compute_workgroups_per_dimension
            )));
        }
        let dev = &ctx.device;
        let mut params = Vec::with_capacity(systems.len());
        let mut base32: Vec<[f32; 2]> = Vec::new();
        for s in systems {
            let start = base32.len() as u32;
            base32.extend(
                s.base
                    .dx
                    .iter()
                    .zip(&s.base.z)
                    .map(|(&a, &b)| [a as f32, b as f32]),
            );
            let mut p = StepParams::from_params(
                &s.params,
                s.base.len() as u32,
                (start as i64 - s.base.j_min) as i32,
            );
            p.base_start = start;
            params.push(p);
        }
        let st32: Vec<[f32; 4]> = states
            .iter()
            .flatten()
            .map(|s| [s[0] as f32, s[1] as f32, s[2] as f32, s[3] as f32])
            .collect();
        if st32.len() != (n * count) as usize {
            return Err(Error::Gpu("one state per system is needed".into()));
        }
        let bytes = st32.len() as u64 * 16;
        let out_size = (4 + nx + ny) as u64 * 16 * count as u64;
        let subject = format!(
            "an ensemble of {count} {nx} × {ny} sliders on {}",
            ctx.info.name
        );
        for (what, b) in [
            ("state (16 B per sphere)", bytes),
            (
                "parameters",
                (params.len() * std::mem::size_of::<StepParams>()) as u64,
            ),
            ("bases (8 B per base sphere)", base32.len() as u64 * 8),
            ("walls", (WALLS_CAP * 4) as u64 * count as u64),
            ("observables", out_size),
        ] {
            check_storage(lim, &subject, what, b)?;
        }
        if lim.max_storage_buffers_per_shader_stage < 10 {
            return Err(Error::Gpu(format!(
                "{}: max_storage_buffers_per_shader_stage = {} < 10 needed by the ensemble kernel",
                ctx.info.name, lim.max_storage_buffers_per_shader_stage
            )));
        }
        let storage = wgpu::BufferUsages::STORAGE
            | wgpu::BufferUsages::COPY_DST
            | wgpu::BufferUsages::COPY_SRC;
        let mk = |label: &str, contents: &[u8]| {
            dev.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(label),
                contents,
                usage: storage,
            })
        };
        let zeros = vec![[0f32; 4]; st32.len()];
        let params_buf = mk("ensemble params", bytemuck::cast_slice(&params));
        let base_buf = mk("ensemble bases", bytemuck::cast_slice(&base32));
        let state = mk("ensemble state", bytemuck::cast_slice(&st32));
        let acc = mk("ensemble accumulators", bytemuck::cast_slice(&zeros));
        let obs: Vec<wgpu::Buffer> = (0..3)
            .map(|k| {
                mk(
                    &format!("ensemble sample terms {k}"),
                    bytemuck::cast_slice(&zeros),
                )
            })
            .collect();
        let trail = mk(
            "ensemble trail",
            bytemuck::cast_slice(&vec![
                [f32::NEG_INFINITY, f32::INFINITY];
                (ny * count) as usize
            ]),
        );
        let walls_buf = mk(
            "ensemble walls",
            bytemuck::cast_slice(&vec![0f32; WALLS_CAP * count as usize]),
        );
        let out = dev.create_buffer(&wgpu::BufferDescriptor {
            label: Some("ensemble observables"),
            size: out_size,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
            mapped_at_creation: false,
        });
        let staging = staging_buffer(dev, "ensemble staging", out_size);
        let state_staging = staging_buffer(dev, "ensemble state staging", bytes);
        let layout = dev.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("ensemble layout"),
            entries: &[
                storage_entry(0, true),
                storage_entry(1, true),
                storage_entry(2, false),
                storage_entry(3, false),
                storage_entry(4, false),
                storage_entry(5, false),
                storage_entry(6, false),
                storage_entry(7, false),
                storage_entry(8, true),
                storage_entry(9, false),
            ],
        });
        let bufs = [
            &params_buf,
            &base_buf,
            &state,
            &acc,
            &obs[0],
            &obs[1],
            &obs[2],
            &trail,
            &walls_buf,
            &out,
        ];
        let entries: Vec<wgpu::BindGroupEntry> = bufs
            .iter()
            .enumerate()
            .map(|(b, buf)| whole(b as u32, buf))
            .collect();
        let bind_group = dev.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("ensemble bind group"),
            layout: &layout,
            entries: &entries,
        });
        let source = shaders::step_ensemble();
        let columns = !per_sphere_loop
            && ctx.info.device_type == wgpu::DeviceType::Cpu
            && columns_fit(lim, nx, ny);
        let step_pipe = if columns {
            let rest_contacts = params.iter().any(|p| p.all_rows != 0);
            compute_pipeline(
                dev,
                "step_ensemble_columns",
                &shaders::step_ensemble_columns(),
                &layout,
                "step_ensemble_columns",
                &columns_constants(nx, ny, rest_contacts),
            )
        } else {
            let wg = n.next_power_of_two().clamp(32, 1024);
            compute_pipeline(
                dev,
                "step_ensemble",
                &source,
                &layout,
                "step_ensemble",
                &[("WG", wg as f64)],
            )
        };
        let reduce_pipe = compute_pipeline(
            dev,
            "reduce_ensemble",
            &source,
            &layout,
            "reduce_ensemble",
            &[],
        );
        Ok(Ensemble {
            frames: vec![0; systems.len()],
            shifts: vec![0; systems.len()],
            sampled: vec![false; systems.len()],
            params,
            nx,
            ny,
            params_buf,
            walls_buf,
            state,
            out,
            staging,
            state_staging,
            step_pipe,
            reduce_pipe,
            bind_group,
            ctx,
        })
    }

    /// The frame of system `s` (x = frame + col + ux).
    pub fn frame(&self, s: usize) -> i64 {
        self.frames[s]
    }

    /// Moves system `s`'s frame by `shift` columns, applied on the device at
    /// the start of the next round (the same ux −= shift as rebase.wgsl).
    pub fn rebase(&mut self, s: usize, shift: i64) {
        self.shifts[s] += shift;
        self.frames[s] += shift;
        self.params[s].base_origin += shift as i32;
    }

    /// One round: each system with a request advances its steps; the
    /// observed ones return their observation.
    pub fn round(&mut self, reqs: &[Option<EnsReq>]) -> Result<Vec<Option<Observation>>> {
        let count = self.params.len();
        // Check the whole request before changing any system's state.
        if reqs.len() != count {
            return Err(Error::Gpu(format!(
                "{} requests for an ensemble of {count}",
                reqs.len()
            )));
        }
        if let Some(r) = reqs.iter().flatten().find(|r| r.walls.len() > WALLS_CAP) {
            return Err(Error::Gpu(format!(
                "{} steps in one round, at most {WALLS_CAP}",
                r.walls.len()
            )));
        }
        let q = &self.ctx.queue;
        let mut any_observe = false;
        for (s, r) in reqs.iter().enumerate() {
            let p = &mut self.params[s];
            p.shift = self.shifts[s] as f32;
            self.shifts[s] = 0;
            match r {
                Some(r) => {
                    self.sampled[s] |= r.sample;
                    // The kernel reads this system's first n_steps walls only.
                    let w: Vec<f32> = r.walls.iter().map(|&x| x as f32).collect();
                    let at = (s * WALLS_CAP * 4) as u64;
                    if !w.is_empty() {
                        q.write_buffer(&self.walls_buf, at, bytemuck::cast_slice(&w));
                    }
                    p.n_steps = r.walls.len() as u32;
                    p.sample = r.sample as u32;
                    p.observe = r.observe as u32;
                    any_observe |= r.observe;
                }
                None => {
                    p.n_steps = 0;
                    p.sample = 0;
                    p.observe = 0;
                }
            }
        }
        q.write_buffer(&self.params_buf, 0, bytemuck::cast_slice(&self.params));
        let mut enc = self
            .ctx
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("ensemble round"),
            });
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("ensemble round"),
                timestamp_writes: None,
            });
            pass.set_bind_group(0, &self.bind_group, &[]);
            pass.set_pipeline(&self.step_pipe);
            pass.dispatch_workgroups(count as u32, 1, 1);
            if any_observe {
                pass.set_pipeline(&self.reduce_pipe);
                pass.dispatch_workgroups(count as u32, 1, 1);
            }
        }
        let stride = (4 + self.nx + self.ny) as usize;
        let size = (stride * count * 16) as u64;
        if any_observe {
            enc.copy_buffer_to_buffer(&self.out, 0, &self.staging, 0, size);
        }
        q.submit([enc.finish()]);
        if !any_observe {
            return Ok(vec![None; count]);
        }
        let bytes = self.ctx.read_buffer(&self.staging, size)?;
        let f: &[[f32; 4]] = bytemuck::cast_slice(&bytes);
        let (nx, ny) = (self.nx as usize, self.ny as usize);
        Ok(reqs
            .iter()
            .enumerate()
            .map(|(s, r)| {
                r.as_ref().filter(|r| r.observe)?;
                let o = &f[s * stride..(s + 1) * stride];
                let sums = [o[0], o[1], o[2], o[3]];
                let sampled = std::mem::take(&mut self.sampled[s]);
                Some(observation(
                    &sums,
                    &o[4..4 + nx],
                    o[4 + nx..4 + nx + ny].iter().map(|t| (t[0], t[1])),
                    sampled,
                ))
            })
            .collect())
    }

    /// The raw f32 state of system `s` (pending shifts not yet applied).
    pub fn state_f32(&self, s: usize) -> Result<Vec<[f32; 4]>> {
        let n = (self.nx * self.ny) as u64;
        let size = n * 16 * self.params.len() as u64;
        let mut enc = self
            .ctx
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("ensemble state"),
            });
        enc.copy_buffer_to_buffer(&self.state, 0, &self.state_staging, 0, size);
        self.ctx.queue.submit([enc.finish()]);
        let bytes = self.ctx.read_buffer(&self.state_staging, size)?;
        let all: &[[f32; 4]] = bytemuck::cast_slice(&bytes);
        Ok(all[s * n as usize..(s + 1) * n as usize].to_vec())
    }
}
