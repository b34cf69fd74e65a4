// step.wgsl — one time step of every sphere (MODEL §2, §5, §8): gather the
// lattice bonds from the previous state, then finish_particle (common.wgsl).
// Dispatch: one invocation per sphere on a 2-D grid, x = column (workgroups
// of 64 along a row), y = row, so no invocation divides by nx. One dispatch
// per step; the step index comes through a dynamic uniform offset.
// Mirrors src/cpu/step.rs (step_particle) and CpuStepper::step_once.
//
//   @binding(0) P          uniform StepParams            (common.wgsl)
//   @binding(1) base       storage read  vec2 per base sphere (common.wgsl)
//   @binding(2) state_in   storage read  vec4 (ux, y, vx, vy) per sphere
//   @binding(3) state_out  storage rw    vec4 per sphere
//   @binding(4) acc        storage rw    vec4 accumulators per sphere
//   @binding(5–7) obs0–2   storage rw    vec4 sample terms per sphere
//   @binding(8) trail      storage rw    vec2 (max, min) of x − wall per row
//   @binding(9) W          uniform       piston walls of the batch
//   @binding(10) S         uniform, dynamic offset: step index, sample flag

struct Walls {
    w: array<vec4<f32>, 256>,
}

struct StepIndex {
    k: u32,
    sample: u32,
    pad0: u32,
    pad1: u32,
}

@group(0) @binding(0) var<uniform> P: StepParams;
@group(0) @binding(1) var<storage, read> base: array<vec2<f32>>;
@group(0) @binding(2) var<storage, read> state_in: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read_write> state_out: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read_write> acc: array<vec4<f32>>;
@group(0) @binding(5) var<storage, read_write> obs0: array<vec4<f32>>;
@group(0) @binding(6) var<storage, read_write> obs1: array<vec4<f32>>;
@group(0) @binding(7) var<storage, read_write> obs2: array<vec4<f32>>;
@group(0) @binding(8) var<storage, read_write> trail: array<vec2<f32>>;
@group(0) @binding(9) var<uniform> W: Walls;
@group(0) @binding(10) var<uniform> S: StepIndex;

@compute @workgroup_size(64)
fn step(@builtin(global_invocation_id) gid: vec3<u32>) {
    let nx = P.nx;
    let col = gid.x;
    let row = gid.y;
    if (col >= nx || row >= P.ny) {
        return;
    }
    let i = row * nx + col;
    let me = state_in[i];
    let sample = S.sample != 0u;
    let left = col > 0u;
    let right = col + 1u < nx;
    let down = row > 0u;
    let up = row + 1u < P.ny;
    // Gather order (dcol, drow): (1,0) (1,1) (0,1) (−1,1) (−1,0) (−1,−1) (0,−1) (1,−1).
    var b = Bonds(vec4<f32>(0.0), 0.0);
    if (right) { b = add_bond(b, me, state_in[i + 1u], 1.0, false, sample); }
    if (right && up) { b = add_bond(b, me, state_in[i + 1u + nx], 1.0, true, sample); }
    if (up) { b = add_bond(b, me, state_in[i + nx], 0.0, false, sample); }
    if (left && up) { b = add_bond(b, me, state_in[i - 1u + nx], -1.0, true, sample); }
    if (left) { b = add_bond(b, me, state_in[i - 1u], -1.0, false, sample); }
    if (left && down) { b = add_bond(b, me, state_in[i - 1u - nx], -1.0, true, sample); }
    if (down) { b = add_bond(b, me, state_in[i - nx], 0.0, false, sample); }
    if (right && down) { b = add_bond(b, me, state_in[i + 1u - nx], 1.0, true, sample); }

    let wall = W.w[S.k / 4u][S.k % 4u];
    let o = finish_particle(col, row, me, b, wall, sample);
    state_out[i] = o.state;
    let a = acc[i];
    acc[i] = vec4<f32>(a.x + o.acc.x, a.y + o.acc.y, a.z + o.acc.z, a.w + o.acc.w);
    if (col == 0u) {
        let t = trail[row];
        trail[row] = vec2<f32>(max(t.x, o.trail), min(t.y, o.trail));
    }
    if (sample) {
        obs0[i] = o.obs0;
        obs1[i] = o.obs1;
        obs2[i] = o.obs2;
    }
}
