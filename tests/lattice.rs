//! The lattice as an elastic solid, and a slider at rest on the base (MODEL §1, §2).

mod common;

use slidefric_gpu::config::{resolve, Config};
use slidefric_gpu::cpu::CpuStepper;
use slidefric_gpu::{Stepper, System};

/// MODEL §2: with k2 = k1/2 the lattice is isotropic with E = 4 k1 / (3 l0)
/// and Poisson's ratio 1/3. Strain the lattice affinely in uniaxial stress
/// (εyy = −εxx/3), read the forces from one Euler step (v' = F dt from rest),
/// and get E from the force transmitted across a vertical cut. The config is
/// in SI units, so this checks the chain E → k1' → forces → E.
#[test]
fn lattice_young_modulus_is_4k1_over_3l0() {
    let (e_pa, l0, rho, t0) = (1.0e7, 1.0e-3, 1000.0, 1.0e-4);
    let cfg = Config::from_toml_str(
        &format!(
            "units = \"si\"\n[slider]\nx = 24\ny = 96\n[material]\ne = {e_pa}\nrho = {rho}\nl0 = {l0}\nt0 = {t0}\nq = 0.0\n\
             [piston]\nv = 0.01\nt_a = 0.01\n[load]\ng = -9.81\n[run]\ndistance = 0.01\nwindow = 0.002\n[base]\njitter = 0.0\n"
        ),
        "test",
    )
    .unwrap();
    let mut p = resolve(&cfg, None).unwrap();
    p.g = 0.0;
    p.dt = 1.0;
    p.scheme = slidefric_gpu::config::Scheme::EulerTrapezoid;
    let scales = p.scales.unwrap();
    let sys = System::new(p).unwrap();
    let (nx, ny) = (sys.params.nx as usize, sys.params.ny as usize);
    let exx = 1e-5;
    let eyy = -exx / 3.0;
    let y0 = sys.initial_height();
    let mut st = sys.initial_state();
    for row in 0..ny {
        for col in 0..nx {
            st[row * nx + col] = [exx * col as f64, y0 + (1.0 + eyy) * row as f64, 0.0, 0.0];
        }
    }
    let mut s = CpuStepper::<f64>::new(&sys, &st);
    s.step_once(-1.0e3, false);
    let f: Vec<[f64; 2]> = s.state_raw().iter().map(|v| [v[2], v[3]]).collect();
    // Interior spheres are in equilibrium in the affine state.
    let max_interior = (2..ny - 2)
        .flat_map(|r| (2..nx - 2).map(move |c| (r, c)))
        .map(|(r, c)| f[r * nx + c][0].abs().max(f[r * nx + c][1].abs()))
        .fold(0.0, f64::max);
    // Force across the cut between columns c and c+1: Σ F_x over columns ≤ c.
    let cut = nx / 2;
    let f_cut: f64 = (0..ny)
        .flat_map(|r| (0..=cut).map(move |c| (r, c)))
        .map(|(r, c)| f[r * nx + c][0])
        .sum();
    let k1 = sys.params.k1;
    assert!(
        max_interior < 1e-6 * k1 * exx,
        "interior not in equilibrium: {max_interior}"
    );
    // Lateral stress free: Σ F_y over the rows above a horizontal cut
    // vanishes but for the two edge columns (one diagonal each, k1 εxx / 3).
    let f_vert: f64 = (ny / 2..ny)
        .flat_map(|r| (0..nx).map(move |c| (r, c)))
        .map(|(r, c)| f[r * nx + c][1])
        .sum();
    assert!(f_vert.abs() < 1.01 * k1 * exx / 3.0, "σ_yy ≠ 0: {f_vert}");
    // σ = F / (Y l0 · l0 thickness), E = σ / εxx, in SI.
    let f_si = f_cut * scales.force();
    let e_measured = f_si / (ny as f64 * l0 * l0) / exx;
    assert!(
        (e_measured / e_pa - 1.0).abs() < 0.01,
        "E = {e_measured:e} Pa vs {e_pa:e} Pa"
    );
    // The reduced-unit statement of the same: E' = 4 k1' / 3.
    assert!((f_cut / ny as f64 / exx / (4.0 * k1 / 3.0) - 1.0).abs() < 0.01);
}

/// A slider resting on a flat jittered base under gravity: the base's normal
/// forces add up to N = −m X Y g, and the tangential ones to zero.
#[test]
fn resting_slider_base_forces_sum_to_the_load() {
    let p = common::params(&format!(
        "{}\n[load]\ng = -2.0\n",
        common::SMALL.replace("q = 0.1", "q = 1.0")
    ));
    let n_load = p.normal_load;
    assert_eq!(n_load, 2.0 * 16.0 * 4.0);
    let steps = (60.0 / p.dt) as usize;
    let (_, mut s) = common::stepper(p, None);
    for _ in 0..steps {
        s.step_once(-100.0, false);
    }
    s.advance(&[-100.0], true).unwrap();
    let o = s.observe(true).unwrap().sample.unwrap();
    assert!(
        (o.base_fy / n_load - 1.0).abs() < 1e-3,
        "ΣF_y = {} vs N = {n_load}",
        o.base_fy
    );
    assert!(o.base_fx.abs() < 1e-3 * n_load, "ΣF_x = {}", o.base_fx);
    assert!(o.kinetic < 1e-6 * n_load, "not at rest: KE = {}", o.kinetic);
    assert!(
        o.bottom_in_contact >= 8.0,
        "the slider rests on the base: {}",
        o.bottom_in_contact
    );
}

/// The top load [ext] and gravity give the same normal force for the same N.
#[test]
fn top_load_and_gravity_press_equally() {
    let run = |extra: &str| {
        let p = common::params(&format!(
            "{}\n{extra}",
            common::SMALL.replace("q = 0.1", "q = 1.0")
        ));
        let steps = (60.0 / p.dt) as usize;
        let n = p.normal_load;
        let (_, mut s) = common::stepper(p, None);
        for _ in 0..steps {
            s.step_once(-100.0, false);
        }
        s.advance(&[-100.0], true).unwrap();
        (s.observe(true).unwrap().sample.unwrap().base_fy, n)
    };
    let (fg, ng) = run("[load]\ng = -2.0\n");
    let (ft, nt) = run("[load]\ng = -1.0\ntop_force = 64.0\n");
    assert_eq!(ng, nt);
    assert!((fg / ft - 1.0).abs() < 1e-3, "{fg} vs {ft}");
}
