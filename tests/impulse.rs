//! The headline µ is the time mean of the piston force (MODEL §8, issue
//! 21): every backend accumulates the impulses F dt of the piston and of
//! the base each step, so that the mean over an interval between samples
//! is exact rather than the force at one sampled step. Checked on the f64
//! reference against two independent sums: the forces of every step added
//! here from the per-sphere sample terms, and Newton's law for the whole
//! slider (the lattice's forces cancel in pairs, m = 1), whose momentum
//! changes by the piston's and the base's impulses alone.

use slidefric_gpu::cpu::CpuStepper;
use slidefric_gpu::stepper::Stepper;
use slidefric_gpu::{Config, System};

fn default_system() -> (slidefric_gpu::config::Params, System) {
    let text = std::fs::read_to_string("configs/default.toml").unwrap();
    let cfg = Config::from_text_with_overrides(&text, "default", &[]).unwrap();
    let p = slidefric_gpu::config::resolve(&cfg, None).unwrap();
    // The sampled vx is then the state's (MODEL §5), so that the momentum
    // at a sample is the one the impulses change.
    assert_eq!(p.scheme, slidefric_gpu::config::Scheme::EulerTrapezoid);
    let sys = System::new(p.clone()).unwrap();
    (p, sys)
}

#[test]
fn the_impulses_are_the_sums_of_every_steps_forces() {
    let (p, sys) = default_system();
    let mut s = CpuStepper::<f64>::new(&sys, &slidefric_gpu::study::start_state(&sys));
    // Far enough for the piston to push and the slider to slide.
    let (from, steps) = (p.steps / 2, 2000);
    for k in 0..from {
        s.step_once(sys.schedule.position(k as f64 * p.dt) + p.x_p0, false);
    }
    s.observe(false).unwrap();
    let mut sum = [0.0f64; 3];
    for k in from..from + steps {
        s.step_once(sys.schedule.position(k as f64 * p.dt) + p.x_p0, true);
        for o in s.obs_raw() {
            sum[0] += o.forces.piston_f * p.dt;
            sum[1] += o.forces.base_fx * p.dt;
            sum[2] += o.forces.base_fy * p.dt;
        }
    }
    let f = s.observe(false).unwrap().flush;
    let got = [f.piston_impulse, f.base_impulse_x, f.base_impulse_y];
    for (name, (a, b)) in ["piston", "base x", "base y"]
        .iter()
        .zip(got.iter().zip(sum))
    {
        assert!(b != 0.0, "{name}: no force over {steps} steps");
        assert!(
            (a - b).abs() <= 1e-12 * b.abs(),
            "{name}: accumulated {a} vs summed {b}"
        );
    }
}

#[test]
fn the_slider_momentum_changes_by_the_piston_and_base_impulses() {
    let (p, sys) = default_system();
    let mut s = CpuStepper::<f64>::new(&sys, &slidefric_gpu::study::start_state(&sys));
    let batch = p.sample_every as u64;
    // Batch k: its sample is of its first step (the momentum before it),
    // its flush the impulses over it; the next batch's sample closes it.
    let mut open: Option<(f64, f64, f64)> = None;
    let (mut checked, mut worst, mut moved) = (0, 0.0f64, 0.0f64);
    let mut k = 0u64;
    while k + batch <= p.steps {
        let walls: Vec<f64> = (k..k + batch)
            .map(|j| sys.schedule.position(j as f64 * p.dt) + p.x_p0)
            .collect();
        s.advance(&walls, true).unwrap();
        let o = s.observe(true).unwrap();
        let px = o.sample.unwrap().sum_vx;
        if let Some((p0, ip, ibx)) = open {
            let d = (px - p0) - (ip + ibx);
            worst = worst.max(d.abs() / (ip.abs() + ibx.abs() + px.abs()));
            moved = moved.max((px - p0).abs());
            checked += 1;
        }
        open = Some((px, o.flush.piston_impulse, o.flush.base_impulse_x));
        k += batch;
    }
    eprintln!("momentum balance over {checked} batches: worst {worst:.2e} of the impulses");
    assert!(checked > 100 && moved > 0.0, "{checked} batches");
    assert!(
        worst < 1e-10,
        "ΔP_x − (I_piston + I_base,x): {worst:e} of the impulses"
    );
}
