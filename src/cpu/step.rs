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

use super::laws::{
    contact_force, direct_factor, load_point_force, pair_damping, piston_force, spring_force,
    Spring,
};
use super::Real;
use crate::config::{AgeingClock, ContactRows, Params, Scheme};
use crate::stepper::{
    AccTerms, EnergyTerms, ForceTerms, JunctionCounts, MotionTerms, SampleTerms, Slot,
};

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
    /// Junction adhesion (MODEL §7), when on.
    pub adhesion: Option<AdhesionCoeffs<T>>,
    /// The rows [first, end) of column 0 an attached load point holds
    /// (MODEL §2 [ext]); None for the push-only piston.
    pub attach: Option<(usize, usize)>,
    /// The direct effect (MODEL §7 [ext]), when on.
    pub direct: Option<DirectCoeffs<T>>,
}

/// s(v) = 1 + α ln(1 + |v_x|/v_ref) on the base contacts' tangential force.
#[derive(Debug, Clone, Copy)]
pub struct DirectCoeffs<T> {
    pub alpha: T,
    pub inv_v_ref: T,
}

/// The adhesion coefficients: δ_b(τ) = δ_b0 (1 + β ln(1 + τ/τ_c)).
#[derive(Debug, Clone, Copy)]
pub struct AdhesionCoeffs<T> {
    pub break_length: T,
    pub beta: T,
    pub inv_tau_c: T,
    pub slots: usize,
    /// Junctions age in tension too (`ageing_clock = "bonded"`, or no
    /// ageing at all, β = 0, so that lifetimes stay lifetimes); else only
    /// while compressed.
    pub age_in_tension: bool,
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
            adhesion: p.adhesion.map(|a| AdhesionCoeffs {
                break_length: T::of(a.break_length),
                beta: T::of(a.beta),
                inv_tau_c: T::of(1.0 / a.tau_c),
                slots: a.slots as usize,
                age_in_tension: a.ageing_clock == AgeingClock::Bonded || a.beta == 0.0,
            }),
            attach: p
                .load_point
                .map(|l| (l.rows[0] as usize, l.rows[1] as usize)),
            direct: p.direct.map(|d| DirectCoeffs {
                alpha: T::of(d.alpha),
                inv_v_ref: T::of(1.0 / d.v_ref),
            }),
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
    let x = T::of(col as f64) + me[0];
    let ct = if row == 0 || c.all_rows {
        base_contacts(c, base, base_origin, x, me[1], sample)
    } else {
        Contacts::default()
    };
    finish_particle(c, col, row, me, sums, ct, wall, sample)
}

/// A sphere's terms from the base this step: force, number of junctions,
/// their energy (when sampled) and (with adhesion) the elastic energy of
/// the junctions that broke, which the step books as dissipated.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Contacts<T> {
    pub fx: T,
    pub fy: T,
    pub n: T,
    pub pe: T,
    pub lost: T,
}

/// The geometric contacts of a sphere at (x, y) (MODEL §2): a spring while
/// compressed. The candidates j_rel = ⌊x⌋ − 1 … ⌊x⌋ + 2 cover every base
/// sphere within l0 because |δx| < 0.5. base_contacts in common.wgsl.
#[inline(always)]
pub fn base_contacts<T: Real>(
    c: &Coeffs<T>,
    base: &[[T; 2]],
    base_origin: i64,
    x: T,
    y: T,
    sample: bool,
) -> Contacts<T> {
    let mut ct = Contacts::default();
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
        let (dx, dy) = base_offset(base, j_rel, b, x, y);
        if let Some(s) = contact_force(dx, dy, c.k_sb) {
            add_contact(&mut ct, s, c.k_sb, sample);
        }
    }
    ct
}

/// The offset (dx, dy) from a sphere at (x, y) to base sphere `b` of the
/// table, `j_rel` from the frame's origin (MODEL §2). Mirrors base_offset
/// in common.wgsl.
#[inline(always)]
fn base_offset<T: Real>(base: &[[T; 2]], j_rel: i64, b: i64, x: T, y: T) -> (T, T) {
    let [bdx, bz] = base[b as usize];
    ((T::of(j_rel as f64) + bdx) - x, bz - y)
}

#[inline(always)]
fn add_contact<T: Real>(ct: &mut Contacts<T>, s: Spring<T>, k_sb: T, sample: bool) {
    ct.fx = ct.fx + s.fx;
    ct.fy = ct.fy + s.fy;
    ct.n = ct.n + T::one();
    if sample {
        ct.pe = ct.pe + T::of(0.5) * k_sb * s.ext * s.ext;
    }
}

/// The adhesive contacts of a sphere at (x, y) whose junctions are `slots`,
/// at global step `step` (MODEL §7, §5 step 2): each junction is a spring
/// k_sb in tension and compression, and breaks (its energy booked as lost)
/// once stretched beyond δ_b(τ); then every candidate within l0 that is not
/// a junction yet becomes one. Counts go to `ev`; a sphere that meets more
/// base spheres than it has slots sets `ev.overflow`. Mirrors
/// junction_contacts in shaders/junctions.wgsl.
#[allow(clippy::too_many_arguments)]
pub fn junction_contacts<T: Real>(
    c: &Coeffs<T>,
    a: &AdhesionCoeffs<T>,
    base: &[[T; 2]],
    base_origin: i64,
    (x, y): (T, T),
    slots: &mut [Slot],
    step: u32,
    sample: bool,
    ev: &mut JunctionEvents,
) -> Contacts<T> {
    let mut ct = Contacts::default();
    let half = T::of(0.5);
    for slot in slots.iter_mut().filter(|s| s.b >= 0) {
        let j_rel = slot.b as i64 - base_origin;
        let (dx, dy) = base_offset(base, j_rel, slot.b as i64, x, y);
        let s = spring_force(dx, dy, c.k_sb, T::one());
        let age = step.wrapping_sub(slot.formed);
        let limit = if a.beta > T::zero() {
            let tau = T::of(age as f64) * c.dt;
            a.break_length * (T::one() + a.beta * (tau * a.inv_tau_c).ln1p_twin())
        } else {
            a.break_length
        };
        if s.ext > limit {
            *slot = Slot::EMPTY;
            ev.counts.broken += 1;
            ev.counts.lifetimes[JunctionCounts::bin(age)] += 1;
            ct.lost = ct.lost + half * c.k_sb * s.ext * s.ext;
        } else {
            // A junction in tension does not age (MODEL §7): its clock
            // starts one step later.
            if !a.age_in_tension && s.ext > T::zero() {
                slot.formed = slot.formed.wrapping_add(1);
            }
            add_contact(&mut ct, s, c.k_sb, sample);
        }
    }
    let j0 = x.floor_i64() - 1;
    for m in 0..4 {
        let j_rel = j0 + m;
        let b = j_rel + base_origin;
        if b < 0 || b >= base.len() as i64 || slots.iter().any(|s| s.b as i64 == b) {
            continue;
        }
        let (dx, dy) = base_offset(base, j_rel, b, x, y);
        if let Some(s) = contact_force(dx, dy, c.k_sb) {
            add_contact(&mut ct, s, c.k_sb, sample);
            match slots.iter_mut().find(|s| s.b < 0) {
                Some(free) => {
                    *free = Slot {
                        b: b as i32,
                        formed: step,
                    };
                    ev.counts.formed += 1;
                }
                None => ev.overflow = true,
            }
        }
    }
    ct
}

/// What the junctions of a step did (with adhesion).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct JunctionEvents {
    pub counts: JunctionCounts,
    /// A sphere met more base spheres than it has slots.
    pub overflow: bool,
}

/// The driver's force on sphere (col, row) at x (MODEL §2): the push-only
/// piston, or the attached load point on column 0 of its rows. Mirrors
/// driver_force in shaders/common.wgsl.
#[inline(always)]
fn driver_force<T: Real>(c: &Coeffs<T>, col: usize, row: usize, wall: T, x: T) -> T {
    match c.attach {
        None => piston_force(c.k_p, wall, x),
        Some((first, end)) if col == 0 && row >= first && row < end => {
            load_point_force(c.k_p, wall, x)
        }
        Some(_) => T::zero(),
    }
}

/// Base contacts, piston, gravity, integration and the measurement terms of
/// sphere (col, row) whose bond sums are `sums` (MODEL §2, §5, §8). Mirrors
/// finish_particle in shaders/common.wgsl.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn finish_particle<T: Real>(
    c: &Coeffs<T>,
    col: usize,
    row: usize,
    me: [T; 4],
    sums: [T; 5],
    ct: Contacts<T>,
    wall: T,
    sample: bool,
) -> ParticleStep<T> {
    let [ux, y, vx, vy] = me;
    let x = T::of(col as f64) + ux;
    let zero = T::zero();
    let half = T::of(0.5);
    let [fsx, fsy, fdx, fdy, pe_lat] = sums;

    let (fby, n_contacts, pe_con) = (ct.fy, ct.n, ct.pe);
    // The direct effect (MODEL §7 [ext]) scales the contacts' tangential
    // force by s(v_x).
    let fbx = c
        .direct
        .map_or(ct.fx, |d| ct.fx * direct_factor(d.alpha, d.inv_v_ref, vx));

    let fp = driver_force(c, col, row, wall, x);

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
    if c.adhesion.is_some() {
        diss = diss + ct.lost;
    }
    // The direct effect's part of the base force is not conservative: its
    // work on the slider is booked as dissipation (MODEL §7 [ext]).
    if c.direct.is_some() {
        diss = diss + (ct.fx - fbx) * wx;
    }
    let acc = AccTerms {
        piston_work: fp * wx,
        dissipation: diss,
        bottom_work: fbx * wx,
        bottom_dx: wx,
        piston_impulse: fp * c.dt,
        base_impulse_x: fbx * c.dt,
        base_impulse_y: fby * c.dt,
        impulse_pad: zero,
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
