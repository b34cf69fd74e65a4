// ensemble_bindings.wgsl — the bind group of the ensemble kernels
// (step_ensemble.wgsl, step_ensemble_columns.wgsl), one layout in
// src/gpu/ensemble.rs:
//
//   @binding(0) PS     storage read  StepParams per system (n_steps, sample,
//                      observe, shift, base_start … per system)
//   @binding(1) base   storage read  vec2 per base sphere, all systems
//   @binding(2) state  storage rw    vec4 per sphere, system s at s·n
//   @binding(3) acc    storage rw    AccTerms per sphere (common.wgsl)
//   @binding(4–6) obs0–2 storage rw  Force/Energy/MotionTerms per sphere
//   @binding(7) trail  storage rw    vec2 per row, system s at s·ny
//   @binding(8) walls  storage read  f32, system s at s·WALLS_CAP
//   @binding(9) out    storage rw    per system: 5 sums, nx bottom-row
//                      work terms, ny trail extremes (vec4 each)
//   @binding(10) jslots, @binding(11) jstats: junctions (junctions.wgsl),
//                      each system's from P.slot_start / P.stats_start

// Steps of one round, the walls each system has (src/gpu: BATCH_CAP).
override WALLS_CAP: u32 = 1024u;

@group(0) @binding(0) var<storage, read> PS: array<StepParams>;
@group(0) @binding(1) var<storage, read> base: array<vec2<f32>>;
@group(0) @binding(2) var<storage, read_write> state: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read_write> acc: array<AccTerms>;
@group(0) @binding(4) var<storage, read_write> obs0: array<ForceTerms>;
@group(0) @binding(5) var<storage, read_write> obs1: array<EnergyTerms>;
@group(0) @binding(6) var<storage, read_write> obs2: array<MotionTerms>;
@group(0) @binding(7) var<storage, read_write> trail: array<vec2<f32>>;
@group(0) @binding(8) var<storage, read> walls: array<f32>;
@group(0) @binding(9) var<storage, read_write> out: array<vec4<f32>>;
@group(0) @binding(10) var<storage, read_write> jslots: array<vec2<i32>>;
@group(0) @binding(11) var<storage, read_write> jstats: array<atomic<u32>>;

var<private> P: StepParams;
