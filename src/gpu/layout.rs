//! Structs shared with the shaders, one layout each (`#[repr(C)]` + Pod,
//! explicit padding, size asserted). Keep in sync with the WGSL structs named
//! in each doc comment; tests/shaders.rs checks the sizes through naga.

use crate::config::Params;
use crate::cpu::Coeffs;
use bytemuck::{Pod, Zeroable};

/// `StepParams` in shaders/common.wgsl: every coefficient of the step,
/// non-dimensional, computed once on the host (MODEL §3).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct StepParams {
    pub nx: u32,
    pub ny: u32,
    pub n: u32,
    pub base_len: u32,
    /// Index into the base of j_rel = 0 (frame − j_min).
    pub base_origin: i32,
    pub all_rows: u32,
    pub verlet: u32,
    /// Ensemble kernels: steps of this system in this round.
    pub n_steps: u32,
    /// Keep the sample terms of the batch's first step.
    pub sample: u32,
    /// Ensemble kernel: reduce and reset this system's accumulators.
    pub observe: u32,
    /// First element of this system's base in the base buffer.
    pub base_start: u32,
    /// Global step of the batch's first step (junction ages, MODEL §7).
    pub step0: u32,
    pub k1: f32,
    pub k2: f32,
    pub d2: f32,
    pub eta1: f32,
    pub eta2: f32,
    pub k_sb: f32,
    pub k_p: f32,
    pub g: f32,
    pub top_f: f32,
    pub dt: f32,
    pub half_dt: f32,
    /// Ensemble kernel: frame shift applied before the steps (ux −= shift).
    pub shift: f32,
    /// Adhesion (MODEL §7): δ_b0, β, 1/τ_c (0 without adhesion).
    pub break_length: f32,
    pub beta: f32,
    pub inv_tau_c: f32,
    /// This system's first junction slot and statistics entry.
    pub slot_start: u32,
    pub stats_start: u32,
    /// The attached load point's rows [first, end) of column 0 (MODEL §2
    /// [ext]); end = 0 for the push-only piston.
    pub attach_first: u32,
    pub attach_end: u32,
    /// The direct effect (MODEL §7 [ext]): α (0 for none) and 1/v_ref.
    pub alpha: f32,
    pub inv_v_ref: f32,
    /// Junctions age in tension too (ageing_clock = "bonded", or β = 0).
    pub age_in_tension: u32,
    pub pad5: u32,
    pub pad6: u32,
}
const _: () = assert!(std::mem::size_of::<StepParams>() == 144);

impl StepParams {
    /// The coefficients of the f32 CPU twin (`cpu::Coeffs::<f32>`), so both
    /// sides round f64 → f32 in one place.
    pub fn from_params(p: &Params, base_len: u32, base_origin: i32) -> Self {
        let c = Coeffs::<f32>::from_params(p);
        StepParams {
            nx: p.nx,
            ny: p.ny,
            n: p.nx * p.ny,
            base_len,
            base_origin,
            all_rows: c.all_rows as u32,
            verlet: c.verlet as u32,
            n_steps: 0,
            sample: 0,
            observe: 0,
            base_start: 0,
            step0: 0,
            k1: c.k1,
            k2: c.k2,
            d2: c.d2,
            eta1: c.eta1,
            eta2: c.eta2,
            k_sb: c.k_sb,
            k_p: c.k_p,
            g: c.g,
            top_f: c.top_f,
            dt: c.dt,
            half_dt: c.half_dt,
            shift: 0.0,
            break_length: c.adhesion.map_or(0.0, |a| a.break_length),
            beta: c.adhesion.map_or(0.0, |a| a.beta),
            inv_tau_c: c.adhesion.map_or(0.0, |a| a.inv_tau_c),
            slot_start: 0,
            stats_start: 0,
            attach_first: c.attach.map_or(0, |a| a.0 as u32),
            attach_end: c.attach.map_or(0, |a| a.1 as u32),
            alpha: c.direct.map_or(0.0, |d| d.alpha),
            inv_v_ref: c.direct.map_or(0.0, |d| d.inv_v_ref),
            age_in_tension: c.adhesion.is_some_and(|a| a.age_in_tension) as u32,
            pad5: 0,
            pad6: 0,
        }
    }
}

/// `Walls` in step_bindings.wgsl: the piston wall x_p + x_p0 of each step
/// of a batch (relative to the frame), four to a vec4.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct Walls {
    pub w: [f32; BATCH_CAP],
}
/// Steps per submitted batch (the size of `Walls`; `gpu::BATCH_CAP`).
pub const BATCH_CAP: usize = 1024;
const _: () = assert!(std::mem::size_of::<Walls>() == 4096);

/// `StepIndex` in step.wgsl, one per step at the dynamic-offset stride: the
/// step's index in its batch (whether it samples is the pipeline's
/// `SAMPLE`).
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct StepIndex {
    pub k: u32,
    pub pad0: u32,
    pub pad1: u32,
    pub pad2: u32,
}
const _: () = assert!(std::mem::size_of::<StepIndex>() == 16);

/// `ReduceParams` in reduce.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, Pod, Zeroable)]
pub struct ReduceParams {
    pub count: u32,
    pub in_offset: u32,
    pub out_offset: u32,
    pub grid_x: u32,
    /// Elements between two summed ones in the input (1, or 2 for one
    /// half of the AccTerms pairs of vec4).
    pub in_stride: u32,
    pub pad0: u32,
    pub pad1: u32,
    pub pad2: u32,
}
const _: () = assert!(std::mem::size_of::<ReduceParams>() == 32);

/// `RebaseParams` in rebase.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct RebaseParams {
    pub n: u32,
    pub grid_x: u32,
    pub shift: f32,
    pub pad: u32,
}
const _: () = assert!(std::mem::size_of::<RebaseParams>() == 16);
