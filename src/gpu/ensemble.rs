//! `Ensemble`: independent small systems (the same X × Y, at most
//! [`WORKGROUP_CAP`] spheres; their own parameters, bases and piston
//! schedules) in the same dispatches, one workgroup each, holding the
//! system's state in workgroup memory for a whole round of steps
//! (shaders/step_ensemble.wgsl, an invocation per sphere, or
//! step_ensemble_columns.wgsl, an invocation per column on software
//! adapters). A single small slider is an ensemble of one
//! ([`super::GpuStepper`]). Rounds: every system advances its own number of
//! steps (0 … BATCH_CAP) in one dispatch; the observed ones are reduced by
//! `reduce_ensemble` (in reduce.wgsl's order) and read back together.
//! Mirrors src/cpu/step.rs, src/cpu/reduce.rs and src/cpu/rebase.rs.

use super::context::GpuContext;
use super::junctions::{self, JunctionBuffers};
use super::layout::StepParams;
use super::reduce::observation;
use super::{bind_group, bind_layout, check, compute_pipeline, init_buffer, shaders};
use super::{staging_buffer, storage_entry, whole, Mode, Needs, BATCH_CAP, WORKGROUP_CAP};
use crate::error::{Error, Result};
use crate::model::{ParticleState, System};
use crate::stepper::Observation;
use crate::stepper::Slot;
use std::sync::Arc;

/// What one system does in a round.
#[derive(Debug, Clone, Copy)]
pub struct EnsReq<'a> {
    /// Piston walls (relative to the system's frame), at most BATCH_CAP.
    pub walls: &'a [f64],
    /// Keep the sample terms of the first step.
    pub sample: bool,
    /// Reduce, read back and reset the accumulators after the steps.
    pub observe: bool,
}

/// Invocations of a column walker: a column each, rounded up to the 8
/// lanes of llvmpipe's SIMD.
fn columns_workgroup(nx: u32) -> u32 {
    nx.div_ceil(8) * 8
}

/// Invocations of the per-sphere kernel: a sphere each, a power of two.
fn sphere_workgroup(n: u32) -> u32 {
    n.next_power_of_two().clamp(32, WORKGROUP_CAP)
}

/// What the step kernel of `mode` and reduce_ensemble need for `count`
/// systems of `nx` × `ny`, with `base_len` base spheres in all.
fn needs(mode: Mode, (nx, ny): (u32, u32), count: u64, base_len: u64, slots: u64) -> Needs {
    let n = (nx * ny) as u64;
    let (invocations, wg_bytes) = match mode {
        // The state twice, the accumulators, a trail entry per row.
        Mode::Columns { workgroup } => (workgroup, 48 * n + 8 * ny as u64),
        // The state once.
        _ => (sphere_workgroup(n as u32), 16 * n),
    };
    let per_system = n * 16 * count;
    Needs {
        // reduce_ensemble: workgroups of 256 with 256 + 4 vec4 partials.
        invocations: invocations.max(256),
        workgroup_bytes: wg_bytes.max(16 * 260),
        storage_buffers: 12,
        storage: vec![
            ("state (16 B per sphere)", per_system),
            ("accumulators (32 B per sphere)", 2 * per_system),
            (
                "parameters",
                count * std::mem::size_of::<StepParams>() as u64,
            ),
            ("bases (8 B per base sphere)", base_len * 8),
            ("walls", BATCH_CAP as u64 * 4 * count),
            ("observables", (5 + nx + ny) as u64 * 16 * count),
            ("junction slots (8 B per slot)", slots * 8),
        ],
        workgroups: count,
        ..Default::default()
    }
}

/// The kernel for `count` systems of `nx` × `ny` on `ctx`: the column
/// walker on software adapters where it fits (unless `per_sphere`), else an
/// invocation per sphere; an error naming the limit when neither fits.
pub(crate) fn small_mode(
    ctx: &GpuContext,
    (nx, ny): (u32, u32),
    count: u64,
    per_sphere: bool,
) -> Result<Mode> {
    let n = nx as u64 * ny as u64;
    let subject = format!(
        "{count} × {nx} × {ny} slider(s) in one workgroup each on {}",
        ctx.info.name
    );
    if n > WORKGROUP_CAP as u64 {
        return Err(Error::Gpu(format!(
            "{subject}: {n} spheres, above the {WORKGROUP_CAP} one workgroup holds"
        )));
    }
    let columns = Mode::Columns {
        workgroup: columns_workgroup(nx),
    };
    if !per_sphere
        && ctx.info.device_type == wgpu::DeviceType::Cpu
        && check(
            &ctx.limits,
            &subject,
            &needs(columns, (nx, ny), count, 0, 0),
        )
        .is_ok()
    {
        return Ok(columns);
    }
    let loops = Mode::Loop {
        workgroup: sphere_workgroup(n as u32),
    };
    check(&ctx.limits, &subject, &needs(loops, (nx, ny), count, 0, 0))?;
    Ok(loops)
}

/// The device buffers of an ensemble, in binding order.
struct Buffers {
    params: wgpu::Buffer,
    base: wgpu::Buffer,
    state: wgpu::Buffer,
    acc: wgpu::Buffer,
    obs: [wgpu::Buffer; 3],
    trail: wgpu::Buffer,
    walls: wgpu::Buffer,
    out: wgpu::Buffer,
    staging: wgpu::Buffer,
    state_staging: wgpu::Buffer,
    junctions: JunctionBuffers,
}

impl Buffers {
    fn new(
        dev: &wgpu::Device,
        params: &[StepParams],
        base: &[[f32; 2]],
        state: &[[f32; 4]],
        ny: u32,
        out_size: u64,
        junctions: JunctionBuffers,
    ) -> Self {
        let usage = wgpu::BufferUsages::STORAGE
            | wgpu::BufferUsages::COPY_DST
            | wgpu::BufferUsages::COPY_SRC;
        let mk = |label: &str, contents: &[u8]| init_buffer(dev, label, contents, usage);
        let count = params.len();
        let zeros = vec![[0f32; 4]; state.len()];
        let trail = vec![[f32::NEG_INFINITY, f32::INFINITY]; ny as usize * count];
        let bytes = std::mem::size_of_val(state) as u64;
        Buffers {
            params: mk("ensemble params", bytemuck::cast_slice(params)),
            base: mk("ensemble bases", bytemuck::cast_slice(base)),
            state: mk("ensemble state", bytemuck::cast_slice(state)),
            acc: mk("ensemble accumulators", &vec![0u8; state.len() * 32]),
            obs: [0, 1, 2].map(|k| {
                mk(
                    &format!("ensemble sample terms {k}"),
                    bytemuck::cast_slice(&zeros),
                )
            }),
            trail: mk("ensemble trail", bytemuck::cast_slice(&trail)),
            walls: mk(
                "ensemble walls",
                bytemuck::cast_slice(&vec![0f32; BATCH_CAP * count]),
            ),
            out: dev.create_buffer(&wgpu::BufferDescriptor {
                label: Some("ensemble observables"),
                size: out_size,
                usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
                mapped_at_creation: false,
            }),
            staging: staging_buffer(dev, "ensemble staging", out_size),
            state_staging: staging_buffer(dev, "ensemble state staging", bytes),
            junctions,
        }
    }

    fn bind_group(&self, dev: &wgpu::Device, layout: &wgpu::BindGroupLayout) -> wgpu::BindGroup {
        let bufs = [
            &self.params,
            &self.base,
            &self.state,
            &self.acc,
            &self.obs[0],
            &self.obs[1],
            &self.obs[2],
            &self.trail,
            &self.walls,
            &self.out,
            &self.junctions.slots,
            &self.junctions.stats,
        ];
        let entries: Vec<_> = bufs
            .iter()
            .enumerate()
            .map(|(b, buf)| whole(b as u32, buf))
            .collect();
        bind_group(dev, "ensemble bind group", layout, &entries)
    }
}

/// A batch of systems on one device.
pub struct Ensemble {
    ctx: Arc<GpuContext>,
    mode: Mode,
    params: Vec<StepParams>,
    frames: Vec<i64>,
    shifts: Vec<i64>,
    /// Whether a system's pending observation holds a sample: a batch may
    /// sample in one round and be observed in a later one.
    sampled: Vec<bool>,
    /// Each system's steps taken (the junctions' clock, MODEL §7).
    steps: Vec<u32>,
    nx: u32,
    ny: u32,
    bufs: Buffers,
    step_pipe: wgpu::ComputePipeline,
    reduce_pipe: wgpu::ComputePipeline,
    bind_group: wgpu::BindGroup,
}

impl Ensemble {
    /// Uploads the systems (all of the same X × Y, at most
    /// [`WORKGROUP_CAP`] spheres) at their states (frame 0).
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
        let size = (first.params.nx, first.params.ny);
        if systems.iter().any(|s| (s.params.nx, s.params.ny) != size) {
            return Err(Error::Gpu(
                "an ensemble's systems must all have the same X × Y".into(),
            ));
        }
        let mode = small_mode(&ctx, size, systems.len() as u64, per_sphere_loop)?;
        Self::with_mode(ctx, systems, states, mode)
    }

    /// An ensemble running `mode`'s kernel (from [`small_mode`]).
    pub(crate) fn with_mode(
        ctx: Arc<GpuContext>,
        systems: &[&System],
        states: &[Vec<ParticleState>],
        mode: Mode,
    ) -> Result<Self> {
        let (nx, ny) = (systems[0].params.nx, systems[0].params.ny);
        let jb = JunctionBuffers::new(&ctx, systems)?;
        let (params, base) = Self::parameters(systems, &jb);
        let state: Vec<[f32; 4]> = states.iter().flat_map(|s| super::to_f32(s)).collect();
        let count = systems.len();
        if state.len() != (nx * ny) as usize * count {
            return Err(Error::Gpu("one state per system is needed".into()));
        }
        let subject = format!(
            "an ensemble of {count} {nx} × {ny} sliders on {}",
            ctx.info.name
        );
        check(
            &ctx.limits,
            &subject,
            &needs(
                mode,
                (nx, ny),
                count as u64,
                base.len() as u64,
                systems.iter().map(|s| junctions::slots_of(s)).sum(),
            ),
        )?;
        let dev = &ctx.device;
        let out_size = (5 + nx + ny) as u64 * 16 * count as u64;
        let bufs = Buffers::new(dev, &params, &base, &state, ny, out_size, jb);
        let entries: Vec<_> = [
            true, true, false, false, false, false, false, false, true, false, false, false,
        ]
        .iter()
        .enumerate()
        .map(|(b, &read_only)| storage_entry(b as u32, read_only))
        .collect();
        let layout = bind_layout(dev, "ensemble layout", &entries);
        let bind_group = bufs.bind_group(dev, &layout);
        let adhesion = bufs.junctions.pipeline_constants();
        let (step_pipe, reduce_pipe) =
            Self::pipelines(dev, &layout, mode, (nx, ny), &params, adhesion);
        Ok(Ensemble {
            frames: vec![0; count],
            shifts: vec![0; count],
            sampled: vec![false; count],
            steps: vec![0; count],
            mode,
            params,
            nx,
            ny,
            bufs,
            step_pipe,
            reduce_pipe,
            bind_group,
            ctx,
        })
    }

    /// Each system's StepParams (its base at its offset in the one base
    /// buffer, its junctions at theirs in `jb`) and that buffer's contents.
    fn parameters(systems: &[&System], jb: &JunctionBuffers) -> (Vec<StepParams>, Vec<[f32; 2]>) {
        let mut params = Vec::with_capacity(systems.len());
        let mut base: Vec<[f32; 2]> = Vec::new();
        for (s, &(slot_start, stats_start)) in systems.iter().zip(&jb.starts) {
            let start = base.len() as u32;
            base.extend(s.base.table(|x| x as f32));
            let origin = (start as i64 - s.base.j_min) as i32;
            let mut p = StepParams::from_params(&s.params, s.base.len() as u32, origin);
            p.base_start = start;
            (p.slot_start, p.stats_start) = (slot_start, stats_start);
            params.push(p);
        }
        (params, base)
    }

    /// The step pipeline of `mode` and reduce_ensemble.
    fn pipelines(
        dev: &wgpu::Device,
        layout: &wgpu::BindGroupLayout,
        mode: Mode,
        (nx, ny): (u32, u32),
        params: &[StepParams],
        adhesion: [(&'static str, f64); 3],
    ) -> (wgpu::ComputePipeline, wgpu::ComputePipeline) {
        let n = (nx * ny) as f64;
        let walls = ("WALLS_CAP", BATCH_CAP as f64);
        let source = shaders::step_ensemble();
        let step = match mode {
            Mode::Columns { workgroup } => {
                let rest_contacts = params.iter().any(|p| p.all_rows != 0);
                let constants = [
                    ("WG", workgroup as f64),
                    ("CAP", n),
                    ("CAP2", 2.0 * n),
                    ("ROWS", ny as f64),
                    ("NX", nx as f64),
                    ("REST_CONTACTS", rest_contacts as u8 as f64),
                    walls,
                    adhesion[0],
                    adhesion[1],
                    adhesion[2],
                ];
                let src = shaders::step_ensemble_columns();
                compute_pipeline(
                    dev,
                    "step_ensemble_columns",
                    &src,
                    layout,
                    "step_ensemble_columns",
                    &constants,
                )
            }
            _ => {
                let constants = [
                    ("WG", sphere_workgroup(n as u32) as f64),
                    ("CAP", n),
                    walls,
                    adhesion[0],
                    adhesion[1],
                    adhesion[2],
                ];
                compute_pipeline(
                    dev,
                    "step_ensemble",
                    &source,
                    layout,
                    "step_ensemble",
                    &constants,
                )
            }
        };
        let reduce = compute_pipeline(
            dev,
            "reduce_ensemble",
            &source,
            layout,
            "reduce_ensemble",
            &[("CAP", n), walls],
        );
        (step, reduce)
    }

    /// The kernel the systems run.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// The frame of system `s` (x = frame + col + ux).
    pub fn frame(&self, s: usize) -> i64 {
        self.frames[s]
    }

    /// The systems' size (X, Y).
    pub fn size(&self) -> (u32, u32) {
        (self.nx, self.ny)
    }

    /// Replaces system `s`'s state by `state` in frame `frame` (a restart);
    /// a shift not yet applied on the device is dropped with the old state.
    pub fn set_state(&mut self, s: usize, state: &[[f32; 4]], frame: i64) {
        let n = (self.nx * self.ny) as u64;
        self.ctx.queue.write_buffer(
            &self.bufs.state,
            s as u64 * n * 16,
            bytemuck::cast_slice(state),
        );
        self.params[s].base_origin += (frame - self.frames[s]) as i32;
        self.frames[s] = frame;
        self.shifts[s] = 0;
    }

    /// Moves system `s`'s frame by `shift` columns, applied on the device at
    /// the start of the next round (the same ux −= shift as rebase.wgsl).
    pub fn rebase(&mut self, s: usize, shift: i64) {
        self.shifts[s] += shift;
        self.frames[s] += shift;
        self.params[s].base_origin += shift as i32;
    }

    /// Writes each system's parameters and walls for a round; whether any
    /// is observed.
    fn upload(&mut self, reqs: &[Option<EnsReq>]) -> bool {
        let q = &self.ctx.queue;
        let mut any_observe = false;
        for (s, r) in reqs.iter().enumerate() {
            let p = &mut self.params[s];
            p.shift = self.shifts[s] as f32;
            self.shifts[s] = 0;
            let (n_steps, sample, observe) = match r {
                Some(r) => {
                    self.sampled[s] |= r.sample;
                    // The kernel reads this system's first n_steps walls only.
                    let w: Vec<f32> = r.walls.iter().map(|&x| x as f32).collect();
                    if !w.is_empty() {
                        let at = (s * BATCH_CAP * 4) as u64;
                        q.write_buffer(&self.bufs.walls, at, bytemuck::cast_slice(&w));
                    }
                    (r.walls.len() as u32, r.sample, r.observe)
                }
                None => (0, false, false),
            };
            (p.n_steps, p.sample, p.observe) = (n_steps, sample as u32, observe as u32);
            p.step0 = self.steps[s];
            self.steps[s] = self.steps[s].wrapping_add(n_steps);
            any_observe |= observe;
        }
        q.write_buffer(&self.bufs.params, 0, bytemuck::cast_slice(&self.params));
        any_observe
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
        if let Some(r) = reqs.iter().flatten().find(|r| r.walls.len() > BATCH_CAP) {
            return Err(Error::Gpu(format!(
                "{} steps in one round, at most {BATCH_CAP}",
                r.walls.len()
            )));
        }
        let any_observe = self.upload(reqs);
        let observed: Vec<bool> = reqs.iter().map(|r| r.is_some_and(|r| r.observe)).collect();
        let adhesion = self.bufs.junctions.on();
        let stride = (5 + self.nx + self.ny) as usize;
        let size = (stride * count * 16) as u64;
        self.ctx.submit("ensemble round", |enc| {
            {
                let mut pass = super::compute_pass(enc, "ensemble round");
                pass.set_bind_group(0, &self.bind_group, &[]);
                pass.set_pipeline(&self.step_pipe);
                pass.dispatch_workgroups(count as u32, 1, 1);
                if any_observe {
                    pass.set_pipeline(&self.reduce_pipe);
                    pass.dispatch_workgroups(count as u32, 1, 1);
                }
            }
            if any_observe {
                enc.copy_buffer_to_buffer(&self.bufs.out, 0, &self.bufs.staging, 0, size);
                if adhesion {
                    self.bufs.junctions.encode_take(enc, &observed);
                }
            }
        });
        if !any_observe {
            return Ok(vec![None; count]);
        }
        let bytes = self.ctx.read_buffer(&self.bufs.staging, size)?;
        let counts = match adhesion {
            true => self.bufs.junctions.read(&self.ctx, &observed)?,
            false => vec![Default::default(); count],
        };
        let (nx, ny) = (self.nx as usize, self.ny as usize);
        Ok(reqs
            .iter()
            .enumerate()
            .map(|(s, r)| {
                r.as_ref().filter(|r| r.observe)?;
                let o = &bytes[s * stride * 16..(s + 1) * stride * 16];
                let trail: Vec<[f32; 4]> = bytemuck::pod_collect_to_vec(&o[(5 + nx) * 16..]);
                let trail: Vec<[f32; 2]> = trail.iter().take(ny).map(|t| [t[0], t[1]]).collect();
                let sampled = std::mem::take(&mut self.sampled[s]);
                let row0: Vec<[f32; 4]> = bytemuck::pod_collect_to_vec(&o[80..(5 + nx) * 16]);
                let mut obs = observation(&o[..80], &row0, &trail, sampled);
                obs.flush.junctions = counts[s];
                Some(obs)
            })
            .collect())
    }

    /// The f32 state of system `s` in its current frame (a shift not yet
    /// applied on the device is applied here, with the same subtraction).
    pub fn state_f32(&self, s: usize) -> Result<Vec<[f32; 4]>> {
        let n = (self.nx * self.ny) as usize;
        let size = self.bufs.state_staging.size();
        self.ctx.submit("ensemble state", |enc| {
            enc.copy_buffer_to_buffer(&self.bufs.state, 0, &self.bufs.state_staging, 0, size);
        });
        let bytes = self.ctx.read_buffer(&self.bufs.state_staging, size)?;
        let all: &[[f32; 4]] = bytemuck::cast_slice(&bytes);
        let shift = self.shifts[s] as f32;
        Ok(all[s * n..(s + 1) * n]
            .iter()
            .map(|v| {
                if shift == 0.0 {
                    *v
                } else {
                    [v[0] - shift, v[1], v[2], v[3]]
                }
            })
            .collect())
    }

    /// System `s`'s junction slots and clock (the steps it has taken, MODEL
    /// §7): the state a restart needs besides [`Self::state_f32`].
    pub fn junctions(&self, s: usize) -> Result<(Vec<Slot>, u32)> {
        Ok((self.bufs.junctions.read_slots(&self.ctx, s)?, self.steps[s]))
    }

    /// Continues system `s` from junction slots and clock saved by
    /// [`Self::junctions`] (or the CPU twin's, which has the same layout).
    pub fn set_junctions(&mut self, s: usize, slots: &[Slot], step: u32) -> Result<()> {
        self.bufs.junctions.write_slots(&self.ctx, s, slots)?;
        self.steps[s] = step;
        Ok(())
    }

    /// Bytes of every buffer the ensemble holds on the device.
    pub fn device_bytes(&self) -> u64 {
        let b = &self.bufs;
        [
            &b.params,
            &b.base,
            &b.state,
            &b.acc,
            &b.obs[0],
            &b.obs[1],
            &b.obs[2],
            &b.trail,
            &b.walls,
            &b.out,
            &b.staging,
            &b.state_staging,
            &b.junctions.slots,
            &b.junctions.stats,
        ]
        .iter()
        .map(|x| x.size())
        .sum()
    }
}
