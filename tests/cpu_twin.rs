//! The CPU stepper computes each lattice bond once and reuses it, negated,
//! for the other end; that must give exactly what the plain gather of
//! step_particle gives (and what the shaders compute).

mod common;

use slidefric_gpu::cpu::CpuStepper;
use slidefric_gpu::{Stepper, System};

fn check<T: slidefric_gpu::cpu::Real>(extra: &str) {
    let p = common::params(&format!(
        "{}\n{extra}",
        common::SMALL.replace("x = 16\ny = 4", "x = 13\ny = 5")
    ));
    let sys = System::new(p).unwrap();
    let st = common::perturbed(&sys);
    let mut a = CpuStepper::<T>::new(&sys, &st);
    let mut b = CpuStepper::<T>::new(&sys, &st);
    for k in 0..300 {
        let wall = 0.2 + 1e-3 * k as f64;
        a.step_once(wall, k % 50 == 0);
        b.step_once_gather(wall, k % 50 == 0);
        assert_eq!(a.state_raw(), b.state_raw(), "{extra:?}: step {k}");
        assert_eq!(a.obs_raw(), b.obs_raw());
    }
    assert_eq!(a.acc_raw(), b.acc_raw());
    assert_eq!(a.observe(true).unwrap(), b.observe(true).unwrap());
}

#[test]
fn bond_once_stepping_equals_the_gather_exactly() {
    for extra in [
        "",
        "[integrator]\nscheme = \"velocity-verlet\"\n",
        "[contact]\nrows = \"all\"\n[load]\ntop_force = 5.0\n",
    ] {
        check::<f32>(extra);
        check::<f64>(extra);
    }
}
