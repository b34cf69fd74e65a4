//! f32 keeps its precision however far the slider has slid (issue 2 item 4):
//! the state stores displacements from lattice columns plus an integer frame.

mod common;

use slidefric_gpu::cpu::CpuStepper;
use slidefric_gpu::{Stepper, System};

fn far_system() -> System {
    // A flat base without jitter is the same everywhere, so the same
    // physical state near x = 0 and near x = 10⁴ must step identically.
    let mut p = common::params(&format!("{}\n[base]\njitter = 0.0\n", common::SMALL));
    p.base.length = 20_100;
    System::new(p).unwrap()
}

fn deformed_state(sys: &System) -> Vec<[f64; 4]> {
    let mut st = sys.initial_state();
    for (i, s) in st.iter_mut().enumerate() {
        let a = i as f64;
        s[0] = 0.3 + 0.01 * (a * 0.7).sin();
        s[1] -= 0.06 + 0.01 * (a * 1.3).cos();
        s[2] = 0.05 * (a * 0.3).sin();
        s[3] = 0.05 * (a * 0.9).cos();
    }
    st
}

#[test]
fn spring_and_contact_forces_far_from_the_origin_equal_those_near_it() {
    let sys = far_system();
    let st = deformed_state(&sys);
    let far = 10_000;
    let mut near = CpuStepper::<f32>::with_frame(&sys, &st, 0);
    let mut away = CpuStepper::<f32>::with_frame(&sys, &st, far);
    for k in 0..200 {
        let wall = 0.45 + 1e-4 * k as f64;
        near.advance(&[wall], k == 0).unwrap();
        away.advance(&[wall], k == 0).unwrap();
    }
    assert_eq!(
        near.state_raw(),
        away.state_raw(),
        "states differ after 200 steps"
    );
    let (a, b) = (near.observe(true).unwrap(), away.observe(true).unwrap());
    assert_eq!(a, b);
    let s = a.sample.unwrap();
    assert!(
        s.junctions > 0.0 && s.piston_f > 0.0,
        "contacts and piston were exercised"
    );
}

/// What a restart (or a hand-over between steppers) relies on: the state
/// `read_state` reports plus the frame are all a stepper needs to go on.
#[test]
fn a_stepper_rebuilt_from_read_state_and_frame_continues_bit_for_bit() {
    let p = common::params(common::SMALL);
    let sys = System::new(p).unwrap();
    let st = deformed_state(&sys);
    let wall = |k: usize| 0.45 + 1e-4 * k as f64;
    let mut a = CpuStepper::<f64>::new(&sys, &st);
    for k in 0..300 {
        a.advance(&[wall(k)], false).unwrap();
    }
    a.observe(true).unwrap();
    a.rebase(2).unwrap();
    let mut b = CpuStepper::<f64>::with_frame(&sys, &a.read_state().unwrap(), a.frame());
    for k in 300..600 {
        let w = wall(k) - 2.0;
        a.advance(&[w], k == 300).unwrap();
        b.advance(&[w], k == 300).unwrap();
    }
    assert_eq!(
        a.state_raw(),
        b.state_raw(),
        "states differ 300 steps after the rebuild"
    );
    let (oa, ob) = (a.observe(true).unwrap(), b.observe(true).unwrap());
    assert_eq!(oa, ob);
    let s = oa.sample.unwrap();
    assert!(
        s.junctions > 0.0 && s.piston_f > 0.0,
        "contacts and piston were exercised"
    );
}

#[test]
fn rebase_moves_the_frame_without_changing_the_physics() {
    let sys = far_system();
    let mut st = deformed_state(&sys);
    st.iter_mut().for_each(|s| s[0] += 3.0);
    let mut a = CpuStepper::<f64>::with_frame(&sys, &st, 0);
    let mut b = CpuStepper::<f64>::with_frame(&sys, &st, 0);
    b.rebase(3).unwrap();
    assert_eq!(b.frame(), 3);
    for _ in 0..100 {
        a.advance(&[-1.0], false).unwrap();
        b.advance(&[-1.0 - 3.0], false).unwrap();
    }
    for (p, q) in a.state_raw().iter().zip(b.state_raw()) {
        assert!((p[0] - (q[0] + 3.0)).abs() < 1e-12 && (p[1] - q[1]).abs() < 1e-12);
    }
}
