//! `GpuStepper`: long-lived buffers, pipelines and bind groups created once;
//! per batch only a parameter write and the dispatches; only small
//! observables are read back (STYLE.md, wgpu habits).

use super::context::GpuContext;
use super::layout::{RebaseParams, ReduceParams, StepIndex, StepParams, Walls, MAX_BATCH};
use super::shaders;
use super::{
    check_storage, columns_constants, columns_fit, columns_workgroup, compute_pipeline, sized,
    staging_buffer, storage_entry, uniform_entry, whole,
};
use crate::error::{Error, Result};
use crate::model::{ParticleState, System};
use crate::stepper::{Flush, Observation, Sample, Stepper};
use std::sync::Arc;
use wgpu::util::DeviceExt;

/// How the step loop runs on the device.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// The whole batch inside one workgroup (sliders of ≤ 1024 spheres),
    /// an invocation per sphere (step_loop.wgsl).
    Loop { workgroup: u32 },
    /// The whole batch inside one workgroup, an invocation per column
    /// walking it upwards (step_columns.wgsl; software adapters, sliders
    /// whose state fits the workgroup memory three times over).
    Columns { workgroup: u32 },
    /// A dispatch per step for row 0 and one for the rows above it, one
    /// invocation per strip of `strip` columns × `rows` rows (row 0's pass:
    /// × 1 row).
    PerStep { strip: u32, rows: u32 },
}

/// Options of the GPU stepper.
#[derive(Debug, Clone, Copy, Default)]
pub struct GpuOptions {
    /// Use a dispatch per step even where the slider fits one workgroup.
    pub force_per_step: bool,
    /// Columns per step.wgsl invocation; `None` picks [`default_strip`].
    pub strip: Option<u32>,
    /// Rows per step.wgsl invocation above row 0, 1 ..= [`MAX_STRIP_ROWS`];
    /// `None` picks [`DEFAULT_STRIP_ROWS`].
    pub rows: Option<u32>,
    /// Keep small sliders on step_loop.wgsl (an invocation per sphere) even
    /// on software adapters, which otherwise take [`Mode::Columns`].
    pub per_sphere_loop: bool,
}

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

/// The most rows a step.wgsl invocation holds (its MAX_ROWS).
pub const MAX_STRIP_ROWS: u32 = 4;

/// Entries of the accumulator buffer the per-step kernel uses for an
/// `nx` × `ny` slider: one per sphere of row 0, then one per strip of
/// `strip` × `rows` spheres above it (step.wgsl).
pub fn acc_len(nx: u64, ny: u64, strip: u32, rows: u32) -> u64 {
    nx + nx.div_ceil(strip as u64) * (ny - 1).div_ceil(rows as u64)
}

/// One dispatch of a step: the pipeline for steps that sample and the one
/// for steps that do not (the same for the loop kernels, which take the
/// sample flag from P), and the grid.
struct StepPass {
    plain: wgpu::ComputePipeline,
    sampling: wgpu::ComputePipeline,
    grid: (u32, u32),
}

/// Where the final value of one reduction lands.
#[derive(Debug, Clone, Copy)]
struct ReduceStep {
    bind_group: usize,
    param_entry: u32,
    groups: (u32, u32),
}

struct ReducePlan {
    steps: Vec<ReduceStep>,
    /// (scratch buffer, element) of each segment's sum.
    finals: Vec<(usize, u32)>,
}

const LOOP_MAX: u32 = 1024;

/// Workgroups for `invocations` at `wg` per group: 1-D up to the limit,
/// then 2-D (x = the limit).
fn grid(invocations: u64, wg: u64, max_dim: u32, what: &str) -> Result<(u32, u32)> {
    let groups = invocations.div_ceil(wg).max(1);
    if groups <= max_dim as u64 {
        return Ok((groups as u32, 1));
    }
    let y = groups.div_ceil(max_dim as u64);
    if y > max_dim as u64 {
        return Err(Error::Gpu(format!(
            "{what}: {groups} workgroups exceed max_compute_workgroups_per_dimension² = {}²",
            max_dim
        )));
    }
    Ok((max_dim, y as u32))
}

/// An observation from the device's sums `[obs0, obs1, obs2, acc]`, the
/// bottom row's accumulators and the per-row trail extremes (max, min).
pub(crate) fn observation(
    sums: &[[f32; 4]; 4],
    row0: &[[f32; 4]],
    trail: impl Iterator<Item = (f32, f32)>,
    with_sample: bool,
) -> Observation {
    let v = |slot: usize, c: usize| sums[slot][c] as f64;
    let sample = with_sample.then(|| Sample {
        base_fx: v(0, 0),
        base_fy: v(0, 1),
        piston_f: v(0, 2),
        junctions: v(0, 3),
        kinetic: v(1, 0),
        lattice: v(1, 1),
        contact: v(1, 2),
        gravity: v(1, 3),
        sum_ux: v(2, 0),
        sum_vx: v(2, 1),
        bottom_in_contact: v(2, 2),
    });
    let (mut tmax, mut tmin) = (f64::NEG_INFINITY, f64::INFINITY);
    for (hi, lo) in trail {
        tmax = tmax.max(hi as f64);
        tmin = tmin.min(lo as f64);
    }
    Observation {
        sample,
        flush: Flush {
            piston_work: v(3, 0),
            dissipation: v(3, 1),
            bottom_work: row0.iter().map(|a| a[2] as f64).collect(),
            bottom_dx: row0.iter().map(|a| a[3] as f64).collect(),
            trail_max: tmax,
            trail_min: tmin,
        },
    }
}

/// The GPU stepper (f32).
pub struct GpuStepper {
    ctx: Arc<GpuContext>,
    p: StepParams,
    mode: Mode,
    frame: i64,
    cur: usize,
    index_stride: u64,
    params_buf: wgpu::Buffer,
    walls_buf: wgpu::Buffer,
    state: [wgpu::Buffer; 2],
    acc: wgpu::Buffer,
    trail: wgpu::Buffer,
    trail_init: wgpu::Buffer,
    scratch: [wgpu::Buffer; 2],
    staging: wgpu::Buffer,
    state_staging: wgpu::Buffer,
    rebase_buf: wgpu::Buffer,
    /// The step kernel's passes, in dispatch order.
    step_passes: Vec<StepPass>,
    step_bg: [wgpu::BindGroup; 2],
    reduce_pipe: wgpu::ComputePipeline,
    reduce_bgs: Vec<wgpu::BindGroup>,
    reduce_stride: u64,
    plan_full: ReducePlan,
    plan_acc: ReducePlan,
    rebase_pipe: wgpu::ComputePipeline,
    rebase_bg: [wgpu::BindGroup; 2],
    rebase_grid: (u32, u32),
    device_bytes: u64,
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
        let p_host = &system.params;
        let n = p_host.n_particles();
        let (nx, ny) = (p_host.nx as u64, p_host.ny as u64);
        let lim = &ctx.limits;
        let dev = &ctx.device;
        let bytes_state = n * 16;
        let base_len = system.base.len() as u64;
        let subject = format!("{nx} × {ny} slider on {}", ctx.info.name);
        check_storage(lim, &subject, "state (16 B per sphere)", bytes_state)?;
        check_storage(lim, &subject, "base (8 B per base sphere)", base_len * 8)?;
        if lim.max_storage_buffers_per_shader_stage < 8 {
            return Err(Error::Gpu(format!(
                "{}: max_storage_buffers_per_shader_stage = {} < 8 needed by the step kernel",
                ctx.info.name, lim.max_storage_buffers_per_shader_stage
            )));
        }
        let max_dim = lim.max_compute_workgroups_per_dimension;
        let strip = opts
            .strip
            .unwrap_or_else(|| default_strip(ctx.info.device_type));
        if strip == 0 {
            return Err(Error::Gpu("GpuOptions::strip must be ≥ 1 column".into()));
        }
        let rows = opts.rows.unwrap_or(DEFAULT_STRIP_ROWS);
        if !(1..=MAX_STRIP_ROWS).contains(&rows) {
            return Err(Error::Gpu(format!(
                "GpuOptions::rows = {rows}: must be 1 ..= {MAX_STRIP_ROWS} rows"
            )));
        }
        // step.wgsl: x = strip of `strip` columns in workgroups of 64,
        // y = band of `rows` rows above row 0.
        let step_grid = (
            nx.div_ceil(strip as u64).div_ceil(64) as u32,
            (ny - 1).div_ceil(rows as u64).max(1) as u32,
        );
        if step_grid.0 > max_dim || step_grid.1 > max_dim {
            return Err(Error::Gpu(format!(
                "{} × {} slider on {}: the step kernel needs {} × {} workgroups, above max_compute_workgroups_per_dimension = {max_dim}",
                nx, ny, ctx.info.name, step_grid.0, step_grid.1
            )));
        }
        let mode = if !opts.force_per_step
            && !opts.per_sphere_loop
            && ctx.info.device_type == wgpu::DeviceType::Cpu
            && n <= LOOP_MAX as u64
            && columns_fit(lim, nx as u32, ny as u32)
        {
            Mode::Columns {
                workgroup: columns_workgroup(nx as u32),
            }
        } else if !opts.force_per_step
            && n <= LOOP_MAX as u64
            && n <= lim.max_compute_invocations_per_workgroup as u64
            && lim.max_compute_workgroup_storage_size >= 16 * LOOP_MAX
        {
            let wg = (n as u32).next_power_of_two().clamp(32, LOOP_MAX);
            if wg <= lim.max_compute_workgroup_size_x
                && wg <= lim.max_compute_invocations_per_workgroup
            {
                Mode::Loop { workgroup: wg }
            } else {
                Mode::PerStep { strip, rows }
            }
        } else {
            Mode::PerStep { strip, rows }
        };
        // Accumulator entries the flush sums (all n for the loop kernels).
        let n_acc = match mode {
            Mode::PerStep { strip, rows } => acc_len(nx, ny, strip, rows),
            _ => n,
        };

        let base_origin = -system.base.j_min;
        let p = StepParams::from_params(p_host, base_len as u32, base_origin as i32);

        let usage_state = wgpu::BufferUsages::STORAGE
            | wgpu::BufferUsages::COPY_SRC
            | wgpu::BufferUsages::COPY_DST;
        let st32: Vec<[f32; 4]> = state
            .iter()
            .map(|s| [s[0] as f32, s[1] as f32, s[2] as f32, s[3] as f32])
            .collect();
        let mk = |label: &str, contents: &[u8], usage| {
            dev.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(label),
                contents,
                usage,
            })
        };
        let state_bufs = [
            mk("state A", bytemuck::cast_slice(&st32), usage_state),
            mk("state B", bytemuck::cast_slice(&st32), usage_state),
        ];
        let base32: Vec<[f32; 2]> = system
            .base
            .dx
            .iter()
            .zip(&system.base.z)
            .map(|(&a, &b)| [a as f32, b as f32])
            .collect();
        let base_buf = mk(
            "base",
            bytemuck::cast_slice(&base32),
            wgpu::BufferUsages::STORAGE,
        );
        let zeros = vec![[0f32; 4]; n as usize];
        let acc = mk(
            "accumulators",
            bytemuck::cast_slice(&zeros[..n_acc as usize]),
            usage_state,
        );
        let obs: Vec<wgpu::Buffer> = (0..3)
            .map(|k| {
                mk(
                    &format!("sample terms {k}"),
                    bytemuck::cast_slice(&zeros),
                    wgpu::BufferUsages::STORAGE,
                )
            })
            .collect();
        drop(zeros);
        let trail_vals = vec![[f32::NEG_INFINITY, f32::INFINITY]; ny as usize];
        let trail = mk(
            "trail extremes",
            bytemuck::cast_slice(&trail_vals),
            usage_state,
        );
        let trail_init = mk(
            "trail reset",
            bytemuck::cast_slice(&trail_vals),
            wgpu::BufferUsages::COPY_SRC,
        );
        let params_buf = mk(
            "step params",
            bytemuck::bytes_of(&p),
            wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        );
        let walls_buf = mk(
            "piston walls",
            bytemuck::bytes_of(&Walls {
                w: [0.0; MAX_BATCH],
            }),
            wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        );
        let align = lim.min_uniform_buffer_offset_alignment.max(16) as u64;
        let mut index_bytes = vec![0u8; (align * MAX_BATCH as u64) as usize];
        for k in 0..MAX_BATCH {
            let e = StepIndex {
                k: k as u32,
                pad0: 0,
                pad1: 0,
                pad2: 0,
            };
            let o = k * align as usize;
            index_bytes[o..o + 16].copy_from_slice(bytemuck::bytes_of(&e));
        }
        let index_buf = mk("step index", &index_bytes, wgpu::BufferUsages::UNIFORM);

        // Step kernels: one layout for both (step_loop leaves binding 10 alone).
        let step_layout = dev.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("step layout"),
            entries: &[
                uniform_entry(0, None),
                storage_entry(1, true),
                storage_entry(2, true),
                storage_entry(3, false),
                storage_entry(4, false),
                storage_entry(5, false),
                storage_entry(6, false),
                storage_entry(7, false),
                storage_entry(8, false),
                uniform_entry(9, None),
                uniform_entry(10, Some(16)),
            ],
        });
        let step_bg = [0usize, 1].map(|c| {
            dev.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some(if c == 0 { "step A→B" } else { "step B→A" }),
                layout: &step_layout,
                entries: &[
                    whole(0, &params_buf),
                    whole(1, &base_buf),
                    whole(2, &state_bufs[c]),
                    whole(3, &state_bufs[1 - c]),
                    whole(4, &acc),
                    whole(5, &obs[0]),
                    whole(6, &obs[1]),
                    whole(7, &obs[2]),
                    whole(8, &trail),
                    whole(9, &walls_buf),
                    sized(10, &index_buf, 16),
                ],
            })
        });
        let one = |pipe: wgpu::ComputePipeline| {
            vec![StepPass {
                plain: pipe.clone(),
                sampling: pipe,
                grid: (1, 1),
            }]
        };
        let step_passes = match mode {
            Mode::Loop { workgroup } => one(compute_pipeline(
                dev,
                "step_loop.wgsl",
                &shaders::step_loop(),
                &step_layout,
                "step_loop",
                &[("WG", workgroup as f64)],
            )),
            Mode::Columns { .. } => one(compute_pipeline(
                dev,
                "step_columns.wgsl",
                &shaders::step_columns(),
                &step_layout,
                "step_columns",
                &columns_constants(nx as u32, ny as u32, p.all_rows != 0),
            )),
            Mode::PerStep { strip, rows } => {
                // Row 0 with base contacts, then the rows above it, without
                // them unless every row meets the base; each with and
                // without the sample terms. On software adapters code costs
                // every sphere that runs it, masked or not (common.wgsl,
                // finish_particle).
                let source = shaders::step();
                let pass = |contacts: bool, first: u32, rows: u32, bands: u32| {
                    let pipe = |sample: bool| {
                        compute_pipeline(
                            dev,
                            "step.wgsl",
                            &source,
                            &step_layout,
                            "step",
                            &[
                                ("STRIP", strip as f64),
                                ("ROWS", rows as f64),
                                ("CONTACTS", contacts as u8 as f64),
                                ("FIRST_ROW", first as f64),
                                ("SAMPLE", sample as u8 as f64),
                            ],
                        )
                    };
                    StepPass {
                        plain: pipe(false),
                        sampling: pipe(true),
                        grid: (step_grid.0, bands),
                    }
                };
                let mut passes = vec![pass(true, 0, 1, 1)];
                if ny > 1 {
                    passes.push(pass(p.all_rows != 0, 1, rows, step_grid.1));
                }
                passes
            }
        };

        // Reductions: segments obs0, obs1, obs2, acc; ping-pong scratch.
        let p1 = n.div_ceil(256).max(1);
        let scratch = [0, 1].map(|k| {
            dev.create_buffer(&wgpu::BufferDescriptor {
                label: Some(if k == 0 {
                    "reduce scratch 0"
                } else {
                    "reduce scratch 1"
                }),
                size: 4 * p1 * 16,
                usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
                mapped_at_creation: false,
            })
        });
        let reduce_layout = dev.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("reduce layout"),
            entries: &[
                uniform_entry(0, Some(16)),
                storage_entry(1, true),
                storage_entry(2, false),
            ],
        });
        let mut params_list: Vec<ReduceParams> = Vec::new();
        // Bind groups: 0..3 = obs0..2 → scratch0, 4 = acc → scratch0,
        // 5 = scratch0 → scratch1, 6 = scratch1 → scratch0.
        let mut plan = |segments: &[usize]| -> Result<ReducePlan> {
            let mut steps = Vec::new();
            let mut finals = Vec::new();
            for (slot, &seg) in segments.iter().enumerate() {
                let mut count = if seg == 4 { n_acc } else { n };
                let mut src_bg = seg;
                let mut in_off = 0u64;
                let mut level = 0;
                loop {
                    let out_buf = level % 2;
                    let groups = count.div_ceil(256).max(1);
                    let out_off = slot as u64 * p1;
                    let g = grid(count, 256, max_dim, "reduce kernel")?;
                    params_list.push(ReduceParams {
                        count: count as u32,
                        in_offset: in_off as u32,
                        out_offset: out_off as u32,
                        grid_x: g.0,
                    });
                    steps.push(ReduceStep {
                        bind_group: src_bg,
                        param_entry: params_list.len() as u32 - 1,
                        groups: g,
                    });
                    if groups == 1 {
                        finals.push((out_buf, out_off as u32));
                        break;
                    }
                    count = groups;
                    in_off = out_off;
                    src_bg = if out_buf == 0 { 5 } else { 6 };
                    level += 1;
                }
            }
            Ok(ReducePlan { steps, finals })
        };
        let plan_full = plan(&[0, 1, 2, 4])?;
        let plan_acc = plan(&[4])?;
        let mut reduce_bytes = vec![0u8; (align as usize) * params_list.len().max(1)];
        for (k, rp) in params_list.iter().enumerate() {
            let o = k * align as usize;
            reduce_bytes[o..o + 16].copy_from_slice(bytemuck::bytes_of(rp));
        }
        let reduce_params = mk("reduce params", &reduce_bytes, wgpu::BufferUsages::UNIFORM);
        let pairs: [(&wgpu::Buffer, &wgpu::Buffer); 7] = [
            (&obs[0], &scratch[0]),
            (&obs[1], &scratch[0]),
            (&obs[2], &scratch[0]),
            (&obs[0], &scratch[0]),
            (&acc, &scratch[0]),
            (&scratch[0], &scratch[1]),
            (&scratch[1], &scratch[0]),
        ];
        let reduce_bgs = pairs
            .iter()
            .map(|(src, dst)| {
                dev.create_bind_group(&wgpu::BindGroupDescriptor {
                    label: Some("reduce bind group"),
                    layout: &reduce_layout,
                    entries: &[sized(0, &reduce_params, 16), whole(1, src), whole(2, dst)],
                })
            })
            .collect();
        let reduce_pipe = compute_pipeline(
            dev,
            "reduce.wgsl",
            &shaders::reduce(),
            &reduce_layout,
            "reduce",
            &[],
        );

        // Rebase.
        let rebase_grid = grid(n, 64, max_dim, "rebase kernel")?;
        let rebase_buf = mk(
            "rebase params",
            bytemuck::bytes_of(&RebaseParams {
                n: n as u32,
                grid_x: rebase_grid.0,
                shift: 0.0,
                pad: 0,
            }),
            wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        );
        let rebase_layout = dev.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("rebase layout"),
            entries: &[uniform_entry(0, None), storage_entry(1, false)],
        });
        let rebase_bg = [0usize, 1].map(|c| {
            dev.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("rebase bind group"),
                layout: &rebase_layout,
                entries: &[whole(0, &rebase_buf), whole(1, &state_bufs[c])],
            })
        });
        let rebase_pipe = compute_pipeline(
            dev,
            "rebase.wgsl",
            shaders::REBASE,
            &rebase_layout,
            "rebase",
            &[],
        );

        let staging_size = 64 + nx * 16 + ny * 8;
        let staging = staging_buffer(dev, "observables staging", staging_size);
        let state_staging = staging_buffer(dev, "state staging", bytes_state);
        let device_bytes = [
            &state_bufs[0],
            &state_bufs[1],
            &base_buf,
            &acc,
            &obs[0],
            &obs[1],
            &obs[2],
            &trail,
            &trail_init,
            &params_buf,
            &walls_buf,
            &index_buf,
            &scratch[0],
            &scratch[1],
            &reduce_params,
            &rebase_buf,
            &staging,
            &state_staging,
        ]
        .iter()
        .map(|b| b.size())
        .sum();

        Ok(GpuStepper {
            device_bytes,
            p,
            mode,
            frame: 0,
            cur: 0,
            index_stride: align,
            params_buf,
            walls_buf,
            state: state_bufs,
            acc,
            trail,
            trail_init,
            scratch,
            staging,
            state_staging,
            rebase_buf,
            step_passes,
            step_bg,
            reduce_pipe,
            reduce_bgs,
            reduce_stride: align,
            plan_full,
            plan_acc,
            rebase_pipe,
            rebase_bg,
            rebase_grid,
            ctx,
        })
    }

    /// Loop or per-step.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// Bytes of every buffer this stepper holds on the device (state,
    /// accumulators, sample terms, reduction scratch, read-back staging).
    pub fn device_bytes(&self) -> u64 {
        self.device_bytes
    }

    /// The raw f32 state.
    pub fn state_f32(&mut self) -> Result<Vec<[f32; 4]>> {
        let size = self.p.n as u64 * 16;
        let mut enc = self
            .ctx
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("read state"),
            });
        enc.copy_buffer_to_buffer(&self.state[self.cur], 0, &self.state_staging, 0, size);
        self.ctx.queue.submit([enc.finish()]);
        let bytes = self.ctx.read_buffer(&self.state_staging, size)?;
        Ok(bytemuck::cast_slice(&bytes).to_vec())
    }
}

impl Stepper for GpuStepper {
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

    fn advance(&mut self, walls: &[f64], sample: bool) -> Result<()> {
        for (c, chunk) in walls.chunks(MAX_BATCH).enumerate() {
            let first_sample = sample && c == 0;
            // Only this batch's walls; the kernels read no further.
            let w: Vec<f32> = chunk.iter().map(|&x| x as f32).collect();
            let q = &self.ctx.queue;
            q.write_buffer(&self.walls_buf, 0, bytemuck::cast_slice(&w));
            let per_step = matches!(self.mode, Mode::PerStep { .. });
            if !per_step {
                // The loop kernels take the step count and sample flag
                // from P; step.wgsl takes the step index from S and the
                // sample flag from its pipeline, and P changes only on a
                // rebase.
                self.p.n_steps = chunk.len() as u32;
                self.p.sample = first_sample as u32;
                q.write_buffer(&self.params_buf, 0, bytemuck::bytes_of(&self.p));
            }
            let mut enc = self
                .ctx
                .device
                .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                    label: Some("steps"),
                });
            {
                let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                    label: Some("steps"),
                    timestamp_writes: None,
                });
                // The loop kernels run the whole batch in one dispatch.
                let steps = if per_step { chunk.len() } else { 1 };
                for k in 0..steps {
                    let off = (k as u64 * self.index_stride) as u32;
                    pass.set_bind_group(0, &self.step_bg[self.cur], &[off]);
                    let sampling = first_sample && k == 0;
                    for sp in &self.step_passes {
                        pass.set_pipeline(if sampling { &sp.sampling } else { &sp.plain });
                        pass.dispatch_workgroups(sp.grid.0, sp.grid.1, 1);
                    }
                    self.cur ^= 1;
                }
            }
            self.ctx.queue.submit([enc.finish()]);
        }
        Ok(())
    }

    fn observe(&mut self, with_sample: bool) -> Result<Observation> {
        let plan = if with_sample {
            &self.plan_full
        } else {
            &self.plan_acc
        };
        let (nx, ny) = (self.p.nx as u64, self.p.ny as u64);
        let mut enc = self
            .ctx
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("observe"),
            });
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("reduce"),
                timestamp_writes: None,
            });
            pass.set_pipeline(&self.reduce_pipe);
            for s in &plan.steps {
                let off = (s.param_entry as u64 * self.reduce_stride) as u32;
                pass.set_bind_group(0, &self.reduce_bgs[s.bind_group], &[off]);
                pass.dispatch_workgroups(s.groups.0, s.groups.1, 1);
            }
        }
        for (slot, &(buf, el)) in plan.finals.iter().enumerate() {
            enc.copy_buffer_to_buffer(
                &self.scratch[buf],
                el as u64 * 16,
                &self.staging,
                slot as u64 * 16,
                16,
            );
        }
        enc.copy_buffer_to_buffer(&self.acc, 0, &self.staging, 64, nx * 16);
        enc.copy_buffer_to_buffer(&self.trail, 0, &self.staging, 64 + nx * 16, ny * 8);
        enc.clear_buffer(&self.acc, 0, None);
        enc.copy_buffer_to_buffer(&self.trail_init, 0, &self.trail, 0, ny * 8);
        self.ctx.queue.submit([enc.finish()]);
        let bytes = self.ctx.read_buffer(&self.staging, 64 + nx * 16 + ny * 8)?;
        let f: &[[f32; 4]] = bytemuck::cast_slice(&bytes[..64 + nx as usize * 16]);
        let tr: &[[f32; 2]] = bytemuck::cast_slice(&bytes[64 + nx as usize * 16..]);
        let zero = [0f32; 4];
        let sums = if with_sample {
            [f[0], f[1], f[2], f[3]]
        } else {
            [zero, zero, zero, f[0]]
        };
        Ok(observation(
            &sums,
            &f[4..],
            tr.iter().map(|t| (t[0], t[1])),
            with_sample,
        ))
    }

    fn read_state(&mut self) -> Result<Vec<ParticleState>> {
        Ok(self
            .state_f32()?
            .iter()
            .map(|s| [s[0] as f64, s[1] as f64, s[2] as f64, s[3] as f64])
            .collect())
    }

    fn rebase(&mut self, shift: i64) -> Result<()> {
        let rp = RebaseParams {
            n: self.p.n,
            grid_x: self.rebase_grid.0,
            shift: shift as f32,
            pad: 0,
        };
        self.ctx
            .queue
            .write_buffer(&self.rebase_buf, 0, bytemuck::bytes_of(&rp));
        let mut enc = self
            .ctx
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("rebase"),
            });
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("rebase"),
                timestamp_writes: None,
            });
            pass.set_pipeline(&self.rebase_pipe);
            pass.set_bind_group(0, &self.rebase_bg[self.cur], &[]);
            pass.dispatch_workgroups(self.rebase_grid.0, self.rebase_grid.1, 1);
        }
        self.ctx.queue.submit([enc.finish()]);
        self.frame += shift;
        self.p.base_origin += shift as i32;
        self.ctx
            .queue
            .write_buffer(&self.params_buf, 0, bytemuck::bytes_of(&self.p));
        Ok(())
    }

    fn frame(&self) -> i64 {
        self.frame
    }
}
