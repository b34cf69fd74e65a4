//! The CPU reference stepper: simple, obviously correct code that every GPU
//! stage is checked against (STYLE.md). Generic over f32 (the shaders' twin)
//! and f64 (the accurate answer). One file per GPU stage:
//! `laws.rs` ↔ shaders/common.wgsl; `step.rs` (and `CpuStepper::step_once`)
//! ↔ every step kernel: step.wgsl, step_ensemble.wgsl (through
//! gather_wg.wgsl) and step_ensemble_columns.wgsl (through walk_wg.wgsl);
//! `reduce.rs` ↔ reduce.wgsl and reduce_ensemble; `rebase.rs` ↔
//! rebase.wgsl and the ensemble's shift.

pub mod laws;
mod real;
pub mod rebase;
pub mod reduce;
pub mod step;

pub use real::Real;
pub use step::{
    bond, finish_particle, step_particle, AdhesionCoeffs, Coeffs, Contacts, JunctionEvents,
    ParticleStep,
};

use crate::error::{Error, Result};
use crate::model::{ParticleState, System};
use crate::stepper::{AccTerms, Observation, SampleTerms, Slot, Snapshot, Stepper};

/// The reference stepper, single-threaded.
pub struct CpuStepper<T: Real> {
    c: Coeffs<T>,
    base: Vec<[T; 2]>,
    /// Index into `base` of j_rel = 0, i.e. frame − j_min.
    base_origin: i64,
    frame: i64,
    cur: Vec<[T; 4]>,
    out: Outputs<T>,
    /// Forward bonds (step::FORWARD) of the previous and the current row.
    bonds: [Vec<[[T; 5]; 4]>; 2],
    /// With adhesion: the junctions of every sphere that can touch the base.
    junctions: Junctions,
}

/// The junction state of a slider (MODEL §7): `slots` per sphere of the
/// contact rows (row 0, or every row with contact.rows = "all"), the global
/// step count that ages them, and what they did since the last observation.
#[derive(Debug, Clone, PartialEq)]
pub struct Junctions {
    pub slots_per_sphere: usize,
    pub slots: Vec<Slot>,
    pub step: u32,
    pub events: JunctionEvents,
    /// The first sphere that met more base spheres than it has slots, and
    /// the step.
    pub overflow: Option<(usize, u32)>,
}

impl Junctions {
    /// Empty slots for the contact rows of `c` (none without adhesion).
    fn new<T: Real>(c: &Coeffs<T>) -> Self {
        let per = c.adhesion.map_or(0, |a| a.slots);
        let spheres = if c.all_rows { c.nx * c.ny } else { c.nx };
        Junctions {
            slots_per_sphere: per,
            slots: vec![Slot::EMPTY; per * spheres],
            step: 0,
            events: JunctionEvents::default(),
            overflow: None,
        }
    }
}

/// What a step writes: the next state, the accumulators, the trail extremes
/// and the sample terms.
struct Outputs<T> {
    next: Vec<[T; 4]>,
    acc: Vec<AccTerms<T>>,
    /// Per row of column 0: [max, min] of x − wall since the last flush.
    trail: Vec<[T; 2]>,
    /// Per sphere, the sample terms of the last sampled step.
    obs: Vec<SampleTerms<T>>,
}

impl<T: Real> Outputs<T> {
    /// Stores sphere i's step (the accumulators add up per sphere; the loop
    /// kernels do the same, while step.wgsl adds the rows above 0 into one
    /// accumulator per strip: only the order of the flush's f32 sums over
    /// spheres differs, as a reduction's would, and tests/gpu_equivalence.rs
    /// compares those sums to rounding, the bottom row's bit for bit).
    fn store(&mut self, i: usize, row: usize, first_col: bool, r: &ParticleStep<T>, sample: bool) {
        self.next[i] = r.state;
        self.acc[i] = self.acc[i] + r.acc;
        if first_col {
            let t = &mut self.trail[row];
            t[0] = t[0].max(r.trail);
            t[1] = t[1].min(r.trail);
        }
        if sample {
            self.obs[i] = r.obs;
        }
    }
}

/// The base's terms on sphere i of `row` at state `me`: none above the
/// contact rows, junctions with adhesion, else the geometric contacts.
fn contacts<T: Real>(
    c: &Coeffs<T>,
    base: &[[T; 2]],
    base_origin: i64,
    j: &mut Junctions,
    (i, row): (usize, usize),
    me: [T; 4],
    sample: bool,
) -> Contacts<T> {
    if !(row == 0 || c.all_rows) {
        return Contacts::default();
    }
    let x = T::of((i % c.nx) as f64) + me[0];
    let Some(a) = c.adhesion else {
        return step::base_contacts(c, base, base_origin, x, me[1], sample);
    };
    let per = j.slots_per_sphere;
    let slots = &mut j.slots[i * per..(i + 1) * per];
    let before = j.events.overflow;
    let ct = step::junction_contacts(
        c,
        &a,
        base,
        base_origin,
        (x, me[1]),
        slots,
        j.step,
        sample,
        &mut j.events,
    );
    if j.events.overflow && !before {
        j.overflow = Some((i, j.step));
    }
    ct
}

impl<T: Real> CpuStepper<T> {
    /// Heap bytes a stepper for `p` allocates in [`Self::with_frame`] (state,
    /// next state, accumulators and sample terms per sphere, two rows of
    /// forward bonds, the trail extremes per row, the base): for memory
    /// estimates before a run.
    pub fn heap_bytes(p: &crate::config::Params) -> u64 {
        let t = std::mem::size_of::<T>() as u64;
        p.n_particles() * 24 * t
            + 2 * p.nx as u64 * 20 * t
            + p.ny as u64 * 2 * t
            + p.base.length as u64 * 2 * t
    }

    /// A stepper at the given state (`[ux, y, vx, vy]` per sphere, frame 0).
    pub fn new(system: &System, state: &[ParticleState]) -> Self {
        Self::with_frame(system, state, 0)
    }

    /// A stepper whose state is given relative to frame `frame`
    /// (x = frame + col + ux).
    pub fn with_frame(system: &System, state: &[ParticleState], frame: i64) -> Self {
        let p = &system.params;
        let n = p.n_particles() as usize;
        assert_eq!(state.len(), n, "state has one entry per sphere");
        let cast = |s: &ParticleState| [T::of(s[0]), T::of(s[1]), T::of(s[2]), T::of(s[3])];
        let cur: Vec<[T; 4]> = state.iter().map(cast).collect();
        let c = Coeffs::from_params(p);
        CpuStepper {
            c,
            base: system.base.table(T::of),
            base_origin: frame - system.base.j_min,
            frame,
            out: Outputs {
                next: cur.clone(),
                acc: vec![AccTerms::default(); n],
                trail: vec![[T::neg_infinity(), T::infinity()]; p.ny as usize],
                obs: vec![SampleTerms::default(); n],
            },
            junctions: Junctions::new(&c),
            cur,
            bonds: [
                vec![[[T::zero(); 5]; 4]; p.nx as usize],
                vec![[[T::zero(); 5]; 4]; p.nx as usize],
            ],
        }
    }

    /// One step of every sphere. Each bond is computed once, by the sphere
    /// that owns it (step::FORWARD), and seen negated from the other end;
    /// the sums run in the gather order of step_particle and step.wgsl, so
    /// the result is bit-identical to a gather (tests/cpu_twin.rs) at about
    /// half the arithmetic. Rows are processed bottom-up, keeping the forward
    /// bonds of the previous row.
    pub fn step_once(&mut self, wall: f64, sample: bool) {
        let wall = T::of(wall);
        let (nx, ny) = (self.c.nx, self.c.ny);
        // A neighbour's forward bond seen from this end (it always exists).
        let neg = |b: [T; 5]| [-b[0], -b[1], -b[2], -b[3], b[4]];
        for row in 0..ny {
            let [prev, bonds] = &mut self.bonds;
            std::mem::swap(prev, bonds);
            for col in 0..nx {
                let i = row * nx + col;
                let me = self.cur[i];
                let mut sums = [T::zero(); 5];
                // Own bonds (1,0) (1,1) (0,1) (−1,1), then the neighbours'
                // (−1,0) (−1,−1) (0,−1) (1,−1) seen from this end.
                for (k, &(dc, dr, diag)) in step::FORWARD.iter().enumerate() {
                    let (nc, nr) = (col as i64 + dc as i64, row + dr as usize);
                    if nc >= 0 && (nc as usize) < nx && nr < ny {
                        let b = bond(
                            &self.c,
                            me,
                            self.cur[nr * nx + nc as usize],
                            dc,
                            diag,
                            sample,
                        );
                        step::add_bond(&mut sums, b, sample);
                        bonds[col][k] = b;
                    }
                }
                if col > 0 {
                    step::add_bond(&mut sums, neg(bonds[col - 1][0]), sample);
                }
                if row > 0 {
                    if col > 0 {
                        step::add_bond(&mut sums, neg(prev[col - 1][1]), sample);
                    }
                    step::add_bond(&mut sums, neg(prev[col][2]), sample);
                    if col + 1 < nx {
                        step::add_bond(&mut sums, neg(prev[col + 1][3]), sample);
                    }
                }
                let ct = contacts(
                    &self.c,
                    &self.base,
                    self.base_origin,
                    &mut self.junctions,
                    (i, row),
                    me,
                    sample,
                );
                let r = finish_particle(&self.c, col, row, me, sums, ct, wall, sample);
                self.out.store(i, row, col == 0, &r, sample);
            }
        }
        std::mem::swap(&mut self.cur, &mut self.out.next);
        self.junctions.step = self.junctions.step.wrapping_add(1);
    }

    /// The junction state (MODEL §7): for a restart, and for tests.
    pub fn junctions(&self) -> &Junctions {
        &self.junctions
    }

    /// Continues from junction state `j` (a restart).
    pub fn set_junctions(&mut self, j: Junctions) {
        self.junctions = j;
    }

    /// One step of every sphere by the plain gather of step_particle: the
    /// textbook form of step_once, kept to show the two agree.
    pub fn step_once_gather(&mut self, wall: f64, sample: bool) {
        let wall = T::of(wall);
        let (nx, ny) = (self.c.nx, self.c.ny);
        for row in 0..ny {
            for col in 0..nx {
                let i = row * nx + col;
                let r = step_particle(
                    &self.c,
                    &self.base,
                    self.base_origin,
                    &self.cur,
                    col,
                    row,
                    wall,
                    sample,
                );
                self.out.store(i, row, col == 0, &r, sample);
            }
        }
        std::mem::swap(&mut self.cur, &mut self.out.next);
    }

    /// The state in the stepper's own precision.
    pub fn state_raw(&self) -> &[[T; 4]] {
        &self.cur
    }

    /// The per-sphere sample terms of the last sampled step.
    pub fn obs_raw(&self) -> &[SampleTerms<T>] {
        &self.out.obs
    }

    /// The per-sphere accumulators since the last observation.
    pub fn acc_raw(&self) -> &[AccTerms<T>] {
        &self.out.acc
    }
}

impl<T: Real> Stepper for CpuStepper<T> {
    fn describe(&self) -> String {
        format!("cpu ({} reference)", T::NAME)
    }

    /// Every bit of it: the describe line names all it depends on.
    fn identity(&self) -> String {
        self.describe()
    }

    fn f64_state(&self) -> bool {
        std::mem::size_of::<T>() == 8
    }

    /// Its advance returns when the steps are done.
    fn sync(&mut self) -> Result<()> {
        Ok(())
    }

    fn advance(&mut self, walls: &[f64], sample: bool) -> Result<()> {
        for (k, &w) in walls.iter().enumerate() {
            self.step_once(w, sample && k == 0);
            if let Some((sphere, step)) = self.junctions.overflow {
                return Err(Error::JunctionSlots {
                    sphere: sphere as u64,
                    col: (sphere % self.c.nx) as u64,
                    row: (sphere / self.c.nx) as u64,
                    step: step as u64,
                    slots: self.junctions.slots_per_sphere as u32,
                });
            }
        }
        Ok(())
    }

    fn observe(&mut self, with_sample: bool) -> Result<Observation> {
        // Sums in f64, sphere after sphere.
        let sample = with_sample.then(|| {
            let zero = SampleTerms::<f64>::default();
            self.out.obs.iter().fold(zero, |s, o| s + o.map(T::to64))
        });
        let acc = self
            .out
            .acc
            .iter()
            .fold(AccTerms::default(), |s, a| s + a.map(T::to64));
        let row0 = self.out.acc[..self.c.nx].iter().map(|a| a.map(T::to64));
        let trail = self.out.trail.iter().map(|t| (t[0].to64(), t[1].to64()));
        let events = std::mem::take(&mut self.junctions.events);
        let o = Observation::from_sums(sample, acc, row0, trail, events.counts);
        let zero = AccTerms::default();
        self.out.acc.iter_mut().for_each(|a| *a = zero);
        self.out
            .trail
            .iter_mut()
            .for_each(|t| *t = [T::neg_infinity(), T::infinity()]);
        Ok(o)
    }

    fn read_state(&mut self) -> Result<Vec<ParticleState>> {
        Ok(self
            .cur
            .iter()
            .map(|s| [s[0].to64(), s[1].to64(), s[2].to64(), s[3].to64()])
            .collect())
    }

    fn rebase(&mut self, shift: i64) -> Result<()> {
        rebase::rebase_state(&mut self.cur, shift);
        self.frame += shift;
        self.base_origin += shift;
        Ok(())
    }

    fn frame(&self) -> i64 {
        self.frame
    }

    fn snapshot(&mut self) -> Result<Snapshot> {
        let state = self.read_state()?;
        let j = &self.junctions;
        Ok(Snapshot {
            frame: self.frame,
            state,
            junctions: (j.slots_per_sphere > 0).then(|| (j.slots.clone(), j.step)),
            threads: None,
        })
    }

    fn restore(&mut self, s: &Snapshot, _steps: u64) -> Result<()> {
        s.check_fits(self.cur.len(), self.junctions.slots.len())?;
        for (c, v) in self.cur.iter_mut().zip(&s.state) {
            *c = v.map(T::of);
        }
        self.base_origin += s.frame - self.frame;
        self.frame = s.frame;
        if let Some((slots, step)) = &s.junctions {
            self.junctions.slots.clone_from(slots);
            self.junctions.step = *step;
        }
        Ok(())
    }
}
