//! GPU vs CPU twin (issue 3 item 4): force laws on a grid of inputs, one
//! step per sphere and field, 1000-step trajectories, a long run's µ_d, and
//! GPU determinism. On llvmpipe (a)–(c) are bit-exact; on other adapters a
//! tolerance applies (real GPUs fuse a*b+c into FMA).

mod common;

use slidefric_gpu::config::Params;
use slidefric_gpu::cpu::CpuStepper;
use slidefric_gpu::gpu::{Api, GpuContext, GpuOptions, GpuStepper, Mode};
use slidefric_gpu::{study, Stepper, System};
use std::sync::{Arc, OnceLock};

/// The shared device, or None (with a loud message) when no adapter exists.
/// With SLIDEFRIC_REQUIRE_GPU=1 a missing adapter fails the test instead.
fn gpu() -> Option<Arc<GpuContext>> {
    static CTX: OnceLock<Option<Arc<GpuContext>>> = OnceLock::new();
    CTX.get_or_init(|| match GpuContext::new(Api::Any, None) {
        Ok(c) => Some(Arc::new(c)),
        Err(e) => {
            if std::env::var("SLIDEFRIC_REQUIRE_GPU").is_ok_and(|v| v == "1") {
                panic!("SLIDEFRIC_REQUIRE_GPU=1 but no GPU adapter: {e}");
            }
            eprintln!("\n*** SKIPPING GPU TEST: no GPU adapter ({e}) ***\n");
            None
        }
    })
    .clone()
}

/// Relative tolerance: 0 on llvmpipe (bit-exact), else FMA-sized.
fn tol(ctx: &GpuContext, steps: usize) -> f32 {
    if ctx.is_llvmpipe() {
        0.0
    } else {
        1e-5 * (1.0 + steps as f32).sqrt() * 10.0
    }
}

fn compare(what: &str, cpu: &[[f32; 4]], gpu: &[[f32; 4]], tol: f32, scale: f32) {
    assert_eq!(cpu.len(), gpu.len());
    const FIELDS: [&str; 4] = ["ux", "y", "vx", "vy"];
    for (i, (c, g)) in cpu.iter().zip(gpu).enumerate() {
        for f in 0..4 {
            let ok = if tol == 0.0 {
                c[f] == g[f]
            } else {
                (c[f] - g[f]).abs() <= tol * (scale + c[f].abs())
            };
            assert!(
                ok,
                "{what}: sphere {i} field {} differs: cpu {:e} vs gpu {:e}",
                FIELDS[f], c[f], g[f]
            );
        }
    }
}

fn params_with(extra: &str) -> Params {
    common::params(&format!("{}\n{extra}", common::SMALL))
}

fn pair(
    p: Params,
    ctx: &Arc<GpuContext>,
    opts: GpuOptions,
    perturb: bool,
) -> (System, CpuStepper<f32>, GpuStepper) {
    let sys = System::new(p).unwrap();
    let mut st = study::start_state(&sys);
    if perturb {
        for (i, s) in st.iter_mut().enumerate() {
            let a = i as f64;
            s[0] += 0.02 * (a * 0.7).sin();
            s[1] -= 0.05 + 0.02 * (a * 1.3).cos();
            s[2] = 0.1 * (a * 0.3).sin();
            s[3] = 0.1 * (a * 0.9).cos();
        }
    }
    let cpu = CpuStepper::<f32>::new(&sys, &st);
    let gpu = GpuStepper::new(ctx.clone(), &sys, &st, opts).unwrap();
    (sys, cpu, gpu)
}

fn walls(sys: &System, k0: usize, n: usize) -> Vec<f64> {
    (k0..k0 + n)
        .map(|k| sys.schedule.position(k as f64 * sys.params.dt) + sys.params.x_p0 + 0.3)
        .collect()
}

#[test]
fn one_step_matches_per_sphere_and_field_in_both_modes() {
    let Some(ctx) = gpu() else { return };
    for force_per_step in [false, true] {
        for extra in [
            "",
            "[integrator]\nscheme = \"velocity-verlet\"\n",
            "[contact]\nrows = \"all\"\n[load]\ntop_force = 10.0\n",
        ] {
            let (sys, mut cpu, mut gpu) = pair(
                params_with(extra),
                &ctx,
                GpuOptions { force_per_step },
                true,
            );
            assert_eq!(matches!(gpu.mode(), Mode::PerStep), force_per_step);
            let w = walls(&sys, 0, 1);
            cpu.advance(&w, true).unwrap();
            gpu.advance(&w, true).unwrap();
            let t = tol(&ctx, 1);
            compare(
                &format!("one step ({extra:?}, per-step {force_per_step})"),
                cpu.state_raw(),
                &gpu.state_f32().unwrap(),
                t,
                1.0,
            );
            let (oc, og) = (cpu.observe(true).unwrap(), gpu.observe(true).unwrap());
            let (sc, sg) = (oc.sample.unwrap(), og.sample.unwrap());
            assert!(sc.junctions > 0.0 && sc.piston_f > 0.0);
            assert_eq!(sc.junctions, sg.junctions);
            for (name, a, b) in [
                ("base_fx", sc.base_fx, sg.base_fx),
                ("base_fy", sc.base_fy, sg.base_fy),
                ("kinetic", sc.kinetic, sg.kinetic),
                ("lattice", sc.lattice, sg.lattice),
                ("piston_f", sc.piston_f, sg.piston_f),
            ] {
                assert!(
                    (a - b).abs() <= 1e-5 * (1.0 + a.abs()),
                    "{name}: cpu {a} vs gpu {b}"
                );
            }
            for (k, (a, b)) in oc
                .flush
                .bottom_work
                .iter()
                .zip(&og.flush.bottom_work)
                .enumerate()
            {
                assert!(
                    (a - b).abs() <= 1e-6 * (1.0 + a.abs()),
                    "bottom_work[{k}]: {a} vs {b}"
                );
            }
            assert_eq!(oc.flush.trail_max as f32, og.flush.trail_max as f32);
        }
    }
}

#[test]
fn thousand_step_trajectories_match_on_jittered_and_sine_bases() {
    let Some(ctx) = gpu() else { return };
    for extra in [
        "[base]\njitter = 0.3\n",
        "[base]\njitter = 0.1\n[base.topography]\nkind = \"sine\"\namplitude = 0.3\nwavelength = 7.0\n",
    ] {
        for force_per_step in [false, true] {
            let (sys, mut cpu, mut gpu) = pair(params_with(extra), &ctx, GpuOptions { force_per_step }, false);
            let w = walls(&sys, 0, 1000);
            for chunk in w.chunks(250) {
                cpu.advance(chunk, true).unwrap();
                gpu.advance(chunk, true).unwrap();
                cpu.observe(true).unwrap();
                gpu.observe(true).unwrap();
            }
            compare(&format!("1000 steps ({extra:?}, per-step {force_per_step})"), cpu.state_raw(), &gpu.state_f32().unwrap(), tol(&ctx, 1000), 10.0);
        }
    }
}
