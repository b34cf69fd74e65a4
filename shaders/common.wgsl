// common.wgsl — the parameter struct, the force laws (MODEL §2) and the
// per-sphere step (MODEL §5, §8) shared by step.wgsl and the ensemble kernels.
// Mirrors src/cpu/laws.rs and src/cpu/step.rs: the same operations in the
// same grouping, sums as chains of single additions, no fma, so that f32
// results match the CPU twin bit for bit on llvmpipe.
//
// The stage file declares `P` (this system's StepParams: a uniform, or a
// private copy of one entry of an array for the ensemble kernel) and
// `base` (storage, read, array<vec2<f32>>: (δx, z) per base sphere).

// Keep in sync with StepParams in src/gpu/layout.rs.
struct StepParams {
    nx: u32,
    ny: u32,
    n: u32,
    base_len: u32,
    base_origin: i32,
    all_rows: u32,
    verlet: u32,
    n_steps: u32,
    sample: u32,
    observe: u32,
    base_start: u32,
    step0: u32,
    k1: f32,
    k2: f32,
    d2: f32,
    eta1: f32,
    eta2: f32,
    k_sb: f32,
    k_p: f32,
    g: f32,
    top_f: f32,
    dt: f32,
    half_dt: f32,
    shift: f32,
    break_length: f32,
    beta: f32,
    inv_tau_c: f32,
    slot_start: u32,
    stats_start: u32,
    attach_first: u32,
    attach_end: u32,
    alpha: f32,
    inv_v_ref: f32,
    age_in_tension: u32,
    pad5: u32,
    pad6: u32,
}

struct Spring {
    f: vec2<f32>,
    ext: f32,
}

// MODEL §2: F_i = k (|r_ij| − d) r̂_ij, r = r_j − r_i = (dx, dy).
fn spring_force(dx: f32, dy: f32, k: f32, d: f32) -> Spring {
    let len = sqrt(dx * dx + dy * dy);
    let ext = len - d;
    let s = k * ext / len;
    return Spring(vec2<f32>(s * dx, s * dy), ext);
}

// MODEL §2: F_i = η (v_j − v_i), dv = v_j − v_i.
fn pair_damping(eta: f32, dv: vec2<f32>) -> vec2<f32> {
    return vec2<f32>(eta * dv.x, eta * dv.y);
}

struct Contact {
    on: bool,
    f: vec2<f32>,
    ext: f32,
}

// MODEL §2: junction spring k_sb (|r| − 1) r̂ while |r|² < 1 (compressed).
fn contact_force(dx: f32, dy: f32, k_sb: f32) -> Contact {
    let r2 = dx * dx + dy * dy;
    if (r2 < 1.0) {
        let len = sqrt(r2);
        let ext = len - 1.0;
        let s = k_sb * ext / len;
        return Contact(true, vec2<f32>(s * dx, s * dy), ext);
    }
    return Contact(false, vec2<f32>(0.0, 0.0), 0.0);
}

// MODEL §2: the piston pushes, never pulls: k_p max(wall − x, 0).
fn piston_force(k_p: f32, wall: f32, x: f32) -> f32 {
    let c = wall - x;
    if (c > 0.0) {
        return k_p * c;
    }
    return 0.0;
}

// MODEL §2 [ext]: the attached load point's spring pulls as well as pushes.
fn load_point_force(k_p: f32, wall: f32, x: f32) -> f32 {
    return k_p * (wall - x);
}

// The driver's force on sphere (col, row): the push-only piston, or with
// P.attach_end > 0 the attached load point on rows [attach_first,
// attach_end) of column 0.
fn driver_force(col: u32, row: u32, wall: f32, x: f32) -> f32 {
    if (P.attach_end == 0u) {
        return piston_force(P.k_p, wall, x);
    }
    if (col == 0u && row >= P.attach_first && row < P.attach_end) {
        return load_point_force(P.k_p, wall, x);
    }
    return 0.0;
}

// ln(1 + u) for u ≥ 0 by basic operations only, one rounding each: 1 + u
// = m 2^e with m in [√½, √2), ln m = 2 atanh z, z = (m − 1)/(m + 1), by its
// series to z⁹. llvmpipe's log is not IEEE-exact; this is the f32 twin's
// Real::ln1p_twin bit for bit.
fn ln1p_twin(u: f32) -> f32 {
    let x = 1.0 + u;
    let bits = bitcast<u32>(x);
    var e = i32((bits >> 23u) & 0xffu) - 127;
    var m = bitcast<f32>((bits & 0x007fffffu) | 0x3f800000u);
    if (m > 1.4142135381698608) {
        m = m * 0.5;
        e = e + 1;
    }
    let z = (m - 1.0) / (m + 1.0);
    let z2 = z * z;
    var p = 0.1111111119389534;
    p = p * z2 + 0.1428571492433548;
    p = p * z2 + 0.2000000029802322;
    p = p * z2 + 0.3333333432674408;
    p = p * z2 + 1.0;
    return f32(e) * 0.6931471824645996 + (2.0 * z) * p;
}

// MODEL §7 [ext], the direct effect: s(v) = 1 + α ln(1 + |v_x|/v_ref).
fn direct_factor(alpha: f32, inv_v_ref: f32, vx: f32) -> f32 {
    return 1.0 + alpha * ln1p_twin(abs(vx) * inv_v_ref);
}

// Running sums over a sphere's bonds: (spring x, spring y, damping x,
// damping y) and the lattice energy (a quarter of k ext² per bond end).
struct Bonds {
    f: vec4<f32>,
    pe: f32,
}

// One lattice bond of sphere `me` to neighbour `nb` at column offset dc, on
// `me`: (spring x, spring y, damping x, damping y) and ¼ k ext² (only when
// `sample`). Seen from `nb` the force is exactly the negative (IEEE
// subtraction is antisymmetric) and the energy the same, so a kernel may
// compute a bond once for both ends (step.wgsl). Mirrors bond in
// src/cpu/step.rs.
fn bond(me: vec4<f32>, nb: vec4<f32>, dc: f32, diag: bool, sample: bool) -> Bonds {
    let rel = vec4<f32>(nb.x - me.x, nb.y - me.y, nb.z - me.z, nb.w - me.w);
    var k = P.k1;
    var d = 1.0;
    var eta = P.eta1;
    if (diag) {
        k = P.k2;
        d = P.d2;
        eta = P.eta2;
    }
    let s = spring_force(dc + rel.x, rel.y, k, d);
    let dp = pair_damping(eta, rel.zw);
    var pe = 0.0;
    if (sample) {
        pe = 0.25 * k * s.ext * s.ext;
    }
    return Bonds(vec4<f32>(s.f.x, s.f.y, dp.x, dp.y), pe);
}

// Adds bond `b` (seen from this sphere) to the running sums, one addition per
// component (add_bond in src/cpu/step.rs).
fn add_pair(acc: Bonds, b: Bonds, sample: bool) -> Bonds {
    var out = acc;
    out.f = vec4<f32>(acc.f.x + b.f.x, acc.f.y + b.f.y, acc.f.z + b.f.z, acc.f.w + b.f.w);
    if (sample) {
        out.pe = acc.pe + b.pe;
    }
    return out;
}

// Adds bond `b` seen from its other end: acc − f equals acc + (−f) exactly.
fn sub_pair(acc: Bonds, b: Bonds, sample: bool) -> Bonds {
    var out = acc;
    out.f = vec4<f32>(acc.f.x - b.f.x, acc.f.y - b.f.y, acc.f.z - b.f.z, acc.f.w - b.f.w);
    if (sample) {
        out.pe = acc.pe + b.pe;
    }
    return out;
}

// One lattice bond of sphere `me` to neighbour `nb`, added to the sums.
fn add_bond(acc: Bonds, me: vec4<f32>, nb: vec4<f32>, dc: f32, diag: bool, sample: bool) -> Bonds {
    return add_pair(acc, bond(me, nb, dc, diag, sample), sample);
}

// A sphere's sample terms at a sampled step (MODEL §8), in three groups
// of four, one storage buffer each (obs0–obs2; their sums are the sample),
// and what it adds to the accumulators each step. Keep in sync with
// ForceTerms, EnergyTerms, MotionTerms and AccTerms in src/stepper.rs
// (tests/shaders.rs checks every field's offset).
struct ForceTerms {
    base_fx: f32,
    base_fy: f32,
    piston_f: f32,
    junctions: f32,
}

struct EnergyTerms {
    kinetic: f32,
    lattice: f32,
    contact: f32,
    gravity: f32,
}

struct MotionTerms {
    ux: f32,
    vx: f32,
    bottom_contact: f32,
    pad: f32,
}

// Two vec4s: the work terms, then the impulses F dt (impulse_pad is 0).
struct AccTerms {
    piston_work: f32,
    dissipation: f32,
    bottom_work: f32,
    bottom_dx: f32,
    piston_impulse: f32,
    base_impulse_x: f32,
    base_impulse_y: f32,
    impulse_pad: f32,
}

fn no_acc() -> AccTerms {
    return AccTerms(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
}

// AccTerms as two vec4s (work, impulses) and back, for the column walker's
// workgroup arrays and the reductions: llvmpipe ran an array of these
// structs in workgroup memory 12 % slower than one of vec4 at 32 × 8
// (BENCHMARKS.md).
fn acc_work(a: AccTerms) -> vec4<f32> {
    return vec4<f32>(a.piston_work, a.dissipation, a.bottom_work, a.bottom_dx);
}

fn acc_impulse(a: AccTerms) -> vec4<f32> {
    return vec4<f32>(a.piston_impulse, a.base_impulse_x, a.base_impulse_y, a.impulse_pad);
}

fn vec_acc(w: vec4<f32>, i: vec4<f32>) -> AccTerms {
    return AccTerms(w.x, w.y, w.z, w.w, i.x, i.y, i.z, i.w);
}

// Field by field a + b, one addition each (src/stepper.rs: AccTerms::add).
fn add_acc(a: AccTerms, b: AccTerms) -> AccTerms {
    return AccTerms(a.piston_work + b.piston_work, a.dissipation + b.dissipation,
                    a.bottom_work + b.bottom_work, a.bottom_dx + b.bottom_dx,
                    a.piston_impulse + b.piston_impulse, a.base_impulse_x + b.base_impulse_x,
                    a.base_impulse_y + b.base_impulse_y, a.impulse_pad + b.impulse_pad);
}

struct Step {
    state: vec4<f32>,
    acc: AccTerms,
    forces: ForceTerms,
    energies: EnergyTerms,
    motion: MotionTerms,
    trail: f32,
}

// A sphere's terms from the base this step: force, junctions, their
// energy (when sampled), and with adhesion the energy of the junctions that
// broke. Mirrors Contacts in src/cpu/step.rs.
struct Contacts {
    f: vec2<f32>,
    n: f32,
    pe: f32,
    lost: f32,
}

fn no_contacts() -> Contacts {
    return Contacts(vec2<f32>(0.0, 0.0), 0.0, 0.0, 0.0);
}

// Whether junctions hold in tension and age (MODEL §7; junctions.wgsl).
override ADHESION: bool = false;
// The direct effect (MODEL §7 [ext]) in some system of the dispatch; one
// with P.alpha = 0 then gets s = 1 and adds +0 to its dissipation, the
// CPU's bits.
override DIRECT: bool = false;

fn add_contact(ct: Contacts, f: vec2<f32>, ext: f32, sample: bool) -> Contacts {
    var o = ct;
    o.f = vec2<f32>(ct.f.x + f.x, ct.f.y + f.y);
    o.n = ct.n + 1.0;
    if (sample) {
        o.pe = ct.pe + 0.5 * P.k_sb * ext * ext;
    }
    return o;
}

// The geometric contacts of a sphere at (x, y) (MODEL §2): candidates
// ⌊x⌋ − 1 … ⌊x⌋ + 2 (|δx| < 0.5); this system's base spheres are
// base[base_start .. base_start + base_len]. Mirrors base_contacts in
// src/cpu/step.rs.
fn base_contacts(x: f32, y: f32, sample: bool) -> Contacts {
    var ct = no_contacts();
    let j0 = i32(floor(x)) - 1;
    for (var m = 0; m < 4; m++) {
        let j_rel = j0 + m;
        let bi = j_rel + P.base_origin;
        if (bi < i32(P.base_start) || bi >= i32(P.base_start + P.base_len)) {
            continue;
        }
        let d = base_offset(j_rel, bi, x, y);
        let c = contact_force(d.x, d.y, P.k_sb);
        if (c.on) {
            ct = add_contact(ct, c.f, c.ext, sample);
        }
    }
    return ct;
}

// The offset (dx, dy) from a sphere at (x, y) to base sphere bi, j_rel
// from the frame's origin (MODEL §2). Mirrors base_offset in
// src/cpu/step.rs.
fn base_offset(j_rel: i32, bi: i32, x: f32, y: f32) -> vec2<f32> {
    let bs = base[bi];
    return vec2<f32>((f32(j_rel) + bs.x) - x, bs.y - y);
}

// Piston, gravity, integration and measurement terms of sphere (col, row)
// whose bond sums are `b` and base terms `ct` (sphere_contacts in
// junctions.wgsl; callers compile the contacts only where a sphere can
// meet the base: software adapters run every branch, masked, for every
// lane, and four contact candidates were a third of step.wgsl's time on
// llvmpipe at 2048 × 512). Mirrors finish_particle in src/cpu/step.rs.
fn finish_particle(col: u32, row: u32, me: vec4<f32>, b: Bonds, ct: Contacts, wall: f32, sample: bool) -> Step {
    let ux = me.x;
    let y = me.y;
    let vx = me.z;
    let vy = me.w;
    let x = f32(col) + ux;
    var fbx = ct.f.x;
    if (DIRECT) {
        fbx = ct.f.x * direct_factor(P.alpha, P.inv_v_ref, vx);
    }
    let fby = ct.f.y;
    let n_contacts = ct.n;
    let pe_con = ct.pe;

    let fp = driver_force(col, row, wall, x);

    var fx = b.f.x + b.f.z;
    fx = fx + fbx;
    fx = fx + fp;
    var fy = b.f.y + b.f.w;
    fy = fy + fby;
    fy = fy + P.g;
    let top = row + 1u == P.ny;
    if (top) {
        fy = fy + P.top_f;
    }

    // MODEL §5 (m = 1); (wx, wy) is the displacement the force acts over.
    let nvx = vx + fx * P.dt;
    let nvy = vy + fy * P.dt;
    var sx: f32;
    var sy: f32;
    var svx: f32;
    var svy: f32;
    var wx: f32;
    var wy: f32;
    if (P.verlet != 0u) {
        svx = 0.5 * (vx + nvx);
        svy = 0.5 * (vy + nvy);
        sx = nvx * P.dt;
        sy = nvy * P.dt;
        wx = svx * P.dt;
        wy = svy * P.dt;
    } else {
        sx = (vx + nvx) * P.half_dt;
        sy = (vy + nvy) * P.half_dt;
        svx = vx;
        svy = vy;
        wx = sx;
        wy = sy;
    }

    var out: Step;
    out.state = vec4<f32>(ux + sx, y + sy, nvx, nvy);
    var diss = 0.0 - b.f.z * wx;
    diss = diss - b.f.w * wy;
    if (ADHESION) {
        diss = diss + ct.lost;
    }
    if (DIRECT) {
        diss = diss + (ct.f.x - fbx) * wx;
    }
    out.acc = AccTerms(fp * wx, diss, fbx * wx, wx, fp * P.dt, fbx * P.dt, fby * P.dt, 0.0);
    out.forces = ForceTerms(0.0, 0.0, 0.0, 0.0);
    out.energies = EnergyTerms(0.0, 0.0, 0.0, 0.0);
    out.motion = MotionTerms(0.0, 0.0, 0.0, 0.0);
    if (sample) {
        let ke = 0.5 * (svx * svx + svy * svy);
        var pe_grav = 0.0 - P.g * y;
        if (top) {
            pe_grav = pe_grav - P.top_f * y;
        }
        var bottom = 0.0;
        if (row == 0u && n_contacts > 0.0) {
            bottom = 1.0;
        }
        out.forces = ForceTerms(fbx, fby, fp, n_contacts);
        out.energies = EnergyTerms(ke, b.pe, pe_con, pe_grav);
        out.motion = MotionTerms(ux, svx, bottom, 0.0);
    }
    out.trail = x - wall;
    return out;
}
