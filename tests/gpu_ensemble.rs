//! The ensemble kernel (issue 4 item 2): independent small systems in the
//! same dispatches give exactly what each gives alone on the CPU twin.

mod common;
mod gpu_common;

use slidefric_gpu::cpu::CpuStepper;
use slidefric_gpu::gpu::{Api, EnsReq, Ensemble, GpuContext};
use slidefric_gpu::{study, Stepper, System};

/// Both step kernels: the column walker (software adapters' default) and
/// the invocation per sphere.
#[test]
fn ensemble_members_match_their_cpu_twins_step_for_step() {
    let Some(ctx) = gpu_common::gpu() else { return };
    for per_sphere_loop in [false, true] {
        members_match(&ctx, per_sphere_loop);
    }
}

fn members_match(ctx: &std::sync::Arc<slidefric_gpu::gpu::GpuContext>, per_sphere_loop: bool) {
    let systems: Vec<System> = [
        ("0.1", "-1.0", 1, "bottom"),
        ("0.3", "-2.0", 2, "bottom"),
        ("0.05", "-0.5", 3, "all"),
    ]
    .iter()
    .map(|(v, g, seed, rows)| {
        let t = format!(
            "{}\n[load]\ng = {g}\n[base]\nseed = {seed}\n[contact]\nrows = \"{rows}\"\n",
            common::SMALL.replace("v = 0.2", &format!("v = {v}"))
        );
        System::new(common::params(&t)).unwrap()
    })
    .collect();
    let states: Vec<_> = systems.iter().map(study::start_state).collect();
    let refs: Vec<&System> = systems.iter().collect();
    let mut ens = Ensemble::with_kernel(ctx.clone(), &refs, &states, per_sphere_loop).unwrap();
    let mut cpus: Vec<CpuStepper<f32>> = systems
        .iter()
        .zip(&states)
        .map(|(s, st)| CpuStepper::new(s, st))
        .collect();
    let mut k0 = [0usize; 3];
    for round in 0..12 {
        // Different lengths per system and per round; system 2 sits out
        // every third round; all observe on even rounds.
        let lens = [300usize, 170, if round % 3 == 2 { 0 } else { 230 }];
        let walls: Vec<Vec<f64>> = (0..3)
            .map(|s| {
                (k0[s]..k0[s] + lens[s])
                    .map(|k| {
                        systems[s]
                            .schedule
                            .position(k as f64 * systems[s].params.dt)
                            + 1.0
                            + 0.2
                            - ens.frame(s) as f64
                    })
                    .collect()
            })
            .collect();
        let reqs: Vec<Option<EnsReq>> = (0..3)
            .map(|s| {
                (lens[s] > 0).then(|| EnsReq {
                    walls: &walls[s],
                    sample: round % 2 == 0,
                    observe: round % 2 == 0,
                })
            })
            .collect();
        let got = ens.round(&reqs).unwrap();
        for s in 0..3 {
            if lens[s] == 0 {
                assert!(got[s].is_none());
                continue;
            }
            cpus[s].advance(&walls[s], round % 2 == 0).unwrap();
            k0[s] += lens[s];
            if round % 2 == 0 {
                let oc = cpus[s].observe(true).unwrap();
                let og = got[s].clone().unwrap();
                assert_eq!(
                    oc.sample.unwrap().junctions,
                    og.sample.unwrap().junctions,
                    "system {s} round {round} (per-sphere kernel {per_sphere_loop})"
                );
                for (a, b) in [
                    (oc.flush.piston_work, og.flush.piston_work),
                    (oc.flush.piston_impulse, og.flush.piston_impulse),
                    (oc.flush.base_impulse_x, og.flush.base_impulse_x),
                    (oc.flush.base_impulse_y, og.flush.base_impulse_y),
                ] {
                    assert!((a - b).abs() <= 1e-5 * (1.0 + a.abs()), "{a} vs {b}");
                }
                assert_eq!(oc.flush.trail_max as f32, og.flush.trail_max as f32);
            }
        }
        if round == 5 {
            ens.rebase(1, 1);
            cpus[1].rebase(1).unwrap();
        }
    }
    for (s, cpu) in cpus.iter().enumerate() {
        let g = ens.state_f32(s).unwrap();
        for (i, (c, gg)) in cpu.state_raw().iter().zip(&g).enumerate() {
            if ctx.is_llvmpipe() {
                assert_eq!(
                    c, gg,
                    "system {s} sphere {i} (per-sphere kernel {per_sphere_loop})"
                );
            } else {
                for f in 0..4 {
                    assert!(
                        (c[f] - gg[f]).abs() < 1e-3 * (1.0 + c[f].abs()),
                        "system {s} sphere {i} field {f}"
                    );
                }
            }
        }
    }
}

/// A batch longer than one round samples in its first round and is observed
/// in its last: the observation must still carry that sample.
#[test]
fn a_batch_split_over_rounds_keeps_its_sample() {
    let Some(ctx) = gpu_common::gpu() else { return };
    let sys = System::new(common::params(common::SMALL)).unwrap();
    let st = study::start_state(&sys);
    let mut ens = Ensemble::new(ctx.clone(), &[&sys], std::slice::from_ref(&st)).unwrap();
    let mut cpu = CpuStepper::<f32>::new(&sys, &st);
    let walls: Vec<f64> = (0..350)
        .map(|k| sys.schedule.position(k as f64 * sys.params.dt) + 1.2)
        .collect();
    let (a, b) = walls.split_at(200);
    let first = ens
        .round(&[Some(EnsReq {
            walls: a,
            sample: true,
            observe: false,
        })])
        .unwrap();
    assert!(first[0].is_none());
    let got = ens
        .round(&[Some(EnsReq {
            walls: b,
            sample: false,
            observe: true,
        })])
        .unwrap()[0]
        .clone()
        .unwrap();
    cpu.advance(&walls, true).unwrap();
    let want = cpu.observe(true).unwrap();
    let (sw, sg) = (
        want.sample.unwrap(),
        got.sample.expect("the sample of round 1 was lost"),
    );
    assert_eq!(sw.junctions, sg.junctions);
    assert!((sw.kinetic - sg.kinetic).abs() <= 1e-4 * sw.kinetic);
    // A round with a request per system is required.
    assert!(ens.round(&[]).is_err());
}

/// An ensemble that does not fit the device's limits is refused with an
/// error naming the limit (the sweep then runs its members one by one),
/// never a wgpu validation panic. The limits are lowered on a context of
/// our own; the device itself could hold these buffers.
#[test]
fn an_ensemble_beyond_the_device_limits_is_refused_naming_the_limit() {
    if gpu_common::gpu().is_none() {
        return;
    }
    let sys = System::new(common::params(common::SMALL)).unwrap();
    let st = study::start_state(&sys);
    let refused = |edit: &dyn Fn(&mut wgpu::Limits)| {
        let mut c = GpuContext::new(Api::Any, None).unwrap();
        edit(&mut c.limits);
        let ctx = std::sync::Arc::new(c);
        Ensemble::new(ctx, &[&sys, &sys], &[st.clone(), st.clone()])
            .err()
            .expect("refused")
            .to_string()
    };
    // 2 × 64 spheres of state fit in 4 KiB; 2 × 4 KiB of walls do not.
    let e = refused(&|l| l.max_storage_buffer_binding_size = 4096);
    assert!(
        e.contains("walls") && e.contains("max_storage_buffer_binding_size = 4096"),
        "{e}"
    );
    let e = refused(&|l| l.max_storage_buffers_per_shader_stage = 8);
    assert!(
        e.contains("max_storage_buffers_per_shader_stage = 8"),
        "{e}"
    );
}
