//! Junction adhesion and ageing on the GPU (issue 13, MODEL §7) against
//! the f32 CPU twin: every kernel (the per-step kernel, the one-workgroup
//! loop, the column walker, the ensemble) forms, ages and breaks the same
//! junctions at the same steps, so states, junction counts and lifetime
//! histograms agree bit for bit on llvmpipe; the slot overflow is the same
//! error; systems of one ensemble keep their own junction clocks.

mod common;
mod gpu_common;

use gpu_common::gpu;

use slidefric_gpu::config::Params;
use slidefric_gpu::cpu::CpuStepper;
use slidefric_gpu::gpu::{EnsReq, Ensemble, GpuContext, GpuOptions, GpuStepper, Mode};
use slidefric_gpu::stepper::JunctionCounts;
use slidefric_gpu::{study, Stepper, System};
use std::sync::Arc;

/// Breaks within a few hundred steps of sliding; β > 0 so that the ages
/// enter every break test.
const ADHESIVE: &str = "[adhesion]\nbreak_length = 0.004\n";
const AGEING: &str = "beta = 0.5\ntau_c = 0.05";

/// SMALL at `size` with ADHESIVE's [adhesion] and `more` keys of it, then
/// `extra` tables.
fn params_more(size: (u32, u32), more: &str, extra: &str) -> Params {
    let small = common::SMALL.replace("x = 16\ny = 4", &format!("x = {}\ny = {}", size.0, size.1));
    common::params(&format!("{small}\n{ADHESIVE}{more}\n{extra}"))
}

fn params(size: (u32, u32), extra: &str) -> Params {
    params_more(size, AGEING, extra)
}

/// The piston walls of steps k0 … k0 + n − 1, started 0.3 l0 into the
/// slider so that it slides from the first step.
fn walls(sys: &System, k0: usize, n: usize) -> Vec<f64> {
    (k0..k0 + n)
        .map(|k| sys.schedule.position(k as f64 * sys.params.dt) + sys.params.x_p0 + 0.3)
        .collect()
}

fn exact(ctx: &GpuContext) -> bool {
    ctx.is_llvmpipe()
}

fn same_state(what: &str, ctx: &GpuContext, cpu: &[[f32; 4]], gpu: &[[f32; 4]]) {
    assert_eq!(cpu.len(), gpu.len());
    for (i, (c, g)) in cpu.iter().zip(gpu).enumerate() {
        for f in 0..4 {
            let ok = if exact(ctx) {
                c[f] == g[f]
            } else {
                (c[f] - g[f]).abs() <= 1e-3 * (1.0 + c[f].abs())
            };
            assert!(
                ok,
                "{what}: sphere {i} field {f}: cpu {:e} vs gpu {:e}",
                c[f], g[f]
            );
        }
    }
}

fn same_counts(what: &str, ctx: &GpuContext, c: &JunctionCounts, g: &JunctionCounts) {
    if exact(ctx) {
        assert_eq!(c, g, "{what}: junction counts");
    }
}

/// `steps` steps in batches of `batch`, observed after each, with a
/// rebase by one column in the middle: the junctions must survive it.
/// Returns the CPU twin's totals.
fn trajectory(
    ctx: &Arc<GpuContext>,
    p: Params,
    opts: GpuOptions,
    steps: usize,
    batch: usize,
) -> (JunctionCounts, Mode) {
    let sys = System::new(p).unwrap();
    let st = study::start_state(&sys);
    let mut cpu = CpuStepper::<f32>::new(&sys, &st);
    let mut gpu = GpuStepper::new(ctx.clone(), &sys, &st, opts).unwrap();
    let what = format!("{} × {}, {:?}", sys.params.nx, sys.params.ny, gpu.mode());
    let mut total = JunctionCounts::default();
    let mut frame = 0;
    for (b, k0) in (0..steps).step_by(batch).enumerate() {
        if b == steps / batch / 2 {
            cpu.rebase(1).unwrap();
            gpu.rebase(1).unwrap();
            frame += 1;
        }
        let w: Vec<f64> = walls(&sys, k0, batch)
            .iter()
            .map(|x| x - frame as f64)
            .collect();
        cpu.advance(&w, b % 2 == 0).unwrap();
        gpu.advance(&w, b % 2 == 0).unwrap();
        let (oc, og) = (
            cpu.observe(b % 2 == 0).unwrap(),
            gpu.observe(b % 2 == 0).unwrap(),
        );
        same_counts(
            &format!("{what}, batch {b}"),
            ctx,
            &oc.flush.junctions,
            &og.flush.junctions,
        );
        if let (Some(sc), Some(sg)) = (oc.sample, og.sample) {
            assert_eq!(
                sc.junctions, sg.junctions,
                "{what}, batch {b}: junctions held"
            );
        }
        total.formed += oc.flush.junctions.formed;
        total.broken += oc.flush.junctions.broken;
        for (t, n) in total
            .lifetimes
            .iter_mut()
            .zip(&oc.flush.junctions.lifetimes)
        {
            *t += n;
        }
    }
    same_state(&what, ctx, cpu.state_raw(), &gpu.state_f32().unwrap());
    (total, gpu.mode())
}

/// (force_per_step, per_sphere_loop): the column walker on software
/// adapters (else the loop), the per-sphere loop, the per-step kernel.
const KERNELS: [(bool, bool); 3] = [(false, false), (false, true), (true, false)];

#[test]
fn every_kernel_forms_ages_and_breaks_the_twins_junctions() {
    let Some(ctx) = gpu() else { return };
    for (size, extra) in [
        ((16, 4), ""),
        ((13, 5), "[contact]\nrows = \"all\"\n[base]\njitter = 0.3\n"),
        ((9, 3), "[integrator]\nscheme = \"velocity-verlet\"\n"),
    ] {
        for (force_per_step, per_sphere_loop) in KERNELS {
            let opts = GpuOptions {
                force_per_step,
                per_sphere_loop,
                ..Default::default()
            };
            let (t, mode) = trajectory(&ctx, params(size, extra), opts, 3000, 250);
            eprintln!("{size:?} {extra:?} {mode:?}: {t:?}");
            // The test sees ageing only if junctions live for many steps
            // and break at several ages.
            assert!(t.formed > 20 && t.broken > 10, "{mode:?}: {t:?}");
            let bins = t.lifetimes.iter().filter(|&&n| n > 0).count();
            assert!(bins >= 2, "{mode:?}: lifetimes in {bins} bin(s): {t:?}");
            assert_eq!(t.lifetimes.iter().sum::<u64>(), t.broken);
        }
    }
}

#[test]
fn an_ensemble_keeps_each_systems_junctions_and_clock() {
    let Some(ctx) = gpu() else { return };
    for per_sphere in [false, true] {
        let ps = [
            params((12, 3), ""),
            params((12, 3), "[base]\nseed = 9\n"),
            params_more((12, 3), "beta = 1.0\ntau_c = 0.01", ""),
        ];
        let systems: Vec<System> = ps.into_iter().map(|p| System::new(p).unwrap()).collect();
        let refs: Vec<&System> = systems.iter().collect();
        let states: Vec<_> = systems.iter().map(study::start_state).collect();
        let mut ens = Ensemble::with_kernel(ctx.clone(), &refs, &states, per_sphere).unwrap();
        let mut cpus: Vec<_> = systems
            .iter()
            .zip(&states)
            .map(|(s, st)| CpuStepper::<f32>::new(s, st))
            .collect();
        let mut done = [0usize; 3];
        let mut broken = [0u64; 3];
        // Each system its own number of steps per round, observed in
        // different rounds: ages and counts must stay the system's own.
        for round in 0..48 {
            let all: Vec<(Vec<f64>, bool)> = (0..3)
                .map(|s| {
                    let n = [100, 37, 64][s] * ((round + s) % 3 != 0) as usize;
                    (walls(&systems[s], done[s], n), (round + s) % 2 == 0)
                })
                .collect();
            let reqs: Vec<Option<EnsReq>> = all
                .iter()
                .map(|(w, observe)| {
                    Some(EnsReq {
                        walls: w,
                        sample: false,
                        observe: *observe,
                    })
                })
                .collect();
            let obs = ens.round(&reqs).unwrap();
            for s in 0..3 {
                cpus[s].advance(&all[s].0, false).unwrap();
                done[s] += all[s].0.len();
                if all[s].1 {
                    let oc = cpus[s].observe(false).unwrap();
                    let og = obs[s].as_ref().expect("an observation");
                    let what = format!("system {s}, round {round}, {:?}", ens.mode());
                    same_counts(&what, &ctx, &oc.flush.junctions, &og.flush.junctions);
                    broken[s] += oc.flush.junctions.broken;
                } else {
                    assert!(obs[s].is_none());
                }
            }
        }
        for s in 0..3 {
            let what = format!("system {s}, {:?}", ens.mode());
            same_state(&what, &ctx, cpus[s].state_raw(), &ens.state_f32(s).unwrap());
            assert!(broken[s] > 3, "{what}: {} broken", broken[s]);
        }
    }
}

#[test]
fn running_out_of_slots_on_the_gpu_names_the_twins_step() {
    let Some(ctx) = gpu() else { return };
    let p = params_more((16, 4), "slots = 1\nbeta = 0.5", "[base]\njitter = 0.0\n");
    let sys = System::new(p).unwrap();
    let st = study::start_state(&sys);
    let w = walls(&sys, 0, 1000);
    let mut cpu = CpuStepper::<f32>::new(&sys, &st);
    let ce = cpu.advance(&w, false).unwrap_err().to_string();
    for (force_per_step, per_sphere_loop) in KERNELS {
        let opts = GpuOptions {
            force_per_step,
            per_sphere_loop,
            ..Default::default()
        };
        let mut gpu = GpuStepper::new(ctx.clone(), &sys, &st, opts).unwrap();
        gpu.advance(&w, false).unwrap();
        let ge = gpu.observe(false).unwrap_err().to_string();
        // Which sphere of that step is named first may differ (the
        // invocations race for the flag); the step and the fix may not.
        let at = |e: &str| {
            e.split("at step")
                .nth(1)
                .map(|s| s.split_whitespace().next().map(str::to_string))
        };
        assert_eq!(at(&ce), at(&ge), "cpu: {ce}\ngpu: {ge}");
        assert!(
            ge.contains("adhesion.slots") && ge.contains("1 junction slots"),
            "{ge}"
        );
    }
}

#[test]
fn an_ensemble_refuses_systems_of_different_slot_counts() {
    let Some(ctx) = gpu() else { return };
    let a = System::new(params((8, 2), "")).unwrap();
    let b = System::new(params_more((8, 2), "slots = 6\nbeta = 0.5", "")).unwrap();
    let c = System::new(common::params(
        &common::SMALL.replace("x = 16\ny = 4", "x = 8\ny = 2"),
    ))
    .unwrap();
    for other in [&b, &c] {
        let states = vec![study::start_state(&a), study::start_state(other)];
        let e = Ensemble::new(ctx.clone(), &[&a, other], &states)
            .err()
            .expect("refused")
            .to_string();
        assert!(e.contains("adhesion.slots"), "{e}");
    }
}

/// A run's config as summary.json holds it, as TOML without its sweep
/// (JSON nulls are keys left out).
fn run_toml(config: &serde_json::Value) -> String {
    fn strip(v: &mut serde_json::Value) {
        if let Some(m) = v.as_object_mut() {
            m.retain(|_, x| !x.is_null());
            m.values_mut().for_each(strip);
        }
    }
    let mut c = config.clone();
    strip(&mut c);
    let mut t: toml::Table = serde_json::from_value(c).unwrap();
    t.remove("sweep");
    t.to_string()
}

/// The f32 twin's run of a resolved config as summary.json holds it.
fn twin_run(config: &serde_json::Value) -> study::RunOutcome {
    let sys = System::new(common::params(&run_toml(config))).unwrap();
    let st = study::start_state(&sys);
    let mut cpu = CpuStepper::<f32>::new(&sys, &st);
    study::run(&sys, &mut cpu, &Default::default()).unwrap()
}

/// Formed, broken and each lifetime bin's count of summary.json's
/// junction_stats.
fn counts(j: &serde_json::Value) -> Vec<u64> {
    let mut c = vec![j["formed"].as_u64().unwrap(), j["broken"].as_u64().unwrap()];
    c.extend(
        j["lifetimes"]
            .as_array()
            .unwrap()
            .iter()
            .map(|b| b["count"].as_u64().unwrap()),
    );
    c
}

fn summary(dir: &std::path::Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

/// `sweep --backend vulkan` with adhesion runs ensembles grouped by slot
/// count (a kernel constant); each run's junction statistics and µ_d
/// windows are its f32 twin's, and `run` gives the same.
#[test]
fn gpu_runs_and_sweeps_with_adhesion_give_the_twins_results() {
    let Some(ctx) = gpu() else { return };
    let dir = tempfile::tempdir().unwrap();
    let toml = common::TINY_SWEEP.replace(
        "[sweep]",
        "[adhesion]\nbreak_length = 0.004\nbeta = 0.5\n[sweep]",
    ) + "[[sweep.param]]\nkey = \"adhesion.slots\"\nvalues = [4, 6]\n";
    let cfg = dir.path().join("sweep.toml");
    std::fs::write(&cfg, toml).unwrap();
    let out = dir.path().join("out");
    let o = common::bin()
        .args([
            "sweep",
            cfg.to_str().unwrap(),
            "--backend",
            "vulkan",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let mut slots_seen = std::collections::BTreeSet::new();
    for run in ["run_0000", "run_0005", "run_0006", "run_0011"] {
        let s = summary(&out.join("runs").join(run));
        let twin = twin_run(&s["config"]);
        let j = twin.results.junction_stats.clone().unwrap();
        slots_seen.insert(s["config"]["adhesion"]["slots"].as_i64());
        assert!(j.broken > 0, "{run}: {j:?}");
        if exact(&ctx) {
            assert_eq!(
                counts(&s["results"]["junction_stats"]),
                counts(&serde_json::to_value(&j).unwrap()),
                "{run}"
            );
            // serde_json parses floats to within an ulp.
            let windows = s["results"]["mu_d_windows"].as_array().unwrap();
            assert_eq!(windows.len(), twin.results.mu_d_windows.len(), "{run}");
            for (g, c) in windows.iter().zip(&twin.results.mu_d_windows) {
                let g = g.as_f64().unwrap();
                assert!(
                    (g - c).abs() <= 1e-15 * c.abs(),
                    "{run}: µ_d window {g} vs twin {c}"
                );
            }
        }
    }
    assert_eq!(
        slots_seen.len(),
        2,
        "both slot counts were run: {slots_seen:?}"
    );
    // A single run of the same config on the GPU.
    let s = summary(&out.join("runs/run_0006"));
    let one = dir.path().join("one.toml");
    std::fs::write(&one, run_toml(&s["config"])).unwrap();
    let o = common::bin()
        .args(["run", one.to_str().unwrap(), "--backend", "vulkan", "--out"])
        .arg(dir.path().join("one"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r = summary(&dir.path().join("one"));
    assert_eq!(
        counts(&r["results"]["junction_stats"]),
        counts(&s["results"]["junction_stats"])
    );
}

/// One slider sphere straight above base sphere 0 of a flat base, pressed
/// into it (a junction forms) and thrown upwards with next to no gravity and no
/// piston: the junction pulls it back with −k_sb ext while ext ≤ δ_b(τ),
/// τ its age, and breaks at the first step that starts beyond it — on
/// every backend, without ageing and with either ageing clock (MODEL §7):
/// "bonded" counts every step since it formed, "compressed" (the default)
/// only the steps that start with the junction compressed.
#[test]
fn one_junction_thrown_off_breaks_at_the_predicted_extension_and_age_on_every_backend() {
    let ctx = gpu();
    // (ageing, upward speed: enough to outrun the growing δ_b(τ)).
    for (ageing, v0) in [
        ("beta = 0.0", 2.5),
        ("beta = 1.0\ntau_c = 0.005\nageing_clock = \"bonded\"", 6.0),
        ("beta = 1.0\ntau_c = 0.005", 6.0),
    ] {
        let bonded = ageing.contains("bonded");
        let p = common::params(&format!(
            "{}\n[adhesion]\nbreak_length = 0.05\n{ageing}\n[load]\ng = -1e-3\n[base]\njitter = 0.0\n",
            common::SMALL.replace("x = 16\ny = 4", "x = 1\ny = 1")
        ));
        let sys = System::new(p).unwrap();
        let (k, dt, a) = (sys.params.k_sb, sys.params.dt, sys.params.adhesion.unwrap());
        let base = sys.base.table(|x| x);
        let [bx, bz] = base[(-sys.base.j_min) as usize];
        let st = vec![[bx, bz + 0.999, 0.0, v0]];
        let mut steppers: Vec<Box<dyn Stepper>> = vec![Box::new(CpuStepper::<f64>::new(&sys, &st))];
        if let Some(ctx) = &ctx {
            for force_per_step in [false, true] {
                let opts = GpuOptions {
                    force_per_step,
                    ..Default::default()
                };
                steppers.push(Box::new(
                    GpuStepper::new(ctx.clone(), &sys, &st, opts).unwrap(),
                ));
            }
        }
        for s in steppers.iter_mut() {
            let what = format!("{ageing:?}, {}", s.describe());
            let mut broke_at = None;
            let mut max_pull: f64 = 0.0;
            // Steps since step 0 that started with the junction stretched.
            let mut stretched = 0u32;
            for step in 0..400u32 {
                let [ux, y, ..] = s.read_state().unwrap()[0];
                let ext = ((ux - bx).powi(2) + (y - bz).powi(2)).sqrt() - 1.0;
                let age = step - stretched;
                let tau = age as f64 * dt;
                let limit = a.break_length * (1.0 + a.beta * (tau / a.tau_c).ln_1p());
                s.advance(&[-100.0], true).unwrap();
                let o = s.observe(true).unwrap();
                let (sm, j) = (o.sample.unwrap(), o.flush.junctions);
                if step == 0 {
                    assert_eq!(
                        (j.formed, sm.junctions),
                        (1, 1.0),
                        "{what}: formed on contact"
                    );
                    continue;
                }
                // f32 ulps of the state on the GPU, in ext and in the limit.
                let slack = 1e-5;
                if ext <= limit - slack {
                    assert_eq!(
                        (sm.junctions, j.broken),
                        (1.0, 0),
                        "{what}: step {step}, ext {ext} ≤ δ_b {limit}"
                    );
                    assert!(
                        (sm.base_fy + k * ext).abs() <= 1e-4 * k * a.break_length,
                        "{what}: step {step}: F = {} vs −k ext = {}",
                        sm.base_fy,
                        -k * ext
                    );
                    max_pull = max_pull.max(-sm.base_fy);
                    if ext > 0.0 && !bonded && a.beta > 0.0 {
                        stretched += 1;
                    }
                } else if ext > limit + slack {
                    assert_eq!(
                        (sm.junctions, j.broken),
                        (0.0, 1),
                        "{what}: step {step}, ext {ext} > δ_b {limit}"
                    );
                    assert_eq!(
                        j.lifetimes[32 - age.leading_zeros() as usize - 1],
                        1,
                        "{what}: lifetime bin of age {age}"
                    );
                    broke_at = Some((step, ext, limit));
                    break;
                }
            }
            let (step, ext, limit) = broke_at.unwrap_or_else(|| panic!("{what}: never broke"));
            // It broke within one step's stretch of δ_b(τ), after the largest
            // pull k δ_b(τ) (to that stretch).
            let stretch = v0 * dt;
            assert!(
                ext - limit < stretch,
                "{what}: broke at ext {ext}, δ_b {limit}"
            );
            assert!(
                (k * limit - max_pull) < k * stretch,
                "{what}: largest pull {max_pull} vs k δ_b {}",
                k * limit
            );
            if a.beta > 0.0 && bonded {
                assert!(
                    limit > 1.5 * a.break_length,
                    "{what}: ageing too weak to see ({limit} at step {step})"
                );
            }
            if a.beta > 0.0 && !bonded {
                // Thrown off at once, it aged only while still compressed.
                assert!(
                    step > 3 * (step - stretched) && limit < 1.5 * a.break_length,
                    "{what}: aged {} of {step} steps ({limit})",
                    step - stretched
                );
            }
            eprintln!("{what}: broke at step {step}, ext {ext:.5} vs δ_b(τ) {limit:.5}");
        }
    }
}

/// A restart across backends (issue 13 item 2): the CPU twin's state and
/// junction slots and clock, taken mid-slide with junctions held, continue
/// on the GPU (every kernel) exactly as the twin continues, and the GPU's
/// continue on the twin. A lost slot, clock or formation step would break
/// a junction at another step and split the trajectories.
#[test]
fn junction_state_carries_a_restart_from_either_backend_to_the_other() {
    let Some(ctx) = gpu() else { return };
    let sys = System::new(params((16, 4), "")).unwrap();
    let st = study::start_state(&sys);
    let (half, batch) = (600, 100);
    let to64 = |s: &[[f32; 4]]| -> Vec<[f64; 4]> {
        s.iter()
            .map(|v| [v[0] as f64, v[1] as f64, v[2] as f64, v[3] as f64])
            .collect()
    };
    for (force_per_step, per_sphere_loop) in KERNELS {
        let opts = GpuOptions {
            force_per_step,
            per_sphere_loop,
            ..Default::default()
        };
        // The first half on the twin.
        let mut cpu = CpuStepper::<f32>::new(&sys, &st);
        for k0 in (0..half).step_by(batch) {
            cpu.advance(&walls(&sys, k0, batch), false).unwrap();
        }
        cpu.observe(false).unwrap(); // the first half's statistics
        let held = cpu.junctions().slots.iter().filter(|s| s.b >= 0).count();
        assert!(
            held > 0,
            "no junction held at the restart: the test is void"
        );
        let snap = to64(cpu.state_raw());
        let mut gpu = GpuStepper::new(ctx.clone(), &sys, &snap, opts).unwrap();
        let what = format!("{:?}", gpu.mode());
        gpu.set_junctions(&cpu.junctions().slots, cpu.junctions().step)
            .unwrap();
        let (slots, step) = gpu.junctions().unwrap();
        assert_eq!(slots, cpu.junctions().slots, "{what}: slots as written");
        assert_eq!(step, half as u32, "{what}: the clock as written");
        // The second half on both, then GPU → twin for a third stretch.
        let (mut formed, mut broken) = (0, 0);
        for k0 in (half..2 * half).step_by(batch) {
            let w = walls(&sys, k0, batch);
            cpu.advance(&w, false).unwrap();
            gpu.advance(&w, false).unwrap();
            let (oc, og) = (cpu.observe(false).unwrap(), gpu.observe(false).unwrap());
            same_counts(&what, &ctx, &oc.flush.junctions, &og.flush.junctions);
            formed += oc.flush.junctions.formed;
            broken += oc.flush.junctions.broken;
        }
        assert!(
            formed > 0 && broken > 0,
            "{what}: no junction formed ({formed}) or broke ({broken}) after the restart"
        );
        same_state(
            &format!("{what}, CPU → GPU"),
            &ctx,
            cpu.state_raw(),
            &gpu.state_f32().unwrap(),
        );
        let (slots, step) = gpu.junctions().unwrap();
        if exact(&ctx) {
            assert_eq!(
                slots,
                cpu.junctions().slots,
                "{what}: slots after the restart"
            );
        }
        assert_eq!(
            step,
            cpu.junctions().step,
            "{what}: clocks after the restart"
        );
        let mut back = CpuStepper::<f32>::new(&sys, &to64(&gpu.state_f32().unwrap()));
        let mut j = back.junctions().clone();
        (j.slots, j.step) = (slots, step);
        back.set_junctions(j);
        for k0 in (2 * half..3 * half).step_by(batch) {
            let w = walls(&sys, k0, batch);
            back.advance(&w, false).unwrap();
            gpu.advance(&w, false).unwrap();
        }
        same_state(
            &format!("{what}, GPU → CPU"),
            &ctx,
            back.state_raw(),
            &gpu.state_f32().unwrap(),
        );
    }
}
