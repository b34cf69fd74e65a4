// step.wgsl — one time step of every sphere (MODEL §2, §5, §8): the lattice
// bonds from the previous state, then finish_particle (common.wgsl).
// Dispatch: one invocation per strip of STRIP columns × 2 rows, on a 2-D grid
// (x = strip along a row, workgroups of 64; y = row pair from FIRST_PAIR),
// so no invocation divides by nx. An invocation walks its strip column by
// column with a window of three columns × four rows in registers and
// computes each bond inside the strip once, for both ends: with 8 columns,
// about 5.75 bond evaluations and 2.5 state loads per sphere instead of 8
// and 9 (software adapters load storage one lane and one component at a
// time). Every sphere still adds its eight
// bonds in the gather order, so the result is bit-identical to the gather
// (step_particle in src/cpu/step.rs) and to CpuStepper::step_once.
// One dispatch per step (two with the bottom pair apart); the step index
// comes through a dynamic uniform offset.
//
// Bindings: step_bindings.wgsl.

// Columns per invocation (a pipeline constant; src/gpu/stepper.rs sizes the
// grid with the same value).
override STRIP: u32 = 8u;

// Whether this pipeline holds the base contacts (finish_particle): the
// bottom row pair's pipeline does, the one of the pairs above does not
// (unless every row meets the base; src/gpu/stepper.rs).
override CONTACTS: bool = true;

// The row pair of gid.y = 0: 0 for the pipeline that holds the base
// contacts, 1 for the pipeline of the rows above them (CONTACTS = false).
override FIRST_PAIR: u32 = 0u;

// Whether this step records the sample terms: the first step of a sampled
// batch runs the pipelines with SAMPLE = true, every other step those
// without, which leave the sample code out (a fifth of the time on
// llvmpipe, which would run it masked).
override SAMPLE: bool = false;

fn load(col: u32, row: u32) -> vec4<f32> {
    return state_in[row * P.nx + col];
}

// The states of one column in rows d = a − 1, a, b = a + 1, u = a + 2
// (zero where a row does not exist).
struct Column {
    d: vec4<f32>,
    a: vec4<f32>,
    b: vec4<f32>,
    u: vec4<f32>,
}

fn load_column(col: u32, a_row: u32, hd: bool, hb: bool, hu: bool) -> Column {
    var k = Column(vec4<f32>(0.0), load(col, a_row), vec4<f32>(0.0), vec4<f32>(0.0));
    if (hd) { k.d = load(col, a_row - 1u); }
    if (hb) { k.b = load(col, a_row + 1u); }
    if (hu) { k.u = load(col, a_row + 2u); }
    return k;
}

// The four bonds between column l and the next column r inside the strip,
// seen from l: a→a, b→b, a→b, b→a (none where row b does not exist).
struct Between {
    aa: Bonds,
    bb: Bonds,
    ab: Bonds,
    ba: Bonds,
}

fn between(l: Column, r: Column, hb: bool, sample: bool) -> Between {
    let none = Bonds(vec4<f32>(0.0), 0.0);
    var w = Between(bond(l.a, r.a, 1.0, false, sample), none, none, none);
    if (hb) {
        w.bb = bond(l.b, r.b, 1.0, false, sample);
        w.ab = bond(l.a, r.b, 1.0, true, sample);
        w.ba = bond(l.b, r.a, 1.0, true, sample);
    }
    return w;
}

// Finishes sphere (col, row) with bond sums `b`, writes its results and
// returns its x − wall (the caller keeps column 0's for the trail).
fn emit(col: u32, row: u32, me: vec4<f32>, b: Bonds, wall: f32, sample: bool) -> f32 {
    let i = row * P.nx + col;
    let o = finish_particle(col, row, me, b, wall, sample, CONTACTS);
    state_out[i] = o.state;
    let a = acc[i];
    acc[i] = vec4<f32>(a.x + o.acc.x, a.y + o.acc.y, a.z + o.acc.z, a.w + o.acc.w);
    if (sample) {
        obs0[i] = o.obs0;
        obs1[i] = o.obs1;
        obs2[i] = o.obs2;
    }
    return o.trail;
}

// Column 0's running extremes of x − wall, updated once per invocation
// rather than under a branch for every sphere (software adapters run it,
// masked, for all of them).
fn update_trail(row: u32, x: f32) {
    let t = trail[row];
    trail[row] = vec2<f32>(max(t.x, x), min(t.y, x));
}

@compute @workgroup_size(64)
fn step(@builtin(global_invocation_id) gid: vec3<u32>) {
    let nx = P.nx;
    let ny = P.ny;
    let c0 = gid.x * STRIP;
    // Rows of the strip: a (lower) and b = a + 1; d = a − 1 below, u = a + 2
    // above (struct Column).
    let a_row = (gid.y + FIRST_PAIR) * 2u;
    if (c0 >= nx || a_row >= ny) {
        return;
    }
    let c1 = min(c0 + STRIP, nx);
    let b_row = a_row + 1u;
    let hb = b_row < ny;
    let hd = a_row > 0u;
    let hu = a_row + 2u < ny;
    let sample = SAMPLE;
    let wall = W.w[S.k / 4u][S.k % 4u];
    let zero = vec4<f32>(0.0);
    let none = Bonds(zero, 0.0);
    let no_column = Column(zero, zero, zero, zero);
    let no_bonds = Between(none, none, none, none);

    // Window: columns c − 1 (l), c (m), c + 1 (r); p = between(l, m).
    var l = no_column;
    var m = load_column(c0, a_row, hd, hb, hu);
    var p = no_bonds;
    if (c0 > 0u) {
        l = load_column(c0 - 1u, a_row, hd, hb, hu);
        p = between(l, m, hb, sample);
    }

    // x − wall of the strip's first column, rows a and b.
    var first_a = 0.0;
    var first_b = 0.0;
    for (var c = c0; c < c1; c++) {
        let left = c > 0u;
        let right = c + 1u < nx;
        var r = no_column;
        var n = no_bonds;
        if (right) {
            r = load_column(c + 1u, a_row, hd, hb, hu);
            n = between(m, r, hb, sample);
        }
        var v = none;
        if (hb) { v = bond(m.a, m.b, 0.0, false, sample); }

        // Sphere (c, a), gather order (1,0) (1,1) (0,1) (−1,1) (−1,0)
        // (−1,−1) (0,−1) (1,−1).
        var s = none;
        if (right) { s = add_pair(s, n.aa, sample); }
        if (right && hb) { s = add_pair(s, n.ab, sample); }
        if (hb) { s = add_pair(s, v, sample); }
        if (left && hb) { s = sub_pair(s, p.ba, sample); }
        if (left) { s = sub_pair(s, p.aa, sample); }
        if (left && hd) { s = add_bond(s, m.a, l.d, -1.0, true, sample); }
        if (hd) { s = add_bond(s, m.a, m.d, 0.0, false, sample); }
        if (right && hd) { s = add_bond(s, m.a, r.d, 1.0, true, sample); }
        let ta = emit(c, a_row, m.a, s, wall, sample);
        if (c == c0) { first_a = ta; }

        // Sphere (c, b).
        if (hb) {
            var t = none;
            if (right) { t = add_pair(t, n.bb, sample); }
            if (right && hu) { t = add_bond(t, m.b, r.u, 1.0, true, sample); }
            if (hu) { t = add_bond(t, m.b, m.u, 0.0, false, sample); }
            if (left && hu) { t = add_bond(t, m.b, l.u, -1.0, true, sample); }
            if (left) { t = sub_pair(t, p.bb, sample); }
            if (left) { t = sub_pair(t, p.ab, sample); }
            t = sub_pair(t, v, sample);
            if (right) { t = add_pair(t, n.ba, sample); }
            let tb = emit(c, b_row, m.b, t, wall, sample);
            if (c == c0) { first_b = tb; }
        }

        l = m;
        m = r;
        p = n;
    }
    if (c0 == 0u) {
        update_trail(a_row, first_a);
        if (hb) { update_trail(b_row, first_b); }
    }
}
