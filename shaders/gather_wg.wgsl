// gather_wg.wgsl — one step of sphere i of a slider held in workgroup
// memory `cur`, for step_ensemble.wgsl (which declares `cur` and obs0–2):
// its bond sums in the gather order
// (1,0) (1,1) (0,1) (−1,1) (−1,0) (−1,−1) (0,−1) (1,−1), then
// finish_particle (common.wgsl). Mirrors step_particle in src/cpu/step.rs.

// left/right/down/up: whether the neighbour on that side exists (computed
// once by the caller, outside its step loop).
fn gather_bonds(i: u32, nx: u32, me: vec4<f32>, left: bool, right: bool, down: bool, up: bool, sample: bool) -> Bonds {
    var b = Bonds(vec4<f32>(0.0), 0.0);
    if (right) { b = add_bond(b, me, cur[i + 1u], 1.0, false, sample); }
    if (right && up) { b = add_bond(b, me, cur[i + 1u + nx], 1.0, true, sample); }
    if (up) { b = add_bond(b, me, cur[i + nx], 0.0, false, sample); }
    if (left && up) { b = add_bond(b, me, cur[i - 1u + nx], -1.0, true, sample); }
    if (left) { b = add_bond(b, me, cur[i - 1u], -1.0, false, sample); }
    if (left && down) { b = add_bond(b, me, cur[i - 1u - nx], -1.0, true, sample); }
    if (down) { b = add_bond(b, me, cur[i - nx], 0.0, false, sample); }
    if (right && down) { b = add_bond(b, me, cur[i + 1u - nx], 1.0, true, sample); }
    return b;
}

// What step_wg returns: the sphere's next state and its running
// accumulators and trail extremes (max, min of x − wall; column 0 only).
struct WgStep {
    next: vec4<f32>,
    acc: AccTerms,
    trail: vec2<f32>,
}

// One step of sphere i = (col, row) with running sums `a` and `t`; the sample
// terms go to obs0–2[oi] when `sample`.
fn step_wg(i: u32, oi: u32, col: u32, row: u32, left: bool, right: bool, down: bool, up: bool, a: AccTerms, t: vec2<f32>, wall: f32, step: u32, sample: bool) -> WgStep {
    let me = cur[i];
    let b = gather_bonds(i, P.nx, me, left, right, down, up, sample);
    let ct = sphere_contacts(col, row, me, step, sample, true);
    let o = finish_particle(col, row, me, b, ct, wall, sample);
    var r = WgStep(o.state, add_acc(a, o.acc), t);
    if (col == 0u) {
        r.trail = vec2<f32>(max(t.x, o.trail), min(t.y, o.trail));
    }
    if (sample) {
        obs0[oi] = o.forces;
        obs1[oi] = o.energies;
        obs2[oi] = o.motion;
    }
    return r;
}
