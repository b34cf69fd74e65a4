// step_ensemble_columns.wgsl — the ensemble's step loop for software
// adapters (llvmpipe), a single small slider being an ensemble of one:
// workgroup s runs system s with an invocation per column walking it
// upwards (walk_wg.wgsl). An invocation per sphere would run every sphere
// through the base-contact code (llvmpipe executes all branches, masked),
// load nine neighbours from workgroup memory per sphere and switch between
// 8-lane batches at two barriers a step; a column walker keeps a window of
// three rows × three columns in registers, computes the vertical bond once
// for both ends, compiles the contacts only into row 0 (unless
// REST_CONTACTS) and needs one barrier a step (the state ping-pongs between
// the halves of `cur`). The results are the same bits as
// step_ensemble.wgsl and the CPU twin.
// Every system of an ensemble has the same X × Y, which the pipeline
// constants carry; each has its own parameters, base and walls.
// reduce_ensemble (step_ensemble.wgsl) then sums the observed systems.
// Dispatch: one workgroup of WG ≥ X invocations per system.
// Bindings: ensemble_bindings.wgsl; the walk, its pipeline constants and
// workgroup arrays: walk_wg.wgsl (CAP, ROWS, NX per system; REST_CONTACTS
// when any system's rows above 0 meet the base).

// The piston wall of system sys's step k (walk_wg.wgsl).
fn wall_at(sys: u32, k: u32) -> f32 {
    return walls[sys * WALLS_CAP + k];
}

@compute @workgroup_size(WG)
fn step_ensemble_columns(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_index) lid: u32) {
    let sys = wid.x;
    P = PS[sys];
    let n = CAP;
    let off = sys * n;
    for (var i = lid; i < n; i += WG) {
        let s = state[off + i];
        cur[i] = vec4<f32>(s.x - P.shift, s.y, s.z, s.w);
        accs[i] = acc_work(acc[off + i]);
    }
    for (var r = lid; r < ROWS; r += WG) {
        trails[r] = trail[sys * ROWS + r];
    }
    // Column lid's impulses so far, kept at its row-0 sphere (walk_wg.wgsl).
    col_imp = vec4<f32>(0.0);
    if (lid < NX) {
        col_imp = acc_impulse(acc[off + lid]);
    }
    workgroupBarrier();

    let n_steps = P.n_steps;
    walk_steps(lid, sys, n_steps, P.sample != 0u);

    let last = (n_steps & 1u) * CAP;
    for (var i = lid; i < n; i += WG) {
        state[off + i] = cur[last + i];
        // i < NX: row 0, sphere lid itself (WG ≥ NX).
        var imp = vec4<f32>(0.0);
        if (i < NX) {
            imp = col_imp;
        }
        acc[off + i] = vec_acc(accs[i], imp);
    }
    for (var r = lid; r < ROWS; r += WG) {
        trail[sys * ROWS + r] = trails[r];
    }
}
