//! The default of every optional field of a config, in one table (reduced
//! units; with `units = "si"` dimensional fields have no defaults). The
//! resolver takes them from here, the schema's doc comments point here, and
//! tests/config.rs checks docs/config.md's default column against
//! [`NUMBERS`] and [`WORDS`].

pub const Q: f64 = 0.1;
pub const K_SB_OVER_K1: f64 = 1.0;
pub const K_P_OVER_K1: f64 = 0.05;
pub const V: f64 = 0.1;
pub const T_A: f64 = 20.0;
pub const G: f64 = -1.0;
pub const TOP_FORCE: f64 = 0.0;
pub const JITTER: f64 = 0.2;
pub const SEED: u64 = 1;
pub const MIN_WAVELENGTH: f64 = 2.0;
pub const DT_SAFETY: f64 = 0.1;
pub const DISTANCE: f64 = 40.0;
pub const SETTLE_DISTANCE: f64 = 0.0;
pub const WINDOW: f64 = 2.0;
/// Samples per µ_d window when neither sample_every nor sample_interval is
/// given.
pub const SAMPLES_PER_WINDOW: f64 = 20.0;
pub const TRAJECTORY_EVERY: u64 = 0;
pub const REPLICAS: u32 = 1;
pub const BETA: f64 = 0.0;
pub const TAU_C: f64 = 1.0;
pub const SLOTS: u32 = 4;
/// Piston travel of each slide of a slide–hold–slide [l0].
pub const SHS_SLIDE: f64 = 4.0;

/// Every numeric default by its key (docs/config.md's default column).
pub const NUMBERS: &[(&str, f64)] = &[
    ("material.q", Q),
    ("contact.k_sb_over_k1", K_SB_OVER_K1),
    ("piston.k_p_over_k1", K_P_OVER_K1),
    ("piston.v", V),
    ("piston.t_a", T_A),
    ("load.g", G),
    ("load.top_force", TOP_FORCE),
    ("base.jitter", JITTER),
    ("base.seed", SEED as f64),
    ("…min_wavelength", MIN_WAVELENGTH),
    ("integrator.dt_safety", DT_SAFETY),
    ("run.distance", DISTANCE),
    ("run.settle_distance", SETTLE_DISTANCE),
    ("run.window", WINDOW),
    ("run.trajectory_every", TRAJECTORY_EVERY as f64),
    ("sweep.replicas", REPLICAS as f64),
    ("adhesion.beta", BETA),
    ("adhesion.tau_c", TAU_C),
    ("adhesion.slots", SLOTS as f64),
    ("piston.slide_hold_slide.slide", SHS_SLIDE),
];

/// Every default that is a word (the `Default` of its enum; the test checks
/// both).
pub const WORDS: &[(&str, &str)] = &[
    ("units", "reduced"),
    ("contact.rows", "bottom"),
    ("base.topography.kind", "flat"),
    ("integrator.scheme", "euler-trapezoid"),
    ("…distribution", "uniform"),
];
