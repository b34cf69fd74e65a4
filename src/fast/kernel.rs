//! The row kernel of the fast CPU stepper: the physics of src/cpu/step.rs
//! (MODEL §2, §5, §8) as two passes per row over structure-of-arrays
//! rows, written in the vectors of lanes.rs (one implementation per
//! instruction set, simd.rs). For each vector of columns `bond_pass`
//! loads the row's state once, computes the bond to the right neighbour
//! and the three bonds up to the row above (each bond once), stores their
//! sum on each sphere of the row above (the carry) and adds to each
//! sphere of this row its bonds and the carry from the row below;
//! `finish_pass` adds the base contacts (`contacts_row`, before both),
//! piston, gravity and top load, integrates and books the accumulator
//! terms. What a lane hands to the next (the bond to the left neighbour
//! is the right bond of the lane before) moves in by a shuffle.
//!
//! The sums run in another order than the reference's gather, so results
//! agree with it to f32 rounding, not bit for bit (tests/cpu_fast.rs
//! states the tolerance). Every operation rounds once, in one order for
//! every lane width, so every instruction set gives the same bits.
//!
//! Layout: a row is `stride(nx)` floats, a multiple of the widest vector;
//! the columns past nx are padding, kept at finite values and never
//! updated, and every state and bond plane has `GUARD` floats before and
//! after it, so that a load one column to either side of a vector stays
//! inside its buffer. Bonds that do not exist (past either edge) are
//! masked to exact zeros.

use super::lanes::{mask, Lanes};
use crate::cpu::Coeffs;
use crate::stepper::SampleTerms;

/// Floats before and after each buffer (the widest vector).
pub const GUARD: usize = 16;

/// Floats per row: nx rounded up to a whole number of the widest vectors.
pub fn stride(nx: usize) -> usize {
    nx.div_ceil(GUARD) * GUARD
}

/// One row of a state: [ux, y, vx, vy] per column (stride long).
#[derive(Clone, Copy)]
pub struct Row<'a> {
    pub ux: &'a [f32],
    pub y: &'a [f32],
    pub vx: &'a [f32],
    pub vy: &'a [f32],
}

/// The terms of a bond: spring force (sx, sy) and damping force (dx, dy)
/// on its lower sphere, and ¼ k ext² (sampled steps).
const TERMS: usize = 5;

/// What the bonds from a row give each sphere of the row above, summed
/// (vertical, from the lower left, from the lower right), as the terms on
/// their lower spheres (the upper sphere takes minus the forces and plus
/// the energies): one plane of `stride` floats per term.
#[derive(Clone, Debug)]
pub struct Carry {
    pub planes: Vec<f32>,
    pub plane: usize,
}

impl Carry {
    pub fn new(nx: usize) -> Self {
        let plane = stride(nx);
        Carry {
            planes: vec![0.0; TERMS * plane],
            plane,
        }
    }
}

/// The base table (MODEL §2): δx and z of each of its `n` spheres as two
/// columns, with `GUARD` zeros after them for vector loads.
#[derive(Clone, Debug)]
pub struct Base {
    pub n: usize,
    pub dx: Vec<f32>,
    pub z: Vec<f32>,
}

impl Base {
    pub fn new(pairs: Vec<[f32; 2]>) -> Self {
        let col = |k: usize| pairs.iter().map(|p| p[k]).chain([0.0; GUARD]).collect();
        Base {
            n: pairs.len(),
            dx: col(0),
            z: col(1),
        }
    }
}

/// The base's terms on each sphere of a contact row (MODEL §2), stride
/// long (zeros past nx).
#[derive(Clone, Debug)]
pub struct ContactRow {
    pub fx: Vec<f32>,
    pub fy: Vec<f32>,
    pub n: Vec<f32>,
    pub pe: Vec<f32>,
}

impl ContactRow {
    pub fn new(nx: usize) -> Self {
        let z = vec![0.0; stride(nx)];
        ContactRow {
            fx: z.clone(),
            fy: z.clone(),
            n: z.clone(),
            pe: z,
        }
    }
}

/// The accumulators of a band, per column (stride long, zeros past nx), in
/// f64 (MODEL §8): piston work, dissipation and the impulses of the piston
/// and the base summed over the band's rows, base work and displacement of
/// row 0.
#[derive(Clone, Debug)]
pub struct Acc {
    pub piston_work: Vec<f64>,
    pub dissipation: Vec<f64>,
    pub bottom_work: Vec<f64>,
    pub bottom_dx: Vec<f64>,
    pub piston_impulse: Vec<f64>,
    pub base_impulse_x: Vec<f64>,
    pub base_impulse_y: Vec<f64>,
}

impl Acc {
    pub fn new(nx: usize) -> Self {
        let z = vec![0.0; stride(nx)];
        Acc {
            piston_work: z.clone(),
            dissipation: z.clone(),
            bottom_work: z.clone(),
            bottom_dx: z.clone(),
            piston_impulse: z.clone(),
            base_impulse_x: z.clone(),
            base_impulse_y: z,
        }
    }

    pub fn clear(&mut self) {
        for v in [
            &mut self.piston_work,
            &mut self.dissipation,
            &mut self.bottom_work,
            &mut self.bottom_dx,
            &mut self.piston_impulse,
            &mut self.base_impulse_x,
            &mut self.base_impulse_y,
        ] {
            v.iter_mut().for_each(|x| *x = 0.0);
        }
    }
}

/// What every row pass reads besides its rows: per column its index as
/// f32 and the masks (all ones, else +0) of the bonds to the right that
/// exist (c + 1 < nx) and of the columns that are spheres (c < nx).
#[derive(Clone, Debug)]
pub struct Columns {
    pub col: Vec<f32>,
    pub right: Vec<f32>,
    pub valid: Vec<f32>,
}

impl Columns {
    pub fn new(nx: usize) -> Self {
        let w = stride(nx);
        Columns {
            col: (0..w).map(|c| c as f32).collect(),
            right: (0..w).map(|c| mask(c + 1 < nx)).collect(),
            valid: (0..w).map(|c| mask(c < nx)).collect(),
        }
    }
}

/// The per-sphere bond sums of a row (spring sx, sy, damping dx, dy; the
/// energy on sampled steps), stride long: written by `bond_pass`, read by
/// `finish_pass` and, on sampled steps, `sample_row`.
#[derive(Clone, Debug)]
pub struct Sums {
    pub terms: [Vec<f32>; TERMS],
}

impl Sums {
    pub fn new(nx: usize) -> Self {
        Sums {
            terms: std::array::from_fn(|_| vec![0.0; stride(nx)]),
        }
    }
}

/// Where one row pass reads and writes, as pointers at column 0 of each
/// row (`fused_row` says what must be valid).
pub struct RowArgs<'a> {
    /// This row's state [ux, y, vx, vy].
    pub cur: [*const f32; 4],
    /// The row above (read when there is one).
    pub up: [*const f32; 4],
    /// This row's next state.
    pub next: [*mut f32; 4],
    /// The bonds from the row below up to this one (zeros for row 0).
    pub dn: &'a Carry,
    /// The bonds from this row up, written when there is a row above.
    pub ub: &'a mut Carry,
    pub ct: &'a ContactRow,
    pub acc: &'a mut Acc,
    /// Row 0: book the base's work and the displacement per column.
    pub bottom: bool,
    /// The row meets the base (row 0, or every row with contacts "all"):
    /// book the base's impulse.
    pub contact: bool,
    /// Sampled steps: the bond sums, per sphere.
    pub sums: &'a mut Sums,
    pub cols: &'a Columns,
    /// x_p + x_p0 − frame.
    pub wall: f32,
    /// The top load's force on each sphere of this row (0 below the top).
    pub top_f: f32,
    /// The attached load point holds this row's column 0 (MODEL §2 [ext]).
    pub attach: bool,
}

/// The lattice laws as vectors: stiffness, rest length, damping, ¼ k.
#[derive(Clone, Copy)]
struct Law<L> {
    k: L,
    d: L,
    eta: L,
    qk: L,
}

impl<L: Lanes> Law<L> {
    /// # Safety
    /// The CPU has L's instruction set.
    #[inline(always)]
    unsafe fn new(k: f32, d: f32, eta: f32) -> Self {
        Law {
            k: L::splat(k),
            d: L::splat(d),
            eta: L::splat(eta),
            qk: L::splat(0.25 * k),
        }
    }
}

/// The state of N spheres, [ux, y, vx, vy], from the pointers at column c.
///
/// # Safety
/// `p[i] + c .. p[i] + c + N` readable.
#[inline(always)]
unsafe fn load4<L: Lanes>(p: &[*const f32; 4], c: isize) -> [L; 4] {
    // Written out: array::map's closure would not be inlined into the
    // target-feature function, and each load would become a call.
    [
        L::load(p[0].offset(c)),
        L::load(p[1].offset(c)),
        L::load(p[2].offset(c)),
        L::load(p[3].offset(c)),
    ]
}

/// The bond from spheres `a` to `b` (b sits `dc` columns right of a,
/// none: above), its terms on a (MODEL §2: spring k (|r| − d) r̂, damping
/// η (v_b − v_a), r = r_b − r_a; with S its energy ¼ k ext²); where mask
/// `m` is +0 the bond does not exist and every term is ±0 (the factors
/// multiplying finite differences are masked).
#[inline(always)]
fn bond<L: Lanes, const S: bool>(
    a: &[L; 4],
    b: &[L; 4],
    dc: Option<L>,
    law: &Law<L>,
    m: Option<L>,
) -> [L; TERMS] {
    let dx = b[0] - a[0];
    let rx = match dc {
        Some(dc) => dc + dx,
        None => dx,
    };
    let ry = b[1] - a[1];
    let len = (rx * rx + ry * ry).sqrt();
    let ext = len - law.d;
    let (mut s, mut eta, mut qk) = (law.k * ext / len, law.eta, law.qk);
    if let Some(m) = m {
        (s, eta) = (s.and(m), eta.and(m));
        if S {
            qk = qk.and(m);
        }
    }
    // The energy only with S (its lane is unused otherwise).
    let pe = if S { qk * ext * ext } else { ext };
    [s * rx, s * ry, eta * (b[2] - a[2]), eta * (b[3] - a[3]), pe]
}

/// What the vector before hands on to the next (kernel doc): its last
/// lane's terms for the first sphere of this vector.
#[derive(Clone, Copy)]
struct Prev<L> {
    /// On the lower sphere to the right: −H + D2 (energies +H + D2); the
    /// slider's top row passes only −H (+H).
    x: [L; TERMS],
    /// On the upper sphere to the right: D1.
    d1: [L; TERMS],
}

/// The bonds of the N spheres at column c of row `cur` along the row and, with UP, up to row `up`:
/// H (c → c + 1), vertical V (c → c above), D1 (c → c + 1 above), D2
/// (c + 1 → c above), each missing one an exact zero. Returns their sums
/// on each lower sphere, ((H + V) + D1) + (D2 − H of the lane before);
/// their sum on each upper sphere, (V + D1 of the lane before) + D2, goes
/// to `carry` at c. The energies add where the forces subtract.
///
/// # Safety
/// `cur` and `up` valid from c to c + N + 1, `carry` made for this nx,
/// c + N ≤ stride.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
unsafe fn chunk_bonds<L: Lanes, const S: bool, const UP: bool>(
    cur: &[*const f32; 4],
    up: &[*const f32; 4],
    c: isize,
    (l1, l2): (&Law<L>, &Law<L>),
    right: L,
    carry: *mut f32,
    plane: usize,
    prev: &mut Prev<L>,
) -> [L; TERMS] {
    let terms = if S { TERMS } else { 4 };
    let (s, sr) = (load4::<L>(cur, c), load4::<L>(cur, c + 1));
    let (one, minus) = (L::splat(1.0), L::splat(-1.0));
    let h = bond::<L, S>(&s, &sr, Some(one), l1, Some(right));
    let mut f = h;
    if UP {
        let (u, ur) = (load4::<L>(up, c), load4::<L>(up, c + 1));
        let v = bond::<L, S>(&s, &u, None, l1, None);
        let d1 = bond::<L, S>(&s, &ur, Some(one), l2, Some(right));
        let d2 = bond::<L, S>(&sr, &u, Some(minus), l2, Some(right));
        for j in 0..terms {
            let x = if j < 4 { d2[j] - h[j] } else { d2[j] + h[j] };
            let (x_before, d1_before) = (x.shift_in(prev.x[j]), d1[j].shift_in(prev.d1[j]));
            ((v[j] + d1_before) + d2[j]).store(carry.add(j * plane).offset(c));
            f[j] = ((f[j] + v[j]) + d1[j]) + x_before;
            prev.x[j] = x;
        }
        prev.d1 = d1;
    } else {
        for j in 0..terms {
            let h_before = h[j].shift_in(prev.x[j]);
            f[j] = if j < 4 {
                f[j] - h_before
            } else {
                f[j] + h_before
            };
            prev.x[j] = h[j];
        }
    }
    f
}

/// The carry of a band's ghost row below (`cur`) into its first row
/// (`up`): the row below's part of a row pass.
///
/// # Safety
/// As `fused_row`, and the CPU has L's instruction set.
#[inline(always)]
pub unsafe fn up_bonds<L: Lanes, const S: bool>(
    c: &Coeffs<f32>,
    cur: [*const f32; 4],
    up: [*const f32; 4],
    carry: &mut Carry,
    cols: &Columns,
) {
    let l1 = Law::<L>::new(c.k1, 1.0, c.eta1);
    let l2 = Law::<L>::new(c.k2, c.d2, c.eta2);
    let (plane, out) = (carry.plane, carry.planes.as_mut_ptr());
    let zero = L::splat(0.0);
    let mut prev = Prev {
        x: [zero; TERMS],
        d1: [zero; TERMS],
    };
    for cu in (0..stride(c.nx)).step_by(L::N) {
        let right = L::load(cols.right.as_ptr().add(cu));
        let lanes = (&l1, &l2);
        chunk_bonds::<L, S, true>(&cur, &up, cu as isize, lanes, right, out, plane, &mut prev);
    }
}

/// One step of one row (MODEL §2, §5, §8) in two passes over its vectors
/// of columns: `bond_pass` (the bonds, each once, and the carry to the
/// row above) and `finish_pass` (contacts, piston, gravity, top load,
/// integration, accumulator terms). Two shorter loops rather than one:
/// one vector's whole step is a chain of ~90 cycles (estimated from
/// the instructions' latencies), and a loop body that long leaves the out-of-order window one vector deep (issue 14,
/// BENCHMARKS.md). Mirrors finish_particle in src/cpu/step.rs. Returns
/// x − wall of column 0.
///
/// # Safety
/// The CPU has L's instruction set; `a.cur`, `a.next` (and `a.up` with UP)
/// point at column 0 of rows of `stride(nx)` floats with `GUARD` readable
/// floats after them; the buffers of `a` are made for this nx.
#[inline(always)]
pub unsafe fn fused_row<L: Lanes, const S: bool, const V: bool, const UP: bool>(
    c: &Coeffs<f32>,
    mut a: RowArgs,
) -> f32 {
    bond_pass::<L, S, UP>(c, &mut a);
    // The direct effect as a separate instance of the pass, so that a
    // slider without it runs the loop it ran before.
    match c.direct.filter(|_| a.contact) {
        Some(d) => finish_pass::<L, V, true>(c, &mut a, (d.alpha, d.inv_v_ref)),
        None => finish_pass::<L, V, false>(c, &mut a, (0.0, 0.0)),
    }
    // x − wall of column 0, for the trailing-edge gap ε (MODEL §8).
    (0.0 + *a.cur[0]) - a.wall
}

/// The bond sums of each sphere of the row into `a.sums` (the energies
/// only with S), and with UP the carry to the row above into `a.ub`.
///
/// # Safety
/// As `fused_row`.
#[inline(always)]
unsafe fn bond_pass<L: Lanes, const S: bool, const UP: bool>(c: &Coeffs<f32>, a: &mut RowArgs) {
    let l1 = Law::<L>::new(c.k1, 1.0, c.eta1);
    let l2 = Law::<L>::new(c.k2, c.d2, c.eta2);
    let zero = L::splat(0.0);
    let (plane, ub, dn) = (a.ub.plane, a.ub.planes.as_mut_ptr(), a.dn.planes.as_ptr());
    let right_p = a.cols.right.as_ptr();
    let sums = a.sums.terms.each_mut().map(|t| t.as_mut_ptr());
    let (cur, up) = (a.cur, a.up);
    let terms = if S { TERMS } else { 4 };
    let mut prev = Prev {
        x: [zero; TERMS],
        d1: [zero; TERMS],
    };
    for cu in (0..stride(c.nx)).step_by(L::N) {
        let ci = cu as isize;
        let right = L::load(right_p.add(cu));
        let lanes = (&l1, &l2);
        let f = chunk_bonds::<L, S, UP>(&cur, &up, ci, lanes, right, ub, plane, &mut prev);
        // And the carry from the row below.
        for j in 0..terms {
            let below = L::load(dn.add(j * plane).offset(ci));
            let x = if j < 4 { f[j] - below } else { f[j] + below };
            x.store(sums[j].add(cu));
        }
    }
}

/// Contacts, piston, gravity and top load added to each sphere's bond sums
/// (`a.sums`), its integration (V: velocity Verlet, else euler-trapezoid)
/// and its accumulator terms; D: the row's contacts feel the direct effect
/// with (α, 1/v_ref).
///
/// # Safety
/// As `fused_row`.
#[inline(always)]
unsafe fn finish_pass<L: Lanes, const V: bool, const D: bool>(
    c: &Coeffs<f32>,
    a: &mut RowArgs,
    (alpha, inv_v_ref): (f32, f32),
) {
    let (zero, half) = (L::splat(0.0), L::splat(0.5));
    let (dt, half_dt, k_p, g) = (
        L::splat(c.dt),
        L::splat(c.half_dt),
        L::splat(c.k_p),
        L::splat(c.g),
    );
    let (wall, top_f) = (L::splat(a.wall), L::splat(a.top_f));
    let attached = c.attach.is_some();
    let (col_p, valid_p) = (a.cols.col.as_ptr(), a.cols.valid.as_ptr());
    let (fx_p, fy_p) = (a.ct.fx.as_ptr(), a.ct.fy.as_ptr());
    let t = &a.sums.terms;
    let sums = [t[0].as_ptr(), t[1].as_ptr(), t[2].as_ptr(), t[3].as_ptr()];
    let acc = &mut *a.acc;
    let (pw_p, diss_p) = (acc.piston_work.as_mut_ptr(), acc.dissipation.as_mut_ptr());
    let (bw_p, bdx_p) = (acc.bottom_work.as_mut_ptr(), acc.bottom_dx.as_mut_ptr());
    let pi_p = acc.piston_impulse.as_mut_ptr();
    let (bix_p, biy_p) = (
        acc.base_impulse_x.as_mut_ptr(),
        acc.base_impulse_y.as_mut_ptr(),
    );
    let (cur, next, bottom, contact) = (a.cur, a.next, a.bottom, a.contact);
    for cu in (0..stride(c.nx)).step_by(L::N) {
        let ci = cu as isize;
        let valid = L::load(valid_p.add(cu));
        let s = load4::<L>(&cur, ci);
        let f = load4::<L>(&sums, ci);
        let (raw_fbx, fby) = (L::load(fx_p.add(cu)), L::load(fy_p.add(cu)));
        // The direct effect (MODEL §7 [ext]) scales the contacts'
        // tangential force by s(v_x), as the reference's finish_particle.
        let fbx = if D {
            direct_lanes(raw_fbx, s[2], alpha, inv_v_ref)
        } else {
            raw_fbx
        };
        let x = L::load(col_p.add(cu)) + s[0];
        // MODEL §2: the piston pushes, never pulls; the attached load
        // point [ext] pulls and pushes column 0 of the rows it holds.
        // Column 0 is lane 0 of the first vector: only that one is masked.
        let fp = match (attached, a.attach && cu == 0) {
            (false, _) => k_p * (wall - x).max(zero),
            (true, true) => (k_p * (wall - x)).and(L::load(col_p).lt(half)),
            (true, false) => zero,
        };
        let fx = ((f[0] + f[2]) + fbx) + fp;
        let fy = (((f[1] + f[3]) + fby) + g) + top_f;
        // MODEL §5, m = 1: euler-trapezoid v' = v + F dt, r' = r + (v + v')/2 dt;
        // velocity Verlet (leapfrog) v(t+dt/2) = v(t−dt/2) + F dt, r' = r + v' dt.
        // (wx, wy): the displacement F(t) acts over, as in src/cpu/step.rs.
        let v1x = s[2] + fx * dt;
        let v1y = s[3] + fy * dt;
        let (sx, sy, wx, wy) = if V {
            let (svx, svy) = (half * (s[2] + v1x), half * (s[3] + v1y));
            (v1x * dt, v1y * dt, svx * dt, svy * dt)
        } else {
            let (sx, sy) = ((s[2] + v1x) * half_dt, (s[3] + v1y) * half_dt);
            (sx, sy, sx, sy)
        };
        // Columns past nx keep their state.
        let new = [s[0] + sx, s[1] + sy, v1x, v1y];
        for i in 0..4 {
            s[i].select(new[i], valid).store(next[i].add(cu));
        }
        // MODEL §8: work of the piston, of damping and of the base.
        // The piston touches only the trailing columns: elsewhere its
        // work is +0 (adding it would change no bit of the sum).
        if !fp.all_zero() {
            (fp * wx).and(valid).add_to_f64(pw_p.add(cu));
            (fp * dt).and(valid).add_to_f64(pi_p.add(cu));
        }
        // And the impulses F dt, whose sums give the forces' time means.
        if contact {
            (fbx * dt).and(valid).add_to_f64(bix_p.add(cu));
            (fby * dt).and(valid).add_to_f64(biy_p.add(cu));
        }
        let mut diss = (zero - f[2] * wx) - f[3] * wy;
        // The direct effect's part is not conservative: booked as
        // dissipation, in the reference's order.
        if D {
            diss = diss + (raw_fbx - fbx) * wx;
        }
        diss.and(valid).add_to_f64(diss_p.add(cu));
        if bottom {
            (fbx * wx).and(valid).add_to_f64(bw_p.add(cu));
            wx.and(valid).add_to_f64(bdx_p.add(cu));
        }
    }
}

/// `fbx` times s(v_x) = 1 + α ln(1 + |v_x| / v_ref) lane by lane
/// (MODEL §7 [ext]): the reference's direct_factor, whose logarithm is
/// made of basic operations, so that every instruction set gives the same
/// bits.
#[inline(always)]
unsafe fn direct_lanes<L: Lanes>(fbx: L, vx: L, alpha: f32, inv_v_ref: f32) -> L {
    let (mut f, mut v) = ([0.0f32; GUARD], [0.0f32; GUARD]);
    fbx.store(f.as_mut_ptr());
    vx.store(v.as_mut_ptr());
    for (f, v) in f.iter_mut().zip(&v).take(L::N) {
        *f *= crate::cpu::laws::direct_factor(alpha, inv_v_ref, *v);
    }
    L::load(f.as_ptr())
}

/// The geometric contacts of each sphere of row `r` with the base
/// (MODEL §2), as the reference's base_contacts (src/cpu/step.rs) does
/// them but N spheres at a time and without branches: the four candidate
/// base spheres of each lane are looked up one lane at a time (a gather),
/// then every candidate's spring is computed and masked out where there
/// is no contact. A vector whose spheres are all higher than one diameter
/// above the highest base sphere cannot touch it and is skipped.
///
/// # Safety
/// The CPU has L's instruction set; `out` and `cols` made for this nx.
#[inline(always)]
pub unsafe fn contacts_row<L: Lanes, const S: bool>(
    c: &Coeffs<f32>,
    base: &Base,
    base_origin: i64,
    z_reach: f32,
    r: Row,
    cols: &Columns,
    out: &mut ContactRow,
) {
    let nx = c.nx;
    let (zero, one) = (L::splat(0.0), L::splat(1.0));
    let (k_sb, half_k) = (L::splat(c.k_sb), L::splat(0.5 * c.k_sb));
    // Per candidate m and lane: j_rel as f32, the base sphere's δx and z,
    // and whether it exists.
    let mut cand = [[[0.0f32; GUARD]; 4]; 4];
    for cu in (0..stride(nx)).step_by(L::N) {
        // (A vector wholly past nx is padding: stride rounds up to the
        // widest vector.)
        let lanes = cu.min(nx)..(cu + L::N).min(nx);
        let dest = [&mut out.fx, &mut out.fy, &mut out.n, &mut out.pe];
        if r.y[lanes].iter().all(|&y| y >= z_reach) {
            for d in dest {
                zero.store(d.as_mut_ptr().add(cu));
            }
            continue;
        }
        // The candidates of lane l are base spheres j0_l .. j0_l + 3. When
        // j0_l = j0_0 + l over the vector (spheres one l0 apart over a base
        // one l0 apart, as nearly always), they are four unaligned loads
        // of the base's columns; else they are gathered lane by lane.
        let j0 = |col: usize| (col as f32 + r.ux[col]).floor() as i64 - 1;
        let (j0_0, mut affine) = (j0(cu), true);
        let b0 = j0_0 + base_origin;
        affine &= b0 >= 0 && b0 as usize + L::N + 3 <= base.n;
        for col in cu + 1..(cu + L::N).min(nx) {
            affine &= j0(col) == j0_0 + (col - cu) as i64;
        }
        let col_v = L::load(cols.col.as_ptr().add(cu));
        let mut cv = [[zero; 4]; 4];
        if affine {
            let valid = L::load(cols.valid.as_ptr().add(cu));
            for (m, v) in cv.iter_mut().enumerate() {
                let b = b0 as usize + m;
                let jf = col_v + L::splat((j0_0 + m as i64 - cu as i64) as f32);
                *v = [
                    jf,
                    L::load(base.dx.as_ptr().add(b)),
                    L::load(base.z.as_ptr().add(b)),
                    valid,
                ];
            }
        } else {
            for l in 0..L::N {
                let col = cu + l;
                let j0 = j0(col);
                for (m, t) in cand.iter_mut().enumerate() {
                    let j_rel = j0 + m as i64;
                    let b = j_rel + base_origin;
                    (t[0][l], t[1][l], t[2][l], t[3][l]) =
                        if col < nx && b >= 0 && (b as usize) < base.n {
                            let b = b as usize;
                            (j_rel as f32, base.dx[b], base.z[b], super::lanes::ONES)
                        } else {
                            (0.0, 0.0, 0.0, 0.0)
                        };
                }
            }
            for (v, t) in cv.iter_mut().zip(&cand) {
                *v = [
                    L::load(t[0].as_ptr()),
                    L::load(t[1].as_ptr()),
                    L::load(t[2].as_ptr()),
                    L::load(t[3].as_ptr()),
                ];
            }
        }
        let x = col_v + L::load(r.ux.as_ptr().add(cu));
        let y = L::load(r.y.as_ptr().add(cu));
        let (mut fx, mut fy, mut n, mut pe) = (zero, zero, zero, zero);
        for &[jf, bdx, bz, ok] in &cv {
            let dx = (jf + bdx) - x;
            let dy = bz - y;
            let r2 = dx * dx + dy * dy;
            let hit = r2.lt(one).and(ok);
            let len = r2.sqrt();
            let ext = len - one;
            let s = (k_sb * ext / len).and(hit);
            fx = fx + s * dx;
            fy = fy + s * dy;
            n = n + one.and(hit);
            if S {
                pe = pe + (half_k * ext * ext).and(hit);
            }
        }
        for (d, v) in dest.into_iter().zip([fx, fy, n, pe]) {
            v.store(d.as_mut_ptr().add(cu));
        }
    }
}

/// The sample terms of a row (MODEL §8), summed into `s` in f64 in column
/// order: forces, energies (kinetic, half of each of its bonds, contacts,
/// gravity and top load) and motion. As in finish_particle of
/// src/cpu/step.rs; the forces and the synchronous velocity are recomputed
/// from the same operations as the row pass's.
pub fn sample_row<const V: bool>(
    c: &Coeffs<f32>,
    cur: Row,
    b: &Sums,
    ct: &ContactRow,
    (wall, top_f, bottom, attach): (f32, f32, bool, bool),
    s: &mut SampleTerms<f64>,
) {
    let [bsx, bsy, bdx, bdy, bpe] = &b.terms;
    for col in 0..c.nx {
        let (ux, y, vx, vy) = (cur.ux[col], cur.y[col], cur.vx[col], cur.vy[col]);
        let x = col as f32 + ux;
        let fp = match (c.attach.is_some(), attach && col == 0) {
            (false, _) => c.k_p * (wall - x).max(0.0),
            (true, true) => c.k_p * (wall - x),
            (true, false) => 0.0,
        };
        let (fbx, fby, n, pe_con) = (ct.fx[col], ct.fy[col], ct.n[col], ct.pe[col]);
        let fbx = c.direct.map_or(fbx, |d| {
            fbx * crate::cpu::laws::direct_factor(d.alpha, d.inv_v_ref, vx)
        });
        let fx = ((bsx[col] + bdx[col]) + fbx) + fp;
        let fy = (((bsy[col] + bdy[col]) + fby) + c.g) + top_f;
        let (svx, svy) = if V {
            (0.5 * (vx + (vx + fx * c.dt)), 0.5 * (vy + (vy + fy * c.dt)))
        } else {
            (vx, vy)
        };
        let ke = 0.5 * (svx * svx + svy * svy);
        let pe_grav = (0.0 - c.g * y) - top_f * y;
        let f = &mut s.forces;
        f.base_fx += fbx as f64;
        f.base_fy += fby as f64;
        f.piston_f += fp as f64;
        f.junctions += n as f64;
        let e = &mut s.energies;
        e.kinetic += ke as f64;
        e.lattice += bpe[col] as f64;
        e.contact += pe_con as f64;
        e.gravity += pe_grav as f64;
        let m = &mut s.motion;
        m.ux += ux as f64;
        m.vx += svx as f64;
        if bottom && n > 0.0 {
            m.bottom_contact += 1.0;
        }
    }
}
