// step_bindings.wgsl — the bind group of the per-step kernel (step.wgsl),
// one layout in src/gpu/step.rs:
//
//   @binding(0) P          uniform StepParams            (common.wgsl)
//   @binding(1) base       storage read  vec2 per base sphere (common.wgsl)
//   @binding(2) state_in   storage read  vec4 (ux, y, vx, vy) per sphere
//   @binding(3) state_out  storage rw    vec4 per sphere
//   @binding(4) acc        storage rw    AccTerms per sphere (common.wgsl)
//   @binding(5–7) obs0–2   storage rw    Force/Energy/MotionTerms per sphere
//   @binding(8) trail      storage rw    vec2 (max, min) of x − wall per row
//   @binding(9) W          uniform       piston walls of the batch
//   @binding(10) S         uniform, dynamic offset: the step's index in its
//                          batch
//   @binding(11) jslots, @binding(12) jstats: junctions (junctions.wgsl)

struct Walls {
    w: array<vec4<f32>, 256>,
}

struct StepIndex {
    k: u32,
    pad0: u32,
    pad1: u32,
    pad2: u32,
}

@group(0) @binding(0) var<uniform> P: StepParams;
@group(0) @binding(1) var<storage, read> base: array<vec2<f32>>;
@group(0) @binding(2) var<storage, read> state_in: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read_write> state_out: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read_write> acc: array<AccTerms>;
@group(0) @binding(5) var<storage, read_write> obs0: array<ForceTerms>;
@group(0) @binding(6) var<storage, read_write> obs1: array<EnergyTerms>;
@group(0) @binding(7) var<storage, read_write> obs2: array<MotionTerms>;
@group(0) @binding(8) var<storage, read_write> trail: array<vec2<f32>>;
@group(0) @binding(9) var<uniform> W: Walls;
@group(0) @binding(10) var<uniform> S: StepIndex;
@group(0) @binding(11) var<storage, read_write> jslots: array<vec2<i32>>;
@group(0) @binding(12) var<storage, read_write> jstats: array<atomic<u32>>;
