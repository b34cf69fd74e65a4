//! The WGSL sources validate with naga, and every struct shared with the host
//! has the size of its Rust twin (naga reflection).

use slidefric_gpu::gpu::layout::{RebaseParams, ReduceParams, StepIndex, StepParams, Walls};
use slidefric_gpu::gpu::shaders;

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

fn struct_size(m: &naga::Module, name: &str) -> u32 {
    let (_, ty) = m
        .types
        .iter()
        .find(|(_, t)| t.name.as_deref() == Some(name))
        .unwrap_or_else(|| panic!("no struct {name}"));
    match &ty.inner {
        naga::TypeInner::Struct { span, .. } => *span,
        other => panic!("{name} is {other:?}"),
    }
}

#[test]
fn every_shader_validates_and_shared_structs_match_their_rust_layout() {
    let step = module(&shaders::step(), "step.wgsl");
    let reduce = module(&shaders::reduce(), "reduce.wgsl");
    let rebase = module(shaders::REBASE, "rebase.wgsl");
    let ensemble = module(&shaders::step_ensemble(), "step_ensemble.wgsl");
    let ensemble_columns = module(
        &shaders::step_ensemble_columns(),
        "step_ensemble_columns.wgsl",
    );
    for m in [&ensemble, &ensemble_columns] {
        assert_eq!(
            struct_size(m, "StepParams") as usize,
            std::mem::size_of::<StepParams>()
        );
    }
    assert_eq!(
        struct_size(&step, "StepParams") as usize,
        std::mem::size_of::<StepParams>()
    );
    assert_eq!(
        struct_size(&step, "Walls") as usize,
        std::mem::size_of::<Walls>()
    );
    assert_eq!(
        struct_size(&step, "StepIndex") as usize,
        std::mem::size_of::<StepIndex>()
    );
    assert_eq!(
        struct_size(&reduce, "ReduceParams") as usize,
        std::mem::size_of::<ReduceParams>()
    );
    assert_eq!(
        struct_size(&rebase, "RebaseParams") as usize,
        std::mem::size_of::<RebaseParams>()
    );
}
