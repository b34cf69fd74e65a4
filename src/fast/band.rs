//! A band of rows of the slider, the work of one thread: its own state in
//! structure of arrays (two copies, ping-pong) with a ghost row beside
//! each edge it shares with another band, its bond rows, its
//! accumulators. One step walks its rows bottom-up, two passes per row
//! (kernel.rs) that compute each bond once; the bonds between a band
//! and its ghost row below are computed by both bands, one row of bonds
//! per shared edge.

use super::kernel::{
    contacts_row, fused_row, sample_row, stride, up_bonds, Acc, Base, Carry, Columns, ContactRow,
    Row, RowArgs, Sums, GUARD,
};
use super::lanes::Lanes;
use crate::cpu::Coeffs;
use crate::stepper::SampleTerms;

/// What every band reads: the coefficients, the columns and the base.
pub struct Env {
    pub c: Coeffs<f32>,
    pub cols: Columns,
    /// The base table; `base_origin` indexes j_rel = 0.
    pub base: Base,
    pub base_origin: i64,
    /// A sphere at y ≥ z_reach cannot touch any base sphere.
    pub z_reach: f32,
}

/// A state in structure of arrays: `rows` rows of `stride(nx)` floats per
/// field, with `GUARD` floats before and after (kernel.rs's layout).
#[derive(Clone, Debug)]
pub struct Soa {
    pub w: usize,
    pub fields: [Vec<f32>; 4],
}

impl Soa {
    /// `rows` rows for a slider `nx` wide, zeros.
    pub fn zeros(rows: usize, nx: usize) -> Self {
        let w = stride(nx);
        Soa {
            w,
            fields: std::array::from_fn(|_| vec![0.0; rows * w + 2 * GUARD]),
        }
    }

    fn span(&self, r: usize) -> std::ops::Range<usize> {
        GUARD + r * self.w..GUARD + (r + 1) * self.w
    }

    pub fn row(&self, r: usize) -> Row<'_> {
        let [ux, y, vx, vy] = &self.fields;
        let s = self.span(r);
        Row {
            ux: &ux[s.clone()],
            y: &y[s.clone()],
            vx: &vx[s.clone()],
            vy: &vy[s],
        }
    }

    /// Sphere `c` of row `r`: [ux, y, vx, vy].
    pub fn get(&self, r: usize, c: usize) -> [f32; 4] {
        let i = self.span(r).start + c;
        self.fields.each_ref().map(|f| f[i])
    }

    /// Sets sphere `c` of row `r`.
    pub fn set(&mut self, r: usize, c: usize, v: [f32; 4]) {
        let i = self.span(r).start + c;
        for (f, x) in self.fields.iter_mut().zip(v) {
            f[i] = x;
        }
    }

    /// Row `r` set from row `from` of `src` (padding included).
    pub fn set_row(&mut self, r: usize, src: &Soa, from: usize) {
        let (d, s) = (self.span(r), src.span(from));
        for (f, g) in self.fields.iter_mut().zip(&src.fields) {
            f[d.clone()].copy_from_slice(&g[s.clone()]);
        }
    }

    fn ptrs(&self, r: usize) -> [*const f32; 4] {
        let i = self.span(r).start;
        self.fields.each_ref().map(|f| f[i..].as_ptr())
    }

    fn ptrs_mut(&mut self, r: usize) -> [*mut f32; 4] {
        let i = self.span(r).start;
        self.fields.each_mut().map(|f| f[i..].as_mut_ptr())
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
    ub: [Carry; 2],
    zero: Carry,
    ct: ContactRow,
    no_ct: ContactRow,
    bsum: Sums,
    pub acc: Acc,
    /// [max, min] of x − wall in column 0 since the last observation.
    pub trail: [f32; 2],
    /// The sample terms of the last sampled step, summed.
    pub sums: SampleTerms<f64>,
}

impl Band {
    /// Rows `a .. b` of a `nx × ny` slider at the state `state` (global
    /// rows, kernel.rs's layout).
    pub fn new(nx: usize, ny: usize, (a, b): (usize, usize), state: &Soa) -> Self {
        let lo = a.saturating_sub(1);
        let hi = (b + 1).min(ny);
        let rows = hi - lo;
        let mut cur = Soa::zeros(rows, nx);
        for r in 0..rows {
            cur.set_row(r, state, lo + r);
        }
        Band {
            a,
            b,
            lo,
            rows,
            next: cur.clone(),
            cur,
            ub: [Carry::new(nx), Carry::new(nx)],
            zero: Carry::new(nx),
            ct: ContactRow::new(nx),
            no_ct: ContactRow::new(nx),
            bsum: Sums::new(nx),
            acc: Acc::new(nx),
            trail: [f32::NEG_INFINITY, f32::INFINITY],
            sums: SampleTerms::default(),
        }
    }

    /// One step of the band's rows with the vectors `L`; the ghost rows
    /// are left for the caller to refresh from the neighbours.
    ///
    /// # Safety
    /// The CPU has L's instruction set.
    #[inline(always)]
    pub unsafe fn step<L: Lanes>(&mut self, env: &Env, wall: f32, sample: bool) {
        match (sample, env.c.verlet) {
            (false, false) => self.step_with::<L, false, false>(env, wall),
            (false, true) => self.step_with::<L, false, true>(env, wall),
            (true, false) => self.step_with::<L, true, false>(env, wall),
            (true, true) => self.step_with::<L, true, true>(env, wall),
        }
    }

    /// # Safety
    /// As `step`.
    #[inline(always)]
    unsafe fn step_with<L: Lanes, const S: bool, const V: bool>(&mut self, env: &Env, wall: f32) {
        let c = &env.c;
        let ny = c.ny;
        if S {
            self.sums = SampleTerms::default();
        }
        // The bonds from the ghost row below into the first row.
        let mut k = 0;
        if self.a > 0 {
            up_bonds::<L, S>(
                c,
                self.cur.ptrs(0),
                self.cur.ptrs(1),
                &mut self.ub[0],
                &env.cols,
            );
        }
        for g in self.a..self.b {
            let r = g - self.lo;
            let has_up = g + 1 < ny;
            let contact = g == 0 || c.all_rows;
            if contact {
                let cur = self.cur.row(r);
                let (base, origin, reach) = (&env.base, env.base_origin, env.z_reach);
                contacts_row::<L, S>(c, base, origin, reach, cur, &env.cols, &mut self.ct);
            }
            let [b0, b1] = &mut self.ub;
            let (dn, ub) = if k == 0 { (&*b0, b1) } else { (&*b1, b0) };
            let ct = if contact { &self.ct } else { &self.no_ct };
            let top_f = if has_up { 0.0 } else { c.top_f };
            let attach = c
                .attach
                .is_some_and(|(first, end)| (first..end).contains(&g));
            let args = RowArgs {
                cur: self.cur.ptrs(r),
                up: if has_up {
                    self.cur.ptrs(r + 1)
                } else {
                    self.cur.ptrs(r)
                },
                next: self.next.ptrs_mut(r),
                dn: if g == 0 { &self.zero } else { dn },
                ub,
                ct,
                acc: &mut self.acc,
                bottom: g == 0,
                contact,
                sums: &mut self.bsum,
                cols: &env.cols,
                wall,
                top_f,
                attach,
            };
            let t = if has_up {
                fused_row::<L, S, V, true>(c, args)
            } else {
                fused_row::<L, S, V, false>(c, args)
            };
            if S {
                let w = (wall, top_f, g == 0, attach);
                sample_row::<V>(c, self.cur.row(r), &self.bsum, ct, w, &mut self.sums);
            }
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
