//! A band of rows of the slider, the work of one thread: its own state in
//! structure of arrays (two copies, ping-pong) with a ghost row beside
//! each edge it shares with another band, its bond rows, its
//! accumulators. One step walks its rows bottom-up, computing each bond
//! once (kernel.rs); the bonds between a band and its ghost row are
//! computed by both bands, one row of bonds per shared edge.

use super::kernel::{
    contacts_row, finish_row, row_bonds, sum_bonds, up_bonds, Acc, BondRow, ContactRow, Row,
    RowInputs, RowMut, Sums, UpBonds,
};
use crate::cpu::Coeffs;
use crate::stepper::SampleTerms;

/// What every band reads: the coefficients and the base.
pub struct Env {
    pub c: Coeffs<f32>,
    /// `[δx, z]` of each base sphere; `base_origin` indexes j_rel = 0.
    pub base: Vec<[f32; 2]>,
    pub base_origin: i64,
    /// A sphere at y ≥ z_reach cannot touch any base sphere.
    pub z_reach: f32,
}

/// A state in structure of arrays, `rows × nx`.
#[derive(Clone, Debug)]
pub struct Soa {
    pub ux: Vec<f32>,
    pub y: Vec<f32>,
    pub vx: Vec<f32>,
    pub vy: Vec<f32>,
}

impl Soa {
    fn zeros(n: usize) -> Self {
        Soa {
            ux: vec![0.0; n],
            y: vec![0.0; n],
            vx: vec![0.0; n],
            vy: vec![0.0; n],
        }
    }

    pub fn row(&self, r: usize, nx: usize) -> Row<'_> {
        let s = r * nx..(r + 1) * nx;
        Row {
            ux: &self.ux[s.clone()],
            y: &self.y[s.clone()],
            vx: &self.vx[s.clone()],
            vy: &self.vy[s],
        }
    }

    fn row_mut(&mut self, r: usize, nx: usize) -> RowMut<'_> {
        let s = r * nx..(r + 1) * nx;
        RowMut {
            ux: &mut self.ux[s.clone()],
            y: &mut self.y[s.clone()],
            vx: &mut self.vx[s.clone()],
            vy: &mut self.vy[s],
        }
    }

    /// Row `r` set from `src`.
    pub fn set_row(&mut self, r: usize, nx: usize, src: Row) {
        let d = self.row_mut(r, nx);
        d.ux.copy_from_slice(src.ux);
        d.y.copy_from_slice(src.y);
        d.vx.copy_from_slice(src.vx);
        d.vy.copy_from_slice(src.vy);
    }
}

/// Rows `a .. b` of the slider, held as local rows `lo .. lo + rows`
/// (a ghost row below when a > 0, above when b < ny).
pub struct Band {
    pub a: usize,
    pub b: usize,
    pub lo: usize,
    pub rows: usize,
    pub cur: Soa,
    next: Soa,
    h: BondRow,
    ub: [UpBonds; 2],
    zero: UpBonds,
    ct: ContactRow,
    bsum: Sums,
    pub acc: Acc,
    /// [max, min] of x − wall in column 0 since the last observation.
    pub trail: [f32; 2],
    /// The sample terms of the last sampled step, summed.
    pub sums: SampleTerms<f64>,
}

impl Band {
    /// Rows `a .. b` of a `nx × ny` slider at the state `state` (global
    /// rows, structure of arrays).
    pub fn new(nx: usize, ny: usize, (a, b): (usize, usize), state: &Soa) -> Self {
        let lo = a.saturating_sub(1);
        let hi = (b + 1).min(ny);
        let rows = hi - lo;
        let mut cur = Soa::zeros(rows * nx);
        for r in 0..rows {
            cur.set_row(r, nx, state.row(lo + r, nx));
        }
        Band {
            a,
            b,
            lo,
            rows,
            next: cur.clone(),
            cur,
            h: BondRow::new(nx),
            ub: [UpBonds::new(nx), UpBonds::new(nx)],
            zero: UpBonds::new(nx),
            ct: ContactRow::new(nx),
            bsum: Sums::new(nx),
            acc: Acc::new(nx),
            trail: [f32::NEG_INFINITY, f32::INFINITY],
            sums: SampleTerms::default(),
        }
    }

    /// One step of the band's rows; the ghost rows are left for the caller
    /// to refresh from the neighbours.
    #[inline(always)]
    pub fn step(&mut self, env: &Env, wall: f32, sample: bool) {
        match (sample, env.c.verlet) {
            (false, false) => self.step_with::<false, false>(env, wall),
            (false, true) => self.step_with::<false, true>(env, wall),
            (true, false) => self.step_with::<true, false>(env, wall),
            (true, true) => self.step_with::<true, true>(env, wall),
        }
    }

    #[inline(always)]
    fn step_with<const S: bool, const V: bool>(&mut self, env: &Env, wall: f32) {
        let c = &env.c;
        let (nx, ny) = (c.nx, c.ny);
        if S {
            self.sums = SampleTerms::default();
        }
        // The bonds from the ghost row below into the first row.
        let mut k = 0;
        if self.a > 0 {
            up_bonds::<S>(c, self.cur.row(0, nx), self.cur.row(1, nx), &mut self.ub[0]);
        }
        for g in self.a..self.b {
            let r = g - self.lo;
            let has_up = g + 1 < ny;
            let [b0, b1] = &mut self.ub;
            let (dn, up) = if k == 0 { (&*b0, b1) } else { (&*b1, b0) };
            let up_row = has_up.then(|| self.cur.row(r + 1, nx));
            row_bonds::<S>(c, self.cur.row(r, nx), up_row, &mut self.h, up);
            let contact = g == 0 || c.all_rows;
            if contact {
                let cur = self.cur.row(r, nx);
                contacts_row::<S>(
                    c,
                    &env.base,
                    env.base_origin,
                    env.z_reach,
                    cur,
                    &mut self.ct,
                );
            }
            let inputs = RowInputs {
                h: &self.h,
                up: if has_up { up } else { &self.zero },
                dn: if g == 0 { &self.zero } else { dn },
                ct: &self.ct,
                wall,
                top_f: if has_up { 0.0 } else { c.top_f },
            };
            sum_bonds::<S>(&inputs, &mut self.bsum);
            let (cur, next) = (self.cur.row(r, nx), self.next.row_mut(r, nx));
            let (b, acc, sums) = (&mut self.bsum, &mut self.acc, &mut self.sums);
            let t = match (contact, g == 0) {
                (false, _) => finish_row::<S, false, false, V>(c, cur, next, b, &inputs, acc, sums),
                (true, false) => {
                    finish_row::<S, true, false, V>(c, cur, next, b, &inputs, acc, sums)
                }
                (true, true) => finish_row::<S, true, true, V>(c, cur, next, b, &inputs, acc, sums),
            };
            self.trail = [self.trail[0].max(t), self.trail[1].min(t)];
            k ^= 1;
        }
        std::mem::swap(&mut self.cur, &mut self.next);
    }

    /// Local row of global row `g`.
    pub fn local(&self, g: usize) -> usize {
        g - self.lo
    }
}
