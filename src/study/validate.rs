//! `slidefric-gpu validate` (issue 12): the checks a physicist would do by
//! hand, run from the shipped configs in `configs/validation/` on the CPU
//! reference, each against a derivation (docs/VALIDATION.md) or a
//! conservation law, with its tolerance and the figure obtained. Writes a
//! Markdown report and its figures; a failed check is a failed command.
//!
//! The checks: geometric friction of an aligned flat base against the
//! quasi-static µ(u) = u/√(1 − u²) (MODEL §6 "flat"), its static peak and
//! period, and how jitter lowers it; the same law on a sine base under a
//! light load, and under a load that brings in its lower spheres against
//! the rigid slider's equilibrium (`rigid_mu`); the junction count A_r(N) on a sine
//! base against the rigid-slider derivation; the energy balance and the
//! dissipation of steady sliding on both schemes (MODEL §5, §8); the
//! non-symplectic drift of the thesis's stepper on an undamped slider;
//! µ_d against dt.

use super::run::{self as driver, RunOptions, RunOutcome};
use crate::config::{resolve, Config, Params, PistonSchedule, Scheme};
use crate::cpu::CpuStepper;
use crate::error::{Error, Result};
use crate::model::{ParticleState, System};
use crate::output::plot::{self, Labels};
use crate::output::write_atomic;
use crate::stepper::Stepper;
use std::fmt::Write as _;
use std::path::PathBuf;

/// The shipped configs the checks start from.
pub const GEOMETRIC_FLAT: &str = include_str!("../../configs/validation/geometric-flat.toml");
pub const CONTACT_AREA_SINE: &str = include_str!("../../configs/validation/contact-area-sine.toml");
pub const GEOMETRIC_SINE_HEAVY: &str =
    include_str!("../../configs/validation/geometric-sine-heavy.toml");
pub const DEFAULT: &str = include_str!("../../configs/default.toml");
pub const SWEEP_VELOCITY: &str = include_str!("../../configs/sweep-velocity.toml");
pub const SWEEP_LOAD: &str = include_str!("../../configs/sweep-load.toml");
pub const SWEEP_RESOLUTION: &str = include_str!("../../configs/sweep-resolution.toml");

/// One check: what it compares, the figure obtained, the tolerance, and
/// whether it held.
#[derive(Debug, Clone)]
pub struct Check {
    pub id: &'static str,
    pub what: String,
    pub obtained: String,
    pub tolerance: String,
    pub pass: bool,
}

/// Makes the stepper each check's runs go to (a backend).
pub type StepperFactory =
    std::sync::Arc<dyn Fn(&System, &[ParticleState]) -> Result<Box<dyn Stepper>> + Send + Sync>;

/// What `validate` does.
#[derive(Clone)]
pub struct ValidateOptions {
    /// The CI set (a few minutes here) instead of the full report.
    pub quick: bool,
    /// Where the report (`report.md`) and its figures (`figures/`) go.
    pub out: PathBuf,
    /// Print each check as it finishes.
    pub verbose: bool,
    /// The backend of the checks' runs; `None`: the CPU reference, f64
    /// (the sweeps of the full report always run on it).
    pub stepper: Option<StepperFactory>,
}

/// A report in the making: checks, Markdown sections, figures.
struct Report {
    checks: Vec<Check>,
    md: String,
    figures: PathBuf,
    verbose: bool,
    stepper: Option<StepperFactory>,
    /// The backend the runs went to (the first run's description).
    backend: std::cell::RefCell<Option<String>>,
}

impl Report {
    /// A whole run on the chosen backend, no files.
    fn run(&self, p: Params) -> Result<RunOutcome> {
        let sys = System::new(p)?;
        let st = driver::start_state(&sys);
        let mut s: Box<dyn Stepper> = match &self.stepper {
            Some(make) => make(&sys, &st)?,
            None => Box::new(CpuStepper::<f64>::new(&sys, &st)),
        };
        self.backend
            .borrow_mut()
            .get_or_insert_with(|| s.describe());
        driver::run(&sys, s.as_mut(), &RunOptions::default())
    }

    fn check(
        &mut self,
        id: &'static str,
        what: &str,
        obtained: String,
        tolerance: &str,
        pass: bool,
    ) {
        if self.verbose {
            println!(
                "{:<5} {id:<28} {obtained}  (tolerance {tolerance})",
                if pass { "ok" } else { "FAIL" }
            );
        }
        self.checks.push(Check {
            id,
            what: what.to_string(),
            obtained,
            tolerance: tolerance.to_string(),
            pass,
        });
    }

    fn figure(&self, name: &str) -> PathBuf {
        self.figures.join(name)
    }

    /// Draws `series` against `x` as figures/`name`.png and .svg.
    fn plot(&self, name: &str, labels: Labels, x: &[f64], series: &[(&str, &[f64])]) -> Result<()> {
        plot::plot_mu_t(&self.figure(name), &labels, x, series, None)
    }
}

/// Runs every check; writes `out/report.md` and `out/figures/*`. Returns
/// the checks (the caller fails when one failed).
pub fn validate(o: &ValidateOptions) -> Result<Vec<Check>> {
    let figures = o.out.join("figures");
    std::fs::create_dir_all(&figures).map_err(|e| Error::write(&figures, e))?;
    let mut r = Report {
        checks: Vec::new(),
        md: String::new(),
        figures,
        verbose: o.verbose,
        stepper: o.stepper.clone(),
        backend: Default::default(),
    };
    geometric(&mut r, o.quick)?;
    geometric_sine(&mut r)?;
    geometric_sine_heavy(&mut r, o.quick)?;
    contact_area(&mut r, o.quick)?;
    energy(&mut r, o.quick)?;
    drift(&mut r, o.quick)?;
    dt_convergence(&mut r, o.quick)?;
    if o.quick {
        r.md.push_str("## 6. Studies\n\nNot in the quick set: `validate` without `--quick` runs µ(v), µ(N) and the l0 resolution sweep.\n\n");
    } else {
        studies(&mut r)?;
    }
    let mut text = String::new();
    let _ = writeln!(
        text,
        "# Validation report\n\nWritten by `slidefric-gpu validate{}` (slidefric-gpu {}); the derivations are in [VALIDATION.md](../VALIDATION.md). The checks ran on {}{}.\n",
        if o.quick { " --quick" } else { "" },
        env!("CARGO_PKG_VERSION"),
        r.backend.borrow().clone().unwrap_or_default(),
        if o.quick { "" } else { "; the sweeps of §6 on the CPU reference, f64" }
    );
    let failed = r.checks.iter().filter(|c| !c.pass).count();
    let _ = writeln!(
        text,
        "**{} of {} checks hold{}.**\n\n| check | what | obtained | tolerance | |\n|---|---|---|---|---|",
        r.checks.len() - failed,
        r.checks.len(),
        if failed > 0 { "; the others FAIL" } else { "" }
    );
    // A | inside a cell (|Δµ|) would end it: escaped.
    let cell = |s: &str| s.replace('|', "\\|");
    for c in &r.checks {
        let _ = writeln!(
            text,
            "| `{}` | {} | {} | {} | {} |",
            c.id,
            cell(&c.what),
            cell(&c.obtained),
            cell(&c.tolerance),
            if c.pass { "ok" } else { "**FAIL**" }
        );
    }
    text.push('\n');
    text.push_str(&r.md);
    write_atomic(&o.out.join("report.md"), text.as_bytes())?;
    Ok(r.checks)
}

/// A shipped config with overrides, resolved.
fn params(text: &str, name: &str, sets: &[String]) -> Result<Params> {
    let cfg = Config::from_text_with_overrides(text, name, sets)?;
    resolve(&cfg, None)
}

fn sets(s: &[&str]) -> Vec<String> {
    s.iter().map(|s| s.to_string()).collect()
}

/// The quasi-static force ratio of a sphere climbing a base sphere whose
/// centre is `u` l0 ahead of its own: u / √(1 − u²) (docs/VALIDATION.md §1).
pub fn climb_mu(u: f64) -> f64 {
    u / (1.0 - u * u).sqrt()
}

/// The bottom row's climbs over the base spheres (docs/VALIDATION.md §1).
struct Climb {
    /// Per sample: the row's position ux, the distance u to the base sphere
    /// ahead, whether it is climbing at the piston's speed.
    ux: Vec<f64>,
    u: Vec<f64>,
    climbing: Vec<bool>,
    /// max |µ − u/√(1 − u²)| over the n climbing samples.
    worst: f64,
    n: usize,
}

/// The phase of a stiff slider's bottom row, x_cm − (X − 1)/2 = the mean
/// ux, against base spheres at integers, and µ's deviation from the
/// climbing law while it climbs (0.02 < u < 0.48, at ±10 % of v for the
/// sample and both its neighbours).
fn climb(o: &RunOutcome, nx: f64, v: f64) -> Climb {
    let ux: Vec<f64> = o.rows.iter().map(|w| w.x_cm - 0.5 * (nx - 1.0)).collect();
    let u: Vec<f64> = ux.iter().map(|x| x.ceil() - x).collect();
    let climbing: Vec<bool> = (0..u.len())
        .map(|k| (0.02..0.48).contains(&u[k]) && at_speed(&o.rows, k, v))
        .collect();
    let mut worst: f64 = 0.0;
    let mut n = 0;
    for ((w, &uk), &c) in o.rows.iter().zip(&u).zip(&climbing) {
        if c {
            worst = worst.max((w.mu_load - climb_mu(uk)).abs());
            n += 1;
        }
    }
    Climb {
        ux,
        u,
        climbing,
        worst,
        n,
    }
}

/// Whether the slider moves at the piston's speed v (±10 %) at sample `k`
/// and at both its neighbours: a bounce after the fall into a gap passes
/// through v for a sample too (µ ~ 3 there), so one sample is not enough.
/// The climbing checks' one test of a quasi-static climb.
fn at_speed(rows: &[crate::observe::Row], k: usize, v: f64) -> bool {
    k > 0
        && rows[k - 1..(k + 2).min(rows.len())]
            .iter()
            .all(|w| (w.v_cm - v).abs() < 0.1 * v)
}

/// The sine base of period 4 l0 under a light load (docs/VALIDATION.md §1):
/// only the spheres at A carry the row, one slider sphere climbing each.
/// A tenth of the flat base's load: the slider resting on a quarter of the
/// base spheres bends between them, which g = −1 shows (−2.5 % on µ_s).
const SINE_LIGHT: [&str; 2] = [
    "base.topography={kind=\"sine\", amplitude=0.05, wavelength=4.0}",
    "load.g=-0.1",
];

/// The climbing law on the sine base of period 4 l0 at a light load: the
/// same µ(u) as the flat base, the same peak.
fn geometric_sine(r: &mut Report) -> Result<()> {
    let p = params(GEOMETRIC_FLAT, "geometric-flat", &sets(&SINE_LIGHT))?;
    let (nx, v) = (p.nx as f64, p.v);
    let o = r.run(p)?;
    let Climb { worst, n, .. } = climb(&o, nx, v);
    r.check(
        "geometric.sine.curve",
        "sine base (period 4 l0, A = 0.05 l0), light load: µ(u) while climbing vs u/√(1 − u²)",
        format!("max |Δµ| = {worst:.2e} over {n} samples"),
        "5e-3",
        n > 100 && worst < 5e-3,
    );
    peak_check(
        r,
        "geometric.sine.peak",
        "sine base, light load: static µ vs 1/√3 = 0.5774",
        static_mu(&o.rows),
        1.0 / 3f64.sqrt(),
    );
    Ok(())
}

/// The sine base of period 4 l0 under a load that brings in its spheres at
/// 0 (docs/VALIDATION.md §1): the first climb's µ(s) against the rigid
/// slider's and its peak, the static µ; the full report adds µ_s against N.
fn geometric_sine_heavy(r: &mut Report, quick: bool) -> Result<()> {
    let p = params(GEOMETRIC_SINE_HEAVY, "geometric-sine-heavy", &[])?;
    let sys = System::new(p.clone())?;
    let (load, schedule) = (p.normal_load, PistonSchedule::from_params(&p));
    let o = r.run(p)?;
    // The speed it is pushed at after settling: the piston's at the end.
    let v = schedule.velocity(o.rows.last().map_or(0.0, |w| w.t));
    let (s, mu) = first_climb(&o);
    let dev: Vec<f64> = (0..s.len())
        .filter(|&k| (0.02..0.48).contains(&s[k]) && at_speed(&o.rows, k, v))
        .map(|k| (mu[k] - rigid_mu(&sys, s[k], load)).abs())
        .collect();
    let (n, worst) = (dev.len(), dev.iter().copied().fold(0.0, f64::max));
    r.check(
        "geometric.sine_heavy.curve",
        "sine base, N = 2 N1 (the spheres at 0 carry too): µ(s) while climbing vs the rigid slider's",
        format!("max |Δµ| = {worst:.2e} over {n} samples"),
        "5e-3",
        n > 100 && worst < 5e-3,
    );
    let peak = mu.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let derived = rigid_static_mu(&sys, load);
    peak_check(
        r,
        "geometric.sine_heavy.peak",
        &format!("sine base, N = 2 N1: static µ vs the rigid slider's {derived:.4} (1/√3 under a light load)"),
        peak,
        derived,
    );
    let rigid: Vec<f64> = s.iter().map(|&s| rigid_mu(&sys, s, load)).collect();
    let light: Vec<f64> = s
        .iter()
        .map(|&s| climb_mu((0.5 - s).clamp(0.0, 0.5)))
        .collect();
    r.plot(
        "geometric_sine_heavy",
        Labels::new(
            "Geometric friction, sine base (period 4 l0, A = 0.05 l0), N = 2 N1",
            "shift of the bottom row s [l0] (its start in the gaps)",
            "µ = −F_x^base / N [-]",
        ),
        &s,
        &[
            ("simulated", &mu),
            ("derived, rigid slider at N = 2 N1", &rigid),
            ("light load: (½ − s)/√(1 − (½ − s)²)", &light),
        ],
    )?;
    let table = if quick {
        String::new()
    } else {
        static_mu_against_load(r, &sys)?
    };
    let _ = write!(
        r.md,
        "### Sine base under a load that brings in its lower spheres\n\n`configs/validation/geometric-sine-heavy.toml`: the 18 × 2 slider of §2 at N = {load:.1} = 2 N1, settled for 400 t0, then pushed at {v} l0/t0. Static µ {peak:.4}, the rigid slider's {derived:.4}.\n\n![µ against shift](figures/geometric_sine_heavy.png)\n\n{table}"
    );
    Ok(())
}

/// The amplitude of the sine base of §1 and §2 (configs/validation/), in l0.
const SINE_A: f64 = 0.05;

/// The first climb of a run from the gaps: per sample until the row has
/// moved ½ l0 (past it, it falls into the next gap), the shift
/// s = x_cm − x_cm(0) and µ_load.
fn first_climb(o: &RunOutcome) -> (Vec<f64>, Vec<f64>) {
    let x0 = o.rows.first().map_or(0.0, |w| w.x_cm);
    o.rows
        .iter()
        .map(|w| (w.x_cm - x0, w.mu_load))
        .take_while(|(s, _)| *s < 0.5)
        .unzip()
}

/// The full report's table of the static µ of the sine base against the
/// load, simulated (the first climb's peak) and the rigid slider's.
fn static_mu_against_load(r: &mut Report, sys: &System) -> Result<String> {
    // The linearised steps of docs/VALIDATION.md §2: 10 junctions closed
    // by A, then 20 by 2A and 18 by A, each carrying (3/4) k_sb per unit.
    let n1 = 0.75 * sys.params.k_sb * SINE_A * 10.0;
    let n2 = 0.75 * sys.params.k_sb * SINE_A * 38.0;
    let steps = format!("N1 = {n1:.1}, N2 = {n2:.1}");
    let mut table = format!(
        "Static µ against load (same config, `load.g` set; {steps}):\n\n| N | N/N1 | static µ | rigid slider | Δ |\n|---|---|---|---|---|\n",
    );
    let fractions = [0.5, 2.0, 3.0, 5.7, 7.6];
    let mut sim = Vec::new();
    for f in fractions {
        let n = f * n1;
        let g = -n / (sys.params.nx * sys.params.ny) as f64;
        let p = params(
            GEOMETRIC_SINE_HEAVY,
            "geometric-sine-heavy",
            &[format!("load.g={g}")],
        )?;
        let (_, mu) = first_climb(&r.run(p)?);
        let peak = mu.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let derived = rigid_static_mu(sys, n);
        let _ = writeln!(
            table,
            "| {n:.1} | {f} | {peak:.4} | {derived:.4} | {:+.1} % |",
            100.0 * (peak / derived - 1.0)
        );
        sim.push((n, peak));
    }
    // The rigid slider's µ_s on a grid from 0.1 N1 to 10 N1 that holds
    // the simulated loads too (drawn as points: NaN elsewhere).
    let mut grid: Vec<f64> = (0..=48)
        .map(|k| 0.1 * n1 * 100f64.powf(k as f64 / 48.0))
        .chain(sim.iter().map(|p| p.0))
        .collect();
    grid.sort_by(f64::total_cmp);
    let derived: Vec<f64> = grid.iter().map(|&n| rigid_static_mu(sys, n)).collect();
    let simulated: Vec<f64> = grid
        .iter()
        .map(|&n| sim.iter().find(|p| p.0 == n).map_or(f64::NAN, |p| p.1))
        .collect();
    r.plot(
        "geometric_sine_load",
        Labels::new(
            "Static µ against load, sine base (period 4 l0, A = 0.05 l0)",
            &format!("normal load N [m0 l0/t0²] ({steps})"),
            "static µ [-]",
        ),
        &grid,
        &[
            ("derived (rigid slider)", &derived),
            ("simulated (first climb's peak)", &simulated),
        ],
    )?;
    table.push_str("\n![static µ against load](figures/geometric_sine_load.png)\n\n");
    Ok(table)
}

/// §1: geometric friction of an aligned flat base.
fn geometric(r: &mut Report, quick: bool) -> Result<()> {
    let p = params(GEOMETRIC_FLAT, "geometric-flat", &[])?;
    let (nx, v) = (p.nx as f64, p.v);
    let o = r.run(p)?;
    let Climb {
        ux,
        u,
        climbing,
        worst,
        n,
    } = climb(&o, nx, v);
    r.check(
        "geometric.curve",
        "flat aligned base: µ(u) while climbing vs u/√(1 − u²)",
        format!("max |Δµ| = {worst:.2e} over {n} samples"),
        "5e-3",
        n > 100 && worst < 5e-3,
    );
    let peak = static_mu(&o.rows);
    peak_check(
        r,
        "geometric.peak",
        "static µ of the aligned flat base vs 1/√3 = 0.5774",
        peak,
        1.0 / 3f64.sqrt(),
    );
    // Period: the climbs start (u falls through 0.45) one l0 apart.
    let starts: Vec<f64> = (1..o.rows.len())
        .filter(|&k| climbing[k] && u[k] < 0.45 && u[k - 1] >= 0.45)
        .map(|k| ux[k])
        .collect();
    let gaps: Vec<f64> = starts.windows(2).map(|w| w[1] - w[0]).collect();
    let worst_gap = gaps.iter().map(|g| (g - 1.0).abs()).fold(0.0, f64::max);
    r.check(
        "geometric.period",
        "period of µ(x) on the aligned flat base vs l0",
        format!("{} climbs, spacing 1 ± {worst_gap:.1e} l0", starts.len()),
        "1e-2 l0",
        !gaps.is_empty() && worst_gap < 1e-2,
    );
    let derived: Vec<f64> = (0..o.rows.len())
        .map(|k| {
            if climbing[k] {
                climb_mu(u[k])
            } else {
                f64::NAN
            }
        })
        .collect();
    let sim: Vec<f64> = o.rows.iter().map(|w| w.mu_load).collect();
    // The drop into each gap is an impact (µ up to ~10); clip the plot.
    let clipped: Vec<f64> = sim.iter().map(|m| m.clamp(-1.0, 1.0)).collect();
    r.plot(
        "geometric_flat",
        Labels::new(
            "Geometric friction, aligned flat base",
            "bottom row position ux [l0] (base spheres at integers)",
            "µ = −F_x^base / N [-]",
        ),
        &ux,
        &[
            ("simulated (clipped to ±1)", &clipped),
            ("derived u/√(1 − u²) while climbing", &derived),
        ],
    )?;
    // Jitter: an incommensurate base, the static µ (peak over the run).
    let jitters: &[f64] = if quick {
        &[0.2]
    } else {
        &[0.05, 0.1, 0.2, 0.3, 0.45]
    };
    let mut rows = String::new();
    let mut lowered = true;
    for &j in jitters {
        let p = params(
            GEOMETRIC_FLAT,
            "geometric-flat",
            &[format!("base.jitter={j}")],
        )?;
        let o = r.run(p)?;
        let peak_j = static_mu(&o.rows);
        let mean = o.results.mu_load.mean.unwrap_or(f64::NAN);
        let _ = writeln!(rows, "| {j} | {peak_j:.4} | {mean:.4} |");
        lowered &= peak_j < peak;
    }
    r.check(
        "geometric.jitter",
        "jitter (an incommensurate base) lowers the static µ",
        format!("aligned {peak:.4}; jitter {jitters:?}: see table"),
        "every jittered µ_s < aligned",
        lowered,
    );
    let _ = write!(
        r.md,
        "## 1. Geometric friction of a flat base\n\n`configs/validation/geometric-flat.toml`: a 16 × 4 slider, k1 = 10⁴, pushed at v = 0.005 by a piston as stiff as the lattice, its bottom row starting in the gaps (`slider.offset = 0.5`), load g = −1.\n\n![µ against position](figures/geometric_flat.png)\n\nStatic µ (the peak of −F_x/N before the slider has moved 0.3 l0) and the mean µ over the collection phase, against the base's jitter (same config, `base.jitter` set):\n\n| jitter | static µ | mean µ |\n|---|---|---|\n| 0 | {peak:.4} | {:.4} |\n{rows}\n",
        o.results.mu_load.mean.unwrap_or(f64::NAN)
    );
    Ok(())
}

/// A static µ against its derived value, to 2 % (the piston's ramp and
/// the slider's elasticity move the peak by up to ~1 %).
fn peak_check(r: &mut Report, id: &'static str, what: &str, peak: f64, derived: f64) {
    let rel = peak / derived - 1.0;
    r.check(
        id,
        what,
        format!("{peak:.4} ({:+.2} %)", 100.0 * rel),
        "2 %",
        rel.abs() < 0.02,
    );
}

/// The static µ of a run: the peak of −F_x/N before the slider has moved
/// 0.3 l0 from its start (what the piston must overcome to set it sliding).
fn static_mu(rows: &[crate::observe::Row]) -> f64 {
    let x0 = rows[0].x_cm;
    rows.iter()
        .take_while(|w| w.x_cm - x0 < 0.3)
        .map(|w| w.mu_load)
        .fold(f64::NEG_INFINITY, f64::max)
}

/// The bottom row's neighbourhoods, the row shifted by `shift` l0 along x
/// from its start: per sphere, the (dx, z) of the base spheres within reach.
fn bottom_row(sys: &System, shift: f64) -> Vec<Vec<(f64, f64)>> {
    let offset = sys.params.offset.unwrap_or(0.0) + shift;
    (0..sys.params.nx)
        .map(|c| {
            let x = c as f64 + offset;
            sys.base.near(x).map(|(bx, bz)| (bx - x, bz)).collect()
        })
        .collect()
}

/// The force (F_x, F_y) of the base's contacts on a rigid slider whose
/// bottom row is shifted by `shift` l0 from its start (x = col + offset +
/// shift) and at height `y`, contacts of stiffness k_sb along the line of
/// centres (MODEL §2).
pub fn rigid_force(sys: &System, shift: f64, y: f64) -> (f64, f64) {
    row_force(&bottom_row(sys, shift), sys.params.k_sb, y)
}

/// [`rigid_force`] of a bottom row's neighbourhoods (from [`bottom_row`]).
fn row_force(row: &[Vec<(f64, f64)>], k_sb: f64, y: f64) -> (f64, f64) {
    let (mut fx, mut fy) = (0.0, 0.0);
    for s in row {
        for &(dx, bz) in s {
            let dy = y - bz;
            let d = (dx * dx + dy * dy).sqrt();
            if d < 1.0 {
                let f = k_sb * (1.0 - d) / d;
                fx -= f * dx;
                fy += f * dy;
            }
        }
    }
    (fx, fy)
}

/// The upward force of the base's contacts on the rigid slider at its
/// start, its bottom row at height `y`.
pub fn rigid_load(sys: &System, y: f64) -> f64 {
    rigid_force(sys, 0.0, y).1
}

/// The height at which the rigid slider's contacts, its row's
/// neighbourhoods `row`, carry `load` (bisection: the upward force falls
/// with height).
fn rigid_height(sys: &System, row: &[Vec<(f64, f64)>], load: f64) -> f64 {
    let (mut lo, mut hi) = (sys.base.max_height(), sys.base.max_height() + 1.0);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if row_force(row, sys.params.k_sb, mid).1 > load {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// The quasi-static force ratio −F_x/N of a rigid slider pressed down by
/// `load`, its bottom row shifted by `shift` l0 from its start
/// (docs/VALIDATION.md §1): vertical equilibrium fixes the height, the
/// contacts there give F_x. The slider's tilt is neglected.
pub fn rigid_mu(sys: &System, shift: f64, load: f64) -> f64 {
    let row = bottom_row(sys, shift);
    let y = rigid_height(sys, &row, load);
    -row_force(&row, sys.params.k_sb, y).0 / load
}

/// The static µ of the rigid slider: the peak of [`rigid_mu`] over the
/// first half period of the row (shifts 0 to ½ l0, on a grid of 10⁻³ l0).
pub fn rigid_static_mu(sys: &System, load: f64) -> f64 {
    (0..=500)
        .map(|k| rigid_mu(sys, k as f64 * 1e-3, load))
        .fold(f64::NEG_INFINITY, f64::max)
}

/// The junction count and contact fraction of a rigid slider pressed down
/// by `load` (docs/VALIDATION.md §2), at the height where its contacts
/// carry the load.
pub fn rigid_contacts(sys: &System, load: f64) -> (f64, f64) {
    let row = bottom_row(sys, 0.0);
    let y = rigid_height(sys, &row, load);
    let (mut junctions, mut touching) = (0.0, 0.0);
    for s in row {
        let n = s
            .iter()
            .filter(|&&(dx, bz)| (dx * dx + (y - bz).powi(2)).sqrt() < 1.0)
            .count();
        junctions += n as f64;
        touching += f64::from(n > 0);
    }
    (junctions, touching / sys.params.nx as f64)
}

/// §2: A_r(N) on a sine base against the rigid slider.
fn contact_area(r: &mut Report, quick: bool) -> Result<()> {
    let base = params(CONTACT_AREA_SINE, "contact-area-sine", &[])?;
    let sys = System::new(base.clone())?;
    // The steps: the rigid row sunk by A and by 2A below touching the
    // spheres at A (docs/VALIDATION.md §2).
    let a = SINE_A;
    let touch = a + 0.75f64.sqrt();
    let (n1, n2) = (
        rigid_load(&sys, touch - a),
        rigid_load(&sys, touch - 2.0 * a),
    );
    let loads: Vec<f64> = if quick {
        vec![0.5 * n1, 2.0 * n1, 2.0 * n2]
    } else {
        vec![
            0.3 * n1,
            0.6 * n1,
            1.4 * n1,
            2.0 * n1,
            0.7 * n2,
            1.4 * n2,
            2.0 * n2,
            3.0 * n2,
        ]
    };
    let mut table = String::new();
    let (mut worst_j, mut worst_f) = (0.0f64, 0.0f64);
    let mut sim_points = Vec::new();
    for &n in &loads {
        // N = −m X Y g (MODEL §2).
        let g = -n / (base.nx as f64 * base.ny as f64);
        let p = params(
            CONTACT_AREA_SINE,
            "contact-area-sine",
            &[format!("load.g={g}")],
        )?;
        let o = r.run(p)?;
        let j = o.results.junctions.mean.unwrap_or(f64::NAN);
        let f = o.results.contact_fraction.mean.unwrap_or(f64::NAN);
        let (dj, df) = rigid_contacts(&sys, n);
        // Compared where the load is a factor 1.5 or more from both steps
        // (the elastic slider rounds the rigid one's staircase).
        let far = [n1, n2].iter().all(|s| (n / s).ln().abs() >= 1.5f64.ln());
        if far {
            worst_j = worst_j.max((j - dj).abs() / dj);
            worst_f = worst_f.max((f - df).abs());
        }
        sim_points.push((n, j));
        let _ = writeln!(
            table,
            "| {n:.1} | {g:.4} | {j:.2} | {dj} | {f:.4} | {df:.4} | {} |",
            if far { "yes" } else { "near a step" }
        );
    }
    r.check(
        "contact_area.junctions",
        "sine base: junction count vs the rigid slider's, loads ≥ 1.5× from the steps",
        format!("max relative deviation {:.1} %", 100.0 * worst_j),
        "10 %",
        worst_j < 0.1,
    );
    r.check(
        "contact_area.fraction",
        "sine base: contact fraction vs the rigid slider's, loads ≥ 1.5× from the steps",
        format!("max |Δ| = {worst_f:.3}"),
        "0.05",
        worst_f < 0.05,
    );
    // The derived curve on a fine grid, the simulation as a step-free line.
    let grid: Vec<f64> = (0..400)
        .map(|k| 0.1 * n1 * (40.0 * n2 / n1).powf(k as f64 / 399.0))
        .collect();
    let derived: Vec<f64> = grid.iter().map(|&n| rigid_contacts(&sys, n).0).collect();
    let sim: Vec<f64> = grid
        .iter()
        .map(|&n| {
            sim_points
                .iter()
                .find(|(m, _)| (m / n - 1.0).abs() < 0.02)
                .map_or(f64::NAN, |p| p.1)
        })
        .collect();
    r.plot(
        "contact_area",
        Labels::new(
            "Junctions against load, sine base (period 4 l0, A = 0.05 l0)",
            "normal load N [m0 l0/t0²]",
            "junctions",
        ),
        &grid,
        &[("derived (rigid slider)", &derived), ("simulated", &sim)],
    )?;
    let _ = write!(
        r.md,
        "## 2. Real area of contact against load\n\n`configs/validation/contact-area-sine.toml`: an 18 × 2 slider, k_sb = 0.01 k1, on Z = A sin(π j/2), A = 0.05 l0, its bottom row in the gaps, both its ends over spheres at A. The rigid slider's steps: N1 = {n1:.2} (sunk by A), N2 = {n2:.2} (by 2A). Means over the last 150 t0 of a 450 t0 settle; compared (the checks) where N is a factor 1.5 or more from both steps:\n\n| N | g | junctions | derived | contact fraction | derived | compared |\n|---|---|---|---|---|---|---|\n{table}\n![junctions against load](figures/contact_area.png)\n\n"
    );
    Ok(())
}

/// §3: energy balance and the dissipation of steady sliding, both schemes.
fn energy(r: &mut Report, quick: bool) -> Result<()> {
    let distance = if quick {
        "run.distance=12"
    } else {
        "run.distance=40"
    };
    let mut table = String::new();
    for (scheme, name, tol) in [
        (Scheme::VelocityVerlet, "velocity-verlet", 1e-3),
        (Scheme::EulerTrapezoid, "euler-trapezoid", 0.1),
    ] {
        let [balance_id, steady_id] = if scheme == Scheme::VelocityVerlet {
            ["energy.balance.verlet", "energy.steady.verlet"]
        } else {
            ["energy.balance.thesis", "energy.steady.thesis"]
        };
        let p = params(
            DEFAULT,
            "default",
            &sets(&[distance, &format!("integrator.scheme=\"{name}\"")]),
        )?;
        debug_assert_eq!(p.scheme, scheme);
        let n_load = p.normal_load;
        let o = r.run(p)?;
        let e = o.results.energy.balance_error.unwrap_or(f64::NAN);
        r.check(
            balance_id,
            &format!("|ΔE − W_piston + D| / W_piston over a sliding run, {name}"),
            format!("{e:.2e}"),
            &format!("{tol:e}"),
            e < tol,
        );
        // Steady sliding: over the collection phase the friction force the
        // pusher measures times the piston's travel is the energy
        // dissipated (ΔE ≈ 0 on average). The base force's samples are
        // far noisier (its 1 l0 period), shown for comparison.
        let c: Vec<_> = o.rows.iter().filter(|w| w.collecting).collect();
        if c.len() < 2 {
            return Err(Error::Validation(format!(
                "the {name} run collected no samples"
            )));
        }
        let (first, last) = (c[0], c[c.len() - 1]);
        let dissipated = last.dissipation - first.dissipation;
        let mean = |f: fn(&crate::observe::Row) -> f64| {
            c.iter().map(|w| f(w)).sum::<f64>() / c.len() as f64
        };
        let friction_work = mean(|w| w.mu_piston) * n_load * (last.x_p - first.x_p);
        let base_work = mean(|w| w.mu_load) * n_load * (last.x_cm - first.x_cm);
        let de = last.e_total - first.e_total;
        let rel = friction_work / dissipated - 1.0;
        // The dissipation is booked to the scheme's order: allow its error.
        let steady_tol = 0.05 + e;
        r.check(
            steady_id,
            &format!("steady sliding: ⟨F_piston⟩ × piston travel vs dissipated energy, {name}"),
            format!(
                "{friction_work:.4} vs {dissipated:.4} ({:+.1} %)",
                100.0 * rel
            ),
            &format!("5 % + the balance error = {:.1} %", 100.0 * steady_tol),
            rel.abs() < steady_tol,
        );
        let _ = writeln!(
            table,
            "| {name} | {e:.2e} | {friction_work:.3} | {base_work:.3} | {dissipated:.3} | {de:.3} | {:+.2} % |",
            100.0 * rel
        );
    }
    let _ = write!(
        r.md,
        "## 3. Energy balance and dissipation\n\n`configs/default.toml` ({}), both schemes. Over the collection phase: the mean piston force times the piston's travel, the mean base force −F_x^base times the centre of mass's travel (from the samples, whose noise is that of the base's 1 l0 period), the damping dissipation and the change in energy; the difference is the first against the dissipation:\n\n| scheme | balance error | ⟨F_p⟩ Δx_p | ⟨−F_x^base⟩ Δx_cm | dissipated | ΔE | difference |\n|---|---|---|---|---|---|---|\n{table}\n",
        distance
    );
    Ok(())
}

/// §3: the thesis's stepper drifts on an undamped slider; Verlet does not.
fn drift(r: &mut Report, quick: bool) -> Result<()> {
    let steps = if quick { 20_000 } else { 60_000 };
    let mut errs = Vec::new();
    let mut curves = Vec::new();
    let mut t_axis = Vec::new();
    for name in ["velocity-verlet", "euler-trapezoid"] {
        // An undamped slider dropped onto the base, the piston far behind
        // (runs warn of the thesis's stepper with q = 0: this shows why).
        let mut p = params(
            DEFAULT,
            "default",
            &sets(&[
                &format!("integrator.scheme=\"{name}\""),
                "material.q=0.1",
                "integrator.dt_safety=0.01",
            ]),
        )?;
        p.q = 0.0;
        p.eta1 = 0.0;
        p.eta2 = 0.0;
        p.x_p_init = -100.0;
        p.steps = steps;
        p.total_time = steps as f64 * p.dt;
        p.collect_from = p.total_time;
        let o = match r.run(p) {
            Ok(o) => o,
            // The thesis's stepper may grow without bound: that is the result.
            Err(Error::Unstable { .. }) if name == "euler-trapezoid" => {
                errs.push(f64::INFINITY);
                curves.push(Vec::new());
                continue;
            }
            Err(e) => return Err(e),
        };
        let e0 = o.rows[0].e_total;
        let scale = o
            .rows
            .iter()
            .map(|w| w.e_kinetic)
            .fold(0.0, f64::max)
            .max(1e-300);
        let dev: Vec<f64> = o.rows.iter().map(|w| (w.e_total - e0) / scale).collect();
        errs.push(dev.iter().map(|d| d.abs()).fold(0.0, f64::max));
        t_axis = o.rows.iter().map(|w| w.t).collect();
        curves.push(dev);
    }
    let (vv, et) = (errs[0], errs[1]);
    r.check(
        "energy.drift",
        "undamped slider: max |E(t) − E(0)| / max E_kin, Verlet vs the thesis's stepper",
        format!("Verlet {vv:.2e}, thesis {et:.2e}"),
        "Verlet < 1e-2 and thesis > 10 × Verlet",
        vv < 1e-2 && et > 10.0 * vv,
    );
    let n = t_axis.len().min(curves[0].len());
    let et_curve: Vec<f64> = (0..n)
        .map(|k| curves[1].get(k).copied().unwrap_or(f64::NAN))
        .collect();
    r.plot(
        "drift",
        Labels::new(
            "Undamped slider: energy error",
            "t [t0]",
            "(E(t) − E(0)) / max E_kin [-]",
        ),
        &t_axis[..n],
        &[
            ("velocity Verlet", &curves[0][..n]),
            ("euler-trapezoid (thesis)", &et_curve),
        ],
    )?;
    let _ = write!(
        r.md,
        "## 4. Non-symplectic drift\n\nThe default slider, undamped (q = 0), dropped onto the base with the piston out of reach, {steps} steps at dt_safety 0.01 (a tenth of the default dt): the energy error relative to the largest kinetic energy reached is {vv:.2e} with velocity Verlet and {et:.2e} with the thesis's euler-trapezoid stepper, which gains energy every step (MODEL §5).\n\n![energy error](figures/drift.png)\n\n"
    );
    Ok(())
}

/// §5: µ_d and ε against dt, halving dt_safety.
fn dt_convergence(r: &mut Report, quick: bool) -> Result<()> {
    let (distance, safeties): (&str, &[f64]) = if quick {
        ("run.distance=12", &[0.2, 0.1, 0.05])
    } else {
        ("run.distance=40", &[0.4, 0.2, 0.1, 0.05, 0.025])
    };
    let mut table = String::new();
    for (name, id) in [
        ("velocity-verlet", "convergence.dt.verlet"),
        ("euler-trapezoid", "convergence.dt.thesis"),
    ] {
        let mut prev: Option<(f64, f64)> = None;
        let mut converged_at = None;
        let mut pts = Vec::new();
        for &s in safeties {
            let p = params(
                DEFAULT,
                "default",
                &sets(&[
                    distance,
                    &format!("integrator.scheme=\"{name}\""),
                    &format!("integrator.dt_safety={s}"),
                ]),
            )?;
            let dt = p.dt;
            let o = r.run(p)?;
            let m = o.results.mu_d.mean.unwrap_or(f64::NAN);
            let se = o.results.mu_d.sem.unwrap_or(f64::NAN);
            let eps = o.results.epsilon.unwrap_or(f64::NAN);
            let change = prev.map(|(pm, _)| (m - pm).abs() / pm.abs());
            if let (Some(c), Some((_, pse))) = (change, prev) {
                let limit = (0.01 * m.abs()).max(2.0 * (se * se + pse * pse).sqrt());
                if converged_at.is_none() && (c * m.abs()) <= limit {
                    converged_at = Some(s);
                }
            }
            let _ = writeln!(
                table,
                "| {name} | {s} | {dt:.3e} | {m:.4} ± {se:.4} | {} | {eps:.4} |",
                change.map_or("–".to_string(), |c| format!("{:.2} %", 100.0 * c))
            );
            pts.push((s, m));
            prev = Some((m, se));
        }
        let default_ok = converged_at.is_some_and(|s| s >= 0.1);
        r.check(
            id,
            &format!("µ_d against dt ({name}): halving dt changes µ_d by < 1 % or < 2 combined se"),
            format!(
                "converged at dt_safety {}",
                converged_at.map_or("– (not in range)".to_string(), |s| s.to_string())
            ),
            "at or above the default dt_safety 0.1",
            default_ok,
        );
    }
    let _ = write!(
        r.md,
        "## 5. Convergence in dt\n\n`configs/default.toml` ({distance}), dt_safety halved (dt = dt_safety × the stability limit). The change is against the row above; a change is converged when it is below 1 % or below twice the combined standard error of the two µ_d (the runs are chaotic, so µ_d at two dt differs by its sampling error whatever the dt).\n\n| scheme | dt_safety | dt [t0] | µ_d ± se | change | ε [l0] |\n|---|---|---|---|---|---|\n{table}\n"
    );
    Ok(())
}

/// A shipped sweep with overrides, run on the CPU reference into a
/// temporary folder; its sweep.json, and its plot `plot` copied into the
/// report's figures as `name`.
fn sweep(
    r: &Report,
    text: &str,
    name: &str,
    sets: &[String],
    plot: &str,
) -> Result<serde_json::Value> {
    use super::sweep::SweepPlan;
    use super::sweep_exec::{run_sweep, Executor, SweepOptions};
    let dir =
        std::env::temp_dir().join(format!("slidefric-validate-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let plan = SweepPlan::from_text(text, name, sets, None)?;
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let opts = SweepOptions {
        out: dir.clone(),
        executor: Executor::Cpu { threads },
        resume: false,
        overwrite: false,
        shard: (1, 1),
        interrupt: None,
        progress: super::Progress::Quiet,
        batch: true,
    };
    let result = run_sweep(&plan, &opts).and_then(|_| {
        let path = dir.join("sweep.json");
        let text = std::fs::read_to_string(&path).map_err(|e| Error::write(&path, e))?;
        for ext in ["png", "svg"] {
            let from = dir.join(format!("{plot}.{ext}"));
            let to = r.figure(&format!("{name}.{ext}"));
            std::fs::copy(&from, &to).map_err(|e| Error::write(&to, e))?;
        }
        serde_json::from_str::<serde_json::Value>(&text)
            .map_err(|e| Error::Validation(format!("{}: {e}", path.display())))
    });
    let _ = std::fs::remove_dir_all(&dir);
    result
}

/// A number of a sweep.json point, or NaN.
fn num(v: &serde_json::Value, path: &[&str]) -> f64 {
    path.iter()
        .try_fold(v, |v, k| v.get(k))
        .and_then(|v| v.as_f64())
        .unwrap_or(f64::NAN)
}

/// The table rows of a sweep.json's points: the swept value's cell and the
/// last one from `cells(value, ε)`, µ_d ± se and ε between them.
fn point_rows(j: &serde_json::Value, cells: impl Fn(f64, f64) -> (String, String)) -> String {
    let mut table = String::new();
    for p in j["points"].as_array().into_iter().flatten() {
        let eps = num(p, &["epsilon", "mean"]);
        let (first, last) = cells(p["values"][0].as_f64().unwrap_or(f64::NAN), eps);
        let _ = writeln!(
            table,
            "| {first} | {:.4} ± {:.4} | {eps:.3} | {last} |",
            num(p, &["mu_d", "mean"]),
            num(p, &["mu_d", "sem"]),
        );
    }
    table
}

/// §6: the thesis's studies from the shipped sweeps: µ(v) of geometric
/// friction over three decades with ε/v, µ against load, µ_d against l0.
fn studies(r: &mut Report) -> Result<()> {
    let sv = sets(&[
        "sweep.param=[{key=\"piston.v\", log={from=0.001, to=1.0, points=7}}]",
        "sweep.replicas=3",
    ]);
    let j = sweep(r, SWEEP_VELOCITY, "sweep_mu_v", &sv, "mu_v")?;
    let table = point_rows(&j, |v, eps| (format!("{v:.4}"), format!("{:.1}", eps / v)));
    let complete = j["complete"].as_bool().unwrap_or(false);
    let ab = num(&j, &["fits", "rate_state", "a_minus_b"]);
    let ab_se = num(&j, &["fits", "rate_state", "a_minus_b_se"]);
    r.check(
        "studies.mu_v",
        "µ(v) of geometric friction over three decades (configs/sweep-velocity.toml, 7 points × 3 seeds)",
        format!("complete: {complete}, a − b = {ab:.4} ± {ab_se:.4}"),
        "every run completes and the fit is defined",
        complete && ab.is_finite(),
    );
    let _ = write!(
        r.md,
        "## 6. Studies\n\n### µ(v), geometric friction\n\n`configs/sweep-velocity.toml` (16 × 4, default material, jitter 0.2), 7 velocities from 0.001 to 1, 3 base seeds each. ε/v is the time the piston takes to cross the gap ε it opens (MODEL §8): where it is long against the slider's own response the slider comes to rest between piston contacts and slides in slips, the thesis's §7.3 piston–slider oscillation.\n\n| v [l0/t0] | µ_d ± se | ε [l0] | ε/v [t0] |\n|---|---|---|---|\n{table}\nFit µ0 + (a − b) ln(v/v0): a − b = {ab:.4} ± {ab_se:.4}.\n\n![µ(v)](figures/sweep_mu_v.png)\n\n"
    );
    let j = sweep(
        r,
        SWEEP_LOAD,
        "sweep_load",
        &sets(&["sweep.replicas=3"]),
        "load",
    )?;
    let complete = j["complete"].as_bool().unwrap_or(false);
    let mu = num(&j, &["fits", "amontons", "friction", "slope"]);
    let mu_se = num(&j, &["fits", "amontons", "friction", "slope_se"]);
    let f0 = num(&j, &["fits", "amontons", "friction", "intercept"]);
    let f0_se = num(&j, &["fits", "amontons", "friction", "intercept_se"]);
    r.check(
        "studies.load",
        "µ against load: Amontons F = µ N + F0 (configs/sweep-load.toml, 3 seeds)",
        format!("complete: {complete}, µ = {mu:.4} ± {mu_se:.4}, F0 = {f0:.3} ± {f0_se:.3}"),
        "every run completes and the fit is defined",
        complete && mu.is_finite(),
    );
    let _ = write!(
        r.md,
        "### µ against load\n\n`configs/sweep-load.toml`, 3 base seeds: F = µ N + F0 with µ = {mu:.4} ± {mu_se:.4}, F0 = {f0:.3} ± {f0_se:.3}.\n\n![friction and A_r against load](figures/sweep_load.png)\n\n"
    );
    let j = sweep(r, SWEEP_RESOLUTION, "sweep_mu_l0", &[], "mu_l0")?;
    let complete = j["complete"].as_bool().unwrap_or(false);
    let change = num(&j, &["fits", "convergence", "relative_change"]);
    r.check(
        "studies.resolution",
        "µ_d against l0 for a fixed physical slider (configs/sweep-resolution.toml)",
        format!(
            "complete: {complete}, change between the two finest l0 {:.1} %",
            100.0 * change
        ),
        "every run completes (the change is reported, not bounded)",
        complete && change.is_finite(),
    );
    let table = point_rows(&j, |l0, eps| {
        // resolution.l0 is in metres; ε in each point's own l0.
        let l0_mm = 1e3 * l0;
        (format!("{l0_mm}"), format!("{:.3}", eps * l0_mm))
    });
    let _ = write!(
        r.md,
        "### µ_d against l0\n\n`configs/sweep-resolution.toml` (a 16 mm × 4 mm slider at l0 = 1, 0.5 and 0.25 mm, 2 seeds): µ_d changes by {:.1} % between the two finest l0. A finer l0 (and more seeds) needs a GPU or a night.\n\n| l0 [mm] | µ_d ± se | ε [l0] | ε [mm] |\n|---|---|---|---|\n{table}\n![µ_d against l0](figures/sweep_mu_l0.png)\n\n",
        100.0 * change
    );
    Ok(())
}
