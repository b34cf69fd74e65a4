//! Every device limit a pipeline depends on is checked before any wgpu
//! object is made (issue 11 item 2): on a device whose limit is lowered
//! below the need (requested so from the adapter, so that wgpu itself would
//! refuse the pipeline with a validation panic), the stepper and the
//! ensemble return an error naming the limit; a small slider that no longer
//! fits one workgroup falls back to the per-step kernel.

mod common;
mod gpu_common;

use slidefric_gpu::gpu::{Api, Ensemble, GpuContext, GpuOptions, GpuStepper, Mode};
use slidefric_gpu::{study, System};
use std::sync::Arc;

type Edit = fn(&mut wgpu::Limits);

/// Each limit, lowered below what a 96 × 24 slider (per-step kernel) and
/// an ensemble of three 16 × 4 sliders need; whether the ensemble depends
/// on it.
const LOWERED: &[(&str, Edit, bool)] = &[
    (
        "max_compute_invocations_per_workgroup",
        |l| l.max_compute_invocations_per_workgroup = 32,
        true,
    ),
    (
        "max_compute_workgroup_size_x",
        |l| l.max_compute_workgroup_size_x = 32,
        true,
    ),
    (
        "max_compute_workgroup_storage_size",
        |l| l.max_compute_workgroup_storage_size = 1024,
        true,
    ),
    (
        "max_storage_buffers_per_shader_stage",
        |l| l.max_storage_buffers_per_shader_stage = 4,
        true,
    ),
    (
        "max_uniform_buffers_per_shader_stage",
        |l| l.max_uniform_buffers_per_shader_stage = 2,
        false,
    ),
    (
        "max_dynamic_uniform_buffers_per_pipeline_layout",
        |l| l.max_dynamic_uniform_buffers_per_pipeline_layout = 0,
        false,
    ),
    (
        "max_storage_buffer_binding_size",
        |l| l.max_storage_buffer_binding_size = 1024,
        true,
    ),
    (
        "max_uniform_buffer_binding_size",
        |l| l.max_uniform_buffer_binding_size = 1024,
        false,
    ),
    (
        "max_compute_workgroups_per_dimension",
        |l| l.max_compute_workgroups_per_dimension = 2,
        true,
    ),
];

fn system(x: u32, y: u32) -> System {
    let text = common::SMALL.replace("x = 16\ny = 4", &format!("x = {x}\ny = {y}"));
    System::new(common::params(&text)).unwrap()
}

#[test]
fn each_lowered_limit_is_named_not_panicked_on() {
    if gpu_common::gpu().is_none() {
        return;
    }
    let large = system(96, 24);
    let small = system(16, 4);
    let (ls, ss) = (study::start_state(&large), study::start_state(&small));
    for &(name, edit, ensemble) in LOWERED {
        let ctx = Arc::new(GpuContext::with_limits(Api::Any, None, edit).unwrap());
        let e = GpuStepper::new(ctx.clone(), &large, &ls, GpuOptions::default())
            .err()
            .unwrap_or_else(|| panic!("{name} lowered: the 96 × 24 slider was accepted"))
            .to_string();
        assert!(e.contains(name), "{name} lowered: {e}");
        let ens = Ensemble::new(
            ctx.clone(),
            &[&small; 3],
            &[ss.clone(), ss.clone(), ss.clone()],
        );
        if ensemble {
            let e = ens
                .err()
                .unwrap_or_else(|| panic!("{name} lowered: the ensemble was accepted"));
            assert!(e.to_string().contains(name), "{name} lowered: {e}");
        } else {
            assert!(ens.is_ok(), "{name} does not concern the ensemble");
        }
    }
}

#[test]
fn a_small_slider_beyond_one_workgroup_takes_the_per_step_kernel() {
    if gpu_common::gpu().is_none() {
        return;
    }
    let small = system(16, 4);
    let st = study::start_state(&small);
    let ctx = Arc::new(
        GpuContext::with_limits(Api::Any, None, |l| {
            l.max_compute_workgroup_storage_size = 1024
        })
        .unwrap(),
    );
    // Both reductions need 4 KiB of workgroup memory: nothing fits 1 KiB.
    let e = GpuStepper::new(ctx, &small, &st, GpuOptions::default()).err();
    assert!(e.is_some_and(|e| e.to_string().contains("max_compute_workgroup_storage_size")));
    let ctx = Arc::new(
        GpuContext::with_limits(Api::Any, None, |l| {
            l.max_compute_invocations_per_workgroup = 256
        })
        .unwrap(),
    );
    let big_small = system(32, 32);
    let st = study::start_state(&big_small);
    // An invocation per sphere needs 1024; a column walker (32) would fit
    // the invocations but not its 48 KiB of workgroup memory (lavapipe has
    // 32 KiB; hardware GPUs do not take it).
    let g = GpuStepper::new(ctx, &big_small, &st, GpuOptions::default()).unwrap();
    assert!(matches!(g.mode(), Mode::PerStep { .. }), "{:?}", g.mode());
}
