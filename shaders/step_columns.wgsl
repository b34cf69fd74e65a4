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

// The piston wall of step k (walk_wg.wgsl); one slider, so `sys` is 0.
fn wall_at(sys: u32, k: u32) -> f32 {
    return W.w[k / 4u][k % 4u];
}

@compute @workgroup_size(WG)
fn step_columns(@builtin(local_invocation_index) lid: u32) {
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

    walk_steps(lid, 0u, P.n_steps, P.sample != 0u);

    let last = (P.n_steps & 1u) * CAP;
    for (var i = lid; i < n; i += WG) {
        state_out[i] = cur[last + i];
        acc[i] = accs[i];
    }
    for (var r = lid; r < ny; r += WG) {
        trail[r] = trails[r];
    }
}
