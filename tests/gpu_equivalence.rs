//! GPU vs CPU twin (issue 3 item 4): force laws on a grid of inputs, one
//! step per sphere and field, 1000-step trajectories, a long run's µ_d, and
//! GPU determinism. On llvmpipe (a)–(c) are bit-exact; on other adapters a
//! tolerance applies (real GPUs fuse a*b+c into FMA).

mod common;
mod gpu_common;

use gpu_common::gpu;

use slidefric_gpu::config::Params;
use slidefric_gpu::cpu::CpuStepper;
use slidefric_gpu::gpu::{GpuContext, GpuOptions, GpuStepper, Mode};
use slidefric_gpu::{study, Stepper, System};
use std::sync::Arc;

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

/// (force_per_step, per_sphere_loop): the default loop kernel (columns on
/// software adapters), the per-sphere loop kernel, and the per-step kernel.
const LOOP_AND_PER_STEP: [(bool, bool); 3] = [(false, false), (false, true), (true, false)];

fn walls(sys: &System, k0: usize, n: usize) -> Vec<f64> {
    (k0..k0 + n)
        .map(|k| sys.schedule.position(k as f64 * sys.params.dt) + sys.params.x_p0 + 0.3)
        .collect()
}

#[test]
fn one_step_matches_per_sphere_and_field_in_both_modes() {
    let Some(ctx) = gpu() else { return };
    for (force_per_step, per_sphere_loop) in LOOP_AND_PER_STEP {
        for extra in [
            "",
            "[integrator]\nscheme = \"velocity-verlet\"\n",
            "[contact]\nrows = \"all\"\n[load]\ntop_force = 10.0\n",
        ] {
            let (sys, mut cpu, mut gpu) = pair(
                params_with(extra),
                &ctx,
                GpuOptions {
                    force_per_step,
                    per_sphere_loop,
                    ..Default::default()
                },
                true,
            );
            assert_eq!(matches!(gpu.mode(), Mode::PerStep { .. }), force_per_step);
            let w = walls(&sys, 0, 1);
            cpu.advance(&w, true).unwrap();
            gpu.advance(&w, true).unwrap();
            let t = tol(&ctx, 1);
            compare(
                &format!("one step ({extra:?}, {:?})", gpu.mode()),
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

/// 40 steps of an `nx` × `ny` slider (contact rows `rows`), observed every
/// 20: the state bit for bit (on llvmpipe), the lattice energy and the
/// trail. Returns the mode the stepper chose.
fn forty_steps_match(
    ctx: &Arc<GpuContext>,
    nx: usize,
    ny: usize,
    rows: &str,
    opts: GpuOptions,
) -> Mode {
    let p = common::params(&format!(
        "{}\n[contact]\nrows = \"{rows}\"\n",
        common::SMALL.replace("x = 16\ny = 4", &format!("x = {nx}\ny = {ny}"))
    ));
    forty_steps_of(ctx, p, &format!("{nx}×{ny} ({rows})"), opts)
}

/// `forty_steps_match` for any parameters.
fn forty_steps_of(ctx: &Arc<GpuContext>, p: Params, what: &str, opts: GpuOptions) -> Mode {
    let (sys, mut cpu, mut gpu) = pair(p, ctx, opts, true);
    let what = format!("{what}, {:?}", gpu.mode());
    let w = walls(&sys, 0, 40);
    for chunk in w.chunks(20) {
        cpu.advance(chunk, true).unwrap();
        gpu.advance(chunk, true).unwrap();
        let (oc, og) = (cpu.observe(true).unwrap(), gpu.observe(true).unwrap());
        let (sc, sg) = (oc.sample.unwrap(), og.sample.unwrap());
        // The sums over spheres are reduced in another order on each
        // side; the per-sphere terms agree (one_step_matches_…).
        let (a, b) = (sc.lattice, sg.lattice);
        assert!(
            (a - b).abs() <= 1e-5 * (1.0 + a.abs()),
            "{what}: lattice energy cpu {a} vs gpu {b}"
        );
        // The flush sums: the per-step kernel adds the rows above 0 per
        // strip and the column walker its impulses per column, the CPU per
        // sphere, so only the order of the f32 sums differs; a strip or a
        // row left out or added twice would not be close.
        let f = |o: &slidefric_gpu::stepper::Observation| {
            [
                o.flush.piston_work,
                o.flush.dissipation,
                o.flush.piston_impulse,
                o.flush.base_impulse_x,
                o.flush.base_impulse_y,
            ]
        };
        let names = [
            "piston work",
            "dissipation",
            "piston impulse",
            "base impulse x",
            "base impulse y",
        ];
        for ((name, a), b) in names.iter().zip(f(&oc)).zip(f(&og)) {
            assert!(
                (a - b).abs() <= 1e-5 * a.abs() && a != 0.0,
                "{what}: {name} cpu {a} vs gpu {b}"
            );
        }
        for (k, (a, b)) in oc
            .flush
            .bottom_work
            .iter()
            .zip(&og.flush.bottom_work)
            .enumerate()
        {
            assert_eq!(*a as f32, *b as f32, "{what}: bottom_work[{k}]");
        }
        assert_eq!(
            oc.flush.trail_max as f32, og.flush.trail_max as f32,
            "{what}: trail max"
        );
        assert_eq!(
            oc.flush.trail_min as f32, og.flush.trail_min as f32,
            "{what}: trail min"
        );
    }
    compare(
        &format!("{what}, 40 steps"),
        cpu.state_raw(),
        &gpu.state_f32().unwrap(),
        tol(ctx, 40),
        1.0,
    );
    gpu.mode()
}

/// The per-step kernel walks strips of `strip` columns × 2 rows and computes
/// each bond inside a strip once; odd row counts, ragged last strips and
/// strips wider than the slider must give the gather's bits all the same.
/// rows = "all" runs one pipeline over every row pair; "bottom" runs the
/// bottom pair with contacts and the pairs above without (two passes).
#[test]
fn strips_of_any_width_match_on_odd_sizes() {
    let Some(ctx) = gpu() else { return };
    for (nx, ny, rows) in [
        (13, 5, "all"),
        (9, 2, "all"),
        (24, 7, "bottom"),
        (5, 3, "bottom"),
        (11, 6, "all"),
        (8, 9, "bottom"),
    ] {
        for (strip, strip_rows) in [(1, 4), (3, 1), (8, 4), (16, 3), (8, 2), (3, 4)] {
            let opts = GpuOptions {
                force_per_step: true,
                strip: Some(strip),
                rows: Some(strip_rows),
                ..Default::default()
            };
            assert_eq!(
                forty_steps_match(&ctx, nx, ny, rows, opts),
                Mode::PerStep {
                    strip,
                    rows: strip_rows
                }
            );
        }
    }
}

/// On software adapters small sliders run step_columns.wgsl: an invocation
/// walks a column, reuses each vertical bond for both ends and compiles the
/// contacts only into row 0 (or every row with rows = "all"). Single rows,
/// single columns, odd sizes and the largest slider that fits must give the
/// gather's bits all the same.
#[test]
fn column_walkers_match_on_odd_sizes() {
    let Some(ctx) = gpu() else { return };
    if ctx.info.device_type != wgpu::DeviceType::Cpu {
        eprintln!(
            "column walkers: {} is not a software adapter, skipped",
            ctx.info.name
        );
        return;
    }
    for (nx, ny, rows) in [
        (13, 5, "all"),
        (9, 2, "bottom"),
        (7, 1, "bottom"),
        (1, 6, "all"),
        (24, 7, "bottom"),
        (26, 26, "bottom"),
        (3, 40, "all"),
    ] {
        let mode = forty_steps_match(&ctx, nx, ny, rows, GpuOptions::default());
        assert!(
            matches!(mode, Mode::Columns { workgroup } if workgroup as usize >= nx),
            "{nx}×{ny}: {mode:?}"
        );
    }
}

/// The attached load point (pulling and pushing column 0, all rows or
/// some) and the direct effect s(v) (MODEL §2, §7 [ext]) in every kernel:
/// the twin's bits after 40 steps. The perturbed start has spheres ahead
/// of and behind the load point and moving both ways.
#[test]
fn the_attached_load_point_and_the_direct_effect_match_in_every_kernel() {
    let Some(ctx) = gpu() else { return };
    let attached = "[piston]\nv = 0.2\nt_a = 5.0\ndriver = \"attached\"\nstiffness = 300.0\n";
    let rows = "[piston]\nv = 0.2\nt_a = 5.0\ndriver = \"attached\"\nstiffness_over_k1 = 2.0\nattach_rows = [1, 2]\n";
    let direct = "[contact]\nrows = \"all\"\nalpha = 0.3\nv_ref = 0.01\n";
    let verlet = "[integrator]\nscheme = \"velocity-verlet\"\n";
    let small = common::SMALL.replace("[piston]\nv = 0.2\nt_a = 5.0\n", "");
    for (name, extra) in [
        ("attached", attached.to_string()),
        ("attached rows 1–2", format!("{rows}{verlet}")),
        ("direct", format!("{direct}[piston]\nv = 0.2\nt_a = 5.0\n")),
        (
            "attached + direct, verlet",
            format!("{attached}{direct}{verlet}"),
        ),
    ] {
        let p = common::params(&format!("{small}\n{extra}"));
        assert!(p.load_point.is_some() || p.direct.is_some(), "{name}");
        let mut modes = LOOP_AND_PER_STEP
            .map(|(force_per_step, per_sphere_loop)| GpuOptions {
                force_per_step,
                per_sphere_loop,
                ..Default::default()
            })
            .to_vec();
        modes.push(GpuOptions {
            force_per_step: true,
            strip: Some(3),
            rows: Some(1),
            ..Default::default()
        });
        for opts in modes {
            forty_steps_of(&ctx, p.clone(), name, opts);
        }
    }
}

/// A slider sunk 2.3 l0 into the base, so that rows 1 and 2 are within
/// reach of the base spheres: with rows = "all" every kernel must add those
/// junctions (the per-step kernel and the column walker compile contacts
/// into the rows above 0 only then) and match the CPU twin bit for bit.
#[test]
fn rows_above_the_bottom_meet_the_base_in_every_kernel() {
    let Some(ctx) = gpu() else { return };
    let with = |rows: &str| {
        common::params(&format!(
            "{}\n[contact]\nrows = \"{rows}\"\n",
            common::SMALL.replace("x = 16\ny = 4", "x = 9\ny = 5")
        ))
    };
    let junctions = |p: Params, opts: Option<GpuOptions>| {
        let sys = System::new(p).unwrap();
        let mut st = study::start_state(&sys);
        for s in st.iter_mut() {
            s[1] -= 2.3;
        }
        let w = walls(&sys, 0, 2);
        let mut cpu = CpuStepper::<f32>::new(&sys, &st);
        cpu.advance(&w, true).unwrap();
        let j = cpu.observe(true).unwrap().sample.unwrap().junctions;
        if let Some(opts) = opts {
            let mut gpu = GpuStepper::new(ctx.clone(), &sys, &st, opts).unwrap();
            gpu.advance(&w, true).unwrap();
            let what = format!("sunk slider, {:?}", gpu.mode());
            assert_eq!(
                j,
                gpu.observe(true).unwrap().sample.unwrap().junctions,
                "{what}: junctions"
            );
            compare(
                &what,
                cpu.state_raw(),
                &gpu.state_f32().unwrap(),
                tol(&ctx, 2),
                10.0,
            );
        }
        j
    };
    let bottom = junctions(with("bottom"), None);
    for (force_per_step, per_sphere_loop) in LOOP_AND_PER_STEP {
        let opts = GpuOptions {
            force_per_step,
            per_sphere_loop,
            ..Default::default()
        };
        let all = junctions(with("all"), Some(opts));
        assert!(
            all > bottom,
            "rows above 0 add no junctions ({all} vs {bottom}): the test would not see them"
        );
    }
}

#[test]
fn thousand_step_trajectories_match_on_jittered_and_sine_bases() {
    let Some(ctx) = gpu() else { return };
    for extra in [
        "[base]\njitter = 0.3\n",
        "[base]\njitter = 0.1\n[base.topography]\nkind = \"sine\"\namplitude = 0.3\nwavelength = 7.0\n",
    ] {
        for (force_per_step, per_sphere_loop) in LOOP_AND_PER_STEP {
            let opts = GpuOptions { force_per_step, per_sphere_loop, ..Default::default() };
            let (sys, mut cpu, mut gpu) = pair(params_with(extra), &ctx, opts, false);
            let w = walls(&sys, 0, 1000);
            for chunk in w.chunks(250) {
                cpu.advance(chunk, true).unwrap();
                gpu.advance(chunk, true).unwrap();
                cpu.observe(true).unwrap();
                gpu.observe(true).unwrap();
            }
            compare(&format!("1000 steps ({extra:?}, {:?})", gpu.mode()), cpu.state_raw(), &gpu.state_f32().unwrap(), tol(&ctx, 1000), 10.0);
        }
    }
}

fn run_gpu(ctx: &Arc<GpuContext>, p: Params, out: Option<std::path::PathBuf>) -> study::RunOutcome {
    let sys = System::new(p).unwrap();
    let st = study::start_state(&sys);
    let mut g = GpuStepper::new(ctx.clone(), &sys, &st, GpuOptions::default()).unwrap();
    let opts = study::RunOptions {
        out_dir: out,
        ..Default::default()
    };
    study::run(&sys, &mut g, &opts).unwrap()
}

fn default_params(sets: &[&str]) -> Params {
    let text =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/configs/default.toml"))
            .unwrap();
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    let cfg = slidefric_gpu::Config::from_text_with_overrides(&text, "default", &sets).unwrap();
    slidefric_gpu::config::resolve(&cfg, None).unwrap()
}

#[test]
fn long_run_mu_agrees_with_the_cpu_reference_within_standard_errors() {
    let Some(ctx) = gpu() else { return };
    let p = default_params(&["run.distance=30"]);
    let g = run_gpu(&ctx, p.clone(), None);
    let sys = System::new(p).unwrap();
    let mut c = CpuStepper::<f64>::new(&sys, &study::start_state(&sys));
    let c = study::run(&sys, &mut c, &Default::default()).unwrap();
    // µ_d has ~14 windows here, too few for a blocking error: the headline
    // µ (the piston force, blocked over its samples) carries the check.
    assert!(g.results.mu_d.n >= 10 && c.results.mu_d.n >= 10);
    let (mg, mc) = (g.results.mu, c.results.mu);
    let diff = (mg.mean.unwrap() - mc.mean.unwrap()).abs();
    let se = (mg.sem.unwrap().powi(2) + mc.sem.unwrap().powi(2)).sqrt();
    assert!(
        diff < 2.0 * se,
        "µ gpu {:?} vs cpu {:?}: |Δ| = {diff} > 2 × {se}",
        mg.mean,
        mc.mean
    );
    // The frame followed the slider on the GPU too (rebase kernel).
    assert!(g.rows.last().unwrap().x_cm > 30.0);
}

#[test]
fn two_gpu_runs_are_bit_identical_and_write_the_cpu_files() {
    let Some(ctx) = gpu() else { return };
    let dir = tempfile::tempdir().unwrap();
    let p = default_params(&["run.distance=12", "run.trajectory_every=5000"]);
    let a = run_gpu(&ctx, p.clone(), Some(dir.path().to_path_buf()));
    let b = run_gpu(&ctx, p, None);
    let strip = |o: &study::RunOutcome| {
        let mut v = serde_json::to_value(&o.summary).unwrap();
        v.as_object_mut().unwrap().remove("timing");
        v
    };
    assert_eq!(strip(&a), strip(&b));
    assert_eq!(a.rows, b.rows);
    for f in ["summary.json", "timeseries.csv", "trajectory.xyz"] {
        assert!(dir.path().join(f).exists(), "{f} written");
    }
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("summary.json")).unwrap())
            .unwrap();
    let backend = s["backend"].as_str().unwrap();
    assert!(
        backend.starts_with("gpu: ") && backend.contains(&ctx.info.name),
        "{backend}"
    );
}

#[test]
fn a_4096_by_1024_slider_steps_and_rebases_like_the_cpu_twin() {
    let Some(ctx) = gpu() else { return };
    let p = common::params(&common::SMALL.replace("x = 16\ny = 4", "x = 4096\ny = 1024"));
    let (sys, mut cpu, mut gpu) = pair(p, &ctx, GpuOptions::default(), true);
    assert!(matches!(gpu.mode(), Mode::PerStep { .. }));
    let w = walls(&sys, 0, 2);
    cpu.advance(&w, true).unwrap();
    gpu.advance(&w, true).unwrap();
    // 4096 × 1024 / 64 = 65536 rebase workgroups: the 2-D dispatch path.
    cpu.rebase(1).unwrap();
    gpu.rebase(1).unwrap();
    compare(
        "4096 × 1024, 2 steps + rebase",
        cpu.state_raw(),
        &gpu.state_f32().unwrap(),
        tol(&ctx, 2),
        10.0,
    );
    let (oc, og) = (cpu.observe(true).unwrap(), gpu.observe(true).unwrap());
    let (sc, sg) = (oc.sample.unwrap(), og.sample.unwrap());
    assert_eq!(sc.junctions, sg.junctions);
    assert!((sc.kinetic - sg.kinetic).abs() < 1e-4 * sc.kinetic);
}

#[test]
fn reduction_matches_its_cpu_twin_bit_for_bit() {
    let Some(ctx) = gpu() else { return };
    // Sums of the sample terms for 70 000 spheres: three reduction levels.
    let p = common::params(&common::SMALL.replace("x = 16\ny = 4", "x = 700\ny = 100"));
    let (sys, mut cpu, mut gpu) = pair(p, &ctx, GpuOptions::default(), true);
    let w = walls(&sys, 0, 1);
    cpu.advance(&w, true).unwrap();
    gpu.advance(&w, true).unwrap();
    let group = |k: usize, o: &slidefric_gpu::stepper::SampleTerms<f32>| match k {
        0 => o.forces.to_array(),
        1 => o.energies.to_array(),
        _ => o.motion.to_array(),
    };
    let tree: Vec<[f32; 4]> = (0..3)
        .map(|k| {
            slidefric_gpu::cpu::reduce::reduce_tree(
                &cpu.obs_raw()
                    .iter()
                    .map(|o| group(k, o))
                    .collect::<Vec<_>>(),
            )
        })
        .collect();
    let s = gpu.observe(true).unwrap().sample.unwrap();
    if ctx.is_llvmpipe() {
        assert_eq!(s.base_fx, tree[0][0] as f64);
        assert_eq!(s.kinetic, tree[1][0] as f64);
        assert_eq!(s.lattice, tree[1][1] as f64);
        assert_eq!(s.sum_ux, tree[2][0] as f64);
    } else {
        assert!((s.kinetic - tree[1][0] as f64).abs() < 1e-4 * s.kinetic.abs());
    }
}

#[test]
fn a_system_beyond_the_device_limits_is_refused_naming_the_limit() {
    let Some(ctx) = gpu() else { return };
    // 16 B per sphere; pick a slider just over the adapter's binding limit.
    let max = ctx.limits.max_storage_buffer_binding_size;
    let ny = 1024u64;
    let nx = (max / 16 / ny + 1).min(1 << 24);
    if nx * ny > 1 << 28 {
        return; // the adapter allows more than any config can ask for
    }
    let p = common::params(&common::SMALL.replace("x = 16\ny = 4", &format!("x = {nx}\ny = {ny}")));
    let sys = System::new(p).unwrap();
    let st = vec![[0.0, 1.0, 0.0, 0.0]; sys.params.n_particles() as usize];
    let e = GpuStepper::new(ctx.clone(), &sys, &st, GpuOptions::default())
        .err()
        .expect("refused")
        .to_string();
    assert!(e.contains("max_storage_buffer_binding_size"), "{e}");
}
