// gather_wg.wgsl — the bond sums of sphere i from the state in workgroup
// memory `cur` (declared by the stage file: step_loop.wgsl,
// step_ensemble.wgsl), in the gather order of step.wgsl:
// (1,0) (1,1) (0,1) (−1,1) (−1,0) (−1,−1) (0,−1) (1,−1).
// Mirrors step_particle in src/cpu/step.rs.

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
