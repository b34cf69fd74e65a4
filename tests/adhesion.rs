//! Junction adhesion and ageing (issue 13, MODEL §7) on the CPU reference:
//! the law of one junction against its analytic break extension and force,
//! ageing's factor, no junction without contact, none surviving its break,
//! the slot overflow error, and the energy balance of whole runs with
//! adhesion.

mod common;

use slidefric_gpu::config::{Params, Scheme};
use slidefric_gpu::cpu::{AdhesionCoeffs, Coeffs, CpuStepper, JunctionEvents};
use slidefric_gpu::stepper::Slot;
use slidefric_gpu::study::{self, RunOptions};
use slidefric_gpu::System;

const ADHESIVE: &str = "[adhesion]\nbreak_length = 0.05\n";

fn params(extra: &str) -> Params {
    common::params(&format!("{}\n{extra}", common::SMALL))
}

/// A flat base of one sphere at the origin (index 0), a sphere of the
/// slider straight above it at height h, and a junction formed at step 0.
fn pull(
    c: &Coeffs<f64>,
    a: &AdhesionCoeffs<f64>,
    h: f64,
    step: u32,
) -> (f64, Slot, JunctionEvents) {
    let base = [[0.0, 0.0]];
    let mut slots = [Slot { b: 0, formed: 0 }];
    let mut ev = JunctionEvents::default();
    let ct = slidefric_gpu::cpu::step::junction_contacts(
        c,
        a,
        &base,
        0,
        (0.0, h),
        &mut slots,
        step,
        true,
        &mut ev,
    );
    (ct.fy, slots[0], ev)
}

#[test]
fn a_junction_pulled_past_its_break_length_breaks_there_with_the_predicted_force() {
    let p = params(ADHESIVE);
    let c = Coeffs::<f64>::from_params(&p);
    let a = c.adhesion.unwrap();
    let (k, d) = (p.k_sb, 0.05);
    // Stretched by ext ≤ δ_b: a spring in tension, F = −k ext (pulls down).
    for ext in [0.0, 0.01, 0.03, d * (1.0 - 1e-9)] {
        let (fy, slot, ev) = pull(&c, &a, 1.0 + ext, 10);
        assert_eq!(slot.b, 0, "ext {ext}: the junction holds");
        assert!(
            (fy + k * ext).abs() <= 1e-9 * k,
            "ext {ext}: F = {fy}, want {}",
            -k * ext
        );
        assert_eq!(ev.counts.broken, 0);
    }
    // Just past δ_b it breaks: no force, the slot empties, a break is counted.
    let (fy, slot, ev) = pull(&c, &a, 1.0 + d * (1.0 + 1e-12) + 1e-12, 10);
    assert_eq!((fy, slot, ev.counts.broken), (0.0, Slot::EMPTY, 1));
    // So the largest pull is k δ_b, the configured break force.
    let q = params("[adhesion]\nbreak_force = 50.0\n");
    assert!((q.adhesion.unwrap().break_length - 50.0 / q.k_sb).abs() < 1e-15);
}

#[test]
fn ageing_raises_the_break_length_by_the_laws_factor() {
    let p = params("[adhesion]\nbreak_length = 0.02\nbeta = 0.5\ntau_c = 2.0\n");
    for (cf, label) in [(false, "f64"), (true, "f32")] {
        let age = 4000u32;
        let tau = age as f64 * p.dt;
        let factor = 1.0 + 0.5 * (1.0 + tau / 2.0).ln();
        let want = 0.02 * factor;
        assert!(factor > 1.5, "the age is long enough to matter: {factor}");
        let holds = |ext: f64| -> bool {
            if cf {
                let c = Coeffs::<f32>::from_params(&p);
                let a = c.adhesion.unwrap();
                let base = [[0.0f32, 0.0]];
                let mut slots = [Slot { b: 0, formed: 0 }];
                let mut ev = JunctionEvents::default();
                slidefric_gpu::cpu::step::junction_contacts(
                    &c,
                    &a,
                    &base,
                    0,
                    (0.0, 1.0 + ext as f32),
                    &mut slots,
                    age,
                    false,
                    &mut ev,
                );
                slots[0].b == 0
            } else {
                let c = Coeffs::<f64>::from_params(&p);
                pull(&c, &c.adhesion.unwrap(), 1.0 + ext, age).1.b == 0
            }
        };
        assert!(holds(want * 0.999), "{label}: holds just below δ_b(τ)");
        assert!(!holds(want * 1.001), "{label}: breaks just above δ_b(τ)");
        assert!(
            holds(0.02 * 1.2),
            "{label}: an aged junction holds beyond δ_b0"
        );
    }
}

#[test]
fn junctions_form_only_on_contact_and_never_survive_their_break() {
    let p = params(ADHESIVE);
    let c = Coeffs::<f64>::from_params(&p);
    let a = c.adhesion.unwrap();
    let base = [[0.0, 0.0], [0.0, 0.0]];
    let mut ev = JunctionEvents::default();
    let step = |slots: &mut [Slot], h: f64, s: u32, ev: &mut JunctionEvents| {
        slidefric_gpu::cpu::step::junction_contacts(&c, &a, &base, 0, (0.0, h), slots, s, false, ev)
    };
    let mut slots = [Slot::EMPTY; 4];
    // Above contact (|r| = 1.001 > l0): nothing forms.
    step(&mut slots, 1.001, 0, &mut ev);
    assert!(slots.iter().all(|s| *s == Slot::EMPTY) && ev.counts.formed == 0);
    // Pressed on base sphere 0 (its neighbour, one l0 away, is out of reach).
    step(&mut slots, 0.99, 1, &mut ev);
    assert_eq!((slots[0], ev.counts.formed), (Slot { b: 0, formed: 1 }, 1));
    // Pressed again: the same junction, not a second one.
    step(&mut slots, 0.98, 2, &mut ev);
    assert_eq!(ev.counts.formed, 1);
    // Pulled apart beyond δ_b: broken, and it stays broken out of contact.
    step(&mut slots, 1.06, 3, &mut ev);
    assert_eq!((slots[0], ev.counts.broken), (Slot::EMPTY, 1));
    step(&mut slots, 1.04, 4, &mut ev);
    assert_eq!(
        slots[0],
        Slot::EMPTY,
        "within δ_b again, but no contact: no junction"
    );
    // Back in contact: a new junction, of a new age.
    step(&mut slots, 0.999, 5, &mut ev);
    assert_eq!((slots[0], ev.counts.formed), (Slot { b: 0, formed: 5 }, 2));
}

#[test]
fn running_out_of_slots_is_an_error_naming_sphere_step_and_slots() {
    // Every bottom sphere of a slider resting in the gaps touches two base
    // spheres: with one slot each that cannot be held.
    let p = params("[adhesion]\nbreak_length = 0.05\nslots = 1\n[base]\njitter = 0.0");
    let sys = System::new(p).unwrap();
    let st = study::start_state(&sys);
    let mut s = CpuStepper::<f64>::new(&sys, &st);
    let e = study::run(&sys, &mut s, &RunOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("slider sphere")
            && e.contains("column")
            && e.contains("at step")
            && e.contains("1 junction slots")
            && e.contains("adhesion.slots"),
        "{e}"
    );
}

#[test]
fn the_energy_balance_closes_with_junctions_that_break() {
    for (scheme, tol) in [
        (Scheme::VelocityVerlet, 0.01),
        (Scheme::EulerTrapezoid, 0.1),
    ] {
        let mut p = params("[adhesion]\nbreak_length = 0.02\nbeta = 0.3\n");
        p.scheme = scheme;
        let sys = System::new(p).unwrap();
        let st = study::start_state(&sys);
        let mut s = CpuStepper::<f64>::new(&sys, &st);
        let o = study::run(&sys, &mut s, &RunOptions::default()).unwrap();
        let j = o
            .results
            .junction_stats
            .clone()
            .expect("junction statistics with adhesion");
        assert!(j.broken > 10 && j.formed >= j.broken, "{scheme:?}: {j:?}");
        let e = o.results.energy.balance_error.unwrap();
        eprintln!(
            "{scheme:?}: balance {e:.3e}, {} formed, {} broken",
            j.formed, j.broken
        );
        assert!(
            e < tol,
            "{scheme:?}: |ΔE − W + D| / W = {e} with {} breaks",
            j.broken
        );
        let binned: u64 = j.lifetimes.iter().map(|b| b.count).sum();
        assert_eq!(binned, j.broken, "every break has a lifetime bin");
    }
}

#[test]
fn without_adhesion_nothing_changes() {
    let a = params("");
    assert!(a.adhesion.is_none());
    let sys = System::new(a).unwrap();
    let st = study::start_state(&sys);
    let mut s = CpuStepper::<f64>::new(&sys, &st);
    let o = study::run(&sys, &mut s, &RunOptions::default()).unwrap();
    assert!(o.results.junction_stats.is_none());
    let v = serde_json::to_value(&o.summary).unwrap();
    assert!(v["params"].get("adhesion").is_none() && v["config"].get("adhesion").is_none());
}

#[test]
fn the_stability_limit_counts_every_slot() {
    let geometric = params("");
    let adhesive = params("[adhesion]\nbreak_length = 0.05\nslots = 6\n");
    assert!(adhesive.omega_max > geometric.omega_max);
    let w2 = 4.0 * adhesive.k1 + 4.0 * adhesive.k2 + 6.0 * adhesive.k_sb + adhesive.k_p;
    assert!((adhesive.omega_max - w2.sqrt()).abs() < 1e-9);
    let _ = CpuStepper::<f32>::new(&System::new(adhesive).unwrap(), &[[0.0, 1.0, 0.0, 0.0]; 64]);
}

#[test]
fn runs_beyond_the_junction_clock_are_refused_naming_the_key() {
    // The junctions count ages in u32 steps: 2^32 steps or more are refused
    // with adhesion, and allowed without it.
    let long = common::SMALL.replace("distance = 6.0", "distance = 1e7");
    let e = common::error_of(&format!("{long}\n{ADHESIVE}"), &[]);
    assert!(
        e.contains("run.distance") && e.contains("2^32") && e.contains("shorten the run"),
        "{e}"
    );
    let p = common::params(&long);
    assert!(
        p.steps >= 1 << 32,
        "{} steps: the test would not reach the limit",
        p.steps
    );
    let q = params(ADHESIVE);
    assert!(q.adhesion.is_some() && q.steps < 1 << 32);
}

#[test]
fn ageing_that_outgrows_a_contact_is_warned_of() {
    // δ_b(T) = 0.05 (1 + 5 ln(1 + T/0.001)) ≫ 0.25 l0 over the run.
    let p = params("[adhesion]\nbreak_length = 0.05\nbeta = 5.0\ntau_c = 0.001\n");
    assert!(
        p.warnings
            .iter()
            .any(|w| w.contains("δ_b") && w.contains("adhesion.beta")),
        "{:?}",
        p.warnings
    );
    // The default test config's ageing stays far below it.
    let q = params("[adhesion]\nbreak_length = 0.05\nbeta = 0.3\n");
    assert!(
        !q.warnings.iter().any(|w| w.contains("δ_b")),
        "{:?}",
        q.warnings
    );
}

/// The shipped µ(N) sweep with adhesion (ADHESION.md §5): junctions that
/// hold a pull of 30, more than the weight per column, give Amontons' line
/// an adhesive offset F0 > 0 well beyond its error over the 8 base seeds;
/// with the `[adhesion]` table removed the offset is not there (the
/// elastic slider's small negative one, docs/VALIDATION.md).
#[test]
fn adhesion_gives_amontons_line_an_offset() {
    let text = include_str!("../configs/sweep-load-adhesion.toml");
    let fit = |toml: &str| -> (f64, f64, f64) {
        let dir = common::cli_in_fresh_dir("sweep", toml, "s");
        let j: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(dir.path().join("s/sweep.json")).unwrap(),
        )
        .unwrap();
        let f = &j["fits"]["amontons"]["friction"];
        let g = |k: &str| f[k].as_f64().unwrap();
        (g("intercept"), g("intercept_se"), g("slope"))
    };
    let (f0, se, mu) = fit(text);
    assert!(f0 > 5.0 * se && f0 > 20.0, "F0 = {f0} ± {se}");
    let start = text.find("[adhesion]").unwrap();
    let end = start + text[start..].find("[run]").unwrap();
    let (g0, gse, mu0) = fit(&format!("{}{}", &text[..start], &text[end..]));
    assert!(
        g0 < f0 - 5.0 * (se + gse),
        "F0 {g0} ± {gse} without adhesion"
    );
    // The slope, Amontons' µ, is that of the adhesionless slider.
    assert!((mu - mu0).abs() < 0.3 * mu0, "µ {mu} vs {mu0}");
}
