//! A single junction's pull-off inside a slider (issue 22 item 4,
//! docs/VALIDATION.md §7): the stretch at which each junction of the
//! bottom row breaks, read off the trajectory, against MODEL §7's
//! δ_b(τ) = δ_b0 (1 + β ln(1 + τ/τ_c)) at its age, on both clocks.

use slidefric_gpu::config::AgeingClock;
use slidefric_gpu::study::validate::{break_length, pull_off, pull_off_params, PullOffPlan};

fn plan(hold: f64, stretch_hold: f64) -> PullOffPlan {
    PullOffPlan {
        hold,
        stretch_hold,
        stretch_at: 0.001,
    }
}

#[test]
fn each_break_is_at_the_break_length_of_its_age() {
    for (name, clock) in [
        ("compressed", AgeingClock::Compressed),
        ("bonded", AgeingClock::Bonded),
    ] {
        let p = pull_off_params(name).unwrap();
        let a = p.adhesion.unwrap();
        for hold in [0.0, 1.0, 10.0, 100.0] {
            let breaks = pull_off(&p, &plan(hold, 0.0)).unwrap();
            assert_eq!(breaks.len(), p.nx as usize, "{name}, hold {hold}");
            // The first break is the quasi-static pull's: its last step
            // stretched it by about v dt (those after it follow its snap).
            let first = breaks[0].broke - breaks[0].held;
            assert!(first < 2.0 * p.v * p.dt, "{:?}", breaks[0]);
            for b in &breaks {
                let law = break_length(&a, b.age(clock));
                assert!(b.brackets(law), "{name}, hold {hold}: {b:?}, δ_b = {law}");
                // Its time in compression is the hold and the start of
                // the push, before it is stretched.
                assert!(
                    b.compressed_age >= hold && b.compressed_age < hold + 0.5,
                    "{b:?}"
                );
                assert!(b.bonded_age > b.compressed_age + 1.0, "{b:?}");
            }
        }
    }
}

#[test]
fn a_junction_held_in_tension_does_not_age_on_the_compressed_clock() {
    let p = pull_off_params("compressed").unwrap();
    let a = p.adhesion.unwrap();
    let breaks = pull_off(&p, &plan(1.0, 10.0)).unwrap();
    assert_eq!(breaks.len(), p.nx as usize);
    for b in &breaks {
        assert!(b.bonded_age > b.compressed_age + 10.0, "{b:?}");
        assert!(b.brackets(break_length(&a, b.compressed_age)), "{b:?}");
        assert!(!b.brackets(break_length(&a, b.bonded_age)), "{b:?}");
    }
    // On the bonded clock the same hold ages it.
    let p = pull_off_params("bonded").unwrap();
    for b in &pull_off(&p, &plan(1.0, 10.0)).unwrap() {
        assert!(b.brackets(break_length(&a, b.bonded_age)), "{b:?}");
    }
}
