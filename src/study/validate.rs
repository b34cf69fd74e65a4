//! `slidefric-gpu validate` (issue 12): the checks a physicist would do by
//! hand, run from the shipped configs in `configs/validation/` on the CPU
//! reference, each against a derivation (docs/VALIDATION.md) or a
//! conservation law, with its tolerance and the figure obtained. Writes a
//! Markdown report and its figures; a failed check is a failed command.
//!
//! The checks: geometric friction of an aligned flat base against the
//! quasi-static µ(u) = u/√(1 − u²) (MODEL §6 "flat") and its static peak;
//! on a jittered base, the static µ against the tilting rigid slider's on
//! the same base (`tilted_mu`), to half its spread over base seeds; the
//! same law on a sine base under a light load, and under a load that
//! brings in its lower spheres against the rigid slider's equilibrium
//! (`rigid_mu`); the period of µ(x) on a base of period 4 l0 against it;
//! the junction count A_r(N) on a sine base against the rigid-slider
//! derivation; the energy balance and the dissipation of steady sliding on
//! both schemes (MODEL §5, §8); the headline µ against −F_x^base/N and the
//! dissipation rate over N v; the non-symplectic drift of the thesis's
//! stepper on an undamped slider; the headline µ at dt and dt/2 to 3 %;
//! each junction's break stretch in a slider pushed off the base after
//! ageing against δ_b(τ) of MODEL §7 on both ageing clocks (`pull_off`);
//! and in the full report a figure of each study against an expectation
//! (µ flat in v in the stick–slip regime, Amontons' F0 = 0 and the two
//! sweeps' common point, the energy route at every l0). Every tolerance is
//! stated in the report with the noise that sets it.

use super::run::{self as driver, RunOptions, RunOutcome};
use crate::config::{
    resolve, AdhesionParams, AgeingClock, Config, Params, PistonSchedule, Scheme, TopographyParams,
};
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
pub const GEOMETRIC_SINE_PERIOD: &str =
    include_str!("../../configs/validation/geometric-sine-period.toml");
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
    geometric_period(&mut r)?;
    contact_area(&mut r, o.quick)?;
    energy(&mut r, o.quick)?;
    reconciled(&mut r)?;
    drift(&mut r, o.quick)?;
    dt_convergence(&mut r, o.quick)?;
    pull_off_check(&mut r)?;
    if o.quick {
        r.md.push_str("## 7. Studies\n\nNot in the quick set: `validate` without `--quick` runs µ(v), µ(N) and the l0 resolution sweep.\n\n");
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
    let failed: Vec<&Check> = r.checks.iter().filter(|c| !c.pass).collect();
    let _ = writeln!(
        text,
        "**{} of {} checks hold{}.**\n",
        r.checks.len() - failed.len(),
        r.checks.len(),
        if failed.is_empty() {
            ""
        } else {
            "; the others FAIL"
        }
    );
    if !failed.is_empty() {
        text.push_str("Failing:\n\n");
        for c in &failed {
            let _ = writeln!(
                text,
                "* `{}`: {} (tolerance {})",
                c.id, c.obtained, c.tolerance
            );
        }
        text.push('\n');
    }
    let _ = writeln!(
        text,
        "| check | what | obtained | tolerance | |\n|---|---|---|---|---|"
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

/// The grid of piston travel on which [`mu_per_l0`] is read [l0].
const PERIOD_GRID: f64 = 2.5e-3;

/// The mean µ over each l0 of the piston's travel: (W(x + 1) − W(x)) / N,
/// W the piston's work (summed every step), x its travel from its start,
/// on a grid of [`PERIOD_GRID`] from `skip` on. Returns (x, µ̄(x)).
fn mu_per_l0(rows: &[crate::observe::Row], load: f64, skip: f64) -> (Vec<f64>, Vec<f64>) {
    let x0 = rows.first().map_or(0.0, |w| w.x_p);
    // The piston's travel and work where the travel grows (it is at rest
    // for the first sample).
    let mut xs: Vec<(f64, f64)> = Vec::new();
    for w in rows {
        let x = w.x_p - x0;
        if xs.last().is_none_or(|l| x > l.0) {
            xs.push((x, w.w_piston));
        }
    }
    let work = |x: f64| -> f64 {
        let k = xs.partition_point(|p| p.0 < x).clamp(1, xs.len() - 1);
        let ((xa, wa), (xb, wb)) = (xs[k - 1], xs[k]);
        wa + (wb - wa) * (x - xa) / (xb - xa)
    };
    let end = xs.last().map_or(0.0, |l| l.0) - 1.0;
    if xs.len() < 2 || end <= skip {
        return (Vec::new(), Vec::new());
    }
    let n = ((end - skip) / PERIOD_GRID) as usize;
    (0..=n)
        .map(|i| {
            let x = skip + i as f64 * PERIOD_GRID;
            (x, (work(x + 1.0) - work(x)) / load)
        })
        .unzip()
}

/// The period of µ(x) on the sine base of period λ = 4 l0 with a slider of
/// 6 columns (docs/VALIDATION.md §1): the lag in 0.5–5 l0 at which the mean
/// µ over each l0 of travel best repeats, against λ.
fn geometric_period(r: &mut Report) -> Result<()> {
    let p = params(GEOMETRIC_SINE_PERIOD, "geometric-sine-period", &[])?;
    let lambda = match p.base.topography {
        TopographyParams::Sine { wavelength, .. } => wavelength,
        _ => f64::NAN,
    };
    let (load, nx) = (p.normal_load, p.nx);
    let o = r.run(p)?;
    // The first l0 of travel starts from rest: left out.
    let (x, m) = mu_per_l0(&o.rows, load, 1.0);
    let lag = |l: f64| (l / PERIOD_GRID).round() as usize;
    let mismatch = |k: usize| -> f64 {
        if k == 0 || k >= m.len() {
            return f64::NAN;
        }
        let n = m.len() - k;
        (m[k..]
            .iter()
            .zip(&m)
            .map(|(a, b)| (a - b).powi(2))
            .sum::<f64>()
            / n as f64)
            .sqrt()
    };
    let (best_k, best) = (lag(0.5)..=lag(5.0))
        .map(|k| (k, mismatch(k)))
        .filter(|(_, e)| e.is_finite())
        .fold((0, f64::INFINITY), |a, b| if b.1 < a.1 { b } else { a });
    let period = best_k as f64 * PERIOD_GRID;
    let at_l0 = mismatch(lag(1.0));
    let at_2 = mismatch(lag(2.0));
    let contrast = best / at_l0.min(at_2);
    r.check(
        "geometric.period",
        &format!("period of µ(x) (its mean over each l0 of travel) on the sine base of period {lambda} l0, a {nx}-column slider, vs {lambda} l0"),
        format!("{period:.4} l0: rms mismatch {best:.1e} (at 1 l0 {at_l0:.1e}, at 2 l0 {at_2:.1e})"),
        "±0.01 l0, and the mismatch below 0.1 × that at 1 and 2 l0",
        (period - lambda).abs() <= 0.01 && contrast < 0.1,
    );
    let k = lag(lambda);
    let later: Vec<f64> = (0..m.len())
        .map(|i| m.get(i + k).copied().unwrap_or(f64::NAN))
        .collect();
    r.plot(
        "geometric_period",
        Labels::new(
            "Mean µ over the next l0 of travel, sine base of period 4 l0, 6 × 4 slider",
            "piston travel x [l0]",
            "(W_piston(x + l0) − W_piston(x)) / (N l0) [-]",
        ),
        &x,
        &[("at x", &m), ("at x + 4 l0", &later)],
    )?;
    let means: Vec<String> = (1..x.last().map_or(0, |l| *l as usize))
        .filter_map(|i| {
            let k = lag(i as f64 - 1.0);
            m.get(k).map(|v| format!("{v:.4}"))
        })
        .collect();
    let _ = write!(
        r.md,
        "### The period of µ(x) on a base whose period is not l0\n\n`configs/validation/geometric-sine-period.toml`: the stiff slider of the flat base cut to {nx} × 4, pushed at 0.01 l0/t0 over the sine base of period {lambda} l0 (A = 0.05 l0) under a light load. The mean µ over each l0 of the piston's travel (its work per l0 over N), from 1 l0 on: {}. It repeats best after {period:.4} l0 (rms mismatch {best:.1e}; at 1 l0 {at_l0:.1e}, at 2 l0 {at_2:.1e}, at 3 l0 {:.1e}): the base's period, not the lattice's.\n\n![mean µ over each l0 of travel](figures/geometric_period.png)\n\n",
        means.join(", "),
        mismatch(lag(3.0))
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
    let derived: Vec<f64> = (0..o.rows.len())
        .map(|k| {
            if climbing[k] {
                climb_mu(u[k])
            } else {
                f64::NAN
            }
        })
        .collect();
    // The drop into each gap is an impact (µ up to ~10); clip the plot.
    let clipped: Vec<f64> = o.rows.iter().map(|w| w.mu_load.clamp(-1.0, 1.0)).collect();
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
    // Jitter: an incommensurate base. The quasi-static peak of each run
    // against the tilting rigid slider's on the same base, to half the
    // spread of that derived static µ over base seeds.
    let runs: Vec<(f64, u64)> = if quick {
        vec![(0.2, 1)]
    } else {
        [0.05, 0.1, 0.2, 0.3, 0.45]
            .iter()
            .map(|&j| (j, 1))
            .chain((2..=4).map(|s| (0.2, s)))
            .collect()
    };
    let mut rows = String::new();
    let mut worst: f64 = 0.0;
    let mut all_ok = true;
    let mut spreads: Vec<(f64, f64)> = Vec::new();
    for &(j, seed) in &runs {
        let p = params(
            GEOMETRIC_FLAT,
            "geometric-flat",
            &[format!("base.jitter={j}"), format!("base.seed={seed}")],
        )?;
        let sys = System::new(p.clone())?;
        let load = p.normal_load;
        let o = r.run(p)?;
        let sim = quasi_static_peak(&o.rows);
        let derived = tilted_static_mu(&sys, load, STATIC_TRAVEL);
        let spread = match spreads.iter().find(|s| s.0 == j) {
            Some(s) => s.1,
            None => {
                let s = jitter_spread(j, load)?;
                spreads.push((j, s));
                s
            }
        };
        // Where the bases barely differ (small jitter) the static peak's
        // own 2 % (geometric.peak: the piston's ramp, the slider's
        // elasticity) is the floor.
        let tol = (0.5 * spread).max(0.02 * derived);
        let dev = sim - derived;
        let ok = dev.abs() < tol;
        all_ok &= ok;
        worst = worst.max(dev.abs() / tol);
        let mean = o.results.mu.mean.unwrap_or(f64::NAN);
        let _ = writeln!(
            rows,
            "| {j} | {seed} | {sim:.4} | {derived:.4} | {dev:+.4} | {spread:.4} | {} | {mean:.4} |",
            if ok { "ok" } else { "**FAIL**" }
        );
    }
    r.check(
        "geometric.jitter",
        "jittered flat base: quasi-static static µ vs the tilting rigid slider's on the same base",
        format!(
            "{} run(s): max |Δ| = {worst:.2} × tolerance (table)",
            runs.len()
        ),
        &format!(
            "½ the spread of the derived µ_s over base seeds {JITTER_SEEDS:?}, at least 2 % of it"
        ),
        all_ok,
    );
    let _ = write!(
        r.md,
        "## 1. Geometric friction of a flat base\n\n`configs/validation/geometric-flat.toml`: a 16 × 4 slider, k1 = 10⁴, pushed at v = 0.005 by a piston as stiff as the lattice, its bottom row starting in the gaps (`slider.offset = 0.5`), load g = −1.\n\n![µ against position](figures/geometric_flat.png)\n\nThe jittered base (same config, `base.jitter` and `base.seed` set): the static µ of each run (the peak of −F_x^base/N before the slider has moved 0.3 l0, over the samples where the piston's force balances the base's to 1 % of N, which leaves out the start), the tilting rigid slider's on the same base (`validate::tilted_static_mu`, docs/VALIDATION.md §1), their difference, the standard deviation of the derived µ_s over base seeds {JITTER_SEEDS:?} at that jitter (the tolerance is half of it, at least 2 % of the derived µ_s), and the mean µ of the sliding:\n\n| jitter | seed | static µ | derived | Δ | spread over seeds | | mean µ |\n|---|---|---|---|---|---|---|---|\n| 0 | – | {peak:.4} | {:.4} | | | | {:.4} |\n{rows}\n",
        1.0 / 3f64.sqrt(),
        o.results.mu.mean.unwrap_or(f64::NAN)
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

/// How far the slider may move from its start for a peak of −F_x/N to
/// count as its static µ [l0].
const STATIC_TRAVEL: f64 = 0.3;

/// The base seeds over which the spread of the derived static µ of a
/// jittered base is taken (the tolerance of `geometric.jitter`).
const JITTER_SEEDS: [u64; 8] = [1, 2, 3, 4, 5, 6, 7, 8];

/// The static µ of a run measured quasi-statically: the peak of
/// −F_x^base/N before the slider has moved [`STATIC_TRAVEL`], over the
/// samples where the piston's force balances the base's to 1 % of N (for
/// the sample and both its neighbours). That leaves out the start, where a
/// slider placed on a jittered base falls onto its supports and the base's
/// force is not yet the piston's.
fn quasi_static_peak(rows: &[crate::observe::Row]) -> f64 {
    let x0 = rows.first().map_or(0.0, |w| w.x_cm);
    let balanced = |w: &crate::observe::Row| (w.mu_piston - w.mu_load).abs() < 0.01;
    (1..rows.len().saturating_sub(1))
        .take_while(|&k| rows[k].x_cm - x0 < STATIC_TRAVEL)
        .filter(|&k| rows[k - 1..=k + 1].iter().all(balanced))
        .map(|k| rows[k].mu_load)
        .fold(f64::NEG_INFINITY, f64::max)
}

/// The quasi-static equilibrium of a rigid slider that may tilt
/// (docs/VALIDATION.md §1, the jittered base): its centre of mass moved by
/// `shift` l0 from its start, tilted by φ, its bottom row's spheres pushed
/// by the base's along their lines of centres, the piston's springs on its
/// trailing column. Vertical equilibrium under `load` fixes the height at
/// each φ, the moment about the centre of mass fixes φ, the piston takes
/// the horizontal force. Returns (µ = −F_x^base / N, φ), or None where no
/// tilt in ±0.2 rad balances it.
pub fn tilted_mu(sys: &System, shift: f64, load: f64) -> Option<(f64, f64)> {
    let p = &sys.params;
    let (nx, ny) = (p.nx as usize, p.ny as usize);
    let (hx, hy) = (0.5 * (nx as f64 - 1.0), 0.5 * (ny as f64 - 1.0));
    let xc = hx + p.offset.unwrap_or(0.0) + shift;
    let top = sys.base.max_height();
    // The base's force and moment about the centre of mass (xc, yc).
    let base = |yc: f64, phi: f64| -> (f64, f64, f64) {
        let (c, s) = (phi.cos(), phi.sin());
        let (mut fx, mut fy, mut m) = (0.0, 0.0, 0.0);
        for col in 0..nx {
            let a = col as f64 - hx;
            let (px, py) = (xc + a * c + hy * s, yc + a * s - hy * c);
            for (bx, bz) in sys.base.near(px) {
                let (dx, dy) = (px - bx, py - bz);
                let d = (dx * dx + dy * dy).sqrt();
                if d < 1.0 {
                    let f = p.k_sb * (1.0 - d) / d;
                    fx += f * dx;
                    fy += f * dy;
                    m += (px - xc) * f * dy - (py - yc) * f * dx;
                }
            }
        }
        (fx, fy, m)
    };
    // The height at which the base carries the load at tilt φ, the lowest
    // bottom sphere between 0.3 l0 (pressed far into the base, the upward
    // force far above any load here) and 1 l0 (out of reach) above the
    // highest base sphere.
    let height = |phi: f64| -> Option<f64> {
        let drop = hy * phi.cos() + hx * phi.sin().abs();
        let (mut lo, mut hi) = (top + 0.3 + drop, top + 1.0 + drop);
        if base(lo, phi).1 < load {
            return None;
        }
        for _ in 0..45 {
            let mid = 0.5 * (lo + hi);
            if base(mid, phi).1 > load {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        Some(0.5 * (lo + hi))
    };
    // The piston's moment about the centre of mass when its springs push
    // the trailing column with the force f in all (a wall at w: each
    // sphere within x_p0 of it pushed by k_p (w − x)).
    let piston = |yc: f64, phi: f64, f: f64| -> f64 {
        if f <= 0.0 {
            return 0.0;
        }
        let (c, s) = (phi.cos(), phi.sin());
        let mut col: Vec<(f64, f64)> = (0..ny)
            .map(|row| {
                let b = row as f64 - hy;
                (xc - hx * c - b * s, yc - hx * s + b * c)
            })
            .collect();
        col.sort_by(|a, b| a.0.total_cmp(&b.0));
        // The wall's position: the force is piecewise linear in it.
        let mut sum = 0.0;
        let mut w = f64::NAN;
        for k in 0..ny {
            sum += col[k].0;
            w = (f / p.k_p + sum) / (k + 1) as f64;
            if k + 1 == ny || w <= col[k + 1].0 {
                break;
            }
        }
        col.iter()
            .map(|&(x, y)| -(y - yc) * p.k_p * (w - x).max(0.0))
            .sum()
    };
    let moment = |phi: f64| -> Option<(f64, f64)> {
        let yc = height(phi)?;
        let (fx, _, m) = base(yc, phi);
        Some((m + piston(yc, phi, -fx), -fx / load))
    };
    let (mut a, mut b) = (-0.2, 0.2);
    let ma = moment(a)?.0;
    if ma * moment(b)?.0 > 0.0 {
        return None;
    }
    for _ in 0..40 {
        let mid = 0.5 * (a + b);
        if (moment(mid)?.0 > 0.0) == (ma > 0.0) {
            a = mid;
        } else {
            b = mid;
        }
    }
    let phi = 0.5 * (a + b);
    Some((moment(phi)?.1, phi))
}

/// The static µ of the tilting rigid slider ([`tilted_mu`]): the peak of
/// µ over shifts 0 to `travel` (a grid of 2 × 10⁻³ l0, refined to 2 × 10⁻⁴
/// around its best point).
pub fn tilted_static_mu(sys: &System, load: f64, travel: f64) -> f64 {
    let mu = |s: f64| tilted_mu(sys, s, load).map_or(f64::NEG_INFINITY, |m| m.0);
    let n = (travel / 2e-3).round() as usize;
    let (mut best, mut at) = (f64::NEG_INFINITY, 0.0);
    for k in 0..=n {
        let s = k as f64 * 2e-3;
        let m = mu(s);
        if m > best {
            (best, at) = (m, s);
        }
    }
    for k in -10i32..=10 {
        let s = at + k as f64 * 2e-4;
        if (0.0..=travel).contains(&s) {
            best = best.max(mu(s));
        }
    }
    best
}

/// The standard deviation over [`JITTER_SEEDS`] of the tilting rigid
/// slider's static µ on the flat base of `configs/validation/
/// geometric-flat.toml` at jitter `j`.
fn jitter_spread(j: f64, load: f64) -> Result<f64> {
    let mut v = Vec::new();
    for seed in JITTER_SEEDS {
        let p = params(
            GEOMETRIC_FLAT,
            "geometric-flat",
            &[format!("base.jitter={j}"), format!("base.seed={seed}")],
        )?;
        v.push(tilted_static_mu(&System::new(p)?, load, STATIC_TRAVEL));
    }
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    Ok((v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt())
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

/// The difference of two means and its combined error √(se₁² + se₂²), or
/// why there is none.
fn combined(
    a: &crate::observe::MeanStd,
    b: &crate::observe::MeanStd,
    names: [&str; 2],
) -> std::result::Result<(f64, f64), String> {
    let part = |m: &crate::observe::MeanStd, name: &str| match (m.mean, m.sem) {
        (Some(x), Some(e)) => Ok((x, e)),
        (None, _) => Err(format!("{name} has no mean")),
        (Some(_), None) => Err(format!(
            "{name} has no standard error ({})",
            m.note.as_deref().unwrap_or("no blocking plateau")
        )),
    };
    let ((xa, ea), (xb, eb)) = (part(a, names[0])?, part(b, names[1])?);
    Ok((xa - xb, (ea * ea + eb * eb).sqrt()))
}

/// §3: the headline µ (the piston's force over N) against the base's force
/// over N and the dissipation rate over N v, on a run of the shipped
/// default config: in steady sliding at constant piston velocity all three
/// are one number (docs/VALIDATION.md §3).
fn reconciled(r: &mut Report) -> Result<()> {
    let p = params(DEFAULT, "default", &[])?;
    let distance = p.travel;
    let o = r.run(p)?;
    let res = &o.results;
    let mut cells = vec![format!("µ = {}", pm(&res.mu, 4))];
    let mut ok = true;
    let mut rows = String::new();
    for (other, name) in [
        (&res.mu_load, "µ_load"),
        (&res.mu_dissipation, "µ_dissipation"),
    ] {
        match combined(&res.mu, other, ["µ", name]) {
            Ok((d, e)) => {
                ok &= d.abs() <= e;
                cells.push(format!(
                    "{name} = {}: Δ = {d:+.4} ({:.2} combined se)",
                    pm(other, 4),
                    d.abs() / e
                ));
                let _ = writeln!(
                    rows,
                    "| {name} | {} | {d:+.4} | {e:.4} | {:.2} |",
                    pm(other, 4),
                    d.abs() / e
                );
            }
            Err(why) => {
                ok = false;
                cells.push(format!("{name}: {why}"));
                let _ = writeln!(rows, "| {name} | {} | – | – | {why} |", pm(other, 4));
            }
        }
    }
    r.check(
        "friction.reconciled",
        "default config: the headline µ (F_piston/N) vs −F_x^base/N and vs the dissipation rate over N v",
        cells.join("; "),
        "each |Δ| ≤ √(se₁² + se₂²) (blocking errors)",
        ok,
    );
    let _ = write!(
        r.md,
        "### The headline µ and its cross-checks\n\n`configs/default.toml` as shipped ({distance:.0} l0 of piston travel, the thesis's stepper): the headline µ = ⟨F_piston⟩/N = {} against the two other routes to the same number in steady sliding at constant piston velocity (`friction.reconciled`), each within the combined blocking error √(se₁² + se₂²):\n\n| measure | value ± se | Δ from µ | combined se | Δ / combined se |\n|---|---|---|---|---|\n{rows}\n",
        pm(&res.mu, 4)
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

/// Sampling of the dt runs: every `DT_SAMPLE_STEPS` steps at dt_safety 0.1,
/// as many more as dt is smaller, so that runs at dt and dt/2 are sampled
/// at the same times (0.6 t0 at the default dt).
const DT_SAMPLE_STEPS: f64 = 400.0;

/// The headline µ's tolerance against dt: a halving of dt may change it by
/// less than this (relative), and the error of the change must be below a
/// third of it, so that the check could see such a change.
const DT_TOL: f64 = 0.03;

/// A run of the dt study: the collected (t, µ_piston) samples, the headline
/// µ with its blocking error, dt and ε.
struct DtRun {
    safety: f64,
    dt: f64,
    samples: Vec<(f64, f64)>,
    mu: crate::observe::MeanStd,
    epsilon: f64,
}

fn dt_run(r: &Report, scheme: &str, safety: f64, extra: &[String]) -> Result<DtRun> {
    let mut s = sets(&[
        &format!("integrator.scheme=\"{scheme}\""),
        &format!("integrator.dt_safety={safety}"),
        &format!(
            "run.sample_every={}",
            (DT_SAMPLE_STEPS * 0.1 / safety).round()
        ),
    ]);
    s.extend_from_slice(extra);
    let p = params(DEFAULT, "default", &s)?;
    let dt = p.dt;
    let o = r.run(p)?;
    Ok(DtRun {
        safety,
        dt,
        samples: o
            .rows
            .iter()
            .filter(|w| w.collecting)
            .map(|w| (w.t, w.mu_piston))
            .collect(),
        mu: o.results.mu.clone(),
        epsilon: o.results.epsilon.unwrap_or(f64::NAN),
    })
}

/// The change of the headline µ from run `b` (dt/2) to run `a` (dt): the
/// mean of the paired difference µ_a(t) − µ_b(t) over the samples both took
/// at the same time, with its blocking error (the runs start from the same
/// state on the same base, so their noise is correlated: the difference's
/// own series carries that, as the two errors would not).
fn dt_change(a: &DtRun, b: &DtRun) -> crate::observe::MeanStd {
    let tol = 0.25 * a.dt.min(b.dt);
    let mut d = Vec::new();
    let mut j = 0;
    for &(t, m) in &a.samples {
        while j < b.samples.len() && b.samples[j].0 < t - tol {
            j += 1;
        }
        if let Some(&(tb, mb)) = b.samples.get(j) {
            if (tb - t).abs() <= tol {
                d.push(m - mb);
            }
        }
    }
    let mut m = crate::observe::MeanStd::of(&d);
    if m.sem.is_none() && d.len() >= 2 * DT_BATCHES {
        // No blocking plateau: the thesis's stepper's runs dephase slowly
        // on the aligned base, so the difference is not stationary noise.
        // The error of its mean from the scatter of the means of
        // DT_BATCHES consecutive stretches (a drift between them shows in
        // it).
        let k = d.len() / DT_BATCHES;
        let means: Vec<f64> = (0..DT_BATCHES)
            .map(|b| {
                let part = &d[b * k..if b + 1 == DT_BATCHES {
                    d.len()
                } else {
                    (b + 1) * k
                }];
                part.iter().sum::<f64>() / part.len() as f64
            })
            .collect();
        m.sem = crate::observe::MeanStd::of_independent(&means).sem;
        m.note = Some(format!(
            "no blocking plateau: error from {DT_BATCHES} batch means"
        ));
    }
    m
}

/// Batches of the paired dt difference when its blocking has no plateau.
const DT_BATCHES: usize = 8;

fn pm(m: &crate::observe::MeanStd, digits: usize) -> String {
    match (m.mean, m.sem) {
        (Some(x), Some(e)) => format!("{x:.digits$} ± {e:.digits$}"),
        (Some(x), None) => format!("{x:.digits$} ± –"),
        _ => "–".to_string(),
    }
}

/// §5: the headline µ against dt. The default slider on an aligned base
/// (its motion is not chaotic, so that runs at dt and dt/2 stay on one
/// trajectory and their difference is resolved far below 3 %), dt_safety
/// halved; the check: 0.1 against 0.05. The full report adds the shipped
/// (jittered) default, whose difference is not resolved.
/// What a dt check says when its paired difference found no blocking
/// plateau.
const BATCH_NOTE: &str = " (no blocking plateau: error from 8 batch means)";

fn dt_convergence(r: &mut Report, quick: bool) -> Result<()> {
    let (distance, safeties): (&str, &[f64]) = if quick {
        ("run.distance=12", &[0.1, 0.05])
    } else {
        ("run.distance=40", &[0.4, 0.2, 0.1, 0.05, 0.025])
    };
    let aligned = sets(&[distance, "base.jitter=0"]);
    let mut table = String::new();
    for (name, id) in [
        ("velocity-verlet", "convergence.dt.verlet"),
        ("euler-trapezoid", "convergence.dt.thesis"),
    ] {
        let runs = safeties
            .iter()
            .map(|&s| dt_run(r, name, s, &aligned))
            .collect::<Result<Vec<_>>>()?;
        let mut check = None;
        for (k, a) in runs.iter().enumerate() {
            let change = runs.get(k + 1).map(|b| {
                let d = dt_change(a, b);
                let rel = |x: Option<f64>| x.zip(b.mu.mean).map(|(x, m)| x / m);
                (rel(d.mean), rel(d.sem), d.note.is_some())
            });
            let cell = match change {
                Some((Some(rel), se, batches)) => format!(
                    "{:+.3} % ± {}{}",
                    100.0 * rel,
                    se.map_or("– (no error)".to_string(), |e| format!(
                        "{:.3} %",
                        100.0 * e
                    )),
                    if batches { " (batch means)" } else { "" }
                ),
                _ => "–".to_string(),
            };
            if a.safety == 0.1 {
                check = change.map(|c| (c.0, c.1, c.2));
            }
            let _ = writeln!(
                table,
                "| {name} | aligned | {} | {:.3e} | {} | {cell} | {:.3} |",
                a.safety,
                a.dt,
                pm(&a.mu, 5),
                a.epsilon
            );
        }
        let (rel, se, batches) = check.unwrap_or((None, None, false));
        let obtained = match (rel, se) {
            (Some(c), Some(e)) => format!(
                "µ(0.1) − µ(0.05) = {:+.3} % ± {:.3} % of µ{}",
                100.0 * c,
                100.0 * e,
                if batches { BATCH_NOTE } else { "" }
            ),
            (Some(c), None) => format!(
                "{:+.3} % of µ, but the difference has no error (no blocking plateau, too few samples for batches)",
                100.0 * c
            ),
            _ => "no µ at dt_safety 0.1 or 0.05".to_string(),
        };
        r.check(
            id,
            &format!("headline µ at the default dt_safety 0.1 vs 0.05 ({name}; default slider, aligned base)"),
            obtained,
            &format!(
                "{:.0} %, its error (blocking se of the paired difference) below {:.0} %",
                100.0 * DT_TOL,
                100.0 * DT_TOL / 3.0
            ),
            matches!((rel, se), (Some(c), Some(e)) if c.abs() < DT_TOL && e < DT_TOL / 3.0),
        );
    }
    if !quick {
        // The shipped default (jittered base), for comparison: chaotic, so
        // its difference carries the sampling error of each run.
        let jittered = sets(&[distance]);
        for name in ["velocity-verlet", "euler-trapezoid"] {
            let a = dt_run(r, name, 0.1, &jittered)?;
            let b = dt_run(r, name, 0.05, &jittered)?;
            let d = dt_change(&a, &b);
            let m = b.mu.mean.unwrap_or(f64::NAN);
            for (x, cell) in [
                (
                    &a,
                    format!(
                        "{:+.1} % ± {}",
                        100.0 * d.mean.unwrap_or(f64::NAN) / m,
                        d.sem
                            .map_or("–".to_string(), |e| format!("{:.1} %", 100.0 * e / m))
                    ),
                ),
                (&b, "–".to_string()),
            ] {
                let _ = writeln!(
                    table,
                    "| {name} | jitter 0.2 | {} | {:.3e} | {} | {cell} | {:.3} |",
                    x.safety,
                    x.dt,
                    pm(&x.mu, 5),
                    x.epsilon
                );
            }
        }
    }
    let _ = write!(
        r.md,
        "## 5. Convergence in dt\n\n`configs/default.toml` ({distance}) on an aligned base (`base.jitter = 0`), dt_safety halved (dt = dt_safety × the stability limit), sampled at the same times at every dt. The change is the headline µ (the piston force over N) at this dt against the next row's (dt/2), relative to the latter, with the blocking standard error of the paired difference µ(t; dt) − µ(t; dt/2): both runs start from the same state on the same base, their noise is correlated, and the difference's own series carries that (where its blocking finds no plateau, the thesis's stepper's runs dephasing slowly, the error is that of the means of 8 consecutive stretches, marked \"batch means\"). On the aligned base the motion is not chaotic, the two runs stay on one trajectory and the change is resolved to a few 10⁻⁴; the check (`convergence.dt.*`) asks that from 0.1 to 0.05 it be below {:.0} % with an error below {:.0} %. {}\n\n| scheme | base | dt_safety | dt [t0] | µ ± se | change to dt/2 ± se | ε [l0] |\n|---|---|---|---|---|---|---|\n{table}\n",
        100.0 * DT_TOL,
        100.0 * DT_TOL / 3.0,
        if quick {
            "The quick set runs 12 l0 at 0.1 and 0.05 only, to the same tolerance: the paired error is far below it already."
        } else {
            "The rows \"jitter 0.2\" are the shipped default: its sliding is chaotic, the runs at dt and dt/2 part within a few l0, and their difference carries each run's sampling error (~10 % of µ over 40 l0); a 3 % change would need ~100 times the sliding to be seen there. They are shown, not checked."
        }
    );
    Ok(())
}

/// The pull-off slider (docs/VALIDATION.md §7): the stiff slider of
/// `geometric-flat.toml` cut to 4 × 2, its bottom row in the gaps of the
/// aligned flat base, with ageing junctions of a short break length (so
/// that their pull stays small against the lattice and the piston).
const PULL_OFF: [&str; 5] = [
    "slider.x=4",
    "slider.y=2",
    "adhesion.break_length=0.002",
    "adhesion.beta=0.5",
    "adhesion.tau_c=1.0",
];

/// The compressed holds of the pull-off check, in τ_c.
const PULL_OFF_HOLDS: [f64; 4] = [0.0, 1.0, 10.0, 100.0];

/// The pull-off slider's parameters with the ageing clock `clock`
/// (`"compressed"` or `"bonded"`).
pub fn pull_off_params(clock: &str) -> Result<Params> {
    let mut s = sets(&PULL_OFF);
    s.push(format!("adhesion.ageing_clock=\"{clock}\""));
    params(GEOMETRIC_FLAT, "geometric-flat", &s)
}

/// MODEL §7: δ_b(τ) = δ_b0 (1 + β ln(1 + τ/τ_c)), written from the model
/// (not the stepper's code) in f64.
pub fn break_length(a: &AdhesionParams, tau: f64) -> f64 {
    a.break_length * (1.0 + a.beta * (tau / a.tau_c).ln_1p())
}

/// What a pull-off does: the slider rests under its weight for `hold` t0,
/// the piston pushes it on at v; if `stretch_hold` > 0, the piston stops
/// for that long once a junction is stretched by `stretch_at` l0, then
/// pushes on until every bottom sphere has lost a junction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PullOffPlan {
    pub hold: f64,
    pub stretch_hold: f64,
    pub stretch_at: f64,
}

/// One junction's break, read off the trajectory: its age on both clocks
/// and its extension |r| − l0 at the last step it held and at the step it
/// broke (MODEL §7: it breaks at the first step its extension exceeds
/// δ_b(τ), so δ_b(τ) lies between the two).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PullOff {
    /// The slider sphere and the base table index of the pair.
    pub sphere: usize,
    pub base: i32,
    /// The time it spent compressed (|r| ≤ l0) since it formed [t0].
    pub compressed_age: f64,
    /// The time since it formed [t0].
    pub bonded_age: f64,
    /// Its extension at the last step it held, and at the step it broke [l0].
    pub held: f64,
    pub broke: f64,
}

impl PullOff {
    /// Its age on `clock`.
    pub fn age(&self, clock: AgeingClock) -> f64 {
        match clock {
            AgeingClock::Compressed => self.compressed_age,
            AgeingClock::Bonded => self.bonded_age,
        }
    }

    /// Whether δ_b = `law` lies within the step it broke in: held ≤ δ_b <
    /// broke (to 10⁻¹² l0 of rounding).
    pub fn brackets(&self, law: f64) -> bool {
        self.held <= law + 1e-12 && law < self.broke + 1e-12
    }
}

/// A junction being followed: the step it formed, its steps in
/// compression, its extension at this step's state and the previous one's.
struct Track {
    key: (usize, i32),
    formed: u64,
    compressed: u64,
    ext: f64,
    prev: f64,
}

/// The junctions of the bottom row after a step.
fn bottom_junctions(s: &CpuStepper<f64>, nx: usize) -> Vec<(usize, i32)> {
    let j = s.junctions();
    let per = j.slots_per_sphere;
    (0..nx)
        .flat_map(|i| {
            j.slots[i * per..(i + 1) * per]
                .iter()
                .map(move |sl| (i, sl.b))
        })
        .filter(|k| k.1 >= 0)
        .collect()
}

/// Runs `plan` on the CPU reference (f64) with parameters `p` (adhesion
/// on, the flat base, the bottom row in the gaps) and returns every
/// junction of the bottom row that broke, in order; stops when every
/// bottom sphere has lost one, or after 0.3 l0 of the piston's travel.
/// Each step, before it, the extension of every junction is computed from
/// the state as MODEL §7 defines it; a junction counts a step as
/// compressed where its extension is ≤ 0.
pub fn pull_off(p: &Params, plan: &PullOffPlan) -> Result<Vec<PullOff>> {
    let sys = System::new(p.clone())?;
    let mut s = CpuStepper::<f64>::new(&sys, &driver::start_state(&sys));
    let (nx, dt) = (p.nx as usize, p.dt);
    let base = sys.base.table(|x| x);
    let j_min = sys.base.j_min;
    let ext_of = |st: &[[f64; 4]], (i, b): (usize, i32)| {
        let me = st[i];
        let [bdx, bz] = base[b as usize];
        let dx = ((b as i64 + j_min) as f64 + bdx) - ((i % nx) as f64 + me[0]);
        let dy = bz - me[1];
        (dx * dx + dy * dy).sqrt() - 1.0
    };
    // The piston touches the trailing column without force.
    let wall0 = p.offset.unwrap_or(0.0);
    let hold_steps = (plan.hold / dt).round() as u64;
    let stretch_steps = (plan.stretch_hold / dt).round() as u64;
    let (mut push, mut stretch_until) = (0.0, None::<u64>);
    let mut tracks: Vec<Track> = Vec::new();
    let mut out = Vec::new();
    let mut k = 0u64;
    while out.len() < nx && push < 0.3 {
        let before = s.state_raw().to_vec();
        for t in &mut tracks {
            t.prev = t.ext;
            t.ext = ext_of(&before, t.key);
        }
        s.advance(&[wall0 + push], false)?;
        let now = bottom_junctions(&s, nx);
        tracks.retain(|t| {
            let held = now.contains(&t.key);
            if !held {
                out.push(PullOff {
                    sphere: t.key.0,
                    base: t.key.1,
                    compressed_age: t.compressed as f64 * dt,
                    bonded_age: (k - t.formed) as f64 * dt,
                    held: t.prev,
                    broke: t.ext,
                });
            }
            held
        });
        for t in &mut tracks {
            t.compressed += u64::from(t.ext <= 0.0);
        }
        for &key in &now {
            if !tracks.iter().any(|t| t.key == key) {
                let ext = ext_of(&before, key);
                tracks.push(Track {
                    key,
                    formed: k,
                    compressed: u64::from(ext <= 0.0),
                    ext,
                    prev: f64::NAN,
                });
            }
        }
        k += 1;
        let stretched = tracks.iter().any(|t| t.ext >= plan.stretch_at);
        if stretch_steps > 0 && stretch_until.is_none() && stretched {
            stretch_until = Some(k + stretch_steps);
        }
        if k > hold_steps && stretch_until.is_none_or(|u| k >= u) {
            push += p.v * dt;
        }
    }
    Ok(out)
}

/// One pull-off run of the check: its plan, and the breaks.
struct PullOffRun {
    clock: AgeingClock,
    plan: PullOffPlan,
    breaks: Vec<PullOff>,
}

impl PullOffRun {
    /// Every bottom sphere lost a junction, and δ_b at each one's age on
    /// `clock` lies within the step it broke in.
    fn holds(&self, nx: usize, a: &AdhesionParams, clock: AgeingClock) -> bool {
        self.breaks.len() >= nx
            && self
                .breaks
                .iter()
                .all(|b| b.brackets(break_length(a, b.age(clock))))
    }

    /// The report's row: the first break (the trailing column's, in the
    /// quasi-static pull), and how many of all lie within their step.
    fn row(&self, a: &AdhesionParams, v_dt: f64) -> String {
        let name = match self.clock {
            AgeingClock::Compressed => "compressed",
            AgeingClock::Bonded => "bonded",
        };
        let (hold, stretch) = (self.plan.hold, self.plan.stretch_hold);
        let Some(w) = self.breaks.first() else {
            return format!("| {name} | {hold} | {stretch} | none broke | | | | | | |\n");
        };
        let law = break_length(a, w.age(self.clock));
        let other = match self.clock {
            AgeingClock::Compressed => w.bonded_age,
            AgeingClock::Bonded => w.compressed_age,
        };
        let within = self
            .breaks
            .iter()
            .filter(|b| b.brackets(break_length(a, b.age(self.clock))))
            .count();
        let widest = self
            .breaks
            .iter()
            .map(|b| (b.broke - b.held) / v_dt)
            .fold(0.0, f64::max);
        format!(
            "| {name} | {hold} | {stretch} | {:.4} ({:.4}) | {:.7} | {:.7} | {:+.2e} | {:.2e} ({:.2} v dt) | {:.7} | {within} of {} ({widest:.1} v dt) |\n",
            w.age(self.clock),
            other,
            law,
            w.broke,
            w.broke - law,
            w.broke - w.held,
            (w.broke - w.held) / v_dt,
            break_length(a, other),
            self.breaks.len(),
        )
    }
}

/// The pull-off check (docs/VALIDATION.md §7): the runs of both clocks,
/// their checks and the report's section.
fn pull_off_check(r: &mut Report) -> Result<()> {
    let p = pull_off_params("compressed")?;
    let a = p
        .adhesion
        .ok_or_else(|| Error::Validation("pull-off: the config has no adhesion".into()))?;
    let mut runs = Vec::new();
    for (clock, name) in [
        (AgeingClock::Compressed, "compressed"),
        (AgeingClock::Bonded, "bonded"),
    ] {
        let pc = pull_off_params(name)?;
        let mut plans: Vec<PullOffPlan> = PULL_OFF_HOLDS
            .iter()
            .map(|&h| PullOffPlan {
                hold: h * a.tau_c,
                stretch_hold: 0.0,
                stretch_at: f64::INFINITY,
            })
            .collect();
        plans.push(PullOffPlan {
            hold: a.tau_c,
            stretch_hold: 10.0 * a.tau_c,
            stretch_at: 0.5 * a.break_length,
        });
        for plan in plans {
            let breaks = pull_off(&pc, &plan)?;
            runs.push(PullOffRun {
                clock,
                plan,
                breaks,
            });
        }
    }
    let (nx, v_dt) = (p.nx as usize, p.v * p.dt);
    let widest = runs
        .iter()
        .flat_map(|u| u.breaks.iter().map(|b| b.broke - b.held))
        .fold(0.0, f64::max);
    let tol = format!(
        "δ_b(τ) within the step it broke in: held ≤ δ_b < broke, a step's stretch ≈ v dt = {v_dt:.1e} l0 (widest {widest:.1e})"
    );
    // The runs `pick` selects: whether every one holds on `clock`, "k of n
    // breaks within their step" and k, and the longest last step of a
    // run's first break in v dt.
    let held = |pick: &dyn Fn(&PullOffRun) -> bool, clock| {
        let sel: Vec<&PullOffRun> = runs.iter().filter(|u| pick(u)).collect();
        let all = || sel.iter().flat_map(|u| &u.breaks);
        let within = all()
            .filter(|b| b.brackets(break_length(&a, b.age(clock))))
            .count();
        let ok = sel.iter().all(|u| u.holds(nx, &a, clock));
        let first = sel
            .iter()
            .filter_map(|u| u.breaks.first())
            .map(|b| (b.broke - b.held) / v_dt)
            .fold(0.0, f64::max);
        let text = format!("{within} of {} breaks", all().count());
        (text, within, ok, first)
    };
    for (id, clock, what) in [
        (
            "adhesion.pull_off.compressed",
            AgeingClock::Compressed,
            "compressed clock",
        ),
        (
            "adhesion.pull_off.bonded",
            AgeingClock::Bonded,
            "bonded clock",
        ),
    ] {
        let (n, _, ok, first) = held(&|u| u.clock == clock, clock);
        r.check(
            id,
            &format!("{what}: each junction's break stretch against δ_b0 (1 + β ln(1 + τ/τ_c)), τ its age on that clock from the trajectory, holds {PULL_OFF_HOLDS:?} τ_c and a 10 τ_c hold in tension"),
            format!(
                "{n} in {} runs within their step (each run's first a step of {first:.2} v dt)",
                runs.len() / 2
            ),
            &tol,
            ok,
        );
    }
    // In tension a junction does not age: its break matches the law at its
    // time in compression, not at its time since it formed.
    let tension = |u: &PullOffRun| u.clock == AgeingClock::Compressed && u.plan.stretch_hold > 0.0;
    let (n, _, ok, _) = held(&tension, AgeingClock::Compressed);
    let (m, at_bonded, _, _) = held(&tension, AgeingClock::Bonded);
    let miss = runs
        .iter()
        .filter(|u| tension(u))
        .flat_map(|u| &u.breaks)
        .map(|b| break_length(&a, b.bonded_age) - b.broke)
        .fold(f64::INFINITY, f64::min);
    r.check(
        "adhesion.pull_off.tension",
        "compressed clock, held 10 τ_c stretched by δ_b0/2: the break at δ_b of its time in compression, not of its time since it formed",
        format!("{n} within their step at the time in compression, {m} at the time since formation (δ_b there minus the break stretch: at least {miss:+.2e} l0)"),
        &format!("{tol}; and none within it at the age since formation"),
        ok && at_bonded == 0,
    );
    let table: String = runs.iter().map(|u| u.row(&a, v_dt)).collect();
    let _ = write!(
        r.md,
        "## 6. A junction's pull-off\n\n`configs/validation/geometric-flat.toml` cut to {} × {}, its bottom row in the gaps of the aligned flat base, with adhesion: δ_b0 = {} l0, β = {}, τ_c = {} t0 (k_sb = {}, dt = {:.3e} t0). The slider rests under its weight for the hold (every bottom sphere holding two junctions in compression), then the piston pushes it at v = {} l0/t0: each bottom sphere climbs the base sphere ahead and its junction with the one behind stretches until it breaks, at the first step whose extension |r| − l0 exceeds δ_b(τ) = δ_b0 (1 + β ln(1 + τ/τ_c)) (MODEL §7). The extensions and the ages are read off the trajectory, step by step (`validate::pull_off`, CPU reference f64 whatever the backend: cpu-fast has no adhesion, and the GPU's junctions are the reference's bit for bit, tests/gpu_adhesion.rs). Each row gives the run's first break (the trailing column's junction, in the quasi-static pull): its age τ on the run's clock (the other clock's in brackets), δ_b(τ), the extension at the step it broke and its excess over δ_b(τ), the stretch of that last step (the tolerance: δ_b(τ) must lie within it), and δ_b at the other clock's age; the last column, how many of the run's breaks (one per bottom sphere; those after the first follow its snap, with longer steps) lie within their step, and the longest step. The last row of each clock holds the slider for 10 τ_c with its junctions stretched by δ_b0/2: with the compressed clock they do not age meanwhile.\n\n| clock | hold [t0] | held in tension [t0] | τ [t0] (other clock) | δ_b(τ) [l0] | broke at [l0] | excess | step's stretch | δ_b at the other age | within their step |\n|---|---|---|---|---|---|---|---|---|---|\n{table}\n",
        p.nx, p.ny, a.break_length, a.beta, a.tau_c, p.k_sb, p.dt, p.v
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
) -> Result<(serde_json::Value, Vec<serde_json::Value>)> {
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
        let json = |path: &std::path::Path, text: &str| {
            serde_json::from_str::<serde_json::Value>(text)
                .map_err(|e| Error::Validation(format!("{}: {e}", path.display())))
        };
        // Each run's summary.json, in the plan's order.
        let mut runs = Vec::new();
        let runs_dir = dir.join(crate::output::folder::RUNS_DIR);
        let mut ids: Vec<_> = std::fs::read_dir(&runs_dir)
            .map_err(|e| Error::write(&runs_dir, e))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .collect();
        ids.sort();
        for run in ids {
            let path = run.join("summary.json");
            if let Ok(t) = std::fs::read_to_string(&path) {
                runs.push(json(&path, &t)?);
            }
        }
        Ok((json(&path, &text)?, runs))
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

/// The headline µ of a sweep.json point (the replica mean of each run's
/// `results.mu`, the force gauge's time mean) and its standard error over
/// the point's replicas.
pub fn point_mu(p: &serde_json::Value) -> (f64, f64) {
    (num(p, &["mu", "mean"]), num(p, &["mu", "sem"]))
}

/// The points of a sweep.json with their swept value.
fn points(j: &serde_json::Value) -> Vec<(f64, &serde_json::Value)> {
    j["points"]
        .as_array()
        .into_iter()
        .flatten()
        .map(|p| (p["values"][0].as_f64().unwrap_or(f64::NAN), p))
        .collect()
}

/// The table rows of a sweep.json's points: the swept value's cell and the
/// last one from `cells(value, ε)`, the headline µ ± se, µ_d ± se and ε
/// between them.
fn point_rows(
    j: &serde_json::Value,
    cells: impl Fn(f64, f64, &serde_json::Value) -> (String, String),
) -> String {
    let mut table = String::new();
    for (x, p) in points(j) {
        let eps = num(p, &["epsilon", "mean"]);
        let (first, last) = cells(x, eps, p);
        let (mu, se) = point_mu(p);
        let _ = writeln!(
            table,
            "| {first} | {mu:.4} ± {se:.4} | {:.4} ± {:.4} | {eps:.3} | {last} |",
            num(p, &["mu_d", "mean"]),
            num(p, &["mu_d", "sem"]),
        );
    }
    table
}

/// The headline µ of a run's summary.json (`results.mu`, the force
/// gauge), NaN without one.
pub fn run_mu(run: &serde_json::Value) -> f64 {
    run["results"]["mu"]["mean"].as_f64().unwrap_or(f64::NAN)
}

/// Per base seed of a sweep's runs (summary.json), the least-squares line
/// y = a + b x through the runs `keep` selects: (seed, b, a). The seeds
/// are the independent replicas; on one seed's base the runs at different
/// swept values share the base's own µ, which the line's slope and
/// intercept do not carry (docs/VALIDATION.md §5).
fn per_seed_lines(
    runs: &[serde_json::Value],
    x: impl Fn(&serde_json::Value) -> f64,
    y: impl Fn(&serde_json::Value) -> f64,
    keep: impl Fn(&serde_json::Value) -> bool,
) -> std::result::Result<Vec<(u64, f64, f64)>, String> {
    let mut seeds: Vec<u64> = runs
        .iter()
        .filter_map(|r| r["params"]["base"]["seed"].as_u64())
        .collect();
    seeds.sort_unstable();
    seeds.dedup();
    let mut out = Vec::new();
    for seed in seeds {
        let pts: Vec<(f64, f64)> = runs
            .iter()
            .filter(|r| r["params"]["base"]["seed"].as_u64() == Some(seed) && keep(r))
            .map(|r| (x(r), y(r)))
            .collect();
        if let Some(p) = pts.iter().find(|p| !(p.0.is_finite() && p.1.is_finite())) {
            return Err(format!("seed {seed}: a run without a value ({p:?})"));
        }
        let n = pts.len() as f64;
        let mx = pts.iter().map(|p| p.0).sum::<f64>() / n;
        let my = pts.iter().map(|p| p.1).sum::<f64>() / n;
        let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
        if pts.len() < 2 || sxx <= 0.0 {
            return Err(format!(
                "seed {seed}: {} runs, too few for a line",
                pts.len()
            ));
        }
        let b = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum::<f64>() / sxx;
        out.push((seed, b, my - b * mx));
    }
    if out.len() < 2 {
        return Err(format!(
            "{} seed(s): a spread over seeds needs two or more",
            out.len()
        ));
    }
    Ok(out)
}

/// Mean ± standard error over seeds of one number per seed.
fn over_seeds(v: impl Iterator<Item = f64>) -> crate::observe::MeanStd {
    crate::observe::MeanStd::of_independent(&v.collect::<Vec<_>>())
}

/// Base seeds of the full report's µ(v) sweep and load sweep: the study
/// checks take their errors from the spread over seeds.
const MU_V_SEEDS: u32 = 6;
const LOAD_SEEDS: u32 = 8;

/// The stick–slip regime of `studies.mu_v`: ε/v above this many periods
/// t_p of the slider on the piston spring. The slips take about t_p / 2, so
/// µ(v) is flat only as far as they are a vanishing part of a cycle; with
/// the exact means of the impulses (MODEL §8) a 5 t_p bound let in v = 0.01,
/// where the slips are 4.5 % of a cycle and µ is 1.6 % above its slow
/// value (27 se over 6 seeds). At 20 t_p they are under 2.5 %.
const STICK_SLIP_PERIODS: f64 = 20.0;

/// The departure from a flat µ(v) that the slips themselves allow over the
/// stick–slip points `v` of a sweep.json: each slip, about t_p / 2 long,
/// is a fraction f = (t_p / 2) / (ε / v) of its cycle, which can move the
/// cycle's mean force by at most f µ (the force falls from its peak during
/// the slip), so the slope through the points is bounded by
/// 2 µ̄ f_max / ln(v_max / v_min), f_max at the fastest point and µ̄ the
/// points' mean µ. It is part of `studies.mu_v`'s tolerance: with the
/// exact means the seeds agree to a few 10⁻⁶, so "3 se" alone would ask µ
/// to be flatter than the law it checks is.
pub fn slip_fraction_bound(j: &serde_json::Value, v: &[f64], t_p: f64) -> f64 {
    let at: Vec<(f64, f64, f64)> = points(j)
        .into_iter()
        .filter(|(x, _)| v.iter().any(|v| (x / v - 1.0).abs() < 1e-9))
        .map(|(x, p)| (x, num(p, &["epsilon", "mean"]) / x, point_mu(p).0))
        .collect();
    let (Some(lo), Some(hi)) = (
        at.iter().map(|a| a.0).reduce(f64::min),
        at.iter().max_by(|a, b| a.0.total_cmp(&b.0)),
    ) else {
        return f64::NAN;
    };
    let mu = at.iter().map(|a| a.2).sum::<f64>() / at.len() as f64;
    2.0 * mu * (t_p / 2.0 / hi.1) / (hi.0 / lo).ln()
}

/// `studies.mu_v`'s figure (docs/VALIDATION.md §5): over the velocities of
/// a µ(v) sweep in the stick–slip regime (its sweep.json points with
/// ε/v > 5 `t_p`, t_p the period of the slider on the piston spring),
/// where µ is expected not to depend on v, the slope dµ/d ln v of each
/// seed's runs, and its mean ± se over seeds. Returns it and the
/// velocities.
pub fn stick_slip_slope(
    j: &serde_json::Value,
    runs: &[serde_json::Value],
    t_p: f64,
) -> std::result::Result<(crate::observe::MeanStd, Vec<f64>), String> {
    let v: Vec<f64> = points(j)
        .into_iter()
        .filter(|(v, p)| num(p, &["epsilon", "mean"]) / v > STICK_SLIP_PERIODS * t_p)
        .map(|p| p.0)
        .collect();
    if v.len() < 2 {
        return Err(format!(
            "{} velocities in the stick–slip regime, too few for a slope",
            v.len()
        ));
    }
    let lines = per_seed_lines(
        runs,
        |r| num(r, &["params", "v"]).ln(),
        run_mu,
        |r| {
            let x = num(r, &["params", "v"]);
            v.iter().any(|v| (x / v - 1.0).abs() < 1e-9)
        },
    )?;
    Ok((over_seeds(lines.iter().map(|l| l.1)), v))
}

/// `studies.load`'s figures: per seed of a load sweep's runs the line
/// F = µ N + F0 through the headline µ × N of its loads; the mean ± se over
/// seeds of F0, of µ and of F(n)/n at the load `n`.
pub fn amontons(
    runs: &[serde_json::Value],
    n: f64,
) -> std::result::Result<[crate::observe::MeanStd; 3], String> {
    let load = |r: &serde_json::Value| num(r, &["params", "normal_load"]);
    let lines = per_seed_lines(runs, load, |r| run_mu(r) * load(r), |_| true)?;
    Ok([
        over_seeds(lines.iter().map(|l| l.2)),
        over_seeds(lines.iter().map(|l| l.1)),
        over_seeds(lines.iter().map(|l| l.1 + l.2 / n)),
    ])
}

/// The load sweep's µ at the load `n` against the µ(v) sweep's runs at
/// velocity `v`, paired by seed: the mean ± se over the seeds both have of
/// F(n)/n − µ(v).
pub fn load_against_velocity(
    load_runs: &[serde_json::Value],
    v_runs: &[serde_json::Value],
    n: f64,
    v: f64,
) -> std::result::Result<crate::observe::MeanStd, String> {
    let load = |r: &serde_json::Value| num(r, &["params", "normal_load"]);
    let lines = per_seed_lines(load_runs, load, |r| run_mu(r) * load(r), |_| true)?;
    let d: Vec<f64> = lines
        .iter()
        .filter_map(|&(seed, b, a)| {
            v_runs
                .iter()
                .find(|r| {
                    r["params"]["base"]["seed"].as_u64() == Some(seed)
                        && (num(r, &["params", "v"]) / v - 1.0).abs() < 1e-9
                })
                .map(|r| b + a / n - run_mu(r))
        })
        .collect();
    if d.len() < 2 {
        return Err(format!("{} seed(s) in both sweeps", d.len()));
    }
    Ok(over_seeds(d.into_iter()))
}

/// `studies.resolution`'s figure: per run of a sweep (its summary.json),
/// the headline µ against the dissipation rate over N v of the same run,
/// in units of their combined blocking error √(se₁² + se₂²). Returns the
/// largest ratio and its run's slider (X × Y), or why a run has none.
pub fn gauge_against_energy(
    runs: &[serde_json::Value],
) -> std::result::Result<(f64, String), String> {
    let mut worst = (f64::NEG_INFINITY, String::new());
    for (k, run) in runs.iter().enumerate() {
        let slider = format!(
            "{} × {}",
            run["params"]["nx"].as_u64().unwrap_or(0),
            run["params"]["ny"].as_u64().unwrap_or(0)
        );
        let part = |key: &str| {
            let m = &run["results"][key];
            match (m["mean"].as_f64(), m["sem"].as_f64()) {
                (Some(x), Some(e)) => Ok((x, e)),
                _ => Err(format!(
                    "run {} ({slider}): {key} has no mean or no standard error ({})",
                    k + 1,
                    m["note"].as_str().unwrap_or("null")
                )),
            }
        };
        let ((mu, se), (md, sd)) = (part("mu")?, part("mu_dissipation")?);
        let z = (mu - md).abs() / (se * se + sd * sd).sqrt();
        // A NaN (no spread at all) is kept: it fails the check.
        if worst.0.is_nan() {
            continue;
        }
        if z.is_nan() || z > worst.0 {
            worst = (z, slider);
        }
    }
    if runs.is_empty() {
        return Err("no runs".into());
    }
    Ok(worst)
}

/// §6: the thesis's studies from the shipped sweeps, each with a figure
/// against an expectation (docs/VALIDATION.md §5): µ(v) of geometric
/// friction over three decades, flat in v in its stick–slip regime; µ
/// against load, Amontons' F0 = 0 and its µ that of the µ(v) sweep at the
/// same v; µ against l0, the force gauge against the energy dissipated.
fn studies(r: &mut Report) -> Result<()> {
    let (v_runs, pv) = studies_mu_v(r)?;
    studies_load(r, &v_runs, &pv)?;
    studies_resolution(r)
}

/// The µ(v) study's check and section; its runs and params for the load
/// study's comparison.
fn studies_mu_v(r: &mut Report) -> Result<(Vec<serde_json::Value>, Params)> {
    let sv = sets(&[
        "sweep.param=[{key=\"piston.v\", log={from=0.001, to=1.0, points=7}}]",
        &format!("sweep.replicas={MU_V_SEEDS}"),
    ]);
    let (jv, v_runs) = sweep(r, SWEEP_VELOCITY, "sweep_mu_v", &sv, "mu_v")?;
    let table = point_rows(&jv, |v, eps, _| {
        (format!("{v:.4}"), format!("{:.1}", eps / v))
    });
    let complete = jv["complete"].as_bool().unwrap_or(false);
    let ab = num(&jv, &["fits", "rate_state", "a_minus_b"]);
    let ab_se = num(&jv, &["fits", "rate_state", "a_minus_b_se"]);
    // The period of the slider (mass X Y m0) on the piston spring.
    let pv = params(SWEEP_VELOCITY, "sweep-velocity", &[])?;
    let t_p = 2.0 * std::f64::consts::PI * ((pv.nx * pv.ny) as f64 / pv.k_p).sqrt();
    let (obtained, pass) = match stick_slip_slope(&jv, &v_runs, t_p) {
        Ok((m, v)) => {
            let vs: Vec<String> = v.iter().map(|v| format!("{v:.4}")).collect();
            let bound = slip_fraction_bound(&jv, &v, t_p);
            match (m.mean, m.sem) {
                (Some(b), Some(e)) if bound.is_finite() => (
                    format!(
                        "dµ/d ln v = {b:+.6} ± {e:.6} ({} seeds) over v = {}; the slips allow {bound:.6}",
                        m.n,
                        vs.join(", ")
                    ),
                    complete && b.abs() <= 3.0 * e + bound,
                ),
                _ => ("no spread over seeds or no bound".to_string(), false),
            }
        }
        Err(why) => (format!("no slope: {why}"), false),
    };
    r.check(
        "studies.mu_v",
        &format!("µ(v) of geometric friction (configs/sweep-velocity.toml, 7 points × {MU_V_SEEDS} seeds): the slope of the headline µ against ln v in the stick–slip regime (ε/v > {STICK_SLIP_PERIODS} t_p), per seed, vs 0"),
        format!("complete: {complete}; {obtained}"),
        "|mean slope| ≤ 3 se over seeds + the slips' bound 2 µ̄ f_max / ln(v_max/v_min), f = (t_p/2)/(ε/v)",
        pass,
    );
    let _ = write!(
        r.md,
        "## 7. Studies\n\n### µ(v), geometric friction\n\n`configs/sweep-velocity.toml` (16 × 4, default material, jitter 0.2), 7 velocities from 0.001 to 1, {MU_V_SEEDS} base seeds each; µ is the headline (the piston force over N), µ_d the displacement-weighted measure, each ± its standard error over the seeds. ε/v is the time the piston takes to cross the gap ε it opens (MODEL §8): where it is long against the period t_p = 2π √(M/k_p) = {t_p:.1} t0 of the slider on the piston spring the slider comes to rest between piston contacts and slides in slips, the thesis's §7.3 piston–slider oscillation; there µ is expected to be independent of v (docs/VALIDATION.md §5). The check (`studies.mu_v`) fits µ against ln v for each seed over the points with ε/v > {STICK_SLIP_PERIODS} t_p = {:.0} t0 (the slips, about t_p / 2 each, under 2.5 % of a cycle), on its own base (the bases' own µ, which differs from seed to seed by more than µ changes with v, drops out), against 0 within 3 se over the seeds plus what the slips allow (a slip, a fraction f = (t_p/2)/(ε/v) of its cycle, moves the cycle's mean force by at most f µ): {obtained}.\n\n| v [l0/t0] | µ ± se | µ_d ± se | ε [l0] | ε/v [t0] |\n|---|---|---|---|---|\n{table}\nThe sweep's own fit over all points (sweep.json, of the headline µ): a − b = {ab:.4} ± {ab_se:.4}.\n\n![µ(v)](figures/sweep_mu_v.png)\n\n",
        STICK_SLIP_PERIODS * t_p
    );
    Ok((v_runs, pv))
}

/// The load study's checks and section, compared with the µ(v) runs.
/// The rigid limit of the load sweep (docs/VALIDATION.md §5): the slider
/// 100× stiffer, so that neither it nor its contacts change shape with
/// the load, and a piston 10× slower, so that the slider follows the base
/// quasi-statically. There the friction is set by the contact angles
/// alone and Amontons' law holds with F0 = 0.
const LOAD_RIGID: [&str; 3] = ["material.k1=1.0e5", "piston.v=0.01", "run.distance=6.0"];

/// Per seed the Amontons line through a load sweep's runs, over seeds: the
/// text of F0 and µ, and whether |F0| ≤ 3 se.
fn amontons_text(runs: &[serde_json::Value], n_v: f64) -> (String, bool) {
    match amontons(runs, n_v) {
        Ok([f0, mu, _]) => {
            let (f0s, z0) = signed_pm(&f0, 3);
            (
                format!(
                    "F0 = {f0s}{}, µ = {}",
                    z0.map_or(String::new(), |z| format!(" ({z:.1} se, {} seeds)", f0.n)),
                    signed_pm(&mu, 4).0
                ),
                z0.is_some_and(|z| z <= 3.0),
            )
        }
        Err(why) => (format!("no fit: {why}"), false),
    }
}

/// A signed mean ± se with `d` decimals, and |mean| / se when there is
/// an se.
fn signed_pm(m: &crate::observe::MeanStd, d: usize) -> (String, Option<f64>) {
    match (m.mean, m.sem) {
        (Some(x), Some(e)) => (
            format!("{x:+.d$} ± {e:.d$}"),
            (e > 0.0).then(|| x.abs() / e),
        ),
        (Some(x), None) => (format!("{x:+.d$} ± –"), None),
        _ => ("–".to_string(), None),
    }
}

fn studies_load(r: &mut Report, v_runs: &[serde_json::Value], pv: &Params) -> Result<()> {
    let replicas = format!("sweep.replicas={LOAD_SEEDS}");
    let (jl, l_runs) = sweep(r, SWEEP_LOAD, "sweep_load", &sets(&[&replicas]), "load")?;
    let mut rigid_sets = sets(&LOAD_RIGID);
    rigid_sets.push(replicas);
    let (jr, r_runs) = sweep(r, SWEEP_LOAD, "sweep_load_rigid", &rigid_sets, "load")?;
    let complete = jl["complete"].as_bool().unwrap_or(false);
    let rigid_complete = jr["complete"].as_bool().unwrap_or(false);
    let pl = params(SWEEP_LOAD, "sweep-load", &[])?;
    // The µ(v) sweep's load (g = −1), within the load sweep's range.
    let n_v = pv.normal_load;
    let (rigid_text, rigid_pass) = amontons_text(&r_runs, n_v);
    let (elastic_text, _) = amontons_text(&l_runs, n_v);
    let (mu_text, mu_pass) = match (
        amontons(&l_runs, n_v),
        load_against_velocity(&l_runs, v_runs, n_v, pl.v),
    ) {
        (Ok([_, _, at]), Ok(d)) => {
            let (ds, z) = signed_pm(&d, 4);
            (
                format!(
                    "F(N)/N at N = {n_v} (the line's, per seed) {} against µ(v = {}) of the µ(v) sweep on the same seed: Δ = {ds}{}",
                    signed_pm(&at, 4).0,
                    pl.v,
                    z.map_or(String::new(), |z| format!(" ({z:.1} se, {} seeds)", d.n))
                ),
                z.is_some_and(|z| z <= 3.0),
            )
        }
        (Err(why), _) | (_, Err(why)) => (format!("no comparison: {why}"), false),
    };
    r.check(
        "studies.load",
        &format!("Amontons in the rigid limit (configs/sweep-load.toml with {}, 4 loads × {LOAD_SEEDS} seeds): the line F = µ N + F0 through the headline µ × N per seed, F0 vs 0 (no adhesion, contact angles fixed)", LOAD_RIGID.join(", ")),
        format!("complete: {rigid_complete}; {rigid_text}"),
        "|mean F0| ≤ 3 se over seeds",
        rigid_complete && rigid_pass,
    );
    r.check(
        "studies.load.mu",
        "the load sweep's µ at the µ(v) sweep's load vs the µ(v) sweep's headline µ at the same v, paired by seed",
        format!("complete: {complete}; {mu_text}"),
        "|mean Δ| ≤ 3 se over seeds",
        complete && mu_pass,
    );
    let rows = |j: &serde_json::Value| {
        point_rows(j, |g, _, p| {
            (
                format!("{g:.3}"),
                format!(
                    "{:.1} | {:.3}",
                    num(p, &["normal_load"]),
                    num(p, &["contact_fraction", "mean"])
                ),
            )
        })
    };
    let head = "| g [l0/t0²] | µ ± se | µ_d ± se | ε [l0] | N | A_r |\n|---|---|---|---|---|---|";
    let _ = write!(
        r.md,
        "### µ against load\n\nAmontons' law, F = µ N, is expected where the contacts keep their shape under load. `studies.load` runs `configs/sweep-load.toml` in that limit ({}), 4 loads, {LOAD_SEEDS} base seeds; per seed, the line F = µ N + F0 through the headline µ × N of its four loads; over the seeds: {rigid_text}.\n\n{head}\n{}\n![friction and A_r against load, rigid limit](figures/sweep_load_rigid.png)\n\nThe shipped sweep as it is (k1 = {}, v = {}), an elastic slider whose bottom row conforms to the base as the load grows (A_r rises), is not Amontonian, and no check expects it to be: {elastic_text} (the sweep's own fit, sweep.json: µ = {:.4} ± {:.4}, F0 = {:.3} ± {:.3}). `studies.load.mu`: {mu_text}.\n\n{head}\n{}\n![friction and A_r against load](figures/sweep_load.png)\n\n",
        LOAD_RIGID.join(", "),
        rows(&jr),
        pl.k1,
        pl.v,
        num(&jl, &["fits", "amontons", "friction", "slope"]),
        num(&jl, &["fits", "amontons", "friction", "slope_se"]),
        num(&jl, &["fits", "amontons", "friction", "intercept"]),
        num(&jl, &["fits", "amontons", "friction", "intercept_se"]),
        rows(&jl),
    );
    Ok(())
}

/// The resolution study's check and section.
fn studies_resolution(r: &mut Report) -> Result<()> {
    let (j, runs) = sweep(r, SWEEP_RESOLUTION, "sweep_mu_l0", &[], "mu_l0")?;
    let complete = j["complete"].as_bool().unwrap_or(false);
    let change = num(&j, &["fits", "convergence", "relative_change"]);
    let (obtained, pass) = match gauge_against_energy(&runs) {
        Ok((z, at)) => (
            format!(
                "complete: {complete}; largest |µ − µ_dissipation| {z:.2} combined se (the {at} slider), over {} runs",
                runs.len()
            ),
            complete && z <= 2.0,
        ),
        Err(why) => (format!("complete: {complete}; {why}"), false),
    };
    r.check(
        "studies.resolution",
        "µ against l0 (configs/sweep-resolution.toml, 3 l0 × 2 seeds): per run the headline µ (the force gauge) vs the dissipation rate over N v (energy)",
        obtained.clone(),
        "every run |Δ| ≤ 2 √(se₁² + se₂²) (blocking errors)",
        pass,
    );
    let mut per_run = String::new();
    for run in &runs {
        let cell = |key: &str| {
            let m = &run["results"][key];
            let (x, e) = (m["mean"].as_f64(), m["sem"].as_f64());
            (
                x.map_or("–".to_string(), |x| {
                    format!(
                        "{x:.4} ± {}",
                        e.map_or("–".to_string(), |e| format!("{e:.4}"))
                    )
                }),
                x.zip(e),
            )
        };
        let ((a, ma), (b, mb)) = (cell("mu"), cell("mu_dissipation"));
        let z = ma.zip(mb).map_or("–".to_string(), |((x, e), (y, f))| {
            format!("{:.2}", (x - y).abs() / (e * e + f * f).sqrt())
        });
        let _ = writeln!(
            per_run,
            "| {} × {} | {} | {a} | {b} | {z} |",
            run["params"]["nx"].as_u64().unwrap_or(0),
            run["params"]["ny"].as_u64().unwrap_or(0),
            run["params"]["base"]["seed"].as_u64().unwrap_or(0),
        );
    }
    let table = point_rows(&j, |l0, eps, p| {
        // resolution.l0 is in metres; ε in each point's own l0.
        let l0_mm = 1e3 * l0;
        (
            format!("{l0_mm}"),
            format!(
                "{:.3} | {:.4} ± {:.4}",
                eps * l0_mm,
                num(p, &["mu_load", "mean"]),
                num(p, &["mu_load", "sem"])
            ),
        )
    });
    let _ = write!(
        r.md,
        "### µ against l0\n\n`configs/sweep-resolution.toml` (a 16 mm × 4 mm slider at l0 = 1, 0.5 and 0.25 mm, 2 seeds): the headline µ changes by {:.1} % between the two finest l0 (sweep.json's convergence, relative to the finest). A finer l0 (and more seeds) needs a GPU or a night. The check (`studies.resolution`): each run's headline µ against its dissipation rate over N v, the energy route to the same number ({obtained}). The base's own force −F_x^base/N, its time mean from the impulses as µ's, is shown beside them.\n\n| l0 [mm] | µ ± se | µ_d ± se | ε [l0] | ε [mm] | µ_load ± se |\n|---|---|---|---|---|---|\n{table}\nPer run (blocking errors):\n\n| slider | seed | µ ± se | µ_dissipation ± se | \\|Δ\\| / combined se |\n|---|---|---|---|---|\n{per_run}\n![µ_d against l0](figures/sweep_mu_l0.png)\n\n",
        100.0 * change
    );
    Ok(())
}
