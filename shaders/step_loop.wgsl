// step_loop.wgsl — the whole step loop of a small slider inside one
// workgroup (WGPU-NOTES: ~3× faster than a dispatch per step): the state
// lives in workgroup memory, each step is gather → barrier → write →
// barrier. Same per-sphere arithmetic as step.wgsl (common.wgsl), so the
// results are bit-identical to it and to the CPU twin on llvmpipe.
// Dispatch: one workgroup of WG ≥ n invocations (WG is a pipeline override,
// n ≤ 1024), P.n_steps steps per dispatch. Hardware GPUs run this one;
// software adapters run step_columns.wgsl (an invocation per column).
// Mirrors src/cpu/step.rs (step_particle) and CpuStepper::step_once; the
// bond gather is in gather_wg.wgsl.
//
// Bindings: step_bindings.wgsl (S unused).

override WG: u32 = 256u;

var<workgroup> cur: array<vec4<f32>, 1024>;

@compute @workgroup_size(WG)
fn step_loop(@builtin(local_invocation_index) i: u32) {
    let live = i < P.n;
    let nx = P.nx;
    let col = i % nx;
    let row = i / nx;
    let left = col > 0u;
    let right = col + 1u < nx;
    let down = row > 0u;
    let up = row + 1u < P.ny;
    var a = vec4<f32>(0.0);
    var t = vec2<f32>(0.0);
    if (live) {
        cur[i] = state_in[i];
        a = acc[i];
        if (col == 0u) {
            t = trail[row];
        }
    }
    workgroupBarrier();
    for (var k = 0u; k < P.n_steps; k++) {
        let sample = P.sample != 0u && k == 0u;
        var next = vec4<f32>(0.0);
        if (live) {
            let r = step_wg(i, i, col, row, left, right, down, up, a, t, W.w[k / 4u][k % 4u], sample);
            next = r.next;
            a = r.acc;
            t = r.trail;
        }
        workgroupBarrier();
        if (live) {
            cur[i] = next;
        }
        workgroupBarrier();
    }
    if (live) {
        state_out[i] = cur[i];
        acc[i] = a;
        if (col == 0u) {
            trail[row] = t;
        }
    }
}
