//! What the thesis's µ_d measures (MODEL §8, issue 21): on the default
//! config, stepped by the f64 reference one step at a time, the bottom
//! row's work and displacement are accumulated per sphere both ways — the
//! horizontal work F_x w_x that `mu_d` uses, and the literal F_x w_x +
//! F_y w_y of the thesis's listing — over windows of d of slip.
//!
//! For elastic contacts the full work of the base is minus the change of
//! the contact energy, bounded, so the literal definition averages to
//! about zero; the horizontal one is the displacement-weighted tangential
//! force, below the time mean of −F_x^base / N in stick–slip. The test
//! checks both and the energy identity they rest on, and prints the figures
//! docs/MODEL.md §8 quotes.

use slidefric_gpu::cpu::CpuStepper;
use slidefric_gpu::{Config, System};

#[test]
fn the_literal_mu_d_averages_to_zero_and_the_horizontal_one_is_below_the_force_mean() {
    let text = std::fs::read_to_string("configs/default.toml").unwrap();
    let cfg = Config::from_text_with_overrides(&text, "default", &[]).unwrap();
    let p = slidefric_gpu::config::resolve(&cfg, None).unwrap();
    assert_eq!(p.scheme, slidefric_gpu::config::Scheme::EulerTrapezoid);
    let sys = System::new(p.clone()).unwrap();
    let nx = p.nx as usize;
    let mut s = CpuStepper::<f64>::new(&sys, &slidefric_gpu::study::start_state(&sys));
    let (mut wx, mut wy, mut dx) = (vec![0.0; nx], vec![0.0; nx], vec![0.0; nx]);
    let (mut horizontal, mut literal) = (Vec::new(), Vec::new());
    // Over the whole collection: Σ over every sphere of F^base · w, the
    // contact energy at its start, and the time mean of −F_x^base.
    let (mut work_all, mut u_start, mut u_end) = (0.0, None, 0.0);
    let (mut fx_sum, mut fx_n) = (0.0, 0u64);
    for k in 0..p.steps {
        let t = k as f64 * p.dt;
        let before: Vec<[f64; 4]> = s.state_raw().to_vec();
        s.step_once(sys.schedule.position(t) + p.x_p0, true);
        if t < p.collect_from {
            continue;
        }
        let (obs, after) = (s.obs_raw(), s.state_raw());
        // The step's displacement is the one its force acts over
        // (euler-trapezoid, MODEL §5).
        let w = |i: usize| (after[i][0] - before[i][0], after[i][1] - before[i][1]);
        let u: f64 = obs.iter().map(|o| o.energies.contact).sum();
        u_start.get_or_insert(u);
        u_end = u;
        let mut fx_all = 0.0;
        for (i, o) in obs.iter().enumerate() {
            let (x, y) = w(i);
            work_all += o.forces.base_fx * x + o.forces.base_fy * y;
            fx_all += o.forces.base_fx;
        }
        fx_sum += -fx_all;
        fx_n += 1;
        for i in 0..nx {
            let (x, y) = w(i);
            wx[i] += obs[i].forces.base_fx * x;
            wy[i] += obs[i].forces.base_fy * y;
            dx[i] += x;
        }
        if dx.iter().sum::<f64>() / nx as f64 >= p.window {
            let mu = |f: &dyn Fn(usize) -> f64| {
                (0..nx)
                    .filter(|&i| dx[i].abs() > 1e-9 * p.window)
                    .map(|i| -f(i) / dx[i])
                    .sum::<f64>()
                    / p.normal_load
            };
            horizontal.push(mu(&|i| wx[i]));
            literal.push(mu(&|i| wx[i] + wy[i]));
            for v in [&mut wx, &mut wy, &mut dx] {
                v.iter_mut().for_each(|x| *x = 0.0);
            }
        }
    }
    let stats = |v: &[f64]| {
        let n = v.len() as f64;
        let m = v.iter().sum::<f64>() / n;
        let sd = (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        (m, sd / n.sqrt())
    };
    let (h, h_se) = stats(&horizontal);
    let (l, l_se) = stats(&literal);
    let force_mean = fx_sum / fx_n as f64 / p.normal_load;
    let du = u_end - u_start.unwrap();
    eprintln!(
        "default config, {} windows of {} l0: µ_d horizontal {h:.4} ± {h_se:.4}, literal (F_x dx + F_y dy) {l:.4} ± {l_se:.4}; time mean of −F_x^base/N {force_mean:.4}; Σ F^base·w over the collection {work_all:.3} against −ΔU_contact {:.3}",
        horizontal.len(),
        p.window,
        -du
    );
    assert!(horizontal.len() >= 10, "{} windows", horizontal.len());
    // The work of the base on every sphere is minus the contact energy's
    // change (elastic contacts), to the scheme's error: far below the
    // horizontal work the friction does over the same slip.
    let friction_work = force_mean * p.normal_load * p.window * horizontal.len() as f64;
    eprintln!("friction work over the windows {friction_work:.1}");
    assert!(
        (work_all + du).abs() < 0.05 * friction_work,
        "Σ F·w = {work_all} against −ΔU = {}; friction work {friction_work}",
        -du
    );
    // So the literal µ_d is about zero: consistent with 0 at 3 se and far
    // below the horizontal one.
    assert!(
        l.abs() < 3.0 * l_se.max(1e-3) && l.abs() < 0.25 * h,
        "literal {l} ± {l_se}, horizontal {h}"
    );
    // And the horizontal one weights force by displacement: below the
    // time mean of the force in this stick–slip.
    assert!(
        h < 0.8 * force_mean,
        "µ_d {h} against the force mean {force_mean}"
    );
}
