// rebase.wgsl — moves the frame by an integer number of columns: ux −= shift
// for every sphere, so displacements stay small and f32 keeps its precision.
// Dispatch: one invocation per sphere, workgroup 64, 2-D beyond 65535.
// Mirrors src/cpu/rebase.rs.
//
//   @binding(0) B      uniform RebaseParams (n, grid_x, shift)
//   @binding(1) state  storage rw vec4 per sphere

struct RebaseParams {
    n: u32,
    grid_x: u32,
    shift: f32,
    pad: u32,
}

@group(0) @binding(0) var<uniform> B: RebaseParams;
@group(0) @binding(1) var<storage, read_write> state: array<vec4<f32>>;

@compute @workgroup_size(64)
fn rebase(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x + gid.y * B.grid_x * 64u;
    if (i < B.n) {
        let s = state[i];
        state[i] = vec4<f32>(s.x - B.shift, s.y, s.z, s.w);
    }
}
