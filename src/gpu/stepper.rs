//! `GpuStepper`, one slider on the GPU, composed of the stages: a small
//! slider is an [`Ensemble`] of one (its whole batch in one workgroup), a
//! large one runs the per-step kernel (step.rs), the reduction (reduce.rs)
//! and the rebase (rebase.rs) over buffers created once (STYLE.md, wgpu
//! habits); per batch only the walls and the dispatches go to the device,
//! and only small observables come back.

use super::context::GpuContext;
use super::ensemble::{small_mode, EnsReq, Ensemble};
use super::junctions::JunctionBuffers;
use super::layout::{StepIndex, StepParams, Walls};
use super::rebase::RebaseStage;
use super::reduce::{observation, ReduceStage, ACC_BYTES, SUMS_BYTES};
use super::step::{self, StepBindings, StepStage, DEFAULT_STRIP_ROWS, MAX_STRIP_ROWS};
use super::{check, init_buffer, staging_buffer, Mode, Needs, BATCH_CAP};
use crate::error::{Error, Result};
use crate::model::{ParticleState, System};
use crate::stepper::Slot;
use crate::stepper::{Observation, Snapshot, Stepper};
use std::sync::Arc;

/// Options of the GPU stepper.
#[derive(Debug, Clone, Copy, Default)]
pub struct GpuOptions {
    /// Use a dispatch per step even where the slider fits one workgroup.
    pub force_per_step: bool,
    /// Columns per step.wgsl invocation; `None` picks [`step::default_strip`].
    pub strip: Option<u32>,
    /// Rows per step.wgsl invocation above row 0, 1 ..= [`MAX_STRIP_ROWS`];
    /// `None` picks [`DEFAULT_STRIP_ROWS`].
    pub rows: Option<u32>,
    /// Keep small sliders on an invocation per sphere even on software
    /// adapters, which otherwise take [`Mode::Columns`].
    pub per_sphere_loop: bool,
}

/// The GPU stepper (f32).
pub struct GpuStepper {
    ctx: Arc<GpuContext>,
    mode: Mode,
    inner: Inner,
}

enum Inner {
    /// An ensemble of one; the last batch of an advance waits for the
    /// observation that follows it, so that both go in one round.
    Small {
        ens: Box<Ensemble>,
        pending: Option<(Vec<f64>, bool)>,
    },
    PerStep(Box<PerStep>),
}

impl GpuStepper {
    /// Uploads a system at a given state (frame 0) and builds every pipeline.
    /// Fails with a message naming the device limit when the system does not fit.
    pub fn new(
        ctx: Arc<GpuContext>,
        system: &System,
        state: &[ParticleState],
        opts: GpuOptions,
    ) -> Result<Self> {
        let size = (system.params.nx, system.params.ny);
        if !opts.force_per_step {
            if let Ok(mode) = small_mode(&ctx, size, 1, opts.per_sphere_loop) {
                let ens = Ensemble::with_mode(ctx.clone(), &[system], &[state.to_vec()], mode)?;
                return Ok(GpuStepper {
                    ctx,
                    mode,
                    inner: Inner::Small {
                        ens: Box::new(ens),
                        pending: None,
                    },
                });
            }
        }
        let strip = opts
            .strip
            .unwrap_or_else(|| step::default_strip(ctx.info.device_type));
        let rows = opts.rows.unwrap_or(DEFAULT_STRIP_ROWS);
        if strip == 0 || !(1..=MAX_STRIP_ROWS).contains(&rows) {
            return Err(Error::Gpu(format!(
                "strips of {strip} columns × {rows} rows: a strip has ≥ 1 column and 1 ..= {MAX_STRIP_ROWS} rows"
            )));
        }
        let ps = PerStep::new(&ctx, system, state, (strip, rows))?;
        Ok(GpuStepper {
            ctx,
            mode: Mode::PerStep { strip, rows },
            inner: Inner::PerStep(Box::new(ps)),
        })
    }

    /// The kernel this stepper runs.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// Bytes of every buffer this stepper holds on the device (state,
    /// accumulators, sample terms, reduction scratch, read-back staging).
    pub fn device_bytes(&self) -> u64 {
        match &self.inner {
            Inner::Small { ens, .. } => ens.device_bytes(),
            Inner::PerStep(ps) => ps.device_bytes,
        }
    }

    /// The raw f32 state.
    pub fn state_f32(&mut self) -> Result<Vec<[f32; 4]>> {
        self.flush()?;
        match &mut self.inner {
            Inner::Small { ens, .. } => ens.state_f32(0),
            Inner::PerStep(ps) => ps.state_f32(&self.ctx),
        }
    }

    /// The junction slots and clock (MODEL §7), laid out as the CPU twin's
    /// `Junctions::slots` and `Junctions::step`: with the state, what a
    /// restart needs.
    pub fn junctions(&mut self) -> Result<(Vec<Slot>, u32)> {
        self.flush()?;
        match &mut self.inner {
            Inner::Small { ens, .. } => ens.junctions(0),
            Inner::PerStep(ps) => Ok((ps.bufs.junctions.read_slots(&self.ctx, 0)?, ps.step)),
        }
    }

    /// Continues from junction slots and a clock saved by
    /// [`Self::junctions`] or by the CPU twin (a restart).
    pub fn set_junctions(&mut self, slots: &[Slot], step: u32) -> Result<()> {
        self.flush()?;
        match &mut self.inner {
            Inner::Small { ens, .. } => ens.set_junctions(0, slots, step),
            Inner::PerStep(ps) => {
                ps.bufs.junctions.write_slots(&self.ctx, 0, slots)?;
                ps.step = step;
                Ok(())
            }
        }
    }

    /// Runs a small slider's waiting batch without observing it.
    fn flush(&mut self) -> Result<()> {
        if let Inner::Small { ens, pending } = &mut self.inner {
            if let Some((walls, sample)) = pending.take() {
                let req = EnsReq {
                    walls: &walls,
                    sample,
                    observe: false,
                };
                ens.round(&[Some(req)])?;
            }
        }
        Ok(())
    }
}

impl Stepper for GpuStepper {
    /// The adapter and the kernel: each kernel sums in its own order.
    fn identity(&self) -> String {
        self.describe()
    }

    fn describe(&self) -> String {
        format!(
            "gpu: {} [{}]",
            self.ctx.describe(),
            match self.mode {
                Mode::Loop { workgroup } => format!("one-workgroup loop, {workgroup} invocations"),
                Mode::Columns { workgroup } => {
                    format!("one-workgroup loop, {workgroup} invocations walking columns")
                }
                Mode::PerStep { strip, rows } => {
                    let s = if rows == 1 { "" } else { "s" };
                    format!("a dispatch per step, strips of {strip} columns × {rows} row{s}")
                }
            }
        )
    }

    fn sync(&mut self) -> Result<()> {
        self.ctx.wait()
    }

    fn advance(&mut self, walls: &[f64], sample: bool) -> Result<()> {
        self.flush()?;
        match &mut self.inner {
            Inner::PerStep(ps) => ps.advance(&self.ctx, walls, sample),
            Inner::Small { ens, pending } => {
                let chunks: Vec<&[f64]> = walls.chunks(BATCH_CAP).collect();
                for (c, chunk) in chunks.iter().enumerate() {
                    let first = sample && c == 0;
                    if c + 1 == chunks.len() {
                        *pending = Some((chunk.to_vec(), first));
                    } else {
                        let req = EnsReq {
                            walls: chunk,
                            sample: first,
                            observe: false,
                        };
                        ens.round(&[Some(req)])?;
                    }
                }
                Ok(())
            }
        }
    }

    fn observe(&mut self, with_sample: bool) -> Result<Observation> {
        match &mut self.inner {
            Inner::PerStep(ps) => ps.observe(&self.ctx, with_sample),
            Inner::Small { ens, pending } => {
                let (walls, sample) = pending.take().unwrap_or_default();
                let req = EnsReq {
                    walls: &walls,
                    sample,
                    observe: true,
                };
                let mut o = ens
                    .round(&[Some(req)])?
                    .pop()
                    .flatten()
                    .ok_or_else(|| Error::Gpu("the ensemble returned no observation".into()))?;
                if !with_sample {
                    o.sample = None;
                }
                Ok(o)
            }
        }
    }

    fn read_state(&mut self) -> Result<Vec<ParticleState>> {
        Ok(self
            .state_f32()?
            .iter()
            .map(|s| [s[0] as f64, s[1] as f64, s[2] as f64, s[3] as f64])
            .collect())
    }

    fn rebase(&mut self, shift: i64) -> Result<()> {
        self.flush()?;
        match &mut self.inner {
            Inner::Small { ens, .. } => ens.rebase(0, shift),
            Inner::PerStep(ps) => ps.rebase(&self.ctx, shift),
        }
        Ok(())
    }

    fn frame(&self) -> i64 {
        match &self.inner {
            Inner::Small { ens, .. } => ens.frame(0),
            Inner::PerStep(ps) => ps.frame,
        }
    }
    fn snapshot(&mut self) -> Result<Snapshot> {
        let (slots, step) = self.junctions()?;
        Ok(Snapshot {
            frame: self.frame(),
            state: self.read_state()?,
            junctions: (!slots.is_empty()).then_some((slots, step)),
            threads: None,
        })
    }

    fn restore(&mut self, s: &Snapshot, _steps: u64) -> Result<()> {
        self.flush()?;
        let (slots, _) = self.junctions()?;
        let (nx, ny) = match &self.inner {
            Inner::Small { ens, .. } => ens.size(),
            Inner::PerStep(ps) => (ps.p.nx, ps.p.ny),
        };
        s.check_fits(nx as usize * ny as usize, slots.len())?;
        let state = super::to_f32(&s.state);
        match &mut self.inner {
            Inner::Small { ens, .. } => ens.set_state(0, &state, s.frame),
            Inner::PerStep(ps) => ps.set_state(&self.ctx, &state, s.frame),
        }
        if let Some((slots, step)) = &s.junctions {
            self.set_junctions(slots, *step)?;
        }
        Ok(())
    }
}

/// The device buffers of a large slider, created once.
struct Buffers {
    params: wgpu::Buffer,
    walls: wgpu::Buffer,
    index: wgpu::Buffer,
    base: wgpu::Buffer,
    state: [wgpu::Buffer; 2],
    acc: wgpu::Buffer,
    obs: [wgpu::Buffer; 3],
    trail: wgpu::Buffer,
    trail_init: wgpu::Buffer,
    staging: wgpu::Buffer,
    state_staging: wgpu::Buffer,
    junctions: JunctionBuffers,
}

impl Buffers {
    fn new(
        ctx: &GpuContext,
        system: &System,
        state: &[ParticleState],
        p: &StepParams,
        n_acc: u64,
        index_stride: u64,
    ) -> Result<Self> {
        let dev = &ctx.device;
        let (nx, ny, n) = (p.nx as u64, p.ny as u64, p.n as usize);
        let rw = wgpu::BufferUsages::STORAGE
            | wgpu::BufferUsages::COPY_SRC
            | wgpu::BufferUsages::COPY_DST;
        let uniform = wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST;
        let st = super::to_f32(state);
        let zeros = vec![[0f32; 4]; n];
        let trail = vec![[f32::NEG_INFINITY, f32::INFINITY]; ny as usize];
        // One step index per step at the uniform-offset stride.
        let mut index = vec![0u8; (index_stride * BATCH_CAP as u64) as usize];
        for k in 0..BATCH_CAP {
            let e = StepIndex {
                k: k as u32,
                pad0: 0,
                pad1: 0,
                pad2: 0,
            };
            let o = k * index_stride as usize;
            index[o..o + 16].copy_from_slice(bytemuck::bytes_of(&e));
        }
        let mk = |label: &str, bytes: &[u8], usage| init_buffer(dev, label, bytes, usage);
        Ok(Buffers {
            params: mk("step params", bytemuck::bytes_of(p), uniform),
            walls: mk(
                "piston walls",
                bytemuck::bytes_of(&Walls {
                    w: [0.0; BATCH_CAP],
                }),
                uniform,
            ),
            index: mk("step index", &index, wgpu::BufferUsages::UNIFORM),
            base: mk(
                "base",
                bytemuck::cast_slice(&system.base.table(|x| x as f32)),
                wgpu::BufferUsages::STORAGE,
            ),
            state: ["state A", "state B"].map(|l| mk(l, bytemuck::cast_slice(&st), rw)),
            acc: mk(
                "accumulators",
                &vec![0u8; n_acc as usize * ACC_BYTES as usize],
                rw,
            ),
            obs: [0, 1, 2].map(|k| {
                mk(
                    &format!("sample terms {k}"),
                    bytemuck::cast_slice(&zeros),
                    wgpu::BufferUsages::STORAGE,
                )
            }),
            trail: mk("trail extremes", bytemuck::cast_slice(&trail), rw),
            trail_init: mk(
                "trail reset",
                bytemuck::cast_slice(&trail),
                wgpu::BufferUsages::COPY_SRC,
            ),
            staging: staging_buffer(
                dev,
                "observables staging",
                SUMS_BYTES + nx * ACC_BYTES + ny * 8,
            ),
            state_staging: staging_buffer(dev, "state staging", n as u64 * 16),
            junctions: JunctionBuffers::new(ctx, &[system])?,
        })
    }

    fn bytes(&self) -> u64 {
        let mut all = vec![
            &self.params,
            &self.walls,
            &self.index,
            &self.base,
            &self.acc,
            &self.trail,
        ];
        all.extend(self.state.iter().chain(&self.obs));
        all.extend([&self.trail_init, &self.staging, &self.state_staging]);
        all.extend([&self.junctions.slots, &self.junctions.stats]);
        all.iter().map(|b| b.size()).sum()
    }
}

/// A large slider: a dispatch per step, the pairwise reduction, the rebase.
struct PerStep {
    p: StepParams,
    frame: i64,
    /// Which state buffer holds the current state.
    cur: usize,
    bufs: Buffers,
    /// Steps taken (the junctions' clock, MODEL §7).
    step: u32,
    step_stage: StepStage,
    reduce: ReduceStage,
    rebase: RebaseStage,
    device_bytes: u64,
}

impl PerStep {
    fn new(
        ctx: &GpuContext,
        system: &System,
        state: &[ParticleState],
        (strip, rows): (u32, u32),
    ) -> Result<Self> {
        let (nx, ny, n) = (
            system.params.nx as u64,
            system.params.ny as u64,
            system.params.n_particles(),
        );
        let base_len = system.base.len() as u64;
        let n_acc = step::acc_len(nx, ny, strip, rows);
        let subject = format!("{nx} × {ny} slider on {}", ctx.info.name);
        let lim = &ctx.limits;
        let max_dim = lim.max_compute_workgroups_per_dimension;
        let mut needs = Needs {
            storage: vec![
                ("state (16 B per sphere)", n * 16),
                ("base (8 B per base sphere)", base_len * 8),
            ],
            ..Needs::default()
        };
        for part in [
            step::needs(nx, ny, strip, rows),
            super::reduce::needs(n, max_dim),
            super::rebase::needs(n, max_dim),
        ] {
            needs = max_needs(needs, part);
        }
        needs.storage.push((
            "junction slots (8 B per slot)",
            super::junctions::slots_of(system) * 8,
        ));
        check(lim, &subject, &needs)?;
        let p = StepParams::from_params(&system.params, base_len as u32, -system.base.j_min as i32);
        let stride = lim.min_uniform_buffer_offset_alignment.max(32) as u64;
        let bufs = Buffers::new(ctx, system, state, &p, n_acc, stride)?;
        let bindings = StepBindings {
            params: &bufs.params,
            base: &bufs.base,
            state: &bufs.state,
            acc: &bufs.acc,
            obs: &bufs.obs,
            trail: &bufs.trail,
            walls: &bufs.walls,
            index: &bufs.index,
            junctions: &bufs.junctions,
        };
        let step_stage = StepStage::new(
            ctx,
            &bindings,
            (nx, ny),
            (strip, rows),
            p.all_rows != 0,
            stride,
        );
        let reduce = ReduceStage::new(ctx, &bufs.obs, &bufs.acc, (n, n_acc), stride);
        let rebase = RebaseStage::new(ctx, &bufs.state, n);
        let device_bytes = bufs.bytes() + reduce.bytes() + rebase.bytes();
        Ok(PerStep {
            p,
            frame: 0,
            cur: 0,
            bufs,
            step: 0,
            step_stage,
            reduce,
            rebase,
            device_bytes,
        })
    }

    fn advance(&mut self, ctx: &GpuContext, walls: &[f64], sample: bool) -> Result<()> {
        for (c, chunk) in walls.chunks(BATCH_CAP).enumerate() {
            // Only this batch's walls; the kernel reads no further.
            let w: Vec<f32> = chunk.iter().map(|&x| x as f32).collect();
            ctx.queue
                .write_buffer(&self.bufs.walls, 0, bytemuck::cast_slice(&w));
            if self.bufs.junctions.on() {
                self.p.step0 = self.step;
                ctx.queue
                    .write_buffer(&self.bufs.params, 0, bytemuck::bytes_of(&self.p));
            }
            self.step = self.step.wrapping_add(chunk.len() as u32);
            let first_sample = sample && c == 0;
            let mut cur = self.cur;
            ctx.submit("steps", |enc| {
                let mut pass = super::compute_pass(enc, "steps");
                for k in 0..chunk.len() {
                    self.step_stage
                        .encode(&mut pass, k, cur, first_sample && k == 0);
                    cur ^= 1;
                }
            });
            self.cur = cur;
        }
        Ok(())
    }

    fn observe(&mut self, ctx: &GpuContext, with_sample: bool) -> Result<Observation> {
        let (nx, ny) = (self.p.nx as u64, self.p.ny as u64);
        let b = &self.bufs;
        ctx.submit("observe", |enc| {
            self.reduce.encode(enc, with_sample, &b.staging);
            let row0 = nx * ACC_BYTES;
            enc.copy_buffer_to_buffer(&b.acc, 0, &b.staging, SUMS_BYTES, row0);
            enc.copy_buffer_to_buffer(&b.trail, 0, &b.staging, SUMS_BYTES + row0, ny * 8);
            enc.clear_buffer(&b.acc, 0, None);
            enc.copy_buffer_to_buffer(&b.trail_init, 0, &b.trail, 0, ny * 8);
            if b.junctions.on() {
                b.junctions.encode_take(enc, &[true]);
            }
        });
        let bytes = ctx.read_buffer(&b.staging, SUMS_BYTES + nx * ACC_BYTES + ny * 8)?;
        let (sums, rest) = bytes.split_at(SUMS_BYTES as usize);
        let (row0, trail) = rest.split_at((nx * ACC_BYTES) as usize);
        let trail: Vec<[f32; 2]> = bytemuck::pod_collect_to_vec(trail);
        // Each AccTerms is two vec4: keep the first, the work terms.
        let row0: Vec<[f32; 4]> = bytemuck::pod_collect_to_vec::<_, [[f32; 4]; 2]>(row0)
            .into_iter()
            .map(|[work, _]| work)
            .collect();
        // Without a sample only the accumulators were reduced (slots 0, 1).
        let mut all = [0u8; SUMS_BYTES as usize];
        if with_sample {
            all.copy_from_slice(sums);
        } else {
            all[48..].copy_from_slice(&sums[..32]);
        }
        let mut o = observation(&all, &row0, &trail, with_sample);
        if b.junctions.on() {
            o.flush.junctions = b.junctions.read(ctx, &[true])?.swap_remove(0);
        }
        Ok(o)
    }

    fn state_f32(&self, ctx: &GpuContext) -> Result<Vec<[f32; 4]>> {
        let size = self.p.n as u64 * 16;
        ctx.submit("read state", |enc| {
            enc.copy_buffer_to_buffer(
                &self.bufs.state[self.cur],
                0,
                &self.bufs.state_staging,
                0,
                size,
            );
        });
        let bytes = ctx.read_buffer(&self.bufs.state_staging, size)?;
        Ok(bytemuck::cast_slice(&bytes).to_vec())
    }

    /// Replaces the state by `state` in frame `frame` (a restart).
    fn set_state(&mut self, ctx: &GpuContext, state: &[[f32; 4]], frame: i64) {
        ctx.queue
            .write_buffer(&self.bufs.state[self.cur], 0, bytemuck::cast_slice(state));
        self.p.base_origin += (frame - self.frame) as i32;
        self.frame = frame;
        ctx.queue
            .write_buffer(&self.bufs.params, 0, bytemuck::bytes_of(&self.p));
    }

    fn rebase(&mut self, ctx: &GpuContext, shift: i64) {
        self.rebase.run(ctx, self.cur, shift);
        self.frame += shift;
        self.p.base_origin += shift as i32;
        ctx.queue
            .write_buffer(&self.bufs.params, 0, bytemuck::bytes_of(&self.p));
    }
}

/// The needs of two stages that run on one device: the larger of each.
fn max_needs(mut a: Needs, b: Needs) -> Needs {
    a.invocations = a.invocations.max(b.invocations);
    a.workgroup_bytes = a.workgroup_bytes.max(b.workgroup_bytes);
    a.storage_buffers = a.storage_buffers.max(b.storage_buffers);
    a.uniform_buffers = a.uniform_buffers.max(b.uniform_buffers);
    a.dynamic_uniforms = a.dynamic_uniforms.max(b.dynamic_uniforms);
    a.workgroups = a.workgroups.max(b.workgroups);
    a.storage.extend(b.storage);
    a.uniform.extend(b.uniform);
    a
}
