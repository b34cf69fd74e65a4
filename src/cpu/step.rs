//! One time step of one slider sphere, gather style (STYLE.md): all forces on
//! sphere i from the previous state, then its integration (MODEL §2, §5) and
//! its per-step measurement terms (MODEL §8).
//! step_particle is mirrored line for line by shaders/gather_wg.wgsl
//! (+ finish_particle in common.wgsl); shaders/step.wgsl and walk_wg.wgsl
//! compute each bond inside a strip or column once for both ends, like
//! CpuStepper::step_once, and add them in the same gather order, so all of
//! them give the same bits.
//!
//! The shaders' compile-time switches have no counterpart here because they
//! only drop code whose condition is false where they drop it:
//! finish_particle's `contacts` (and the pipeline constants CONTACTS and
//! REST_CONTACTS that feed it) is false only for rows above 0 when
//! contact.rows = "bottom", where `row == 0 || all_rows` below is false too;
//! SAMPLE and the column walkers' peeled first step drop the sample terms
//! only on steps that do not sample. tests/gpu_equivalence.rs
//! (rows_above_the_bottom_meet_the_base_in_every_kernel and the sampling
//! checks) fails when a switch drops more.

use super::laws::{contact_force, pair_damping, piston_force, spring_force};
use super::Real;
use crate::config::{ContactRows, Params, Scheme};
use crate::stepper::{AccTerms, EnergyTerms, ForceTerms, MotionTerms, SampleTerms};

/// Non-dimensional coefficients, computed once on the host (MODEL §3).
#[derive(Debug, Clone, Copy)]
pub struct Coeffs<T> {
    pub nx: usize,
    pub ny: usize,
    pub k1: T,
    pub k2: T,
    pub d2: T,
    pub eta1: T,
    pub eta2: T,
    pub k_sb: T,
    pub k_p: T,
    pub g: T,
    /// Vertical force on each top-row sphere from the top load (≤ 0).
    pub top_f: T,
    pub dt: T,
    pub half_dt: T,
    pub all_rows: bool,
    pub verlet: bool,
}

impl<T: Real> Coeffs<T> {
    pub fn from_params(p: &Params) -> Self {
        Coeffs {
            nx: p.nx as usize,
            ny: p.ny as usize,
            k1: T::of(p.k1),
            k2: T::of(p.k2),
            d2: T::of(std::f64::consts::SQRT_2),
            eta1: T::of(p.eta1),
            eta2: T::of(p.eta2),
            k_sb: T::of(p.k_sb),
            k_p: T::of(p.k_p),
            g: T::of(p.g),
            top_f: T::of(-p.top_force / p.nx as f64),
            dt: T::of(p.dt),
            half_dt: T::of(0.5 * p.dt),
            all_rows: p.contact_rows == ContactRows::All,
            verlet: p.scheme == Scheme::VelocityVerlet,
        }
    }
}

/// What one sphere's step produces.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParticleStep<T> {
    /// New state [ux, y, vx, vy].
    pub state: [T; 4],
    /// Increments of the accumulators (w the displacement the step's force
    /// acts over, see the integration).
    pub acc: AccTerms<T>,
    /// Sample terms (zero when the step does not sample).
    pub obs: SampleTerms<T>,
    /// x_i − wall, for the trailing-edge gap ε (meaningful in column 0).
    pub trail: T,
}

/// The four bonds each sphere owns, (dcol, drow, diagonal); the other four
/// of its eight are its neighbours' forward bonds seen from the other end.
pub const FORWARD: [(i32, i32, bool); 4] =
    [(1, 0, false), (1, 1, true), (0, 1, false), (-1, 1, true)];

/// One lattice bond of sphere `me` to its neighbour `nb` at column offset
/// `dc` (MODEL §2): [spring x, spring y, damping x, damping y, ¼ k ext²]
/// on `me`; the energy term only when `sample`. Mirrors add_bond in
/// shaders/common.wgsl. Seen from `nb` every component but the energy is
/// exactly the negative (IEEE subtraction is antisymmetric), which lets the
/// stepper compute each bond once.
#[inline(always)]
pub fn bond<T: Real>(
    c: &Coeffs<T>,
    me: [T; 4],
    nb: [T; 4],
    dc: i32,
    diag: bool,
    sample: bool,
) -> [T; 5] {
    // State of j relative to i: [Δux, Δy, Δvx, Δvy].
    let rel = [nb[0] - me[0], nb[1] - me[1], nb[2] - me[2], nb[3] - me[3]];
    let (k, d, eta) = if diag {
        (c.k2, c.d2, c.eta2)
    } else {
        (c.k1, T::one(), c.eta1)
    };
    let s = spring_force(T::of(dc as f64) + rel[0], rel[1], k, d);
    let (dpx, dpy) = pair_damping(eta, rel[2], rel[3]);
    let pe = if sample {
        T::of(0.25) * k * s.ext * s.ext
    } else {
        T::zero()
    };
    [s.fx, s.fy, dpx, dpy, pe]
}

/// Adds one bond's terms to the running sums, as a chain of single
/// additions (the same as add_bond in common.wgsl).
#[inline(always)]
pub fn add_bond<T: Real>(sums: &mut [T; 5], b: [T; 5], sample: bool) {
    for (a, v) in sums.iter_mut().zip(b).take(4) {
        *a = *a + v;
    }
    if sample {
        sums[4] = sums[4] + b[4];
    }
}

/// Advances sphere (col, row) by one step from the previous state `cur`,
/// gathering its eight bonds (the textbook form; [`crate::cpu::CpuStepper`]
/// computes each bond once and gets the same bits). The energy terms of
/// `obs` are computed only when `sample` is set.
/// `base[b] = [δx, z]` of base sphere j = b − base_origin + frame, i.e.
/// j_rel = j − frame = b − base_origin; `wall` = x_p + x_p0 − frame.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn step_particle<T: Real>(
    c: &Coeffs<T>,
    base: &[[T; 2]],
    base_origin: i64,
    cur: &[[T; 4]],
    col: usize,
    row: usize,
    wall: T,
    sample: bool,
) -> ParticleStep<T> {
    // Lattice springs and pair damping (MODEL §2). Gather order (dcol, drow):
    // (1,0) (1,1) (0,1) (−1,1) (−1,0) (−1,−1) (0,−1) (1,−1); diagonals k2.
    let i = row * c.nx + col;
    let me = cur[i];
    let mut sums = [T::zero(); 5];
    for (dc, dr, diag) in FORWARD
        .into_iter()
        .chain(FORWARD.map(|(dc, dr, g)| (-dc, -dr, g)))
    {
        let (nc, nr) = (col as i64 + dc as i64, row as i64 + dr as i64);
        if nc >= 0 && nr >= 0 && nc < c.nx as i64 && nr < c.ny as i64 {
            let nb = cur[nr as usize * c.nx + nc as usize];
            add_bond(&mut sums, bond(c, me, nb, dc, diag, sample), sample);
        }
    }
    finish_particle(c, base, base_origin, col, row, me, sums, wall, sample)
}

/// The base junctions of a sphere at (x, y) (MODEL §2): its base force,
/// number of junctions and (when `sample`) their energy. The candidates
/// j_rel = ⌊x⌋ − 1 … ⌊x⌋ + 2 cover every base sphere within l0 because
/// |δx| < 0.5. The contact loop of finish_particle in common.wgsl.
#[inline(always)]
fn base_contacts<T: Real>(
    c: &Coeffs<T>,
    base: &[[T; 2]],
    base_origin: i64,
    x: T,
    y: T,
    sample: bool,
) -> (T, T, T, T) {
    let (mut fbx, mut fby, mut n, mut pe) = (T::zero(), T::zero(), T::zero(), T::zero());
    let j0 = x.floor_i64() - 1;
    for m in 0..4 {
        let j_rel = j0 + m;
        let b = j_rel + base_origin;
        // common.wgsl checks base_start ≤ b < base_start + base_len, as the
        // ensemble keeps every system's base in one buffer; here `base` is
        // this system's alone (base_start = 0).
        if b < 0 || b >= base.len() as i64 {
            continue;
        }
        let [bdx, bz] = base[b as usize];
        let dx = (T::of(j_rel as f64) + bdx) - x;
        let dy = bz - y;
        if let Some(s) = contact_force(dx, dy, c.k_sb) {
            fbx = fbx + s.fx;
            fby = fby + s.fy;
            n = n + T::one();
            if sample {
                pe = pe + T::of(0.5) * c.k_sb * s.ext * s.ext;
            }
        }
    }
    (fbx, fby, n, pe)
}

/// Base contacts, piston, gravity, integration and the measurement terms of
/// sphere (col, row) whose bond sums are `sums` (MODEL §2, §5, §8). Mirrors
/// finish_particle in shaders/common.wgsl.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn finish_particle<T: Real>(
    c: &Coeffs<T>,
    base: &[[T; 2]],
    base_origin: i64,
    col: usize,
    row: usize,
    me: [T; 4],
    sums: [T; 5],
    wall: T,
    sample: bool,
) -> ParticleStep<T> {
    let [ux, y, vx, vy] = me;
    let x = T::of(col as f64) + ux;
    let zero = T::zero();
    let half = T::of(0.5);
    let [fsx, fsy, fdx, fdy, pe_lat] = sums;

    let (fbx, fby, n_contacts, pe_con) = if row == 0 || c.all_rows {
        base_contacts(c, base, base_origin, x, y, sample)
    } else {
        (zero, zero, zero, zero)
    };

    let fp = piston_force(c.k_p, wall, x);

    // Total force, as a chain of single additions (WGPU-NOTES: llvmpipe may
    // re-associate anything else).
    let mut fx = fsx + fdx;
    fx = fx + fbx;
    fx = fx + fp;
    let mut fy = fsy + fdy;
    fy = fy + fby;
    fy = fy + c.g;
    let top = row + 1 == c.ny;
    if top {
        fy = fy + c.top_f;
    }

    // MODEL §5, m = 1.
    // euler-trapezoid: v' = v + F dt; r' = r + (v + v')/2 dt.
    // velocity-verlet (leapfrog form): v(t+dt/2) = v(t−dt/2) + F dt; r' = r + v(t+dt/2) dt.
    // (wx, wy) is the displacement the force F(t) acts over, so that Σ F·w
    // matches the kinetic energy change to the scheme's order: the step
    // itself for euler-trapezoid (exactly), v(t) dt centred on t for Verlet.
    let nvx = vx + fx * c.dt;
    let nvy = vy + fy * c.dt;
    let (sx, sy, svx, svy, wx, wy) = if c.verlet {
        let svx = half * (vx + nvx);
        let svy = half * (vy + nvy);
        (nvx * c.dt, nvy * c.dt, svx, svy, svx * c.dt, svy * c.dt)
    } else {
        let sx = (vx + nvx) * c.half_dt;
        let sy = (vy + nvy) * c.half_dt;
        (sx, sy, vx, vy, sx, sy)
    };
    let state = [ux + sx, y + sy, nvx, nvy];

    // MODEL §8: work of the piston, of damping and of the base's horizontal force.
    let mut diss = zero - fdx * wx;
    diss = diss - fdy * wy;
    let acc = AccTerms {
        piston_work: fp * wx,
        dissipation: diss,
        bottom_work: fbx * wx,
        bottom_dx: wx,
    };

    let obs = if sample {
        let ke = half * (svx * svx + svy * svy);
        let mut pe_grav = zero - c.g * y;
        if top {
            pe_grav = pe_grav - c.top_f * y;
        }
        let bottom_contact = if row == 0 && n_contacts > zero {
            T::one()
        } else {
            zero
        };
        SampleTerms {
            forces: ForceTerms {
                base_fx: fbx,
                base_fy: fby,
                piston_f: fp,
                junctions: n_contacts,
            },
            energies: EnergyTerms {
                kinetic: ke,
                lattice: pe_lat,
                contact: pe_con,
                gravity: pe_grav,
            },
            motion: MotionTerms {
                ux,
                vx: svx,
                bottom_contact,
                pad: zero,
            },
        }
    } else {
        SampleTerms::default()
    };
    ParticleStep {
        state,
        acc,
        obs,
        trail: x - wall,
    }
}
