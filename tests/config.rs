//! Config parsing, unit conversion and every kind of bad value (MODEL §3).

mod common;

use common::{error_of, params, SMALL};

#[test]
fn each_bad_config_names_key_value_and_fix() {
    let cases: &[(&[&str], &[&str])] = &[
        (&["slider.x=0"], &["slider.x", "0"]),
        (&["material.k1=-5"], &["material.k1", "-5", "positive"]),
        (&["material.q=-0.1"], &["material.q", "-0.1", "[0, 10]"]),
        (&["material.e=1e7"], &["material.e", "units = \"si\""]),
        (
            &["contact.k_sb=100", "contact.k_sb_over_k1=1"],
            &["contact.k_sb", "exactly one"],
        ),
        (
            &["contact.k_sb_over_k1=0"],
            &["contact.k_sb_over_k1", "positive"],
        ),
        (&["piston.k_p_over_k1=-1"], &["piston.k_p_over_k1"]),
        (&["piston.v=0"], &["piston.v", "forward"]),
        (&["piston.t_a=-1"], &["piston.t_a"]),
        (&["piston.a_p=0.1"], &["piston.t_a / piston.a_p"]),
        (&["load.g=1.0"], &["load.g", "down"]),
        (&["load.g=0.0"], &["load.g", "normal load"]),
        (&["load.top_force=-3"], &["load.top_force"]),
        (&["base.jitter=0.5"], &["base.jitter", "0.5", "[0, 0.5)"]),
        (&["base.length=20"], &["base.length", "20", "travels"]),
        (
            &[
                "base.topography.kind=\"sine\"",
                "base.topography.amplitude=0.3",
                "base.topography.wavelength=0",
            ],
            &["base.topography.wavelength"],
        ),
        (
            &[
                "base.topography.kind=\"self-affine\"",
                "base.topography.rms=0.3",
                "base.topography.hurst=1.5",
            ],
            &["base.topography.hurst", "1.5"],
        ),
        (
            &["base.topography.kind=\"random\"", "base.topography.rms=-1"],
            &["base.topography.rms"],
        ),
        (
            &[
                "base.topography.kind=\"file\"",
                "base.topography.path=\"/nonexistent/h.csv\"",
            ],
            &["/nonexistent/h.csv"],
        ),
        (
            &["integrator.dt=0.5"],
            &["integrator.dt", "unstable", "needs dt <"],
        ),
        (&["integrator.dt=-0.001"], &["integrator.dt", "positive"]),
        (
            &["integrator.dt_safety=1.5"],
            &["integrator.dt_safety", "1.5"],
        ),
        (&["integrator.scheme=\"rk4\""], &["rk4", "euler-trapezoid"]),
        (&["run.window=0"], &["run.window", "positive"]),
        (&["run.sample_every=0"], &["run.sample_every"]),
        (
            &["run.settle_distance=100"],
            &["run.distance", "data collection starts"],
        ),
        (
            &["run.duration=10"],
            &["run.duration / run.distance", "exactly one"],
        ),
        (&["slider.colour=3"], &["colour"]),
        (&["nonsense"], &["--set", "missing '='"]),
    ];
    for (sets, needles) in cases {
        let e = error_of(SMALL, sets);
        for n in *needles {
            assert!(
                e.contains(n),
                "for {sets:?} the error\n  {e}\nshould mention {n:?}"
            );
        }
    }
}

#[test]
fn si_config_needs_the_whole_physical_set() {
    let si =
        "units = \"si\"\n[slider]\nx = 4\ny = 2\n[material]\ne = 1e7\nrho = 1000.0\nl0 = 1e-3\n";
    let e = error_of(si, &[]);
    assert!(e.contains("material.t0"), "{e}");
    let e = error_of(&format!("{si}t0 = 1e-4\n"), &[]);
    assert!(e.contains("piston.v") && e.contains("si"), "{e}");
    let e = error_of(&format!("{si}t0 = 1e-4\nk1 = 5.0\n"), &[]);
    assert!(e.contains("material.k1"), "{e}");
}

#[test]
fn si_units_convert_as_model_section_3() {
    let (e, rho, l0, t0): (f64, f64, f64, f64) = (1e7, 1200.0, 2e-3, 5e-5);
    let p = params(&format!(
        "units = \"si\"\n[slider]\nx = 8\ny = 4\n[material]\ne = {e}\nrho = {rho}\nl0 = {l0}\nt0 = {t0}\nq = 0.2\n\
         [contact]\nk_sb = 5000.0\n[piston]\nv = 0.01\nt_a = 0.002\nk_p_over_k1 = 0.1\n[load]\ng = -9.81\n\
         [run]\ndistance = 0.04\nwindow = 0.004\n"
    ));
    let m0 = std::f64::consts::PI * rho * l0.powi(3) / 6.0;
    // k1' = (9/(2π)) E t0² / (ρ l0²)
    let k1 = 9.0 / (2.0 * std::f64::consts::PI) * e * t0 * t0 / (rho * l0 * l0);
    assert!((p.k1 / k1 - 1.0).abs() < 1e-12);
    assert!((p.k_sb / (5000.0 * t0 * t0 / m0) - 1.0).abs() < 1e-12);
    assert!((p.k_p / (0.1 * k1) - 1.0).abs() < 1e-12);
    assert!((p.g / (-9.81 * t0 * t0 / l0) - 1.0).abs() < 1e-12);
    assert!((p.v / (0.01 * t0 / l0) - 1.0).abs() < 1e-12);
    assert!((p.t_a / (0.002 / t0) - 1.0).abs() < 1e-12);
    assert!((p.window / 2.0 - 1.0).abs() < 1e-12);
    assert!((p.eta1 / (2.0 * 0.2 * k1.sqrt()) - 1.0).abs() < 1e-12);
    assert!((p.normal_load / (8.0 * 4.0 * 9.81 * t0 * t0 / l0) - 1.0).abs() < 1e-12);
}

#[test]
fn load_as_n_sets_g_and_a_p_sets_t_a() {
    let p = params(&format!("{SMALL}\n[load]\nn = 128.0\n"));
    assert_eq!(p.g, -2.0);
    assert_eq!(p.normal_load, 128.0);
    let p = params(&SMALL.replace("t_a = 5.0", "a_p = 0.1"));
    assert!((p.t_a - 2.0).abs() < 1e-12);
}

#[test]
fn dt_defaults_to_a_fraction_of_the_limit_and_the_limit_holds() {
    let p = params(SMALL);
    assert!((p.dt / p.dt_max - 0.1).abs() < 1e-12);
    // dt just under the limit is accepted and stays bounded for velocity
    // Verlet; just over it is refused.
    let ok = params(&format!(
        "{SMALL}\n[integrator]\nscheme = \"velocity-verlet\"\ndt = {}\n",
        0.95 * p.dt_max
    ));
    assert!(ok.dt < ok.dt_max);
    let e = error_of(
        &format!("{SMALL}\n[integrator]\ndt = {}\n", 1.05 * p.dt_max),
        &[],
    );
    assert!(e.contains("unstable"), "{e}");
}

#[test]
fn set_overrides_any_field() {
    let cfg = slidefric_gpu::Config::from_text_with_overrides(
        SMALL,
        "t",
        &[
            "piston.v=0.05".into(),
            "integrator.scheme=velocity-verlet".into(),
            "base.topography.kind=sine".into(),
            "base.topography.amplitude=0.2".into(),
            "base.topography.wavelength=8".into(),
        ],
    )
    .unwrap();
    assert_eq!(cfg.piston.v, Some(0.05));
    assert_eq!(
        cfg.integrator.scheme,
        slidefric_gpu::config::Scheme::VelocityVerlet
    );
    assert!(matches!(
        cfg.base.topography,
        slidefric_gpu::config::TopographyCfg::Sine { .. }
    ));
}

#[test]
fn shipped_configs_resolve() {
    for entry in std::fs::read_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/configs")).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            let cfg = slidefric_gpu::Config::load(&path, &[])
                .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            slidefric_gpu::config::resolve(&cfg, path.parent())
                .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            // A sweep config must also expand into runs that all resolve.
            if cfg.sweep.is_some() {
                let plan = slidefric_gpu::study::sweep::SweepPlan::load(&path, &[])
                    .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
                assert!(!plan.runs.is_empty(), "{}: no runs", path.display());
                for r in &plan.runs {
                    if let Err(e) = &r.config {
                        panic!("{} {}: {e}", path.display(), r.id);
                    }
                }
            }
        }
    }
}

#[test]
fn the_fingerprint_follows_every_resolved_number_and_the_height_file() {
    let a = params(SMALL);
    assert_eq!(a.fingerprint(), params(SMALL).fingerprint());
    let mut b = a.clone();
    b.warnings.push("a warning changes nothing".into());
    assert_eq!(a.fingerprint(), b.fingerprint());
    for sets in [["material.q=0.11"], ["base.seed=2"], ["run.window=1.5"]] {
        let cfg =
            slidefric_gpu::Config::from_text_with_overrides(SMALL, "t", &sets.map(String::from))
                .unwrap();
        let p = slidefric_gpu::config::resolve(&cfg, None).unwrap();
        assert_ne!(a.fingerprint(), p.fingerprint(), "{sets:?}");
    }
    // The same file name with other heights is another config.
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("h.csv");
    let text = format!("{SMALL}[base.topography]\nkind = \"file\"\npath = \"h.csv\"\n");
    let cfg = slidefric_gpu::Config::from_toml_str(&text, "t").unwrap();
    let mut prints = vec![];
    for h in ["0.0", "0.1"] {
        std::fs::write(&csv, format!("{h}\n").repeat(100)).unwrap();
        prints.push(
            slidefric_gpu::config::resolve(&cfg, Some(dir.path()))
                .unwrap()
                .fingerprint(),
        );
    }
    assert_ne!(prints[0], prints[1]);
}

/// The default column of docs/config.md, by key: each row's keys
/// (backticked, comma-separated) paired with its default cells.
fn documented_defaults() -> std::collections::BTreeMap<String, String> {
    let docs =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/docs/config.md")).unwrap();
    let mut out = std::collections::BTreeMap::new();
    for line in docs.lines().filter(|l| l.starts_with("| `")) {
        let cells: Vec<&str> = line.split(" | ").collect();
        let keys: Vec<String> = cells[0]
            .trim_start_matches("| ")
            .split(", ")
            .map(|k| k.trim_matches('`').to_string())
            .collect();
        let defaults: Vec<&str> = cells[2].split(", ").collect();
        for (i, k) in keys.iter().enumerate() {
            let d = if defaults.len() == keys.len() {
                defaults[i]
            } else {
                cells[2]
            };
            out.insert(k.clone(), d.to_string());
        }
    }
    out
}

#[test]
fn docs_default_column_matches_the_one_defaults_table() {
    use slidefric_gpu::config::defaults::{NUMBERS, WORDS};
    let docs = documented_defaults();
    for (key, value) in NUMBERS {
        let cell = docs
            .get(*key)
            .unwrap_or_else(|| panic!("docs/config.md has no row for {key}"));
        let first = cell.replace('−', "-");
        let first = first.split_whitespace().next().unwrap_or("");
        let doc: f64 = first
            .parse()
            .unwrap_or_else(|_| panic!("docs/config.md: {key}'s default {cell:?} is not a number"));
        assert_eq!(
            doc, *value,
            "docs/config.md says {key} defaults to {cell}, the table {value}"
        );
    }
    for (key, word) in WORDS {
        let cell = docs
            .get(*key)
            .unwrap_or_else(|| panic!("docs/config.md has no row for {key}"));
        assert_eq!(cell.trim_matches(|c| c == '`' || c == '"'), *word, "{key}");
    }
    // The words are the schema's own defaults.
    use slidefric_gpu::config::{ContactRows, Distribution, Scheme, UnitSystem};
    let name = |v: serde_json::Value| v.as_str().unwrap().to_string();
    let schema = [
        (
            "units",
            name(serde_json::to_value(UnitSystem::default()).unwrap()),
        ),
        (
            "contact.rows",
            name(serde_json::to_value(ContactRows::default()).unwrap()),
        ),
        (
            "integrator.scheme",
            name(serde_json::to_value(Scheme::default()).unwrap()),
        ),
        (
            "…distribution",
            name(serde_json::to_value(Distribution::default()).unwrap()),
        ),
    ];
    for (key, got) in schema {
        let want = WORDS.iter().find(|(k, _)| *k == key).unwrap().1;
        assert_eq!(got, want, "{key}");
    }
    let flat = serde_json::to_value(slidefric_gpu::config::TopographyCfg::default()).unwrap();
    assert_eq!(flat["kind"], "flat");
}
