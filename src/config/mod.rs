//! The TOML run config: its schema (every field with unit and default), loading
//! with `--set key=value` overrides, and resolution into the non-dimensional
//! [`Params`] the steppers run with (MODEL §3).
//!
//! Units: with `units = "reduced"` (the default) every dimensional number is
//! non-dimensional: lengths in l0, masses in the sphere mass m0, times in t0.
//! With `units = "si"` they are SI: lengths in m, times in s, velocities in
//! m/s, accelerations in m/s², forces in N, stiffnesses in N/m. Field docs say
//! "[l0 | m]" for "l0 in reduced units, metres in SI".

pub mod defaults;
mod heights;
mod piston;
mod resolve;
pub mod sweep;

pub use heights::read_heights;
pub use piston::{Hold, PistonSchedule, Protocol, VelocityStep};
pub use resolve::{
    human_duration, resolve, AdhesionParams, BaseParams, DirectParams, LoadPoint, Loading, Params,
    Scales, TopographyParams, REFERENCE_RATE,
};

use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Which unit system the dimensional numbers of a config are in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum UnitSystem {
    /// Non-dimensional: length l0, mass m0, time t0 (MODEL §3).
    #[default]
    Reduced,
    /// SI units; `material` must give E, rho, l0 and t0.
    Si,
}

/// A whole run config. See `configs/default.toml` for a commented example.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    /// Unit system of every dimensional field (default in [`defaults`]).
    #[serde(default)]
    pub units: UnitSystem,
    pub slider: SliderCfg,
    pub material: MaterialCfg,
    #[serde(default)]
    pub contact: ContactCfg,
    #[serde(default)]
    pub piston: PistonCfg,
    #[serde(default)]
    pub load: LoadCfg,
    #[serde(default)]
    pub base: BaseCfg,
    #[serde(default)]
    pub integrator: IntegratorCfg,
    #[serde(default)]
    pub run: RunCfg,
    /// Junction adhesion and ageing (MODEL §7); absent = none (pure
    /// geometric friction).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub adhesion: Option<AdhesionCfg>,
    /// A parameter sweep, read by `slidefric-gpu sweep` (ignored by `run`).
    #[serde(default)]
    pub sweep: Option<sweep::SweepCfg>,
}

/// The slider lattice (MODEL §1).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SliderCfg {
    /// Number of columns X (spheres along the sliding direction). Required, ≥ 2.
    pub x: u32,
    /// Number of rows Y. Required, ≥ 1.
    pub y: u32,
    /// [ext] Shift of the slider (and of the piston's start) along x
    /// against the base lattice [l0 | m], 0 ≤ offset < 1 l0; with it the
    /// slider starts at the lowest height at which its bottom row touches
    /// the base.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub offset: Option<f64>,
}

/// The slider's material (MODEL §2, §3): either `k1` (reduced units) or the
/// physical set `e`, `rho`, `l0`, `t0` (SI units).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialCfg {
    /// Nearest-neighbour spring stiffness k1 [m0/t0²]; reduced units only.
    pub k1: Option<f64>,
    /// Young's modulus E [Pa]; SI only. k1 = (3/4) E l0.
    pub e: Option<f64>,
    /// Mass density ρ [kg/m³]; SI only. m0 = π ρ l0³ / 6.
    pub rho: Option<f64>,
    /// Sphere diameter (lattice spacing) l0 [m]; SI only.
    pub l0: Option<f64>,
    /// Time unit t0 [s]; SI only.
    pub t0: Option<f64>,
    /// Damping as a fraction q of critical damping of each spring,
    /// η = 2 q √(k m) [1]; 0 ≤ q ≤ 10. Default [`defaults::Q`].
    pub q: Option<f64>,
}

/// Which slider rows interact with the base.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ContactRows {
    /// Only row 0 touches the base (the thesis). The default.
    #[default]
    Bottom,
    /// Every row is checked (for rough bases whose peaks reach row 1).
    All,
}

/// Slider–base junction springs (MODEL §2).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactCfg {
    /// Junction stiffness k_sb [m0/t0² | N/m]. Give this or `k_sb_over_k1`.
    pub k_sb: Option<f64>,
    /// Junction stiffness as a multiple of k1 [1]. Default
    /// [`defaults::K_SB_OVER_K1`].
    pub k_sb_over_k1: Option<f64>,
    /// Rows checked for base contacts: "bottom" (default) or "all".
    #[serde(default)]
    pub rows: ContactRows,
    /// The direct effect (MODEL §7 [ext], seed eq. 2.14): the tangential
    /// force of a sphere's base contacts is multiplied by
    /// s(v) = 1 + α ln(1 + |v_x|/v_ref), v_x the sphere's velocity [1],
    /// ≥ 0. Absent or 0: none (the thesis).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub alpha: Option<f64>,
    /// The velocity scale v_ref of the direct effect [l0/t0 | m/s], > 0;
    /// needed with `alpha`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub v_ref: Option<f64>,
}

/// Junction adhesion (MODEL §7 [ext]): a junction formed on contact acts as
/// a spring k_sb in tension as well as compression until its extension
/// passes the break length δ_b, which grows with the junction's age τ as
/// δ_b(τ) = δ_b0 (1 + β ln(1 + τ/τ_c)).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AdhesionCfg {
    /// Break length δ_b0 [l0 | m]. Give this or `break_force`.
    pub break_length: Option<f64>,
    /// Break force k_sb δ_b0 [m0 l0/t0² | N].
    pub break_force: Option<f64>,
    /// Ageing strength β [1], ≥ 0; 0 = constant adhesion. Default
    /// [`defaults::BETA`].
    pub beta: Option<f64>,
    /// Ageing time τ_c [t0 | s]. Default [`defaults::TAU_C`] in reduced
    /// units.
    pub tau_c: Option<f64>,
    /// Junction slots per slider sphere that can touch the base, 1–16: how
    /// many junctions it may hold at once. Default [`defaults::SLOTS`].
    pub slots: Option<u32>,
    /// Which time ages a junction (MODEL §7): "compressed" (the default)
    /// counts only the steps it is loaded in compression, "bonded" every
    /// step since it formed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ageing_clock: Option<AgeingClock>,
}

/// The clock of junction ageing (MODEL §7).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AgeingClock {
    /// A junction ages only while it is loaded in compression: one pulled
    /// apart does not strengthen. The default.
    #[default]
    Compressed,
    /// A junction ages from the step it formed, in tension or compression.
    Bonded,
}

/// What drives the slider (MODEL §2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Driver {
    /// The thesis's piston: a wall that pushes every sphere closer than
    /// x_p0 with k_p and never pulls. The default.
    #[default]
    Push,
    /// A laboratory load point: a spring of total stiffness K from the
    /// prescribed position to the trailing column that pulls and pushes.
    Attached,
}

/// The piston and its schedule (MODEL §2, §4).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PistonCfg {
    /// "push" (default, the thesis) or "attached" (a load point whose spring
    /// pulls as well as pushes, MODEL §2 [ext]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub driver: Option<Driver>,
    /// The attached load point's total stiffness K [m0/t0² | N/m], shared
    /// evenly by the spheres it holds. Give this or `stiffness_over_k1`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stiffness: Option<f64>,
    /// K as a multiple of k1 [1].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stiffness_over_k1: Option<f64>,
    /// The rows of the trailing column the load point holds, [first, last]
    /// (0 = bottom). Default: every row.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub attach_rows: Option<[u32; 2]>,
    /// Piston spring stiffness k_p [m0/t0² | N/m]. Give this or `k_p_over_k1`.
    pub k_p: Option<f64>,
    /// Piston spring stiffness as a multiple of k1 [1]; soft. Default
    /// [`defaults::K_P_OVER_K1`].
    pub k_p_over_k1: Option<f64>,
    /// Final piston velocity v [l0/t0 | m/s]. Default [`defaults::V`] in
    /// reduced units.
    pub v: Option<f64>,
    /// Duration of the linear acceleration phase t_a [t0 | s]. Give this or
    /// `a_p`. Default [`defaults::T_A`] in reduced units.
    pub t_a: Option<f64>,
    /// Piston acceleration a_p [l0/t0² | m/s²]; then t_a = v / a_p.
    pub a_p: Option<f64>,
    /// Velocity steps after the ramp (MODEL §4 [ext]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub velocity_steps: Option<VelocityStepsCfg>,
    /// Slide–hold–slide after the ramp (MODEL §4 [ext]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub slide_hold_slide: Option<SlideHoldSlideCfg>,
}

/// `[piston.velocity_steps]`: after the ramp to `piston.v` the piston
/// changes to `v[0]`, `v[1]`, … at the piston travels `at_distance` (or the
/// times `at_time`), instantly, keeping its position continuous.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VelocityStepsCfg {
    /// The velocities after each step [l0/t0 | m/s].
    pub v: Vec<f64>,
    /// Piston travel at each step [l0 | m], increasing. Give this or
    /// `at_time`.
    pub at_distance: Option<Vec<f64>>,
    /// Time of each step [t0 | s], increasing.
    pub at_time: Option<Vec<f64>>,
}

/// `[piston.slide_hold_slide]`: after the ramp the piston slides `slide` at
/// `piston.v`, stops for `holds[0]`, reloads at v for another `slide`, stops
/// for `holds[1]`, …, and slides `slide` after the last hold.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SlideHoldSlideCfg {
    /// Hold times t_h [t0 | s].
    pub holds: Vec<f64>,
    /// Piston travel of each slide [l0 | m]. Default
    /// [`defaults::SHS_SLIDE`] in reduced units.
    pub slide: Option<f64>,
}

/// The normal load (MODEL §2): gravity g (the thesis varies g), or the total
/// load N from which g is derived, plus an optional top load [ext].
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LoadCfg {
    /// Gravitational acceleration g, negative = down [l0/t0² | m/s²].
    /// Default [`defaults::G`] in reduced units. Give this or `n`.
    pub g: Option<f64>,
    /// Normal load from gravity N = −m X Y g [m0 l0/t0² | N]; sets g.
    pub n: Option<f64>,
    /// Extra downward load spread evenly over the top row [m0 l0/t0² | N].
    /// Default [`defaults::TOP_FORCE`]. The total normal load is
    /// N = −m X Y g + top_force.
    pub top_force: Option<f64>,
}

/// Shape of the base heights Z(j) (MODEL §6).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum TopographyCfg {
    /// Z = 0 everywhere (geometric friction from the gaps only). A struct
    /// variant with no fields, not a unit variant: serde ignores unknown
    /// keys beside the tag of a unit variant (`amplitude` on a flat base),
    /// and refuses them here.
    Flat {},
    /// Z(j) = amplitude · sin(2π j l0 / wavelength).
    Sine {
        /// [l0 | m], ≥ 0.
        amplitude: f64,
        /// [l0 | m], > 0.
        wavelength: f64,
    },
    /// Independent random heights with the given rms.
    Random {
        /// rms height [l0 | m], ≥ 0.
        rms: f64,
        /// "uniform" (default) or "gaussian".
        #[serde(default)]
        distribution: Distribution,
    },
    /// Self-affine profile by spectral synthesis, power ∝ q^−(1+2H).
    SelfAffine {
        /// rms height [l0 | m], ≥ 0.
        rms: f64,
        /// Hurst exponent H, 0 < H < 1.
        hurst: f64,
        /// Shortest wavelength kept [l0 | m]; default
        /// [`defaults::MIN_WAVELENGTH`] l0 (the Nyquist limit).
        min_wavelength: Option<f64>,
    },
    /// Heights read from a CSV file: one height per line (an optional header
    /// line is skipped), one per base sphere from its left end.
    File {
        /// Path; relative paths are relative to the config file.
        path: String,
    },
}

impl Default for TopographyCfg {
    fn default() -> Self {
        TopographyCfg::Flat {}
    }
}

/// Distribution of `random` heights.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Distribution {
    #[default]
    Uniform,
    Gaussian,
}

/// The rigid base chain (MODEL §1, §6).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BaseCfg {
    /// Horizontal jitter of base spheres, uniform in ±jitter·l0 [1].
    /// 0 ≤ jitter < 0.5. Default [`defaults::JITTER`].
    pub jitter: Option<f64>,
    /// Seed of the base's random numbers (jitter and heights). Default
    /// [`defaults::SEED`].
    pub seed: Option<u64>,
    /// Number of base spheres. Default: long enough for the whole slide plus
    /// margins; a given length that is too short is an error saying how long.
    pub length: Option<u32>,
    /// Heights, default flat.
    #[serde(default)]
    pub topography: TopographyCfg,
}

/// Time integration scheme (MODEL §5).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Scheme {
    /// The thesis stepper: v += F/m dt; r += (v_old + v_new)/2 dt.
    #[default]
    EulerTrapezoid,
    /// Velocity Verlet (kick–drift–kick), damping at the half-step velocity.
    VelocityVerlet,
}

/// Integrator settings (MODEL §5).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IntegratorCfg {
    /// "euler-trapezoid" (default) or "velocity-verlet".
    #[serde(default)]
    pub scheme: Scheme,
    /// Time step [t0 | s]. Default: dt_safety × the stability limit. A dt
    /// above the limit is refused.
    pub dt: Option<f64>,
    /// Fraction of the stability limit used when dt is not given [1].
    /// 0 < dt_safety ≤ 1. Default [`defaults::DT_SAFETY`].
    pub dt_safety: Option<f64>,
}

/// How long to run and what to measure (MODEL §8).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunCfg {
    /// Simulated time [t0 | s]. Give this or `distance`.
    pub duration: Option<f64>,
    /// Piston travel over the whole run [l0 | m]. Default
    /// [`defaults::DISTANCE`] in reduced units.
    pub distance: Option<f64>,
    /// Piston travel after the acceleration phase before data collection
    /// starts [l0 | m]. Default [`defaults::SETTLE_DISTANCE`].
    pub settle_distance: Option<f64>,
    /// Slid distance d of one µ_d window [l0 | m]. Default
    /// [`defaults::WINDOW`] in reduced units.
    pub window: Option<f64>,
    /// Steps between samples (timeseries rows, measurement updates). Give
    /// this or `sample_interval`. Default:
    /// [`defaults::SAMPLES_PER_WINDOW`] samples per window.
    pub sample_every: Option<u32>,
    /// Time between samples [t0 | s].
    pub sample_interval: Option<f64>,
    /// Write an extended-XYZ trajectory frame every this many steps; 0 = off
    /// (default).
    pub trajectory_every: Option<u64>,
}

impl Config {
    /// Parses TOML text. `origin` names the source in error messages.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self> {
        Self::from_text_with_overrides(text, origin, &[])
    }

    /// Deserializes an already-parsed TOML table (after `--set` overrides).
    pub fn from_table(table: toml::Table, origin: &str) -> Result<Self> {
        toml::Value::Table(table)
            .try_into()
            .map_err(|e: toml::de::Error| Error::Parse {
                path: origin.to_string(),
                message: toml_message(&e),
            })
    }

    /// Reads a config file and applies `key=value` overrides (`--set`).
    pub fn load(path: &Path, overrides: &[String]) -> Result<Self> {
        let text = read_config_text(path)?;
        Self::from_text_with_overrides(&text, &path.display().to_string(), overrides)
    }

    /// Parses config text and applies `key=value` overrides.
    pub fn from_text_with_overrides(
        text: &str,
        origin: &str,
        overrides: &[String],
    ) -> Result<Self> {
        Ok(load_table(text, origin, overrides)?.1)
    }
}

/// The text of a config file: a regular file of at most 16 MiB (a config
/// is a page; this refuses /dev/zero, folders and mistaken data files
/// before reading them).
pub fn read_config_text(path: &Path) -> Result<String> {
    const MAX_BYTES: u64 = 16 << 20;
    let meta = std::fs::metadata(path).map_err(|e| Error::read(path, e))?;
    if !meta.is_file() || meta.len() > MAX_BYTES {
        return Err(Error::Parse {
            path: path.display().to_string(),
            message: if meta.is_file() {
                format!(
                    "{} bytes is not a config (at most 16 MiB of TOML)",
                    meta.len()
                )
            } else {
                "not a regular file; give a TOML config file".into()
            },
        });
    }
    std::fs::read_to_string(path).map_err(|e| Error::read(path, e))
}

/// Parses config text, applies `--set` overrides and checks the result
/// against the schema. Returns the table (for sweeps, which edit it further)
/// and the config. An error caused by an override names the override, not
/// the file.
pub fn load_table(text: &str, origin: &str, overrides: &[String]) -> Result<(toml::Table, Config)> {
    let mut table: toml::Table = toml::from_str(text).map_err(|e| Error::Parse {
        path: origin.to_string(),
        message: toml_message(&e),
    })?;
    let original = table.clone();
    for o in overrides {
        apply_override(&mut table, o)?;
    }
    match Config::from_table(table.clone(), origin) {
        Ok(c) => Ok((table, c)),
        Err(e) if overrides.is_empty() => Err(e),
        Err(e) => {
            // Blame the first override after which the schema fails, if the
            // file alone passes.
            if Config::from_table(original.clone(), origin).is_err() {
                return Err(e);
            }
            let mut t = original;
            for o in overrides {
                apply_override(&mut t, o)?;
                if let Err(Error::Parse { message, .. }) = Config::from_table(t.clone(), origin) {
                    return Err(Error::Override {
                        assignment: crate::error::shorten(o, 240),
                        message,
                    });
                }
            }
            Err(e)
        }
    }
}

/// A TOML error message with every line cut to 240 characters: the parser
/// quotes the offending line, which in a generated or mangled file may be
/// megabytes long.
fn toml_message(e: &impl std::fmt::Display) -> String {
    e.to_string()
        .trim_end()
        .lines()
        .map(|l| crate::error::shorten(l, 240))
        .collect::<Vec<_>>()
        .join("\n")
}

/// 64-bit FNV-1a of `bytes`: a stable digest (the same on every platform
/// and version) for telling configs and height files apart.
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

/// Sets `a.b.c` in a TOML table to `value`, creating tables on the way.
pub fn set_value(table: &mut toml::Table, key: &str, value: toml::Value) -> Result<()> {
    let parts: Vec<&str> = key.split('.').collect();
    if parts.iter().any(|p| p.is_empty()) {
        return Err(Error::config(
            key,
            &value,
            "dotted keys such as piston.v",
            "empty key part",
        ));
    }
    let mut cur = table;
    for p in &parts[..parts.len() - 1] {
        let entry = cur
            .entry(p.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        cur = match entry {
            toml::Value::Table(t) => t,
            other => {
                return Err(Error::config(
                    key,
                    other.to_string(),
                    "a table",
                    format!("'{p}' is a value, not a table, so '{key}' cannot be set"),
                ))
            }
        };
    }
    cur.insert(parts[parts.len() - 1].to_string(), value);
    Ok(())
}

/// Applies one `a.b.c=value` override to a TOML table. The value is parsed as
/// TOML (number, bool, string in quotes, array); a bare word that is not valid
/// TOML is taken as a string, so `--set integrator.scheme=velocity-verlet` works.
pub fn apply_override(table: &mut toml::Table, assignment: &str) -> Result<()> {
    let malformed = |why: &str| Error::Override {
        assignment: crate::error::shorten(assignment, 240),
        message: format!("{why}: expected KEY=VALUE, e.g. --set piston.v=0.1"),
    };
    let Some((key, raw)) = assignment.split_once('=') else {
        return Err(malformed("missing '='"));
    };
    let key = key.trim();
    let raw = raw.trim();
    if key.is_empty() {
        return Err(malformed("no key before '='"));
    }
    if raw.is_empty() {
        return Err(malformed("no value after '='"));
    }
    let value: toml::Value = match toml::from_str::<toml::Table>(&format!("v = {raw}")) {
        Ok(mut t) => t
            .remove("v")
            .unwrap_or(toml::Value::String(raw.to_string())),
        Err(_) => toml::Value::String(raw.to_string()),
    };
    set_value(table, key, value).map_err(|e| Error::Override {
        assignment: crate::error::shorten(assignment, 240),
        message: e.to_string(),
    })
}
