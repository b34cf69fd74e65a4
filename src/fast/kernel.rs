//! The row loops of the fast CPU stepper: the physics of src/cpu/step.rs
//! (MODEL §2, §5, §8) rewritten as whole-row loops over structure-of-arrays
//! rows, so that the compiler vectorises them (simd.rs compiles them once
//! per instruction set). Each bond is computed once, in `bond_loop`, and
//! added to both its ends in `finish_row`; the sums run in another order
//! than the reference's gather, so results agree with it to f32 rounding,
//! not bit for bit (tests/cpu_fast.rs states the tolerance).
//!
//! No `mul_add`: every operation rounds once, as in the reference, and the
//! instruction sets give the same bits (tests/cpu_fast.rs checks it).

use crate::cpu::Coeffs;
use crate::stepper::SampleTerms;

/// One row of a state, structure of arrays: [ux, y, vx, vy] per column.
#[derive(Clone, Copy)]
pub struct Row<'a> {
    pub ux: &'a [f32],
    pub y: &'a [f32],
    pub vx: &'a [f32],
    pub vy: &'a [f32],
}

impl<'a> Row<'a> {
    /// Columns `from .. from + n`.
    #[inline(always)]
    fn cols(self, from: usize, n: usize) -> Row<'a> {
        Row {
            ux: &self.ux[from..from + n],
            y: &self.y[from..from + n],
            vx: &self.vx[from..from + n],
            vy: &self.vy[from..from + n],
        }
    }
}

/// The next state of one row.
pub struct RowMut<'a> {
    pub ux: &'a mut [f32],
    pub y: &'a mut [f32],
    pub vx: &'a mut [f32],
    pub vy: &'a mut [f32],
}

/// One kind of bond along a row, `nx + 1` long so that a missing bond at
/// either edge reads as an exact zero: spring force (sx, sy) and damping
/// force (dx, dy) on the bond's first sphere, and ¼ k ext² (sampled steps).
#[derive(Clone, Debug)]
pub struct BondRow {
    pub sx: Vec<f32>,
    pub sy: Vec<f32>,
    pub dx: Vec<f32>,
    pub dy: Vec<f32>,
    pub pe: Vec<f32>,
}

impl BondRow {
    pub fn new(nx: usize) -> Self {
        let z = vec![0.0; nx + 1];
        BondRow {
            sx: z.clone(),
            sy: z.clone(),
            dx: z.clone(),
            dy: z.clone(),
            pe: z,
        }
    }
}

/// The bonds from a row to the row above: vertical `v[c]` from (c, r) to
/// (c, r+1); diagonal `d1[c+1]` from (c, r) to (c+1, r+1); diagonal
/// `d2[c+1]` from (c+1, r) to (c, r+1).
#[derive(Clone, Debug)]
pub struct UpBonds {
    pub v: BondRow,
    pub d1: BondRow,
    pub d2: BondRow,
}

impl UpBonds {
    pub fn new(nx: usize) -> Self {
        UpBonds {
            v: BondRow::new(nx),
            d1: BondRow::new(nx),
            d2: BondRow::new(nx),
        }
    }
}

/// The base's terms on each sphere of a contact row (MODEL §2).
#[derive(Clone, Debug)]
pub struct ContactRow {
    pub fx: Vec<f32>,
    pub fy: Vec<f32>,
    pub n: Vec<f32>,
    pub pe: Vec<f32>,
}

impl ContactRow {
    pub fn new(nx: usize) -> Self {
        let z = vec![0.0; nx];
        ContactRow {
            fx: z.clone(),
            fy: z.clone(),
            n: z.clone(),
            pe: z,
        }
    }
}

/// The accumulators of a band, per column, in f64 (MODEL §8): piston work
/// and dissipation summed over the band's rows, base work and displacement
/// of row 0.
#[derive(Clone, Debug)]
pub struct Acc {
    pub piston_work: Vec<f64>,
    pub dissipation: Vec<f64>,
    pub bottom_work: Vec<f64>,
    pub bottom_dx: Vec<f64>,
}

impl Acc {
    pub fn new(nx: usize) -> Self {
        let z = vec![0.0; nx];
        Acc {
            piston_work: z.clone(),
            dissipation: z.clone(),
            bottom_work: z.clone(),
            bottom_dx: z,
        }
    }

    pub fn clear(&mut self) {
        for v in [
            &mut self.piston_work,
            &mut self.dissipation,
            &mut self.bottom_work,
            &mut self.bottom_dx,
        ] {
            v.iter_mut().for_each(|x| *x = 0.0);
        }
    }
}

/// A lattice law: stiffness, rest length, damping.
#[derive(Clone, Copy)]
pub struct Law {
    pub k: f32,
    pub d: f32,
    pub eta: f32,
}

/// The bonds from `a[c]` to `b[c]` for c < n, written to `out[o + c]`,
/// where b sits `dc` columns to the right of a (MODEL §2: spring
/// k (|r| − d) r̂ and damping η (v_b − v_a), r = r_b − r_a).
#[inline(always)]
pub fn bond_loop<const S: bool>(a: Row, b: Row, dc: f32, law: Law, out: &mut BondRow, o: usize) {
    let n = a.ux.len();
    let (a, b) = (a.cols(0, n), b.cols(0, n));
    let sx = &mut out.sx[o..o + n];
    let sy = &mut out.sy[o..o + n];
    let dx = &mut out.dx[o..o + n];
    let dy = &mut out.dy[o..o + n];
    let pe = &mut out.pe[o..o + n];
    for c in 0..n {
        let rx = dc + (b.ux[c] - a.ux[c]);
        let ry = b.y[c] - a.y[c];
        let len = (rx * rx + ry * ry).sqrt();
        let ext = len - law.d;
        let s = law.k * ext / len;
        sx[c] = s * rx;
        sy[c] = s * ry;
        dx[c] = law.eta * (b.vx[c] - a.vx[c]);
        dy[c] = law.eta * (b.vy[c] - a.vy[c]);
        if S {
            pe[c] = 0.25 * law.k * ext * ext;
        }
    }
}

/// The bonds of row `r` along it (`h`) and to the row above `up` (when
/// there is one) into `ub`.
#[inline(always)]
pub fn row_bonds<const S: bool>(
    c: &Coeffs<f32>,
    r: Row,
    up: Option<Row>,
    h: &mut BondRow,
    ub: &mut UpBonds,
) {
    let nx = c.nx;
    let l1 = Law {
        k: c.k1,
        d: 1.0,
        eta: c.eta1,
    };
    let l2 = Law {
        k: c.k2,
        d: c.d2,
        eta: c.eta2,
    };
    let m = nx - 1;
    bond_loop::<S>(r.cols(0, m), r.cols(1, m), 1.0, l1, h, 1);
    if let Some(u) = up {
        bond_loop::<S>(r, u, 0.0, l1, &mut ub.v, 0);
        bond_loop::<S>(r.cols(0, m), u.cols(1, m), 1.0, l2, &mut ub.d1, 1);
        bond_loop::<S>(r.cols(1, m), u.cols(0, m), -1.0, l2, &mut ub.d2, 1);
    }
}

/// Only the bonds from row `r` up to row `u` into `ub`: those from the
/// ghost row below a band into its first row.
#[inline(always)]
pub fn up_bonds<const S: bool>(c: &Coeffs<f32>, r: Row, u: Row, ub: &mut UpBonds) {
    let m = c.nx - 1;
    let l1 = Law {
        k: c.k1,
        d: 1.0,
        eta: c.eta1,
    };
    let l2 = Law {
        k: c.k2,
        d: c.d2,
        eta: c.eta2,
    };
    bond_loop::<S>(r, u, 0.0, l1, &mut ub.v, 0);
    bond_loop::<S>(r.cols(0, m), u.cols(1, m), 1.0, l2, &mut ub.d1, 1);
    bond_loop::<S>(r.cols(1, m), u.cols(0, m), -1.0, l2, &mut ub.d2, 1);
}

/// The geometric contacts of each sphere of row `r` with the base
/// (MODEL §2): the reference's own base_contacts (src/cpu/step.rs) per
/// sphere, into the row's arrays. A sphere higher than one
/// diameter above the highest base sphere cannot touch it and is skipped.
#[inline(always)]
pub fn contacts_row<const S: bool>(
    c: &Coeffs<f32>,
    base: &[[f32; 2]],
    base_origin: i64,
    z_reach: f32,
    r: Row,
    out: &mut ContactRow,
) {
    for col in 0..c.nx {
        let y = r.y[col];
        let ct = if y < z_reach {
            let x = col as f32 + r.ux[col];
            crate::cpu::step::base_contacts(c, base, base_origin, x, y, S)
        } else {
            Default::default()
        };
        out.fx[col] = ct.fx;
        out.fy[col] = ct.fy;
        out.n[col] = ct.n;
        out.pe[col] = ct.pe;
    }
}

/// What `finish_row` needs besides the state: the row's bonds along it,
/// to the row above (`up`) and from the row below (`dn`), its contacts.
pub struct RowInputs<'a> {
    pub h: &'a BondRow,
    pub up: &'a UpBonds,
    pub dn: &'a UpBonds,
    pub ct: &'a ContactRow,
    /// x_p + x_p0 − frame.
    pub wall: f32,
    /// The top load's force on each sphere of this row (0 below the top).
    pub top_f: f32,
}

/// The bond sums of a row: spring (sx, sy), damping (dx, dy) and energy;
/// then the row's accumulator terms of this step (piston work,
/// dissipation, base work, w_x) before they go into the f64 accumulators
/// in a loop of their own (which keeps the main loop at full f32 width).
#[derive(Clone, Debug)]
pub struct Sums {
    pub sx: Vec<f32>,
    pub sy: Vec<f32>,
    pub dx: Vec<f32>,
    pub dy: Vec<f32>,
    pub pe: Vec<f32>,
    pw: Vec<f32>,
    diss: Vec<f32>,
    bw: Vec<f32>,
    wx: Vec<f32>,
    /// Each column's index as f32.
    col: Vec<f32>,
}

impl Sums {
    pub fn new(nx: usize) -> Self {
        let z = vec![0.0; nx];
        Sums {
            sx: z.clone(),
            sy: z.clone(),
            dx: z.clone(),
            dy: z.clone(),
            pe: z.clone(),
            pw: z.clone(),
            diss: z.clone(),
            bw: z.clone(),
            wx: z,
            col: (0..nx).map(|c| c as f32).collect(),
        }
    }
}

/// One component's sum on each sphere of the row, `out[c]` =
/// +h[c+1] − h[c] (along the row) + v[c] + d1[c+1] + d2[c] (to the row
/// above) − v[c] − d1[c] − d2[c+1] (from the row below); with `PLUS` every
/// term is added (the energies, half of each bond to each end).
#[inline(always)]
fn sum_component<const PLUS: bool>(
    pick: impl Fn(&BondRow) -> &Vec<f32>,
    i: &RowInputs,
    out: &mut [f32],
) {
    let n = out.len();
    let (h, uv, ud1, ud2) = (pick(i.h), pick(&i.up.v), pick(&i.up.d1), pick(&i.up.d2));
    let (dv, dd1, dd2) = (pick(&i.dn.v), pick(&i.dn.d1), pick(&i.dn.d2));
    let (h1, h0) = (&h[1..n + 1], &h[..n]);
    let (uv, ud1, ud2) = (&uv[..n], &ud1[1..n + 1], &ud2[..n]);
    let (dv, dd1, dd2) = (&dv[..n], &dd1[..n], &dd2[1..n + 1]);
    let sign = if PLUS { 1.0f32 } else { -1.0 };
    for c in 0..n {
        // Negation is exact, so −b is added as b subtracted.
        let along = h1[c] + sign * h0[c];
        let above = ((along + uv[c]) + ud1[c]) + ud2[c];
        out[c] = ((above + sign * dv[c]) + sign * dd1[c]) + sign * dd2[c];
    }
}

/// The bond sums of every sphere of the row into `sums` (the energies only
/// when sampled).
#[inline(always)]
pub fn sum_bonds<const S: bool>(i: &RowInputs, sums: &mut Sums) {
    sum_component::<false>(|b| &b.sx, i, &mut sums.sx);
    sum_component::<false>(|b| &b.sy, i, &mut sums.sy);
    sum_component::<false>(|b| &b.dx, i, &mut sums.dx);
    sum_component::<false>(|b| &b.dy, i, &mut sums.dy);
    if S {
        sum_component::<true>(|b| &b.pe, i, &mut sums.pe);
    }
}

/// Adds base contacts (CT), piston, gravity and top load to the bond sums
/// `b` of each sphere of a row, integrates it (V: velocity Verlet, else
/// euler-trapezoid) and books its measurement terms (B0: the base work of
/// row 0; S: the sample terms, summed into `sums`). Mirrors
/// finish_particle in src/cpu/step.rs (MODEL §2, §5, §8). Returns x − wall
/// of column 0.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub fn finish_row<const S: bool, const CT: bool, const B0: bool, const V: bool>(
    c: &Coeffs<f32>,
    cur: Row,
    next: RowMut,
    b: &mut Sums,
    i: &RowInputs,
    acc: &mut Acc,
    sums: &mut SampleTerms<f64>,
) -> f32 {
    let nx = c.nx;
    let cur = cur.cols(0, nx);
    let (nu, ny, nvx, nvy) = (
        &mut next.ux[..nx],
        &mut next.y[..nx],
        &mut next.vx[..nx],
        &mut next.vy[..nx],
    );
    let (bsx, bsy, bdx_, bdy) = (&b.sx[..nx], &b.sy[..nx], &b.dx[..nx], &b.dy[..nx]);
    let (cfx, cfy, colf) = (&i.ct.fx[..nx], &i.ct.fy[..nx], &b.col[..nx]);
    let (pw, diss) = (&mut b.pw[..nx], &mut b.diss[..nx]);
    let (bw, bdx) = (&mut b.bw[..nx], &mut b.wx[..nx]);
    let (dt, half_dt, k_p, g, wall, top_f) = (c.dt, c.half_dt, c.k_p, c.g, i.wall, i.top_f);
    for col in 0..nx {
        let (ux, y, vx, vy) = (cur.ux[col], cur.y[col], cur.vx[col], cur.vy[col]);
        let (fsx, fsy, fdx, fdy) = (bsx[col], bsy[col], bdx_[col], bdy[col]);
        let x = colf[col] + ux;
        // MODEL §2: the piston pushes, never pulls.
        let fp = k_p * (wall - x).max(0.0);
        let (fbx, fby) = if CT { (cfx[col], cfy[col]) } else { (0.0, 0.0) };
        let fx = ((fsx + fdx) + fbx) + fp;
        let fy = (((fsy + fdy) + fby) + g) + top_f;
        // MODEL §5, m = 1: euler-trapezoid v' = v + F dt, r' = r + (v + v')/2 dt;
        // velocity Verlet (leapfrog) v(t+dt/2) = v(t−dt/2) + F dt, r' = r + v' dt.
        // (wx, wy): the displacement F(t) acts over, as in src/cpu/step.rs.
        let v1x = vx + fx * dt;
        let v1y = vy + fy * dt;
        let (sx, sy, wx, wy) = if V {
            let svx = 0.5 * (vx + v1x);
            let svy = 0.5 * (vy + v1y);
            (v1x * dt, v1y * dt, svx * dt, svy * dt)
        } else {
            let sx = (vx + v1x) * half_dt;
            let sy = (vy + v1y) * half_dt;
            (sx, sy, sx, sy)
        };
        nu[col] = ux + sx;
        ny[col] = y + sy;
        nvx[col] = v1x;
        nvy[col] = v1y;
        // MODEL §8: work of the piston, of damping and of the base.
        pw[col] = fp * wx;
        diss[col] = (0.0 - fdx * wx) - fdy * wy;
        if B0 {
            bw[col] = fbx * wx;
            bdx[col] = wx;
        }
    }
    accumulate(&b.pw, &mut acc.piston_work);
    accumulate(&b.diss, &mut acc.dissipation);
    if B0 {
        accumulate(&b.bw, &mut acc.bottom_work);
        accumulate(&b.wx, &mut acc.bottom_dx);
    }
    if S {
        sample_row::<CT, B0, V>(c, cur, b, i, sums);
    }
    // x − wall of column 0, for the trailing-edge gap ε (MODEL §8).
    (0.0 + cur.ux[0]) - wall
}

/// `acc[c] += v[c]` in f64.
#[inline(always)]
fn accumulate(v: &[f32], acc: &mut [f64]) {
    let n = acc.len();
    for (a, &x) in acc.iter_mut().zip(&v[..n]) {
        *a += x as f64;
    }
}

/// The sample terms of a row (MODEL §8), summed into `s` in f64: forces,
/// energies (kinetic, half of each of its bonds, contacts, gravity and top
/// load) and motion. As in finish_particle of src/cpu/step.rs; the
/// synchronous velocity is recomputed from the same operations.
#[inline(always)]
fn sample_row<const CT: bool, const B0: bool, const V: bool>(
    c: &Coeffs<f32>,
    cur: Row,
    b: &Sums,
    i: &RowInputs,
    s: &mut SampleTerms<f64>,
) {
    for col in 0..c.nx {
        let (ux, y, vx, vy) = (cur.ux[col], cur.y[col], cur.vx[col], cur.vy[col]);
        let x = col as f32 + ux;
        let fp = c.k_p * (i.wall - x).max(0.0);
        let (fbx, fby, n, pe_con) = if CT {
            (i.ct.fx[col], i.ct.fy[col], i.ct.n[col], i.ct.pe[col])
        } else {
            (0.0, 0.0, 0.0, 0.0)
        };
        let fx = ((b.sx[col] + b.dx[col]) + fbx) + fp;
        let fy = (((b.sy[col] + b.dy[col]) + fby) + c.g) + i.top_f;
        let (svx, svy) = if V {
            (0.5 * (vx + (vx + fx * c.dt)), 0.5 * (vy + (vy + fy * c.dt)))
        } else {
            (vx, vy)
        };
        let ke = 0.5 * (svx * svx + svy * svy);
        let pe_grav = (0.0 - c.g * y) - i.top_f * y;
        let f = &mut s.forces;
        f.base_fx += fbx as f64;
        f.base_fy += fby as f64;
        f.piston_f += fp as f64;
        f.junctions += n as f64;
        let e = &mut s.energies;
        e.kinetic += ke as f64;
        e.lattice += b.pe[col] as f64;
        e.contact += pe_con as f64;
        e.gravity += pe_grav as f64;
        let m = &mut s.motion;
        m.ux += ux as f64;
        m.vx += svx as f64;
        if B0 && n > 0.0 {
            m.bottom_contact += 1.0;
        }
    }
}
