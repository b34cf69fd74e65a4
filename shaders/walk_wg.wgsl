// walk_wg.wgsl — one step of a small slider held in workgroup memory, an
// invocation per column walking it upwards (step_ensemble_columns.wgsl),
// with its pipeline constants and workgroup arrays; the stage file
// declares obs0–2, `P` and `fn wall_at(sys: u32, k: u32) -> f32`, the
// piston wall of step k.
// An invocation keeps a window of three rows × three columns in
// registers: three loads per sphere, the vertical bond computed once for
// both ends, contacts compiled only into the row-0 call unless
// REST_CONTACTS. Every sphere adds its eight bonds in the gather order, so
// results are bit-identical to gather_wg.wgsl and to the CPU twin
// (step_particle in src/cpu/step.rs) on llvmpipe.

// Invocations per workgroup, ≥ NX.
override WG: u32 = 32u;
// The slider's size as pipeline constants, not uniforms: CAP = spheres
// (n), CAP2 = 2 n, ROWS = rows (ny), NX = columns. They size the
// workgroup arrays and bound the row walk, so both are constants at
// pipeline creation. Read from the uniform P they cost ~10 ms a
// batch in lavapipe's compiler (perf), 0.2e6 instead of 4.5e6
// particle-steps/s at 10 steps a batch: apparently it re-specialises a
// shader on uniform values that bound loops (DEVELOPERS.md).
override CAP: u32 = 256u;
override CAP2: u32 = 512u;
override ROWS: u32 = 8u;
override NX: u32 = 32u;
// Whether rows above 0 meet the base (contact.rows = "all"; in the
// ensemble, in any system).
override REST_CONTACTS: bool = false;

// The state, twice: step k reads half k % 2 and writes the other.
var<workgroup> cur: array<vec4<f32>, CAP2>;
// Running work terms per sphere, and column 0's trail per row.
var<workgroup> accs: array<vec4<f32>, CAP>;
// The running impulses of this invocation's column, summed over its rows
// in the walk's order (kept at the column's row-0 sphere in `acc`, the
// rows above holding 0): they are sums only, like step.wgsl's strips, and
// a workgroup array of them would not leave room for the largest sliders.
var<private> col_imp: vec4<f32>;
var<workgroup> trails: array<vec2<f32>, ROWS>;

// One row of the window: columns c − 1, c, c + 1 (zero where absent).
struct Row3 {
    l: vec4<f32>,
    m: vec4<f32>,
    r: vec4<f32>,
}

fn load_row(h: u32, c: u32, row: u32, left: bool, right: bool) -> Row3 {
    let i = h + row * NX + c;
    var w = Row3(vec4<f32>(0.0), cur[i], vec4<f32>(0.0));
    if (left) { w.l = cur[i - 1u]; }
    if (right) { w.r = cur[i + 1u]; }
    return w;
}

// Bond sums of the middle sphere of row m in the gather order; `below` is
// the vertical bond from the sphere under it (seen from there). Also
// returns the vertical bond to the sphere above, for the next row.
struct Walk {
    b: Bonds,
    up: Bonds,
}

fn walk_bonds(d: Row3, m: Row3, u: Row3, below: Bonds, left: bool, right: bool, down: bool, up: bool, sample: bool) -> Walk {
    let none = Bonds(vec4<f32>(0.0), 0.0);
    var b = none;
    var v = none;
    if (right) { b = add_bond(b, m.m, m.r, 1.0, false, sample); }
    if (right && up) { b = add_bond(b, m.m, u.r, 1.0, true, sample); }
    if (up) {
        v = bond(m.m, u.m, 0.0, false, sample);
        b = add_pair(b, v, sample);
    }
    if (left && up) { b = add_bond(b, m.m, u.l, -1.0, true, sample); }
    if (left) { b = add_bond(b, m.m, m.l, -1.0, false, sample); }
    if (left && down) { b = add_bond(b, m.m, d.l, -1.0, true, sample); }
    if (down) { b = sub_pair(b, below, sample); }
    if (right && down) { b = add_bond(b, m.m, d.r, 1.0, true, sample); }
    return Walk(b, v);
}

// Integrates sphere (c, row) from its bond sums and writes its next state
// to half `dst`, its accumulators, (column 0) its trail and, when
// sampling, its sample terms at obs0–2[oi + sphere].
fn walk_finish(dst: u32, oi: u32, c: u32, row: u32, me: vec4<f32>, b: Bonds, wall: f32, step: u32, sample: bool, contacts: bool) {
    let i = row * NX + c;
    let ct = sphere_contacts(c, row, me, step, sample, contacts);
    let o = finish_particle(c, row, me, b, ct, wall, sample);
    cur[dst + i] = o.state;
    // Field by field, as add_acc: the work terms per sphere, the impulses
    // per column.
    accs[i] = accs[i] + acc_work(o.acc);
    col_imp = col_imp + acc_impulse(o.acc);
    if (c == 0u) {
        let t = trails[row];
        trails[row] = vec2<f32>(max(t.x, o.trail), min(t.y, o.trail));
    }
    if (sample) {
        obs0[oi + i] = o.forces;
        obs1[oi + i] = o.energies;
        obs2[oi + i] = o.motion;
    }
}

// One step k of column c with the piston at `wall`: reads half k % 2 of
// `cur`, writes the other.
fn column_step(k: u32, oi: u32, c: u32, left: bool, right: bool, wall: f32, sample: bool) {
    let ny = ROWS;
    let none = Bonds(vec4<f32>(0.0), 0.0);
    let no_row = Row3(vec4<f32>(0.0), vec4<f32>(0.0), vec4<f32>(0.0));
    let src = (k & 1u) * CAP;
    let dst = CAP - src;
    // Row 0, the one that meets the base.
    var m = load_row(src, c, 0u, left, right);
    var u = no_row;
    let up0 = ny > 1u;
    if (up0) { u = load_row(src, c, 1u, left, right); }
    let w0 = walk_bonds(no_row, m, u, none, left, right, false, up0, sample);
    let step = P.step0 + k;
    walk_finish(dst, oi, c, 0u, m.m, w0.b, wall, step, sample, true);
    var below = w0.up;
    // Rows 1 … ny − 1.
    for (var r = 1u; r < ny; r++) {
        let d = m;
        m = u;
        let up = r + 1u < ny;
        u = no_row;
        if (up) { u = load_row(src, c, r + 1u, left, right); }
        let w = walk_bonds(d, m, u, below, left, right, true, up, sample);
        walk_finish(dst, oi, c, r, m.m, w.b, wall, step, sample, REST_CONTACTS);
        below = w.up;
    }
}

// A batch of n_steps steps of system `sys` (its sample terms go to obs0–2
// from sys · CAP), invocation c walking column c.
// Only the first step may sample (`sample0`): it is peeled off so that the
// other steps are compiled without the sample terms, which software
// adapters would otherwise run, masked, every step.
fn walk_steps(c: u32, sys: u32, n_steps: u32, sample0: bool) {
    let live = c < NX;
    let left = c > 0u;
    let right = c + 1u < NX;
    let oi = sys * CAP;
    if (n_steps > 0u) {
        if (live) { column_step(0u, oi, c, left, right, wall_at(sys, 0u), sample0); }
        workgroupBarrier();
    }
    for (var k = 1u; k < n_steps; k++) {
        if (live) { column_step(k, oi, c, left, right, wall_at(sys, k), false); }
        workgroupBarrier();
    }
}
