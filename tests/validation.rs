//! `validate` (issue 12): the quick report's checks all hold, its report
//! and figures are written, and the derivations the checks use agree with
//! the hand derivations of docs/VALIDATION.md; `slider.offset` starts the
//! bottom row where the geometry says.

mod common;

use slidefric_gpu::config::{resolve, Config};
use slidefric_gpu::study::validate::{
    self, amontons, climb_mu, gauge_against_energy, rigid_contacts, rigid_mu, rigid_static_mu,
    tilted_mu, tilted_static_mu, ValidateOptions,
};
use slidefric_gpu::System;

fn system(text: &str, sets: &[&str]) -> System {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    let cfg = Config::from_text_with_overrides(text, "test", &sets).unwrap();
    System::new(resolve(&cfg, None).unwrap()).unwrap()
}

#[test]
fn the_quick_report_holds_and_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let checks = validate::validate(&ValidateOptions {
        quick: true,
        out: dir.path().to_path_buf(),
        verbose: false,
        stepper: None,
    })
    .unwrap();
    assert!(checks.len() >= 18, "{} checks", checks.len());
    let failed: Vec<String> = checks
        .iter()
        .filter(|c| !c.pass)
        .map(|c| format!("{}: {} (tolerance {})", c.id, c.obtained, c.tolerance))
        .collect();
    assert!(failed.is_empty(), "failed checks: {failed:#?}");
    let report = std::fs::read_to_string(dir.path().join("report.md")).unwrap();
    // The headline counts them.
    let headline = format!("**{} of {} checks hold.**", checks.len(), checks.len());
    assert!(report.contains(&headline), "no {headline:?} in the report");
    for c in &checks {
        assert!(report.contains(c.id), "{} missing from the report", c.id);
        // Its row of the table has the table's five cells: a | in a value
        // (max |Δµ|) is escaped.
        let row = report
            .lines()
            .find(|l| l.starts_with(&format!("| `{}` |", c.id)))
            .unwrap_or_else(|| panic!("no table row for {}", c.id));
        let bars = row.replace("\\|", "").matches('|').count();
        assert_eq!(bars, 6, "{} has {} cells: {row}", c.id, bars - 1);
    }
    for f in [
        "geometric_flat",
        "geometric_period",
        "contact_area",
        "drift",
    ] {
        for ext in ["png", "svg"] {
            let p = dir.path().join("figures").join(format!("{f}.{ext}"));
            assert!(
                std::fs::metadata(&p).unwrap().len() > 1000,
                "{}",
                p.display()
            );
        }
    }
}

#[test]
fn the_climb_law_peaks_at_one_over_root_three_in_the_gap() {
    // In the gap of an aligned base the sphere ahead is ½ l0 away and the
    // line of centres is 30° from the vertical: tan 30° = 1/√3.
    assert!((climb_mu(0.5) - (30f64).to_radians().tan()).abs() < 1e-15);
    assert_eq!(climb_mu(0.0), 0.0);
    // Monotonic over the climb.
    assert!((1..50).all(|k| climb_mu(k as f64 / 100.0) > climb_mu((k - 1) as f64 / 100.0)));
}

#[test]
fn the_rigid_slider_on_the_sine_base_has_the_hand_derived_steps() {
    // docs/VALIDATION.md §2 for X = 18 over 0, A, 0, −A, …, the row in the
    // gaps: the spheres at A (j = 1, 5, …, 17) are touched by 10 bottom
    // spheres; sunk by A every one of the 18 touches a sphere at 0 too;
    // by 2A the 8 beside the spheres at −A as well. A contact closed by d
    // carries (3/4) k_sb d (30° from the vertical), so the steps are at
    // N1 = (3/4) k_sb A 10 and N2 = (3/4) k_sb (2A 10 + A 18).
    let sys = system(validate::CONTACT_AREA_SINE, &[]);
    let p = &sys.params;
    assert_eq!(p.nx, 18);
    let a = 0.05;
    let (n1, n2) = (
        0.75 * p.k_sb * a * 10.0,
        0.75 * p.k_sb * (2.0 * a * 10.0 + a * 18.0),
    );
    // The exact rigid load at those depths: the linearisation's error is
    // second order in A.
    let touch = a + 0.75f64.sqrt();
    for (y, n) in [(touch - a, n1), (touch - 2.0 * a, n2)] {
        let exact = validate::rigid_load(&sys, y);
        assert!(
            (exact / n - 1.0).abs() < 0.05,
            "rigid load {exact} vs linearised {n}"
        );
    }
    assert!(validate::rigid_load(&sys, touch + 1e-9) == 0.0);
    for (load, junctions, fraction) in [
        (0.5 * n1, 10.0, 10.0 / 18.0),
        (0.9 * n1, 10.0, 10.0 / 18.0),
        (1.2 * n1, 28.0, 1.0),
        (0.8 * n2, 28.0, 1.0),
        (1.2 * n2, 36.0, 1.0),
    ] {
        assert_eq!(
            rigid_contacts(&sys, load),
            (junctions, fraction),
            "load {load} (N1 = {n1}, N2 = {n2})"
        );
    }
}

#[test]
fn the_rigid_slider_climbs_the_sine_base_by_the_light_law_and_less_steeply_when_pressed() {
    // Under a vanishing load only the spheres at A carry the row, each
    // climbed by the one bottom sphere behind it: the §1 law of the flat
    // base, u = ½ − s the distance to the sphere ahead (docs/VALIDATION.md
    // §1). This checks the solver's geometry and signs against the hand
    // derivation. (N = 1e-6 compresses a contact by ~2e-9 l0; far smaller
    // loads lose digits to 1 − d.)
    let sys = system(validate::GEOMETRIC_SINE_HEAVY, &[]);
    for k in 1..50 {
        let s = k as f64 / 100.0;
        let (got, want) = (rigid_mu(&sys, s, 1e-6), climb_mu(0.5 - s));
        assert!((got - want).abs() < 1e-6, "s = {s}: {got} vs {want}");
    }
    // Pressed onto the spheres at 0 (N = 2 N1, the config's load), the row
    // starts from rest between both levels (µ(0) = 0 by the symmetry of
    // each pair of gaps) and its contacts lean less steeply than the light
    // law's: the static µ is below 1/√3.
    let n = sys.params.normal_load;
    assert!((n - 75.0).abs() < 1e-9, "N = {n}");
    assert!(rigid_mu(&sys, 0.0, n).abs() < 1e-9);
    let mu_s = rigid_static_mu(&sys, n);
    assert!(mu_s < 0.95 / 3f64.sqrt(), "static µ {mu_s}");
    assert!(mu_s > climb_mu(0.5 - 0.1), "static µ {mu_s}");
}

#[test]
fn the_tilting_rigid_slider_gives_the_climbing_law_on_an_aligned_base() {
    // On the aligned flat base every bottom sphere climbs at the same
    // angle: whatever the tilt the piston's moment brings, µ(s) is the
    // climbing law of u = ½ − s (to the contacts' compression, ~1e-4 l0),
    // and the static µ is 1/√3.
    let sys = system(validate::GEOMETRIC_FLAT, &[]);
    let n = sys.params.normal_load;
    for k in 1..30 {
        let s = k as f64 / 100.0;
        let (mu, phi) = tilted_mu(&sys, s, n).unwrap();
        let want = climb_mu(0.5 - s);
        assert!((mu - want).abs() < 2e-3, "s = {s}: {mu} vs {want}");
        assert!(phi.abs() < 1e-2, "s = {s}: tilt {phi}");
    }
    let mu_s = tilted_static_mu(&sys, n, 0.3);
    assert!((mu_s / (1.0 / 3f64.sqrt()) - 1.0).abs() < 5e-3, "{mu_s}");
}

#[test]
fn the_tilting_rigid_slider_tells_jittered_bases_apart_and_tilts_on_them() {
    // docs/VALIDATION.md §1: on a jittered base the row rests on a few
    // supports and tilts; its static µ falls with the jitter and differs
    // from one base seed to the next by more than the check's tolerance
    // (half the spread over seeds) would let a wrong base through.
    let at = |j: f64, seed: u64| {
        let sys = system(
            validate::GEOMETRIC_FLAT,
            &[
                format!("base.jitter={j}").as_str(),
                format!("base.seed={seed}").as_str(),
            ],
        );
        let n = sys.params.normal_load;
        let tilt = (0..30)
            .filter_map(|k| tilted_mu(&sys, k as f64 / 100.0, n))
            .map(|m| m.1.abs())
            .fold(0.0, f64::max);
        (tilted_static_mu(&sys, n, 0.3), tilt)
    };
    let (aligned, _) = at(0.0, 1);
    let (j1, tilt1) = at(0.2, 1);
    let (j2, _) = at(0.2, 2);
    let (j45, _) = at(0.45, 1);
    assert!(aligned > j1 && j1 > j45, "{aligned} {j1} {j45}");
    assert!((j1 - j2).abs() > 0.01, "seeds 1 and 2: {j1} {j2}");
    assert!(tilt1 > 1e-4, "tilt {tilt1}");
}

#[test]
fn the_rigid_slider_on_the_period_config_repeats_after_the_base_period_only() {
    // The expectation of geometric.period (docs/VALIDATION.md §1): the base
    // of geometric-sine-period.toml repeats after 4 l0, so the slider's
    // period divides 4 l0; shifted by 1 or 2 l0 its 6-column row rests on
    // other spheres (4 contacts on the spheres at A in the first climb, 3
    // and 2 one and two l0 on), so the period is neither: it is 4 l0.
    // Checked on the rigid row along the first climb.
    let sys = system(validate::GEOMETRIC_SINE_PERIOD, &[]);
    let n = sys.params.normal_load;
    let mut apart: f64 = f64::INFINITY;
    for k in 1..45 {
        let s = k as f64 / 100.0;
        assert!((rigid_mu(&sys, s + 4.0, n) - rigid_mu(&sys, s, n)).abs() < 1e-9);
        assert!((rigid_height_at(&sys, s + 4.0) - rigid_height_at(&sys, s)).abs() < 1e-12);
        for d in [1.0, 2.0] {
            apart = apart.min((rigid_height_at(&sys, s + d) - rigid_height_at(&sys, s)).abs());
        }
    }
    assert!(
        apart > 1e-5,
        "the row's height repeats after 1 or 2 l0: {apart}"
    );
}

/// The rigid row's height where its contacts carry the load, from the
/// upward force at the start (validate::rigid_load) shifted by `s`.
fn rigid_height_at(sys: &System, s: f64) -> f64 {
    let n = sys.params.normal_load;
    let (mut lo, mut hi) = (sys.base.max_height(), sys.base.max_height() + 1.0);
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if validate::rigid_force(sys, s, mid).1 > n {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// A sweep.json of points (value, ε), as aggregate writes them.
fn sweep_json(points: &[(f64, f64)]) -> serde_json::Value {
    serde_json::json!({
        "complete": true,
        "points": points.iter().map(|&(x, eps)| serde_json::json!({
            "values": [x],
            "epsilon": {"n": 3, "mean": eps},
            "mu": {"n": 3, "mean": 0.07, "sem": 0.005},
        })).collect::<Vec<_>>(),
    })
}

/// A run's summary.json: its velocity, load, seed and headline µ.
fn run_json(v: f64, n: f64, seed: u64, mu: f64) -> serde_json::Value {
    serde_json::json!({
        "params": {"v": v, "normal_load": n, "nx": 16, "ny": 4, "base": {"seed": seed}},
        "results": {"mu": {"mean": mu, "sem": 0.02}},
    })
}

#[test]
fn the_study_checks_fail_on_data_that_breaks_their_expectation() {
    // studies.mu_v: per seed, µ flat in ln v over the stick–slip points
    // (ε/v > 20 t_p) passes, whatever each base's own µ; a slope of 0.005
    // per e-fold on every seed does not; a point outside the regime is
    // left out.
    let t_p = 1.0;
    let j = sweep_json(&[(0.001, 0.8), (0.01, 0.8), (0.1, 0.8), (1.0, 0.3)]);
    let runs = |slope: f64| -> Vec<serde_json::Value> {
        let mut out = Vec::new();
        for (seed, base) in [(1, 0.06), (2, 0.08), (3, 0.07)] {
            for (k, v) in [0.001f64, 0.01, 0.1, 1.0].iter().enumerate() {
                let wobble = 0.0005 * ((seed as usize + k) % 3) as f64;
                let mu = if *v < 0.5 {
                    base + slope * v.ln() + wobble
                } else {
                    0.01
                };
                out.push(run_json(*v, 64.0, seed, mu));
            }
        }
        out
    };
    let (m, v) = validate::stick_slip_slope(&j, &runs(0.0), t_p).unwrap();
    assert_eq!(v, vec![0.001, 0.01]);
    let (b, e) = (m.mean.unwrap(), m.sem.unwrap());
    assert!(b.abs() <= 3.0 * e, "{b} ± {e}");
    // What the slips allow: 2 µ̄ f_max / ln(v_max / v_min), f_max =
    // (t_p / 2) / (ε / v) at v = 0.01: 2 · 0.07 · (0.5 / 80) / ln 10.
    let bound = validate::slip_fraction_bound(&j, &v, t_p);
    let want = 2.0 * 0.07 * (0.5 / 80.0) / 10f64.ln();
    assert!((bound / want - 1.0).abs() < 1e-12, "{bound} vs {want}");
    let (m, _) = validate::stick_slip_slope(&j, &runs(0.005), t_p).unwrap();
    let (b, e) = (m.mean.unwrap(), m.sem.unwrap());
    assert!(b.abs() > 3.0 * e + bound, "{b} ± {e}, bound {bound}");
    // Too few velocities in the regime: no slope (the check fails).
    let fast = sweep_json(&[(0.1, 0.8), (0.3, 0.8), (1.0, 0.3)]);
    assert!(validate::stick_slip_slope(&fast, &runs(0.0), t_p).is_err());
    // studies.load: F0 of a µ independent of N is 0; an offset of 2 (an
    // adhesion-like force) is seen; µ at N = 64 is the µ(v) runs' at the
    // same v, seed by seed.
    let loads = |offset: f64| -> Vec<serde_json::Value> {
        let mut out = Vec::new();
        for (seed, base) in [(1, 0.06), (2, 0.08), (3, 0.07)] {
            for (k, n) in [32.0, 106.7, 181.3, 256.0].iter().enumerate() {
                let wobble = 0.0005 * ((seed as usize + k) % 3) as f64;
                out.push(run_json(0.1, *n, seed, base + wobble + offset / n));
            }
        }
        out
    };
    let [f0, ..] = amontons(&loads(0.0), 64.0).unwrap();
    assert!(f0.mean.unwrap().abs() <= 3.0 * f0.sem.unwrap(), "{f0:?}");
    let [f0, ..] = amontons(&loads(2.0), 64.0).unwrap();
    assert!(f0.mean.unwrap().abs() > 3.0 * f0.sem.unwrap(), "{f0:?}");
    let at_v: Vec<serde_json::Value> = [(1, 0.0605), (2, 0.0805), (3, 0.0708)]
        .iter()
        .map(|&(seed, mu)| run_json(0.1, 64.0, seed, mu))
        .collect();
    let d = validate::load_against_velocity(&loads(0.0), &at_v, 64.0, 0.1).unwrap();
    assert!(d.mean.unwrap().abs() <= 3.0 * d.sem.unwrap(), "{d:?}");
    let d = validate::load_against_velocity(&loads(4.0), &at_v, 64.0, 0.1).unwrap();
    assert!(d.mean.unwrap().abs() > 3.0 * d.sem.unwrap(), "{d:?}");
    // studies.resolution: each run's gauge against its dissipation rate;
    // a run without a standard error is a reason, not a pass.
    let run = |nx: u64, mu: f64, se: Option<f64>, md: f64, sd: f64| {
        serde_json::json!({
            "params": {"nx": nx, "ny": nx / 4},
            "results": {
                "mu": {"mean": mu, "sem": se},
                "mu_dissipation": {"mean": md, "sem": sd},
            },
        })
    };
    let agree = [
        run(16, 0.056, Some(0.018), 0.068, 0.022),
        run(64, 0.046, Some(0.019), 0.052, 0.014),
    ];
    let (z, _) = gauge_against_energy(&agree).unwrap();
    assert!(z <= 2.0, "{z}");
    let apart = [
        run(16, 0.056, Some(0.018), 0.068, 0.022),
        run(64, 0.046, Some(0.004), 0.1, 0.004),
    ];
    let (z, at) = gauge_against_energy(&apart).unwrap();
    assert!(z > 2.0 && at == "64 × 16", "{z} {at}");
    let none = [run(16, 0.056, None, 0.068, 0.022)];
    assert!(gauge_against_energy(&none)
        .unwrap_err()
        .contains("no standard error"));
}

#[test]
fn an_offset_slider_starts_touching_in_the_gaps() {
    let flat = "units = \"reduced\"\n[slider]\nx = 8\ny = 2\noffset = 0.5\n[material]\nk1 = 1000.0\n[base]\njitter = 0.0\n";
    let sys = system(flat, &[]);
    // √(1 − ¼) l0 above an aligned flat base, touching two spheres each.
    assert!((sys.initial_height() - 0.75f64.sqrt()).abs() < 1e-12);
    assert!(sys.initial_gap().abs() < 1e-12);
    assert!(sys.initial_state().iter().all(|s| s[0] == 0.5));
    // The piston still just touches the trailing edge (MODEL §1).
    assert_eq!(sys.params.x_p_init + sys.params.x_p0, 0.5);
    // Without the key: one diameter above the highest sphere, as before.
    let plain = system(&flat.replace("offset = 0.5\n", ""), &[]);
    assert_eq!(plain.initial_height(), 1.0);
    assert!(plain.params.offset.is_none());
    // With jitter the row still only touches: nothing overlaps.
    let j = system(flat, &["base.jitter=0.3", "slider.offset=0.25"]);
    assert!(j.initial_gap().abs() < 1e-12, "gap {}", j.initial_gap());
    // Out of range: an error naming the key, the value and the fix.
    for bad in ["1.0", "-0.1", "nan"] {
        let sets = vec![format!("slider.offset={bad}")];
        let e = Config::from_text_with_overrides(flat, "test", &sets)
            .and_then(|c| resolve(&c, None))
            .unwrap_err()
            .to_string();
        assert!(e.contains("slider.offset"), "{e}");
    }
}

#[test]
fn validate_runs_its_checks_on_the_backend_asked_for_and_fails_with_status_3() {
    // The f32 backends miss the light-load sine check's tolerance
    // (contacts compressed by ~2e-5 l0 are resolved to ~1 % in f32:
    // VALIDATION.md §6), so this run usually also shows a failed check's
    // exit status and report; either way the status must match it.
    let dir = tempfile::tempdir().unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_slidefric-gpu"))
        .args(["validate", "--quick", "--backend", "cpu-fast", "--out"])
        .arg(dir.path())
        .output()
        .unwrap();
    let report = std::fs::read_to_string(dir.path().join("report.md")).unwrap();
    assert!(
        report.contains("The checks ran on cpu-fast"),
        "{}",
        &report[..300.min(report.len())]
    );
    let failed = report.matches("**FAIL**").count();
    assert_eq!(
        out.status.code(),
        Some(if failed > 0 { 3 } else { 0 }),
        "{failed} failed checks; stderr {}",
        String::from_utf8_lossy(&out.stderr)
    );
}
