// step.wgsl — one time step of every sphere (MODEL §2, §5, §8): the lattice
// bonds from the previous state, then finish_particle (common.wgsl).
// Dispatch: one invocation per strip of STRIP columns × ROWS rows, on a 2-D
// grid (x = strip along a row, workgroups of 64; y = band of ROWS rows from
// FIRST_ROW), so no invocation divides by nx. Two passes a step: row 0 alone
// with the base contacts (FIRST_ROW = 0, ROWS = 1), then the rows above in
// bands (FIRST_ROW = 1; contacts only with rows = "all").
// An invocation walks its strip column by column with a window of three
// columns × ROWS + 2 rows in registers and computes each bond inside the
// strip once, for both ends: with 8 × 4 strips, counting the strip's edge
// columns, about 5.1 bond evaluations and 1.9 state loads per sphere
// instead of 8 and 9 (software adapters load
// storage one lane and one component at a time, each load a loop of its
// own). Every sphere still adds its eight bonds in the gather order, so the
// state is bit-identical to the gather (step_particle in src/cpu/step.rs)
// and to CpuStepper::step_once.
// Accumulators (MODEL §8): row 0 keeps one vec4 per sphere (bottom_work and
// bottom_dx are per bottom sphere); the rows above add their terms, in the
// walk's order, into one AccTerms per strip: acc[nx + band · strips + strip]
// (see acc_len in src/gpu/step.rs). Only the flush's sums over spheres
// change order, as a reduction's do; each sphere's terms are the twin's.
// One dispatch per pass; the step index comes through a dynamic uniform
// offset.
//
// Bindings: step_bindings.wgsl.

// Columns per invocation (a pipeline constant; src/gpu/step.rs sizes the
// grid with the same value).
override STRIP: u32 = 8u;

// Rows per invocation, 1 … 4 (src/gpu/step.rs: MAX_STRIP_ROWS). The
// rows are written out one by one below, not looped over: llvmpipe keeps a
// looped-over array in memory and ran such a kernel 15× slower.
override ROWS: u32 = 4u;

// Whether this pipeline holds the base contacts (finish_particle): row 0's
// pass does, the pass of the rows above only when every row meets the base.
override CONTACTS: bool = true;

// The first row of band gid.y = 0: 0 for row 0's pass, 1 for the rows above.
override FIRST_ROW: u32 = 0u;

// Whether this step records the sample terms: the first step of a sampled
// batch runs the pipelines with SAMPLE = true, every other step those
// without, which leave the sample code out (a fifth of the time on
// llvmpipe, which would run it masked).
override SAMPLE: bool = false;

fn load(col: u32, row: u32) -> vec4<f32> {
    return state_in[row * P.nx + col];
}

// One column of the window: rows a − 1 (d), a … a + 3 (r0 … r3; those
// below a + ROWS) and a + ROWS (u), zero where a row does not exist.
struct Column {
    d: vec4<f32>,
    r0: vec4<f32>,
    r1: vec4<f32>,
    r2: vec4<f32>,
    r3: vec4<f32>,
    u: vec4<f32>,
}

// Which rows of the window exist for a strip from row a: d, r1 … r3 (only
// those below a + ROWS) and u; r0 always does. The same for every column.
struct Rows {
    a: u32,
    d: bool,
    r1: bool,
    r2: bool,
    r3: bool,
    u: bool,
}

fn strip_rows(a: u32) -> Rows {
    let ny = P.ny;
    return Rows(a, a > 0u, ROWS > 1u && a + 1u < ny, ROWS > 2u && a + 2u < ny,
                ROWS > 3u && a + 3u < ny, a + ROWS < ny);
}

fn load_column(col: u32, h: Rows) -> Column {
    let z = vec4<f32>(0.0);
    let a = h.a;
    var k = Column(z, load(col, a), z, z, z, z);
    if (h.d) { k.d = load(col, a - 1u); }
    if (h.r1) { k.r1 = load(col, a + 1u); }
    if (h.r2) { k.r2 = load(col, a + 2u); }
    if (h.r3) { k.r3 = load(col, a + 3u); }
    if (h.u) { k.u = load(col, a + ROWS); }
    return k;
}

// The bonds between column l and the next column r inside the strip, seen
// from l: h_j = l_j → r_j, up_j = l_j → r_{j+1}, dn_j = l_{j+1} → r_j
// (none where a row does not exist).
struct Between {
    h0: Bonds,
    h1: Bonds,
    h2: Bonds,
    h3: Bonds,
    up0: Bonds,
    up1: Bonds,
    up2: Bonds,
    dn0: Bonds,
    dn1: Bonds,
    dn2: Bonds,
}

fn between(l: Column, r: Column, h: Rows, sample: bool) -> Between {
    let z = Bonds(vec4<f32>(0.0), 0.0);
    var w = Between(bond(l.r0, r.r0, 1.0, false, sample), z, z, z, z, z, z, z, z, z);
    if (h.r1) {
        w.h1 = bond(l.r1, r.r1, 1.0, false, sample);
        w.up0 = bond(l.r0, r.r1, 1.0, true, sample);
        w.dn0 = bond(l.r1, r.r0, 1.0, true, sample);
    }
    if (h.r2) {
        w.h2 = bond(l.r2, r.r2, 1.0, false, sample);
        w.up1 = bond(l.r1, r.r2, 1.0, true, sample);
        w.dn1 = bond(l.r2, r.r1, 1.0, true, sample);
    }
    if (h.r3) {
        w.h3 = bond(l.r3, r.r3, 1.0, false, sample);
        w.up2 = bond(l.r2, r.r3, 1.0, true, sample);
        w.dn2 = bond(l.r3, r.r2, 1.0, true, sample);
    }
    return w;
}

// The strip's neighbours of one sphere `me` in the gather order (1,0)
// (1,1) (0,1) (−1,1) (−1,0) (−1,−1) (0,−1) (1,−1). Bonds inside the strip
// come computed (seen from their left or lower end): h_r, up_r, dn_rb from
// between(m, r), dn_l, h_l, up_lb from between(l, m), v_u and v_b the
// vertical ones above and below. `top` (the strip's top row: the bonds
// upwards go to row u) and `bottom` (its bottom row: downwards to row d)
// are constants at every call, so each call keeps one branch of each.
fn sums(me: vec4<f32>, right: bool, left: bool, up: bool, down: bool, top: bool, bottom: bool,
        h_r: Bonds, up_r: Bonds, v_u: Bonds, dn_l: Bonds, h_l: Bonds, up_lb: Bonds, v_b: Bonds,
        dn_rb: Bonds, l: Column, m: Column, r: Column, sample: bool) -> Bonds {
    var s = Bonds(vec4<f32>(0.0), 0.0);
    if (right) { s = add_pair(s, h_r, sample); }
    if (right && up) {
        if (top) { s = add_bond(s, me, r.u, 1.0, true, sample); } else { s = add_pair(s, up_r, sample); }
    }
    if (up) {
        if (top) { s = add_bond(s, me, m.u, 0.0, false, sample); } else { s = add_pair(s, v_u, sample); }
    }
    if (left && up) {
        if (top) { s = add_bond(s, me, l.u, -1.0, true, sample); } else { s = sub_pair(s, dn_l, sample); }
    }
    if (left) { s = sub_pair(s, h_l, sample); }
    if (left && down) {
        if (bottom) { s = add_bond(s, me, l.d, -1.0, true, sample); } else { s = sub_pair(s, up_lb, sample); }
    }
    if (down) {
        if (bottom) { s = add_bond(s, me, m.d, 0.0, false, sample); } else { s = sub_pair(s, v_b, sample); }
    }
    if (right && down) {
        if (bottom) { s = add_bond(s, me, r.d, 1.0, true, sample); } else { s = add_pair(s, dn_rb, sample); }
    }
    return s;
}

// Finishes sphere (col, row) with bond sums `b` and writes its state (and
// sample terms); returns its step for the accumulators and the trail.
fn emit(col: u32, row: u32, me: vec4<f32>, b: Bonds, wall: f32, sample: bool) -> Step {
    let i = row * P.nx + col;
    let ct = sphere_contacts(col, row, me, P.step0 + S.k, sample, CONTACTS);
    let o = finish_particle(col, row, me, b, ct, wall, sample);
    state_out[i] = o.state;
    if (sample) {
        obs0[i] = o.forces;
        obs1[i] = o.energies;
        obs2[i] = o.motion;
    }
    return o;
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
    let c0 = gid.x * STRIP;
    let a = FIRST_ROW + gid.y * ROWS;
    if (c0 >= nx || a >= P.ny) {
        return;
    }
    let c1 = min(c0 + STRIP, nx);
    let h = strip_rows(a);
    let hd = h.d;
    let h1 = h.r1;
    let h2 = h.r2;
    let h3 = h.r3;
    let hu = h.u;
    let sample = SAMPLE;
    let wall = W.w[S.k / 4u][S.k % 4u];
    let zero = vec4<f32>(0.0);
    let z = Bonds(zero, 0.0);
    let no_column = Column(zero, zero, zero, zero, zero, zero);
    let no_bonds = Between(z, z, z, z, z, z, z, z, z, z);

    // Window: columns c − 1 (l), c (m), c + 1 (r); p = between(l, m).
    var l = no_column;
    var m = load_column(c0, h);
    var p = no_bonds;
    if (c0 > 0u) {
        l = load_column(c0 - 1u, h);
        p = between(l, m, h, sample);
    }

    // x − wall of the strip's first column, per row, and the strip's sum of
    // the accumulator terms (rows above 0).
    var t0 = 0.0;
    var t1 = 0.0;
    var t2 = 0.0;
    var t3 = 0.0;
    var part = no_acc();
    for (var c = c0; c < c1; c++) {
        let left = c > 0u;
        let right = c + 1u < nx;
        var r = no_column;
        var n = no_bonds;
        if (right) {
            r = load_column(c + 1u, h);
            n = between(m, r, h, sample);
        }
        // Vertical bonds inside the strip: v_j = m_j → m_{j+1}.
        var v0 = z;
        var v1 = z;
        var v2 = z;
        if (h1) { v0 = bond(m.r0, m.r1, 0.0, false, sample); }
        if (h2) { v1 = bond(m.r1, m.r2, 0.0, false, sample); }
        if (h3) { v2 = bond(m.r2, m.r3, 0.0, false, sample); }

        // Row a; the arguments of a row's unused branches are z.
        let up0 = select(h1, hu, ROWS == 1u);
        let s0 = sums(m.r0, right, left, up0, hd, ROWS == 1u, true,
                      n.h0, n.up0, v0, p.dn0, p.h0, z, z, z, l, m, r, sample);
        let o0 = emit(c, a, m.r0, s0, wall, sample);
        if (c == c0) { t0 = o0.trail; }
        if (FIRST_ROW == 0u) {
            acc[c] = add_acc(acc[c], o0.acc);
        } else {
            part = add_acc(part, o0.acc);
        }
        if (h1) {
            let up1 = select(h2, hu, ROWS == 2u);
            let s1 = sums(m.r1, right, left, up1, true, ROWS == 2u, false,
                          n.h1, n.up1, v1, p.dn1, p.h1, p.up0, v0, n.dn0, l, m, r, sample);
            let o1 = emit(c, a + 1u, m.r1, s1, wall, sample);
            if (c == c0) { t1 = o1.trail; }
            part = add_acc(part, o1.acc);
        }
        if (h2) {
            let up2 = select(h3, hu, ROWS == 3u);
            let s2 = sums(m.r2, right, left, up2, true, ROWS == 3u, false,
                          n.h2, n.up2, v2, p.dn2, p.h2, p.up1, v1, n.dn1, l, m, r, sample);
            let o2 = emit(c, a + 2u, m.r2, s2, wall, sample);
            if (c == c0) { t2 = o2.trail; }
            part = add_acc(part, o2.acc);
        }
        if (h3) {
            let s3 = sums(m.r3, right, left, hu, true, true, false,
                          n.h3, z, z, z, p.h3, p.up2, v2, n.dn2, l, m, r, sample);
            let o3 = emit(c, a + 3u, m.r3, s3, wall, sample);
            if (c == c0) { t3 = o3.trail; }
            part = add_acc(part, o3.acc);
        }

        l = m;
        m = r;
        p = n;
    }
    if (FIRST_ROW != 0u) {
        let strips = (nx + STRIP - 1u) / STRIP;
        let k = nx + gid.y * strips + gid.x;
        acc[k] = add_acc(acc[k], part);
    }
    if (c0 == 0u) {
        update_trail(a, t0);
        if (h1) { update_trail(a + 1u, t1); }
        if (h2) { update_trail(a + 2u, t2); }
        if (h3) { update_trail(a + 3u, t3); }
    }
}
