//! From a [`Config`] to the non-dimensional [`Params`] the steppers run with:
//! unit conversion (MODEL §3), derived stiffnesses and damping (MODEL §2), the
//! stability limit of the time step (MODEL §5), the run length and the base
//! length it needs (MODEL §1), and validation of every value.

use super::piston::{Hold, Protocol, VelocityStep};
use super::{
    defaults, fnv1a64, AgeingClock, Config, ContactRows, Distribution, Driver, MaterialCfg,
    PistonSchedule, Scheme, SlideHoldSlideCfg, TopographyCfg, UnitSystem, VelocityStepsCfg,
};
use crate::error::{Error, Result};
use serde::{Deserialize, Deserializer, Serialize};
use std::path::Path;

/// Physical scales of the reduced units (MODEL §3). Present when the config
/// was given in SI units.
#[derive(Debug, Clone, Copy, Serialize, PartialEq, Deserialize)]
pub struct Scales {
    /// Young's modulus [Pa].
    pub e: f64,
    /// Density [kg/m³].
    pub rho: f64,
    /// Length unit = sphere diameter [m].
    pub l0: f64,
    /// Time unit [s].
    pub t0: f64,
    /// Mass unit = sphere mass π ρ l0³ / 6 [kg].
    pub m0: f64,
}

impl Scales {
    pub fn length(&self) -> f64 {
        self.l0
    }
    pub fn time(&self) -> f64 {
        self.t0
    }
    pub fn velocity(&self) -> f64 {
        self.l0 / self.t0
    }
    pub fn acceleration(&self) -> f64 {
        self.l0 / (self.t0 * self.t0)
    }
    pub fn force(&self) -> f64 {
        self.m0 * self.l0 / (self.t0 * self.t0)
    }
    pub fn stiffness(&self) -> f64 {
        self.m0 / (self.t0 * self.t0)
    }
    pub fn damping(&self) -> f64 {
        self.m0 / self.t0
    }
    pub fn energy(&self) -> f64 {
        self.force() * self.l0
    }
}

/// Base heights, in l0, resolved from the config.
#[derive(Debug, Clone, Serialize, PartialEq, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum TopographyParams {
    Flat,
    Sine {
        amplitude: f64,
        wavelength: f64,
    },
    Random {
        rms: f64,
        distribution: Distribution,
    },
    SelfAffine {
        rms: f64,
        hurst: f64,
        min_wavelength: f64,
    },
    /// Heights already read from the file, in l0, and a digest of them
    /// (so that a changed file changes [`Params::fingerprint`]).
    File {
        path: String,
        #[serde(skip)]
        heights: Vec<f64>,
        digest: String,
    },
}

/// The base chain: sphere j (j_min ≤ j < j_min + length) sits near x = j l0.
#[derive(Debug, Clone, Serialize, PartialEq, Deserialize)]
pub struct BaseParams {
    pub jitter: f64,
    pub seed: u64,
    /// Index of the first base sphere (the base starts behind the slider).
    pub j_min: i64,
    /// Number of base spheres.
    pub length: u32,
    pub topography: TopographyParams,
}

/// Adhesion in reduced units (MODEL §7).
#[derive(Debug, Clone, Copy, Serialize, PartialEq, Deserialize)]
pub struct AdhesionParams {
    /// Break length δ_b0 [l0].
    pub break_length: f64,
    /// Ageing δ_b(τ) = δ_b0 (1 + β ln(1 + τ/τ_c)); β = 0 for none.
    pub beta: f64,
    pub tau_c: f64,
    /// Junctions a sphere may hold at once.
    pub slots: u32,
    /// Which time ages a junction (MODEL §7).
    #[serde(default)]
    pub ageing_clock: AgeingClock,
}

/// The attached load point (MODEL §2 [ext]): a spring of total stiffness
/// K from the prescribed position x_p + x_p0 to the spheres of rows
/// `rows[0]` ≤ r < `rows[1]` of the trailing column, k_p = K / their count
/// each, pulling as well as pushing.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub struct LoadPoint {
    pub stiffness: f64,
    pub rows: [u32; 2],
}

/// The direct effect (MODEL §7 [ext]): the tangential force of a sphere's
/// base contacts times s(v) = 1 + α ln(1 + |v_x|/v_ref).
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub struct DirectParams {
    pub alpha: f64,
    pub v_ref: f64,
}

impl BaseParams {
    /// One past the index of the last base sphere.
    pub fn j_end(&self) -> i64 {
        self.j_min + self.length as i64
    }
}

/// Every number a run needs, non-dimensional (length l0, mass m0, time t0).
#[derive(Debug, Clone, Serialize, PartialEq, Deserialize)]
pub struct Params {
    /// Columns X and rows Y.
    pub nx: u32,
    pub ny: u32,
    /// Lattice springs (MODEL §2): k1 nearest, k2 = k1/2 diagonal.
    pub k1: f64,
    pub k2: f64,
    /// Damping fraction q and pair damping η = 2 q √k (m = 1).
    pub q: f64,
    pub eta1: f64,
    pub eta2: f64,
    /// Junction and piston springs (k_p: each attached sphere's share of K
    /// with an attached load point).
    pub k_sb: f64,
    pub k_p: f64,
    /// The attached load point (MODEL §2 [ext]); absent for the thesis's
    /// push-only piston.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub load_point: Option<LoadPoint>,
    /// The direct effect (MODEL §7 [ext]); absent without it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub direct: Option<DirectParams>,
    pub contact_rows: ContactRows,
    /// Gravity (negative) and total extra top load (positive = pressing down).
    pub g: f64,
    pub top_force: f64,
    /// Total normal load N = −X Y g + top_force (MODEL §2).
    pub normal_load: f64,
    /// Piston schedule (MODEL §4): x_p(t) = x_init + a_p t²/2 … then v.
    pub v: f64,
    pub t_a: f64,
    /// v / t_a; infinite (JSON null) for t_a = 0.
    #[serde(deserialize_with = "null_is_infinite")]
    pub a_p: f64,
    pub x_p_init: f64,
    /// Range of the piston spring x_p0 = l0.
    pub x_p0: f64,
    pub scheme: Scheme,
    pub dt: f64,
    /// Stability limit of dt for these stiffnesses and this scheme.
    pub dt_max: f64,
    /// ω_max and γ_max used for the limit.
    pub omega_max: f64,
    pub gamma_max: f64,
    pub steps: u64,
    pub total_time: f64,
    /// Piston travel over the run.
    pub travel: f64,
    pub settle_distance: f64,
    /// Time at which data collection starts: t_a + settle_distance / v.
    pub collect_from: f64,
    pub window: f64,
    pub sample_every: u32,
    pub trajectory_every: u64,
    pub base: BaseParams,
    /// Junction adhesion and ageing (MODEL §7); absent without it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub adhesion: Option<AdhesionParams>,
    /// The slider's shift along x against the base [l0] (`slider.offset`
    /// [ext]), the piston's start shifted with it; absent: 0, starting one
    /// diameter above the highest base sphere (MODEL §1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub offset: Option<f64>,
    /// The piston protocol after the ramp (MODEL §4 [ext]); absent for the
    /// ramp and constant velocity alone.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub protocol: Option<Protocol>,
    /// Present when the config was in SI units.
    pub scales: Option<Scales>,
    /// Things that are allowed but probably not what the user wants.
    pub warnings: Vec<String>,
}

/// A number written as JSON null because it was infinite.
fn null_is_infinite<'de, D: Deserializer<'de>>(d: D) -> std::result::Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::INFINITY))
}

/// The loading system against the block (MODEL §2 [ext]): the driver's
/// total stiffness K and the slider's mass M, the block-on-spring period
/// 2π √(M/K), and the slider's first elastic mode.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub struct Loading {
    /// "push" or "attached".
    pub driver: super::Driver,
    /// K [m0/t0²]: the attached spring's, or for the push-only piston
    /// slider.y × k_p, its stiffness while it touches the whole trailing
    /// column.
    pub stiffness: f64,
    /// M = X Y m [m0].
    pub mass: f64,
    /// 2π √(M/K) [t0].
    pub block_period: f64,
    /// The slider's lowest longitudinal mode, free at both ends:
    /// T = 2 X l0 / c, c = √(E/ρ) = √(4 k1 / 3m) the speed of a long
    /// wave in the sheet (plane stress, MODEL §2) [t0].
    pub first_mode_period: f64,
}

impl Params {
    /// The loading system (MODEL §2 [ext]).
    pub fn loading(&self) -> Loading {
        let (driver, stiffness) = match self.load_point {
            Some(l) => (super::Driver::Attached, l.stiffness),
            None => (super::Driver::Push, self.ny as f64 * self.k_p),
        };
        let mass = self.n_particles() as f64;
        let c_bar = (4.0 * self.k1 / 3.0).sqrt();
        Loading {
            driver,
            stiffness,
            mass,
            block_period: std::f64::consts::TAU * (mass / stiffness).sqrt(),
            first_mode_period: 2.0 * self.nx as f64 / c_bar,
        }
    }

    pub fn n_particles(&self) -> u64 {
        self.nx as u64 * self.ny as u64
    }
    pub fn particle_steps(&self) -> u64 {
        self.n_particles() * self.steps
    }
    /// A digest of every resolved number a run depends on (the warnings
    /// aside): equal fingerprints mean the same system and schedule. Sweeps
    /// record it per run to resume and merge only runs of the same config.
    pub fn fingerprint(&self) -> String {
        let mut v = serde_json::to_value(self).unwrap_or_default();
        if let Some(o) = v.as_object_mut() {
            o.remove("warnings");
        }
        format!("{:016x}", fnv1a64(v.to_string().as_bytes()))
    }

    /// Wall time of the run on one core of the f64 CPU reference, at
    /// [`REFERENCE_RATE`].
    pub fn reference_seconds(&self) -> f64 {
        self.particle_steps() as f64 / REFERENCE_RATE
    }

    /// Longitudinal sound speed of the lattice along x, √((k1 + k2)/m) l0
    /// (the x-bond and the two diagonals' projections, m = 1).
    pub fn sound_speed(&self) -> f64 {
        (self.k1 + self.k2).sqrt()
    }
}

/// Particle-steps per second of the f64 CPU reference on one core, as
/// measured on the build machine (BENCHMARKS.md: 4.3–4.5 × 10⁷); used for
/// wall-time estimates before a run.
pub const REFERENCE_RATE: f64 = 4.0e7;

/// "3.2 s", "5.0 min", "2.1 h", "76 days".
pub fn human_duration(secs: f64) -> String {
    if secs < 60.0 {
        format!("{secs:.1} s")
    } else if secs < 3600.0 {
        format!("{:.1} min", secs / 60.0)
    } else if secs < 86_400.0 {
        format!("{:.1} h", secs / 3600.0)
    } else if secs < 86_400.0 * 365.0 * 10.0 {
        format!("{:.0} days", secs / 86_400.0)
    } else {
        format!("{:.2e} years", secs / (86_400.0 * 365.25))
    }
}

struct Conv {
    units: UnitSystem,
    scales: Option<Scales>,
}

impl Conv {
    fn si(&self) -> bool {
        self.units == UnitSystem::Si
    }
    /// Converts an optional dimensional value; `default` (reduced units) is
    /// allowed only in reduced units.
    fn get(
        &self,
        key: &str,
        v: Option<f64>,
        default: Option<f64>,
        scale: fn(&Scales) -> f64,
    ) -> Result<Option<f64>> {
        match v {
            Some(x) => {
                if !x.is_finite() {
                    return Err(Error::config(key, x, "a finite number", "not finite"));
                }
                Ok(Some(match &self.scales {
                    Some(s) => x / scale(s),
                    None => x,
                }))
            }
            None if self.si() => Ok(None),
            None => Ok(default),
        }
    }

    /// [`Conv::get`] of a value a run cannot do without: `v`, or `default`
    /// in reduced units; missing in SI units is an error.
    fn need(
        &self,
        key: &str,
        v: Option<f64>,
        default: f64,
        scale: fn(&Scales) -> f64,
    ) -> Result<f64> {
        require(key, self.get(key, v, Some(default), scale)?, self)
    }
}

fn require(key: &str, v: Option<f64>, conv: &Conv) -> Result<f64> {
    v.ok_or_else(|| {
        Error::config(
            key,
            "(missing)",
            "a value in SI units",
            if conv.si() {
                "required when units = \"si\" (reduced-unit defaults do not apply)"
            } else {
                "required"
            },
        )
    })
}

/// Neither of two keys given in SI units, where the reduced-unit default
/// does not apply: the error names `key`, the one the message prefers.
fn si_needs(key: &str, other: &str, allowed: &str) -> Error {
    Error::config(
        key,
        "(missing)",
        allowed,
        format!("units = \"si\" needs {key} or {other}"),
    )
}

fn check_range(key: &str, v: f64, lo: f64, hi: f64, lo_open: bool, why: &str) -> Result<()> {
    let ok_lo = if lo_open { v > lo } else { v >= lo };
    if !(v.is_finite() && ok_lo && v <= hi) {
        let why = if v.is_infinite() {
            format!("{why}, and finite")
        } else {
            why.to_string()
        };
        return Err(Error::config(key, v, interval(lo, hi, lo_open), why));
    }
    Ok(())
}

/// The values [`check_range`] accepts, written as an interval: finite
/// values only, so an infinite end is open ("(0, ∞)", never "(0, ∞]").
fn interval(lo: f64, hi: f64, lo_open: bool) -> String {
    let end = |x: f64| match x {
        f64::INFINITY => "∞".to_string(),
        f64::NEG_INFINITY => "−∞".to_string(),
        x => x.to_string(),
    };
    format!(
        "{}{}, {}{}",
        if lo_open || lo.is_infinite() {
            "("
        } else {
            "["
        },
        end(lo),
        end(hi),
        if hi.is_infinite() { ")" } else { "]" }
    )
}

fn one_of(
    key_a: &str,
    a: Option<f64>,
    key_b: &str,
    b: Option<f64>,
) -> Result<(Option<f64>, Option<f64>)> {
    if a.is_some() && b.is_some() {
        return Err(Error::config(
            format!("{key_a} / {key_b}"),
            format!("{} and {}", a.unwrap_or_default(), b.unwrap_or_default()),
            "exactly one of the two",
            "both are given; remove one",
        ));
    }
    Ok((a, b))
}

fn material(m: &MaterialCfg, units: UnitSystem) -> Result<(f64, Option<Scales>)> {
    match units {
        UnitSystem::Reduced => {
            for (key, v) in [
                ("material.e", m.e),
                ("material.rho", m.rho),
                ("material.l0", m.l0),
                ("material.t0", m.t0),
            ] {
                if let Some(v) = v {
                    return Err(Error::config(
                        key,
                        v,
                        "absent with units = \"reduced\"",
                        "physical material values need units = \"si\" (then give e, rho, l0, t0 and no k1)",
                    ));
                }
            }
            let k1 = m.k1.ok_or_else(|| {
                Error::config(
                    "material.k1",
                    "(missing)",
                    "(0, ∞)",
                    "reduced units need the stiffness k1 (or set units = \"si\" and give e, rho, l0, t0)",
                )
            })?;
            positive("material.k1", k1, "the lattice stiffness must be positive")?;
            Ok((k1, None))
        }
        UnitSystem::Si => {
            if let Some(k1) = m.k1 {
                return Err(Error::config(
                    "material.k1",
                    k1,
                    "absent with units = \"si\"",
                    "in SI units k1 follows from E: k1 = 3 E l0 / 4; remove k1",
                ));
            }
            let get = |key: &str, v: Option<f64>| -> Result<f64> {
                let v = v.ok_or_else(|| {
                    Error::config(
                        key,
                        "(missing)",
                        "(0, ∞)",
                        "units = \"si\" needs e [Pa], rho [kg/m³], l0 [m] and t0 [s]",
                    )
                })?;
                positive(key, v, "must be positive")?;
                Ok(v)
            };
            let e = get("material.e", m.e)?;
            let rho = get("material.rho", m.rho)?;
            let l0 = get("material.l0", m.l0)?;
            let t0 = get("material.t0", m.t0)?;
            let m0 = std::f64::consts::PI * rho * l0.powi(3) / 6.0;
            let scales = Scales { e, rho, l0, t0, m0 };
            // MODEL §2–3: k1 = (3/4) E l0, k1' = k1 t0² / m0 = (9/(2π)) E t0² / (ρ l0²).
            let k1 = 0.75 * e * l0 / scales.stiffness();
            Ok((k1, Some(scales)))
        }
    }
}

/// Stability limit of the time step (MODEL §5). ω_max² = 4 k1 + 4 k2 +
/// n_c k_sb + k_p is the zone-boundary mode of the lattice (neighbouring columns moving
/// against each other) plus the springs a bottom sphere can have on top of it;
/// γ_max = 4 η1 + 8 η2 the damping rate of that mode. For the explicit schemes
/// a mode with rate γ is stable while ω² dt² + 2 γ dt < 4; euler-trapezoid in
/// addition grows energy unless dt ≤ 2 γ / ω² (its determinant is
/// 1 − γ dt + ω² dt² / 2), which damped lattice modes satisfy at the same
/// ratio.
fn stability(p: &Params) -> (f64, f64, f64) {
    let mut n_c = match p.contact_rows {
        ContactRows::Bottom => 2.0,
        ContactRows::All => 3.0,
    };
    // A sphere may hold as many stretched or compressed junctions as it
    // has slots (MODEL §7).
    if let Some(a) = &p.adhesion {
        n_c = f64::max(n_c, a.slots as f64);
    }
    let w2 = 4.0 * p.k1 + 4.0 * p.k2 + n_c * p.k_sb + p.k_p;
    let gamma = 4.0 * p.eta1 + 8.0 * p.eta2;
    let crit = (-gamma + (gamma * gamma + 4.0 * w2).sqrt()) / w2;
    let dt_max = match p.scheme {
        Scheme::VelocityVerlet => crit,
        Scheme::EulerTrapezoid if gamma > 0.0 => crit.min(2.0 * gamma / w2),
        Scheme::EulerTrapezoid => crit,
    };
    (dt_max, w2.sqrt(), gamma)
}

/// `v` > 0 and finite, or an error naming `key`.
fn positive(key: &str, v: f64, why: &str) -> Result<()> {
    check_range(key, v, 0.0, f64::INFINITY, true, why)
}

/// `v` ≥ 0 and finite, or an error naming `key`.
fn non_negative(key: &str, v: f64, why: &str) -> Result<()> {
    check_range(key, v, 0.0, f64::INFINITY, false, why)
}

/// Validates a config and derives the reduced parameter set, one config
/// section after another. `config_dir` is where relative file paths
/// (topography files) are looked up.
pub fn resolve(cfg: &Config, config_dir: Option<&Path>) -> Result<Params> {
    let mut w = Vec::new();
    let (nx, ny) = slider(cfg)?;
    let (k1, scales) = material(&cfg.material, cfg.units)?;
    let conv = Conv {
        units: cfg.units,
        scales,
    };
    let mut p = lattice(cfg, (nx, ny), k1, scales)?;
    springs(cfg, &conv, &mut p, &mut w)?;
    piston(cfg, &conv, &mut p, &mut w)?;
    p.protocol = protocol(cfg, &conv, &p, &mut w)?;
    load(cfg, &conv, &mut p)?;
    let j = p.base.jitter;
    if !(j.is_finite() && (0.0..0.5).contains(&j)) {
        return Err(Error::config(
            "base.jitter",
            j,
            "[0, 0.5)",
            "base spheres would overlap or swap order",
        ));
    }
    p.base.topography = topography(&cfg.base.topography, &conv, config_dir, &mut w)?;
    p.adhesion = adhesion(cfg, &conv, p.k_sb)?;
    p.offset = conv.get("slider.offset", cfg.slider.offset, None, Scales::length)?;
    if let Some(o) = p.offset {
        if !(0.0..1.0).contains(&o) {
            return Err(Error::config(
                "slider.offset",
                o,
                "[0, 1) l0",
                "a shift by whole diameters is another stretch of the same base: give the fraction of l0 (0.5: the bottom row starts in the gaps of an aligned base)",
            ));
        }
        // The piston keeps its place against the trailing edge (MODEL §1).
        p.x_p_init += o;
    }
    time_step(cfg, &conv, &mut p, &mut w)?;
    run_length(cfg, &conv, &mut p, &mut w)?;
    if let Some(a) = p.adhesion {
        // The oldest a junction can get is the run (MODEL §7).
        let d = a.break_length * (1.0 + a.beta * (p.total_time / a.tau_c).ln_1p());
        if d > 0.25 {
            w.push(format!(
                "a junction as old as the run would hold until stretched by δ_b = {d:.3} l0 (adhesion.break_length {} × ageing): junctions that long are bonds, not contacts, and their breaks release k_sb δ_b²/2 = {:.3e} each; lower adhesion.beta or raise adhesion.tau_c",
                a.break_length,
                0.5 * p.k_sb * d * d
            ));
        }
    }
    sampling(cfg, &conv, &mut p)?;
    base_length(cfg, &mut p)?;
    let secs = p.reference_seconds();
    if secs > 86_400.0 {
        w.push(format!(
            "{:.3e} particle-steps: about {} on one core of the CPU reference at its typical {REFERENCE_RATE:.0e} particle-steps/s (`check` times this machine); a GPU is faster for large sliders (`slidefric-gpu bench`), or shorten the run",
            p.particle_steps() as f64,
            human_duration(secs)
        ));
    }
    p.warnings = w;
    Ok(p)
}

/// `[slider]`: X and Y.
fn slider(cfg: &Config) -> Result<(u32, u32)> {
    let (nx, ny) = (cfg.slider.x, cfg.slider.y);
    for (key, n, what) in [("slider.x", nx, "column"), ("slider.y", ny, "row")] {
        if n < 1 {
            return Err(Error::config(
                key,
                n,
                "[1, 16777216]",
                format!("the slider needs at least one {what}"),
            ));
        }
    }
    if nx > 1 << 24 || ny > 1 << 24 || (nx as u64) * (ny as u64) > 1 << 28 {
        return Err(Error::config(
            "slider.x × slider.y",
            format!("{nx} × {ny}"),
            "at most 2^24 per side and 2^28 spheres",
            "too large for f32 lattice indices and one device buffer",
        ));
    }
    Ok((nx, ny))
}

/// `material.q` and the lattice's springs and damping (MODEL §2), in a
/// parameter set whose other fields the later sections fill.
fn lattice(cfg: &Config, (nx, ny): (u32, u32), k1: f64, scales: Option<Scales>) -> Result<Params> {
    let q = cfg.material.q.unwrap_or(defaults::Q);
    check_range(
        "material.q",
        q,
        0.0,
        10.0,
        false,
        "fraction of critical damping",
    )?;
    let k2 = 0.5 * k1;
    // MODEL §2: η_ij = q · 2 √(k_ij m), m = 1.
    let (eta1, eta2) = (2.0 * q * k1.sqrt(), 2.0 * q * k2.sqrt());
    let base = BaseParams {
        jitter: cfg.base.jitter.unwrap_or(defaults::JITTER),
        seed: cfg.base.seed.unwrap_or(defaults::SEED),
        j_min: -8,
        length: 0,
        topography: TopographyParams::Flat,
    };
    Ok(Params {
        nx,
        ny,
        k1,
        k2,
        q,
        eta1,
        eta2,
        k_sb: 0.0,
        k_p: 0.0,
        load_point: None,
        direct: None,
        contact_rows: cfg.contact.rows,
        g: 0.0,
        top_force: 0.0,
        normal_load: 0.0,
        v: 0.0,
        t_a: 0.0,
        a_p: 0.0,
        x_p_init: -1.0,
        x_p0: 1.0,
        scheme: cfg.integrator.scheme,
        dt: 0.0,
        dt_max: 0.0,
        omega_max: 0.0,
        gamma_max: 0.0,
        steps: 0,
        total_time: 0.0,
        travel: 0.0,
        settle_distance: 0.0,
        collect_from: 0.0,
        window: 0.0,
        sample_every: 1,
        trajectory_every: 0,
        base,
        adhesion: None,
        offset: None,
        protocol: None,
        scales,
        warnings: Vec::new(),
    })
}

/// A spring given absolutely (`key_abs`, [m0/t0² | N/m]) or as a multiple
/// of k1 (`key_rel`), else `default_rel` × k1.
fn stiffness(
    conv: &Conv,
    k1: f64,
    (key_abs, abs): (&str, Option<f64>),
    (key_rel, rel): (&str, Option<f64>),
    default_rel: f64,
) -> Result<f64> {
    let (abs, rel) = one_of(key_abs, abs, key_rel, rel)?;
    let why = "a spring stiffness must be positive";
    Ok(
        match (conv.get(key_abs, abs, None, Scales::stiffness)?, rel) {
            (Some(k), _) => {
                positive(key_abs, k, why)?;
                k
            }
            (None, Some(r)) => {
                positive(key_rel, r, why)?;
                r * k1
            }
            (None, None) => default_rel * k1,
        },
    )
}

/// `[contact]` and the piston spring: k_sb, k_p (MODEL §2).
fn springs(cfg: &Config, conv: &Conv, p: &mut Params, w: &mut Vec<String>) -> Result<()> {
    let c = &cfg.contact;
    p.k_sb = stiffness(
        conv,
        p.k1,
        ("contact.k_sb", c.k_sb),
        ("contact.k_sb_over_k1", c.k_sb_over_k1),
        defaults::K_SB_OVER_K1,
    )?;
    p.direct = direct(cfg, conv)?;
    let pc = &cfg.piston;
    if pc.driver.unwrap_or_default() == Driver::Attached {
        return load_point(cfg, conv, p);
    }
    refuse_given(
        &[
            ("piston.stiffness", pc.stiffness.is_some()),
            ("piston.stiffness_over_k1", pc.stiffness_over_k1.is_some()),
            ("piston.attach_rows", pc.attach_rows.is_some()),
        ],
        "only with piston.driver = \"attached\"",
        "it sets the attached load point; add piston.driver = \"attached\", or give the push-only piston's piston.k_p",
    )?;
    p.k_p = stiffness(
        conv,
        p.k1,
        ("piston.k_p", pc.k_p),
        ("piston.k_p_over_k1", pc.k_p_over_k1),
        defaults::K_P_OVER_K1,
    )?;
    if p.k_p > 0.5 * p.k1 {
        w.push(format!(
            "piston.k_p = {:.3} k1 is not soft (MODEL §2 wants k_p ≪ k1): the piston will dictate the slider's motion",
            p.k_p / p.k1
        ));
    }
    Ok(())
}

/// The first of `keys` that is given (key, given), refused as allowed
/// only `allowed`, with the fix `why`.
fn refuse_given(keys: &[(&str, bool)], allowed: &str, why: &str) -> Result<()> {
    match keys.iter().find(|(_, given)| *given) {
        Some((key, _)) => Err(Error::config(*key, "(given)", allowed, why)),
        None => Ok(()),
    }
}

/// `piston.driver = "attached"` (MODEL §2 [ext]): K given, over the rows
/// of the trailing column it holds; k_p = K / their count.
fn load_point(cfg: &Config, conv: &Conv, p: &mut Params) -> Result<()> {
    let pc = &cfg.piston;
    refuse_given(
        &[
            ("piston.k_p", pc.k_p.is_some()),
            ("piston.k_p_over_k1", pc.k_p_over_k1.is_some()),
        ],
        "only with piston.driver = \"push\"",
        "the attached load point's spring is piston.stiffness (its total K) or piston.stiffness_over_k1",
    )?;
    if pc.stiffness.is_none() && pc.stiffness_over_k1.is_none() {
        return Err(Error::config(
            "piston.stiffness",
            "(missing)",
            "(0, ∞) [m0/t0² | N/m], or piston.stiffness_over_k1",
            "an attached load point needs its total stiffness K",
        ));
    }
    let k = stiffness(
        conv,
        p.k1,
        ("piston.stiffness", pc.stiffness),
        ("piston.stiffness_over_k1", pc.stiffness_over_k1),
        0.0,
    )?;
    let [first, last] = pc.attach_rows.unwrap_or([0, p.ny - 1]);
    if first > last || last >= p.ny {
        return Err(Error::config(
            "piston.attach_rows",
            format!("[{first}, {last}]"),
            format!("[first, last] with 0 ≤ first ≤ last ≤ {}", p.ny - 1),
            "rows of the trailing column, 0 the bottom one",
        ));
    }
    p.k_p = k / (last + 1 - first) as f64;
    p.load_point = Some(LoadPoint {
        stiffness: k,
        rows: [first, last + 1],
    });
    Ok(())
}

/// `contact.alpha`, `contact.v_ref`: the direct effect (MODEL §7 [ext]).
fn direct(cfg: &Config, conv: &Conv) -> Result<Option<DirectParams>> {
    let c = &cfg.contact;
    let alpha = c.alpha.unwrap_or(0.0);
    non_negative(
        "contact.alpha",
        alpha,
        "a junction's strength rises with its slip rate (α ≥ 0); 0 for none",
    )?;
    let v_ref = conv.get("contact.v_ref", c.v_ref, None, Scales::velocity)?;
    match (alpha > 0.0, v_ref) {
        (false, None) => Ok(None),
        (false, Some(v)) => Err(Error::config(
            "contact.v_ref",
            v,
            "only with contact.alpha > 0",
            "v_ref is the direct effect's velocity scale; give contact.alpha too, or leave v_ref out",
        )),
        (true, None) => Err(Error::config(
            "contact.v_ref",
            "(missing)",
            "(0, ∞) [l0/t0 | m/s]",
            "the direct effect s(v) = 1 + α ln(1 + |v|/v_ref) needs its velocity scale",
        )),
        (true, Some(v_ref)) => {
            positive("contact.v_ref", v_ref, "a velocity scale is positive")?;
            Ok(Some(DirectParams { alpha, v_ref }))
        }
    }
}

/// `[piston]`: v, t_a (or a_p) (MODEL §4), against the sound speed.
fn piston(cfg: &Config, conv: &Conv, p: &mut Params, w: &mut Vec<String>) -> Result<()> {
    let pc = &cfg.piston;
    let v = conv.need("piston.v", pc.v, defaults::V, Scales::velocity)?;
    positive("piston.v", v, "the piston must move forward")?;
    let (t_a_cfg, a_p_cfg) = one_of("piston.t_a", pc.t_a, "piston.a_p", pc.a_p)?;
    let t_a = match (
        conv.get("piston.t_a", t_a_cfg, None, Scales::time)?,
        conv.get("piston.a_p", a_p_cfg, None, Scales::acceleration)?,
    ) {
        (Some(t), _) => {
            non_negative("piston.t_a", t, "an acceleration time cannot be negative")?;
            t
        }
        (None, Some(a)) => {
            positive("piston.a_p", a, "the piston must accelerate forward")?;
            v / a
        }
        (None, None) if conv.si() => return Err(si_needs("piston.t_a", "piston.a_p", "[0, ∞) s")),
        (None, None) => defaults::T_A,
    };
    (p.v, p.t_a) = (v, t_a);
    p.a_p = if t_a > 0.0 { v / t_a } else { f64::INFINITY };
    let c_sound = p.sound_speed();
    if v >= c_sound {
        w.push(format!(
            "piston.v = {v:.4} l0/t0 outruns the lattice's sound speed √((k1 + k2)/m) = {c_sound:.4} l0/t0: the slider is crushed against the piston before a stress wave crosses it, and ε, µ(t) and µ_d mean nothing; lower piston.v or raise the stiffness"
        ));
    } else if v >= 0.1 * c_sound {
        w.push(format!(
            "piston.v = {v:.4} l0/t0 is {:.0} % of the lattice's sound speed ({c_sound:.4} l0/t0): expect compression waves, not quasi-static sliding",
            100.0 * v / c_sound
        ));
    }
    Ok(())
}

/// `[load]`: g (or N) and the top load (MODEL §2): N = −m X Y g + F_app.
fn load(cfg: &Config, conv: &Conv, p: &mut Params) -> Result<()> {
    let n_spheres = p.nx as f64 * p.ny as f64;
    let (g_cfg, n_cfg) = one_of("load.g", cfg.load.g, "load.n", cfg.load.n)?;
    let g = match (
        conv.get("load.g", g_cfg, None, Scales::acceleration)?,
        conv.get("load.n", n_cfg, None, Scales::force)?,
    ) {
        (Some(g), _) => {
            // conv.get has refused a non-finite g.
            if g > 0.0 {
                return Err(Error::config(
                    "load.g",
                    cfg.load.g.unwrap_or(g),
                    "(−∞, 0]",
                    "gravity points down (g ≤ 0); for a heavier load give a more negative g",
                ));
            }
            g
        }
        (None, Some(n)) => {
            positive("load.n", n, "a normal load must press the slider down")?;
            -n / n_spheres
        }
        (None, None) if conv.si() => return Err(si_needs("load.g", "load.n", "(−∞, 0] m/s²")),
        (None, None) => defaults::G,
    };
    let top_force = conv
        .get(
            "load.top_force",
            cfg.load.top_force,
            Some(defaults::TOP_FORCE),
            Scales::force,
        )?
        .unwrap_or(defaults::TOP_FORCE);
    non_negative(
        "load.top_force",
        top_force,
        "the top load presses down (≥ 0)",
    )?;
    let normal_load = -n_spheres * g + top_force;
    if normal_load <= 0.0 {
        return Err(Error::config(
            "load.g",
            g,
            "g < 0 or load.top_force > 0",
            "the normal load N = −X Y g + top_force is zero, so µ = F/N is undefined",
        ));
    }
    (p.g, p.top_force, p.normal_load) = (g, top_force, normal_load);
    Ok(())
}

/// `[base.topography]` (MODEL §6), lengths in l0.
fn topography(
    t: &TopographyCfg,
    conv: &Conv,
    config_dir: Option<&Path>,
    w: &mut Vec<String>,
) -> Result<TopographyParams> {
    let len = |key: &str, v: f64| -> Result<f64> {
        Ok(conv.get(key, Some(v), None, Scales::length)?.unwrap_or(v))
    };
    let rms_of = |rms: f64| -> Result<f64> {
        let rms = len("base.topography.rms", rms)?;
        non_negative("base.topography.rms", rms, "an rms height is ≥ 0")?;
        Ok(rms)
    };
    Ok(match t {
        TopographyCfg::Flat {} => TopographyParams::Flat,
        TopographyCfg::Sine {
            amplitude,
            wavelength,
        } => {
            let amplitude = len("base.topography.amplitude", *amplitude)?;
            let wavelength = len("base.topography.wavelength", *wavelength)?;
            non_negative(
                "base.topography.amplitude",
                amplitude,
                "an amplitude is ≥ 0 (in l0)",
            )?;
            positive(
                "base.topography.wavelength",
                wavelength,
                "a wavelength is > 0 (in l0)",
            )?;
            if wavelength < 2.0 {
                w.push(format!(
                    "base.topography.wavelength = {wavelength} l0 is below 2 l0: the base spheres alias it"
                ));
            }
            TopographyParams::Sine {
                amplitude,
                wavelength,
            }
        }
        TopographyCfg::Random { rms, distribution } => TopographyParams::Random {
            rms: rms_of(*rms)?,
            distribution: *distribution,
        },
        TopographyCfg::SelfAffine {
            rms,
            hurst,
            min_wavelength,
        } => {
            let rms = rms_of(*rms)?;
            if !(hurst.is_finite() && *hurst > 0.0 && *hurst < 1.0) {
                return Err(Error::config(
                    "base.topography.hurst",
                    hurst,
                    "(0, 1)",
                    "a self-affine surface has 0 < H < 1",
                ));
            }
            let min_wavelength = match min_wavelength {
                Some(wl) => len("base.topography.min_wavelength", *wl)?,
                None => defaults::MIN_WAVELENGTH,
            };
            let why = "wavelengths below 2 l0 cannot be resolved by spheres l0 apart";
            check_range(
                "base.topography.min_wavelength",
                min_wavelength,
                2.0,
                f64::INFINITY,
                false,
                why,
            )?;
            TopographyParams::SelfAffine {
                rms,
                hurst: *hurst,
                min_wavelength,
            }
        }
        TopographyCfg::File { path } => {
            let full = match config_dir {
                Some(d) if Path::new(path).is_relative() => d.join(path),
                _ => Path::new(path).to_path_buf(),
            };
            let heights: Vec<f64> = super::read_heights(&full)?
                .into_iter()
                .map(|h| match &conv.scales {
                    Some(s) => h / s.l0,
                    None => h,
                })
                .collect();
            let bits: Vec<u8> = heights.iter().flat_map(|h| h.to_le_bytes()).collect();
            TopographyParams::File {
                path: full.display().to_string(),
                heights,
                digest: format!("{:016x}", fnv1a64(&bits)),
            }
        }
    })
}

/// `[adhesion]` (MODEL §7), in reduced units.
fn adhesion(cfg: &Config, conv: &Conv, k_sb: f64) -> Result<Option<AdhesionParams>> {
    let Some(a) = &cfg.adhesion else {
        return Ok(None);
    };
    let (len, force) = one_of(
        "adhesion.break_length",
        a.break_length,
        "adhesion.break_force",
        a.break_force,
    )?;
    let break_length = match (
        conv.get("adhesion.break_length", len, None, Scales::length)?,
        conv.get("adhesion.break_force", force, None, Scales::force)?,
    ) {
        (Some(d), _) => {
            positive(
                "adhesion.break_length",
                d,
                "a junction breaks beyond a positive extension",
            )?;
            d
        }
        (None, Some(f)) => {
            positive(
                "adhesion.break_force",
                f,
                "a junction breaks beyond a positive pull",
            )?;
            f / k_sb
        }
        (None, None) => {
            return Err(Error::config(
                "adhesion.break_length",
                "(missing)",
                "(0, ∞) [l0 | m], or adhesion.break_force",
                "an [adhesion] table needs the junctions' break length or break force",
            ))
        }
    };
    let beta = a.beta.unwrap_or(defaults::BETA);
    non_negative(
        "adhesion.beta",
        beta,
        "junctions do not weaken with age (β ≥ 0)",
    )?;
    let tau_c = require(
        "adhesion.tau_c",
        conv.get(
            "adhesion.tau_c",
            a.tau_c,
            Some(defaults::TAU_C),
            Scales::time,
        )?,
        conv,
    );
    let tau_c = match tau_c {
        Ok(t) => t,
        // Without ageing τ_c is never used.
        Err(_) if beta == 0.0 => defaults::TAU_C,
        Err(e) => return Err(e),
    };
    positive("adhesion.tau_c", tau_c, "an ageing time is positive")?;
    let slots = a.slots.unwrap_or(defaults::SLOTS);
    if !(1..=16).contains(&slots) {
        return Err(Error::config(
            "adhesion.slots",
            slots,
            "[1, 16]",
            "junction slots per sphere",
        ));
    }
    Ok(Some(AdhesionParams {
        break_length,
        beta,
        tau_c,
        slots,
        ageing_clock: a.ageing_clock.unwrap_or_default(),
    }))
}

/// `[integrator]`: dt against the stability limit (MODEL §5).
fn time_step(cfg: &Config, conv: &Conv, p: &mut Params, w: &mut Vec<String>) -> Result<()> {
    let (dt_max, omega, gamma) = stability(p);
    (p.dt_max, p.omega_max, p.gamma_max) = (dt_max, omega, gamma);
    let safety = cfg.integrator.dt_safety.unwrap_or(defaults::DT_SAFETY);
    check_range(
        "integrator.dt_safety",
        safety,
        0.0,
        1.0,
        true,
        "the fraction of the stability limit used",
    )?;
    p.dt = match conv.get("integrator.dt", cfg.integrator.dt, None, Scales::time)? {
        Some(dt) if dt <= 0.0 || dt.is_nan() => {
            return Err(Error::config(
                "integrator.dt",
                cfg.integrator.dt.unwrap_or(dt),
                "(0, dt_max]",
                "a time step must be positive",
            ))
        }
        Some(dt) if dt > dt_max => {
            let unit = if conv.si() { " s" } else { " t0" };
            let f = conv.scales.map(|s| s.t0).unwrap_or(1.0);
            let (k1, k_sb, k_p, q) = (p.k1, p.k_sb, p.k_p, p.q);
            return Err(Error::config(
                "integrator.dt",
                format!("{}{unit}", dt * f),
                format!("(0, {:.4e}{unit}]", dt_max * f),
                format!(
                    "unstable for k1 = {k1:.4}, k_sb = {k_sb:.4}, k_p = {k_p:.4}, q = {q} with {:?} (ω_max = {omega:.4}, γ_max = {gamma:.4}): needs dt < {dt_max:.4e} (MODEL §5); use a smaller dt or leave it out to get dt_safety × the limit",
                    p.scheme
                ),
            ));
        }
        Some(dt) => dt,
        None => safety * dt_max,
    };
    if p.scheme == Scheme::EulerTrapezoid && p.q == 0.0 {
        w.push(
            "euler-trapezoid with q = 0 is not energy-stable: each step multiplies an undamped mode's energy by ≈ 1 + ω²dt²/2 (MODEL §5); use q > 0 or velocity-verlet".to_string(),
        );
    }
    Ok(())
}

/// The values of a list key, converted and checked one by one
/// (`key[k]`): finite, and positive (`why` says why).
fn positive_list(
    key: &str,
    values: &[f64],
    conv: &Conv,
    scale: fn(&Scales) -> f64,
    why: &str,
) -> Result<Vec<f64>> {
    if values.is_empty() {
        return Err(Error::config(key, "[]", "a list of one value or more", why));
    }
    if values.len() > MAX_PROTOCOL_EVENTS {
        return Err(Error::config(
            key,
            format!("{} values", values.len()),
            format!("at most {MAX_PROTOCOL_EVENTS}"),
            "a protocol of that many events is not a laboratory protocol; use a sweep",
        ));
    }
    values
        .iter()
        .enumerate()
        .map(|(k, &x)| {
            let key = format!("{key}[{k}]");
            let v = conv.get(&key, Some(x), None, scale)?.unwrap_or(x);
            positive(&key, v, why)?;
            Ok(v)
        })
        .collect()
}

/// Steps or holds one protocol may have.
const MAX_PROTOCOL_EVENTS: usize = 1000;

/// `[piston.velocity_steps]` / `[piston.slide_hold_slide]` (MODEL §4
/// [ext]): the protocol after the ramp, as times and travels.
fn protocol(
    cfg: &Config,
    conv: &Conv,
    p: &Params,
    w: &mut Vec<String>,
) -> Result<Option<Protocol>> {
    let pc = &cfg.piston;
    match (&pc.velocity_steps, &pc.slide_hold_slide) {
        (None, None) => Ok(None),
        (Some(_), Some(_)) => Err(Error::config(
            "piston.velocity_steps / piston.slide_hold_slide",
            "both tables",
            "at most one protocol",
            "a run follows one piston schedule; make two runs",
        )),
        (Some(vs), None) => velocity_steps(vs, conv, p, w).map(Some),
        (None, Some(shs)) => slide_hold_slide(shs, conv, p).map(Some),
    }
}

fn velocity_steps(
    vs: &VelocityStepsCfg,
    conv: &Conv,
    p: &Params,
    w: &mut Vec<String>,
) -> Result<Protocol> {
    let v = positive_list(
        "piston.velocity_steps.v",
        &vs.v,
        conv,
        Scales::velocity,
        "the piston moves forward after each step (a stop is a hold: [piston.slide_hold_slide])",
    )?;
    let (key, raw, scale): (&str, &Vec<f64>, fn(&Scales) -> f64) =
        match (&vs.at_distance, &vs.at_time) {
            (Some(d), None) => ("piston.velocity_steps.at_distance", d, Scales::length),
            (None, Some(t)) => ("piston.velocity_steps.at_time", t, Scales::time),
            (Some(_), Some(_)) => {
                return Err(Error::config(
                    "piston.velocity_steps.at_distance / piston.velocity_steps.at_time",
                    "both",
                    "exactly one of the two",
                    "both are given; remove one",
                ))
            }
            (None, None) => {
                return Err(Error::config(
                    "piston.velocity_steps.at_distance",
                    "(missing)",
                    "a piston travel per velocity, or piston.velocity_steps.at_time",
                    "the steps need their places",
                ))
            }
        };
    let at = positive_list(key, raw, conv, scale, "steps happen after the start")?;
    if at.len() != v.len() {
        return Err(Error::config(
            key,
            format!("{} values", at.len()),
            format!(
                "{} values, one per velocity in piston.velocity_steps.v",
                v.len()
            ),
            "each step needs its place",
        ));
    }
    let by_time = key.ends_with("at_time");
    // From the end of the ramp: (time, travel, velocity).
    let ramp = PistonSchedule::new(0.0, p.v, p.t_a, None);
    let (mut t, mut d, mut v_now) = (p.t_a, ramp.travel(p.t_a), p.v);
    let mut steps = Vec::with_capacity(v.len());
    for (k, (&a, &v_new)) in at.iter().zip(&v).enumerate() {
        let (t_k, d_k) = if by_time {
            (a, d + v_now * (a - t))
        } else {
            (t + (a - d) / v_now, a)
        };
        let start = if by_time { t } else { d };
        if a <= start {
            return Err(Error::config(
                format!("{key}[{k}]"),
                a,
                format!("> {start:.6}"),
                if k == 0 {
                    "the first step comes after the ramp to piston.v (t_a, or its travel v t_a / 2)"
                } else {
                    "steps are in increasing order"
                },
            ));
        }
        steps.push(VelocityStep {
            t: t_k,
            travel: d_k,
            v_before: v_now,
            v: v_new,
        });
        (t, d, v_now) = (t_k, d_k, v_new);
        let c_sound = p.sound_speed();
        if v_new >= c_sound {
            w.push(format!(
                "piston.velocity_steps.v[{k}] = {v_new:.4} l0/t0 outruns the lattice's sound speed {c_sound:.4} l0/t0: the slider is crushed against the piston"
            ));
        }
    }
    Ok(Protocol::VelocitySteps { steps })
}

fn slide_hold_slide(shs: &SlideHoldSlideCfg, conv: &Conv, p: &Params) -> Result<Protocol> {
    let holds = positive_list(
        "piston.slide_hold_slide.holds",
        &shs.holds,
        conv,
        Scales::time,
        "a hold lasts a positive time",
    )?;
    let key = "piston.slide_hold_slide.slide";
    let slide = conv.need(key, shs.slide, defaults::SHS_SLIDE, Scales::length)?;
    positive(
        key,
        slide,
        "the piston slides a positive distance between holds",
    )?;
    let ramp_end = 0.5 * p.v * p.t_a;
    let mut t = p.t_a;
    let holds = holds
        .iter()
        .enumerate()
        .map(|(k, &duration)| {
            t += slide / p.v;
            let h = Hold {
                t,
                travel: ramp_end + (k + 1) as f64 * slide,
                duration,
            };
            t += duration;
            h
        })
        .collect();
    Ok(Protocol::SlideHoldSlide { slide, holds })
}

/// The piston travel at which a protocol's run ends by default: one more
/// segment after the last velocity step (as long as the one before it), or
/// one more slide after the last hold.
fn protocol_distance(pr: &Protocol, p: &Params) -> f64 {
    match pr {
        Protocol::VelocitySteps { steps } => {
            let last = steps[steps.len() - 1].travel;
            let prev = steps
                .len()
                .checked_sub(2)
                .map_or(0.5 * p.v * p.t_a, |k| steps[k].travel);
            last + (last - prev)
        }
        Protocol::SlideHoldSlide { slide, holds } => holds[holds.len() - 1].travel + slide,
    }
}

/// A run too short for its protocol's last event is an error naming the
/// run's length; a reload after the last hold shorter than a slide is a
/// warning.
fn check_protocol_length(
    pr: &Protocol,
    p: &Params,
    key: &str,
    value: f64,
    w: &mut Vec<String>,
) -> Result<()> {
    let (what, t_last) = match pr {
        Protocol::VelocitySteps { steps } => ("velocity step", steps[steps.len() - 1].t),
        Protocol::SlideHoldSlide { holds, .. } => {
            let h = holds[holds.len() - 1];
            ("hold's end", h.t + h.duration)
        }
    };
    if t_last >= p.total_time {
        return Err(Error::config(
            key,
            value,
            format!("a run beyond t = {t_last:.6} (its last {what})"),
            format!(
                "the run ends at t = {:.6}; lengthen it, or leave run.distance and run.duration out to run the whole protocol",
                p.total_time
            ),
        ));
    }
    if let Protocol::SlideHoldSlide { slide, holds } = pr {
        let reload = p.travel - holds[holds.len() - 1].travel;
        if reload < *slide {
            w.push(format!(
                "the reload after the last hold is {reload:.3} l0 of piston travel, less than a slide ({slide} l0): its peak µ may be missed"
            ));
        }
    }
    Ok(())
}

/// `run.duration` or `run.distance` (a protocol's end, or the default, when
/// neither is given): the run's simulated time, and the key and value it
/// came from (for errors).
fn run_time(cfg: &Config, conv: &Conv, p: &Params) -> Result<(f64, &'static str, f64)> {
    let r = &cfg.run;
    let (v, t_a) = (p.v, p.t_a);
    let (dur, dist) = one_of("run.duration", r.duration, "run.distance", r.distance)?;
    let dur = conv.get("run.duration", dur, None, Scales::time)?;
    let dist = match (dur, conv.get("run.distance", dist, None, Scales::length)?) {
        (None, None) => match &p.protocol {
            Some(pr) => Some(protocol_distance(pr, p)),
            None if !conv.si() => Some(defaults::DISTANCE),
            None => None,
        },
        (_, d) => d,
    };
    match (dur, dist) {
        (Some(t), _) => {
            positive("run.duration", t, "a run lasts a positive time")?;
            Ok((t, "run.duration", t))
        }
        (None, Some(d)) => {
            positive(
                "run.distance",
                d,
                "the piston must travel a positive distance",
            )?;
            let t = if p.protocol.is_some() {
                PistonSchedule::from_params(p).time_at_travel(d)
            } else if d <= 0.5 * v * t_a {
                (2.0 * d * t_a / v).sqrt()
            } else {
                t_a + (d - 0.5 * v * t_a) / v
            };
            Ok((t, "run.distance", d))
        }
        (None, None) => Err(si_needs("run.distance", "run.duration", "(0, ∞) m")),
    }
}

/// `[run]`: the run's length in time or piston travel (MODEL §4), the
/// settling distance and the µ_d window (MODEL §8).
fn run_length(cfg: &Config, conv: &Conv, p: &mut Params, w: &mut Vec<String>) -> Result<()> {
    let r = &cfg.run;
    let (v, t_a, dt) = (p.v, p.t_a, p.dt);
    let (total_time, key, value) = run_time(cfg, conv, p)?;
    let schedule = PistonSchedule::from_params(p);
    let steps_f = (total_time / dt).ceil();
    if steps_f > 1e15 {
        return Err(Error::config(
            key,
            value,
            "at most 1e15 steps",
            format!("{steps_f:.3e} steps of dt = {dt:.3e}: far too many; shorten the run"),
        ));
    }
    // The junctions' clock is a u32 step count on every backend (MODEL §7).
    if p.adhesion.is_some() && steps_f >= 4_294_967_296.0 {
        return Err(Error::config(
            key,
            value,
            format!("< 2^32 steps with [adhesion], at most {:.4e}", u32::MAX as f64 * dt),
            format!("{steps_f:.3e} steps of dt = {dt:.3e}: junction ages count steps in 32 bits; shorten the run or split it"),
        ));
    }
    p.steps = steps_f as u64;
    p.total_time = p.steps as f64 * dt;
    p.travel = schedule.travel(p.total_time);
    if let Some(pr) = &p.protocol {
        check_protocol_length(pr, p, key, value, w)?;
    }
    let settle = conv
        .get(
            "run.settle_distance",
            r.settle_distance,
            Some(defaults::SETTLE_DISTANCE),
            Scales::length,
        )?
        .unwrap_or(defaults::SETTLE_DISTANCE);
    non_negative("run.settle_distance", settle, "a distance ≥ 0")?;
    p.settle_distance = settle;
    p.collect_from = match p.protocol {
        Some(_) => schedule.time_at_travel(schedule.travel(t_a) + settle),
        None => t_a + settle / v,
    };
    let window = conv.need("run.window", r.window, defaults::WINDOW, Scales::length)?;
    positive(
        "run.window",
        window,
        "a µ_d window is a positive slid distance",
    )?;
    p.window = window;
    if p.collect_from >= p.total_time {
        return Err(Error::config(
            "run.distance",
            format!("{:.4} l0 of piston travel", p.travel),
            format!("more than {:.4} l0", schedule.travel(p.collect_from)),
            format!(
                "data collection starts at t = {:.4} (t_a + settle_distance / v), after the run ends at t = {:.4}",
                p.collect_from, p.total_time
            ),
        ));
    }
    let collected = match p.protocol {
        Some(_) => p.travel - schedule.travel(p.collect_from),
        None => v * (p.total_time - p.collect_from),
    };
    if collected < 2.0 * window {
        w.push(format!(
            "only {:.2} µ_d windows of d = {window} l0 fit in the data-collection phase ({collected:.3} l0): the standard error needs ≥ 2",
            collected / window
        ));
    }
    Ok(())
}

/// `run.sample_every` / `run.sample_interval` and `run.trajectory_every`.
fn sampling(cfg: &Config, conv: &Conv, p: &mut Params) -> Result<()> {
    let (se, si) = (cfg.run.sample_every, cfg.run.sample_interval);
    if let (Some(a), Some(b)) = (se, si) {
        return Err(Error::config(
            "run.sample_every / run.sample_interval",
            format!("{a} and {b}"),
            "exactly one of the two",
            "both are given; remove one",
        ));
    }
    let dt = p.dt;
    p.sample_every = match (se, conv.get("run.sample_interval", si, None, Scales::time)?) {
        (Some(0), _) => {
            return Err(Error::config(
                "run.sample_every",
                0,
                "[1, 2^32)",
                "a sample every 0 steps",
            ))
        }
        (Some(n), _) => n,
        (None, Some(t)) => {
            check_range(
                "run.sample_interval",
                t,
                dt,
                f64::INFINITY,
                false,
                "at least one step between samples",
            )?;
            let n = (t / dt).round();
            if n > u32::MAX as f64 {
                return Err(Error::config(
                    "run.sample_interval",
                    t,
                    format!("at most {:.4e} (2^32 − 1 steps)", u32::MAX as f64 * dt),
                    format!("{n:.3e} steps between samples"),
                ));
            }
            n as u32
        }
        // defaults::SAMPLES_PER_WINDOW samples per window, ≥ 1 step apart.
        (None, None) => {
            let v = p.protocol.as_ref().map_or(p.v, |pr| pr.v_max(p.v));
            let n = (p.window / (defaults::SAMPLES_PER_WINDOW * v) / dt).round();
            if n > u32::MAX as f64 {
                return Err(Error::config(
                    "run.window",
                    p.window,
                    "a window that the piston crosses in < 2^32 steps",
                    format!(
                        "20 samples per window would be {n:.3e} steps apart; give run.sample_every"
                    ),
                ));
            }
            n.max(1.0) as u32
        }
    };
    p.trajectory_every = cfg
        .run
        .trajectory_every
        .unwrap_or(defaults::TRAJECTORY_EVERY);
    Ok(())
}

/// How far the slider may run ahead of a protocol's piston, which pushes
/// but never pulls: after a step down (or the stop of a hold) it coasts
/// from v_before to v over (v_before² − v²) / (2 µ a_N), a_N = N / m the
/// normal load per mass, taking µ ≥ 0.05 while it coasts.
fn coasting(p: &Params) -> f64 {
    let a_n = p.normal_load / p.n_particles() as f64;
    let drop = match &p.protocol {
        None => return 0.0,
        Some(Protocol::VelocitySteps { steps }) => steps
            .iter()
            .map(|s| (s.v_before * s.v_before - s.v * s.v).max(0.0))
            .fold(0.0, f64::max),
        Some(Protocol::SlideHoldSlide { .. }) => p.v * p.v,
    };
    drop / (2.0 * 0.05 * a_n)
}

/// `base.length`: long enough for the whole slide (MODEL §1), from 8 l0
/// behind the trailing edge to 8 l0 beyond where the leading edge can get;
/// and a height file long enough for it.
fn base_length(cfg: &Config, p: &mut Params) -> Result<()> {
    let nx = p.nx as f64;
    let needed_end = (nx + p.travel + 8.0 + coasting(p)).ceil() as i64;
    let needed = (needed_end - p.base.j_min) as u64;
    p.base.length = match cfg.base.length {
        Some(l) if (l as u64) < needed => {
            return Err(Error::config(
                "base.length",
                l,
                format!("≥ {needed}"),
                format!(
                    "the slider's leading edge travels to x ≈ {:.1} l0; the base must reach {needed_end} l0 from its start at {} l0",
                    nx + p.travel,
                    p.base.j_min
                ),
            ));
        }
        Some(l) => l,
        None if needed + 16 > u32::MAX as u64 => {
            return Err(Error::config(
                "run.distance",
                p.travel,
                "a slide shorter than 4e9 l0",
                "the base would not fit in memory",
            ));
        }
        None => (needed + 16) as u32,
    };
    let length = p.base.length;
    if let TopographyParams::File { path, heights, .. } = &p.base.topography {
        if heights.len() < length as usize {
            return Err(Error::config(
                "base.topography.path",
                path,
                format!("a file with ≥ {length} heights"),
                format!(
                    "it has {} heights, but this run needs {length} base spheres",
                    heights.len()
                ),
            ));
        }
    }
    Ok(())
}
