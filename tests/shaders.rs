//! The WGSL sources validate with naga, and every struct shared with the
//! host has its Rust twin's layout: the same size and every field at the
//! same offset (naga reflection).

use slidefric_gpu::gpu::layout::{RebaseParams, ReduceParams, StepIndex, StepParams, Walls};
use slidefric_gpu::gpu::shaders;
use slidefric_gpu::stepper::{AccTerms, EnergyTerms, ForceTerms, MotionTerms};
use std::mem::{offset_of, size_of};

fn module(src: &str, name: &str) -> naga::Module {
    let m = naga::front::wgsl::parse_str(src)
        .unwrap_or_else(|e| panic!("{name}: {}", e.emit_to_string(src)));
    naga::valid::Validator::new(
        naga::valid::ValidationFlags::all(),
        naga::valid::Capabilities::all(),
    )
    .validate(&m)
    .unwrap_or_else(|e| panic!("{name} does not validate: {e:?}"));
    m
}

/// A WGSL struct's size and (field, offset) list.
fn layout(m: &naga::Module, name: &str) -> (usize, Vec<(String, usize)>) {
    let (_, ty) = m
        .types
        .iter()
        .find(|(_, t)| t.name.as_deref() == Some(name))
        .unwrap_or_else(|| panic!("no struct {name}"));
    match &ty.inner {
        naga::TypeInner::Struct { span, members } => (
            *span as usize,
            members
                .iter()
                .map(|mb| (mb.name.clone().unwrap_or_default(), mb.offset as usize))
                .collect(),
        ),
        other => panic!("{name} is {other:?}"),
    }
}

/// `$ty`'s Rust layout: its size and each field's offset, by name.
macro_rules! rust_layout {
    ($ty:ty { $($f:ident),* $(,)? }) => {
        (size_of::<$ty>(), vec![$((stringify!($f).to_string(), offset_of!($ty, $f))),*])
    };
}

fn same(m: &naga::Module, name: &str, rust: (usize, Vec<(String, usize)>)) {
    assert_eq!(layout(m, name), rust, "{name}: WGSL (size, fields) vs Rust");
}

#[test]
fn every_shader_validates_and_shared_structs_match_their_rust_layout() {
    let step = module(&shaders::step(), "step.wgsl");
    let reduce = module(&shaders::reduce(), "reduce.wgsl");
    let rebase = module(shaders::REBASE, "rebase.wgsl");
    let ensemble = module(&shaders::step_ensemble(), "step_ensemble.wgsl");
    let columns = module(
        &shaders::step_ensemble_columns(),
        "step_ensemble_columns.wgsl",
    );
    for m in [&step, &ensemble, &columns] {
        same(
            m,
            "StepParams",
            rust_layout!(StepParams {
                nx,
                ny,
                n,
                base_len,
                base_origin,
                all_rows,
                verlet,
                n_steps,
                sample,
                observe,
                base_start,
                step0,
                k1,
                k2,
                d2,
                eta1,
                eta2,
                k_sb,
                k_p,
                g,
                top_f,
                dt,
                half_dt,
                shift,
                break_length,
                beta,
                inv_tau_c,
                slot_start,
                stats_start,
                attach_first,
                attach_end,
                alpha,
                inv_v_ref,
                age_in_tension,
                pad5,
                pad6,
            }),
        );
        same(
            m,
            "ForceTerms",
            rust_layout!(ForceTerms<f32> { base_fx, base_fy, piston_f, junctions }),
        );
        same(
            m,
            "EnergyTerms",
            rust_layout!(EnergyTerms<f32> { kinetic, lattice, contact, gravity }),
        );
        same(
            m,
            "MotionTerms",
            rust_layout!(MotionTerms<f32> { ux, vx, bottom_contact, pad }),
        );
        same(
            m,
            "AccTerms",
            rust_layout!(AccTerms<f32> {
                piston_work,
                dissipation,
                bottom_work,
                bottom_dx,
                piston_impulse,
                base_impulse_x,
                base_impulse_y,
                impulse_pad
            }),
        );
    }
    // Walls: an array of vec4 in WGSL, of f32 in Rust; the sizes agree.
    assert_eq!(layout(&step, "Walls").0, size_of::<Walls>());
    same(
        &step,
        "StepIndex",
        rust_layout!(StepIndex {
            k,
            pad0,
            pad1,
            pad2
        }),
    );
    same(
        &reduce,
        "ReduceParams",
        rust_layout!(ReduceParams {
            count,
            in_offset,
            out_offset,
            grid_x,
            in_stride,
            pad0,
            pad1,
            pad2
        }),
    );
    same(
        &rebase,
        "RebaseParams",
        rust_layout!(RebaseParams {
            n,
            grid_x,
            shift,
            pad
        }),
    );
}
