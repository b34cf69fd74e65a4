// step_columns.wgsl — the whole step loop of a small slider inside one
// workgroup, one invocation per column, for software adapters (llvmpipe).
// step_loop.wgsl gives each sphere an invocation; llvmpipe then runs every
// sphere through the base-contact code (it executes all branches, masked),
// loads nine neighbours from workgroup memory per sphere and switches
// between 8-lane batches at two barriers a step. Here an invocation walks
// its column upwards with a window of three rows × three columns in
// registers: three loads per sphere, the vertical bond computed once for
// both ends, contacts compiled only into the row-0 call (unless every row
// meets the base), and one barrier a step (the state ping-pongs between
// the two halves of `cur`). Every sphere still adds its eight bonds in the
// gather order, so results are bit-identical to step_loop.wgsl, step.wgsl
// and the CPU twin (step_particle in src/cpu/step.rs) on llvmpipe.
//
// Dispatch: one workgroup of WG ≥ nx invocations, P.n_steps steps.
// Bindings: step_bindings.wgsl (S unused); the walk, its pipeline
// constants and workgroup arrays: walk_wg.wgsl.

@compute @workgroup_size(WG)
fn step_columns(@builtin(local_invocation_index) lid: u32) {
    let nx = NX;
    let ny = ROWS;
    let n = CAP;
    for (var i = lid; i < n; i += WG) {
        cur[i] = state_in[i];
        accs[i] = acc[i];
    }
    for (var r = lid; r < ny; r += WG) {
        trails[r] = trail[r];
    }
    workgroupBarrier();

    let c = lid;
    let live = c < nx;
    let left = c > 0u;
    let right = c + 1u < nx;
    // Only a batch's first step can sample: it is peeled off so that the
    // other steps are compiled without the sample terms (software adapters
    // would run them, masked, every step).
    if (P.n_steps > 0u) {
        if (live) { column_step(0u, 0u, c, left, right, W.w[0][0], P.sample != 0u); }
        workgroupBarrier();
    }
    for (var k = 1u; k < P.n_steps; k++) {
        if (live) { column_step(k, 0u, c, left, right, W.w[k / 4u][k % 4u], false); }
        workgroupBarrier();
    }

    let last = (P.n_steps & 1u) * CAP;
    for (var i = lid; i < n; i += WG) {
        state_out[i] = cur[last + i];
        acc[i] = accs[i];
    }
    for (var r = lid; r < ny; r += WG) {
        trail[r] = trails[r];
    }
}
