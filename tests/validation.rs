//! `validate` (issue 12): the quick report's checks all hold, its report
//! and figures are written, and the derivations the checks use agree with
//! the hand derivations of docs/VALIDATION.md; `slider.offset` starts the
//! bottom row where the geometry says.

mod common;

use slidefric_gpu::config::{resolve, Config};
use slidefric_gpu::study::validate::{
    self, climb_mu, rigid_contacts, rigid_mu, rigid_static_mu, ValidateOptions,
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
    assert!(checks.len() >= 12, "{} checks", checks.len());
    let failed: Vec<String> = checks
        .iter()
        .filter(|c| !c.pass)
        .map(|c| format!("{}: {} (tolerance {})", c.id, c.obtained, c.tolerance))
        .collect();
    assert!(failed.is_empty(), "failed checks: {failed:#?}");
    let report = std::fs::read_to_string(dir.path().join("report.md")).unwrap();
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
    for f in ["geometric_flat", "contact_area", "drift"] {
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
