//! The fast CPU backend (src/fast/, issue 14) against the CPU reference.
//! It sums its bonds in another order, so it cannot match the reference bit
//! for bit; the yardstick is the f32 reference's own deviation from the f64
//! reference: per field, cpu-fast may deviate from f64 by at most
//! `FACTOR` times the f32 reference's largest deviation (over the slider,
//! and in a trajectory over the steps so far), plus one f32 ulp of the
//! field's scale. A failure names the sphere, the field and both values.

mod common;

use slidefric_gpu::cpu::CpuStepper;
use slidefric_gpu::fast::{FastOptions, FastStepper, Level};
use slidefric_gpu::model::ParticleState;
use slidefric_gpu::stepper::Observation;
use slidefric_gpu::study::{self, RunOptions};
use slidefric_gpu::{Stepper, System};

/// How many times the f32 reference's deviation from f64 cpu-fast may
/// deviate (measured: below 2 for one step, below 3 over 10⁴ steps).
const FACTOR: f64 = 4.0;

const FIELDS: [&str; 4] = ["ux", "y", "vx", "vy"];

/// The configs every check runs: the default (euler-trapezoid, bottom-row
/// contacts), velocity Verlet, contacts on every row with a top load on a
/// rough base, undamped (with velocity Verlet: euler-trapezoid is
/// unstable without damping, MODEL §5), an attached load point on rows
/// 1–3 (MODEL §2 [ext]), and the direct effect (MODEL §7 [ext]) with v_ref
/// within the spheres' speeds, so that s(v_x) varies from sphere to sphere.
const CASES: [&str; 6] = [
    "",
    "[integrator]\nscheme = \"velocity-verlet\"\n",
    "[contact]\nrows = \"all\"\n[load]\ntop_force = 5.0\n[base]\ntopography = { kind = \"random\", rms = 0.3 }\n",
    "undamped",
    "attached",
    "[contact]\nalpha = 0.3\nv_ref = 0.01\n",
];

fn system(extra: &str) -> System {
    system_sized(extra, 13, 5)
}

fn system_sized(extra: &str, nx: usize, ny: usize) -> System {
    let text = common::SMALL.replace("x = 16\ny = 4", &format!("x = {nx}\ny = {ny}"));
    let p = match extra {
        "undamped" => common::params(&format!(
            "{}\n[integrator]\nscheme = \"velocity-verlet\"\n",
            text.replace("q = 0.1", "q = 0.0")
        )),
        "attached" => common::params(&text.replace(
            "[piston]\n",
            "[piston]\ndriver = \"attached\"\nstiffness = 300.0\nattach_rows = [1, 3]\n",
        )),
        _ => common::params(&format!("{text}\n{extra}")),
    };
    System::new(p).unwrap()
}

use common::perturbed;

fn fast(sys: &System, st: &[ParticleState], threads: usize, level: Option<Level>) -> FastStepper {
    let opts = FastOptions {
        threads: Some(threads),
        level,
    };
    FastStepper::new(sys, st, opts).unwrap()
}

/// Per field, the largest |a − b| over the slider.
fn max_dev(a: &[ParticleState], b: &[ParticleState]) -> [f64; 4] {
    let mut m = [0.0f64; 4];
    for (p, q) in a.iter().zip(b) {
        for f in 0..4 {
            m[f] = m[f].max((p[f] - q[f]).abs());
        }
    }
    m
}

/// Per field, one f32 ulp of its largest magnitude in `s`.
fn ulp(s: &[ParticleState]) -> [f64; 4] {
    let mut m = [0.0f64; 4];
    for p in s {
        for f in 0..4 {
            m[f] = m[f].max(p[f].abs());
        }
    }
    m.map(|v| v * f32::EPSILON as f64)
}

/// Every sphere and field of `fast` within FACTOR × `envelope` (+ one ulp)
/// of `exact`; else the first that is not, named.
fn within(
    fast: &[ParticleState],
    exact: &[ParticleState],
    envelope: [f64; 4],
    nx: usize,
    what: &str,
) {
    let floor = ulp(exact);
    for (i, (a, b)) in fast.iter().zip(exact).enumerate() {
        for f in 0..4 {
            let tol = FACTOR * envelope[f] + floor[f];
            assert!(
                (a[f] - b[f]).abs() <= tol,
                "{what}: sphere {i} (column {}, row {}) field {}: cpu-fast {}, f64 reference {} (|Δ| = {:.3e} > {FACTOR} × the f32 reference's {:.3e} + ulp {:.1e})",
                i % nx,
                i / nx,
                FIELDS[f],
                a[f],
                b[f],
                (a[f] - b[f]).abs(),
                envelope[f],
                floor[f]
            );
        }
    }
}

/// The scalars of an observation, named.
fn scalars(o: &Observation) -> Vec<(&'static str, f64)> {
    let f = &o.flush;
    let mut v = vec![
        ("piston_work", f.piston_work),
        ("dissipation", f.dissipation),
        ("piston_impulse", f.piston_impulse),
        ("base_impulse_x", f.base_impulse_x),
        ("base_impulse_y", f.base_impulse_y),
        ("trail_max", f.trail_max),
        ("trail_min", f.trail_min),
        ("bottom_work", f.bottom_work.iter().sum()),
        ("bottom_dx", f.bottom_dx.iter().sum()),
    ];
    if let Some(s) = &o.sample {
        v.extend([
            ("base_fx", s.base_fx),
            ("base_fy", s.base_fy),
            ("piston_f", s.piston_f),
            ("junctions", s.junctions),
            ("bottom_in_contact", s.bottom_in_contact),
            ("kinetic", s.kinetic),
            ("lattice", s.lattice),
            ("contact", s.contact),
            ("gravity", s.gravity),
            ("sum_ux", s.sum_ux),
            ("sum_vx", s.sum_vx),
        ]);
    }
    v
}

/// Each measurement of `fast` within FACTOR × the f32 reference's
/// deviation from f64 (+ 1e-6 of its size, f32 round-off of a sum); in a
/// trajectory `envelope` keeps that deviation's largest value so far.
fn observations_within(
    fast: &Observation,
    r32: &Observation,
    r64: &Observation,
    envelope: &mut Vec<f64>,
    what: &str,
) {
    assert_eq!(fast.sample.is_some(), r64.sample.is_some());
    let (a, b, c) = (scalars(fast), scalars(r32), scalars(r64));
    envelope.resize(envelope.len().max(a.len()), 0.0);
    for (k, (((name, x), (_, y)), (_, z))) in a.into_iter().zip(b).zip(c).enumerate() {
        envelope[k] = envelope[k].max((y - z).abs());
        let tol = FACTOR * envelope[k] + 1e-6 * z.abs().max(1e-3);
        assert!(
            (x - z).abs() <= tol,
            "{what}: {name}: cpu-fast {x}, f64 reference {z}, f32 reference {y} (f32 envelope {:.3e})",
            envelope[k]
        );
    }
    let (bx, bz) = (&fast.flush.bottom_work, &r64.flush.bottom_work);
    assert_eq!(
        bx.len(),
        bz.len(),
        "{what}: bottom_work has one entry per column"
    );
}

#[test]
fn one_step_is_within_the_f32_references_round_off() {
    for extra in CASES {
        let sys = system(extra);
        let st = perturbed(&sys);
        let mut r64 = CpuStepper::<f64>::new(&sys, &st);
        let mut r32 = CpuStepper::<f32>::new(&sys, &st);
        let mut f = fast(&sys, &st, 1, None);
        let wall = [0.3];
        for s in [&mut r64 as &mut dyn Stepper, &mut r32, &mut f] {
            s.advance(&wall, true).unwrap();
        }
        let (e, x, y) = (
            r64.read_state().unwrap(),
            r32.read_state().unwrap(),
            f.read_state().unwrap(),
        );
        let nx = sys.params.nx as usize;
        let env = max_dev(&x, &e);
        within(&y, &e, env, nx, &format!("one step of {extra:?}"));
        let (d, u) = (max_dev(&y, &e), ulp(&e));
        let worst = (0..4).map(|k| d[k] / (env[k] + u[k])).fold(0.0, f64::max);
        eprintln!("{extra:?}: one step, cpu-fast's deviation from f64 at most {worst:.2} × the f32 reference's");
        let (o64, o32, of) = (
            r64.observe(true).unwrap(),
            r32.observe(true).unwrap(),
            f.observe(true).unwrap(),
        );
        let what = format!("one step of {extra:?}");
        observations_within(&of, &o32, &o64, &mut vec![], &what);
    }
}

/// One observation of the three steppers after a batch: (what, cpu-fast,
/// f32 reference, f64 reference).
type Observed = (String, Observation, Observation, Observation);

/// `batches` batches of 100 steps of the f64 and f32 references and
/// cpu-fast on two threads (sampled every tenth), cpu-fast's state checked
/// against the f32 reference's running envelope of f64 after each; with
/// `observe` each batch's observations. Returns the observations and
/// cpu-fast's largest deviation in units of that envelope.
fn in_the_envelope(
    sys: &System,
    label: &str,
    batches: usize,
    observe: bool,
) -> (Vec<Observed>, f64) {
    let st = perturbed(sys);
    let mut r64 = CpuStepper::<f64>::new(sys, &st);
    let mut r32 = CpuStepper::<f32>::new(sys, &st);
    let mut f = fast(sys, &st, 2, None);
    let nx = sys.params.nx as usize;
    let mut envelope = [0.0f64; 4];
    let mut worst = 0.0f64;
    let mut observed = vec![];
    for batch in 0..batches {
        let walls: Vec<f64> = (0..100)
            .map(|k| 0.2 + 1e-4 * (batch * 100 + k) as f64)
            .collect();
        let sample = batch % 10 == 0;
        for s in [&mut r64 as &mut dyn Stepper, &mut r32, &mut f] {
            s.advance(&walls, sample).unwrap();
        }
        let what = format!("{label} after {} steps", (batch + 1) * 100);
        if observe {
            let (o64, o32, of) = (
                r64.observe(sample).unwrap(),
                r32.observe(sample).unwrap(),
                f.observe(sample).unwrap(),
            );
            observed.push((what.clone(), of, o32, o64));
        }
        let (e, x, y) = (
            r64.read_state().unwrap(),
            r32.read_state().unwrap(),
            f.read_state().unwrap(),
        );
        let d32 = max_dev(&x, &e);
        for k in 0..4 {
            envelope[k] = envelope[k].max(d32[k]);
        }
        within(&y, &e, envelope, nx, &what);
        let dfast = max_dev(&y, &e);
        for k in 0..4 {
            worst = worst.max(dfast[k] / (envelope[k] + ulp(&e)[k]));
        }
    }
    eprintln!(
        "{label}: cpu-fast's deviation from f64 at most {worst:.2} × the f32 reference's envelope"
    );
    (observed, worst)
}

#[test]
fn a_trajectory_of_ten_thousand_steps_stays_in_the_envelope() {
    for extra in CASES {
        let sys = system(extra);
        let (observed, _) = in_the_envelope(&sys, &format!("{extra:?}"), 100, true);
        // The measurements against the f32 reference's largest deviation
        // over the whole trajectory (one sample may by chance be exact).
        let mut envelope = vec![];
        for (_, of, o32, o64) in &observed {
            let (b, c) = (scalars(o32), scalars(o64));
            envelope.resize(envelope.len().max(b.len()), 0.0f64);
            for (k, ((_, y), (_, z))) in b.into_iter().zip(c).enumerate() {
                envelope[k] = envelope[k].max((y - z).abs());
            }
            assert_eq!(of.sample.is_some(), o64.sample.is_some());
        }
        for (what, of, o32, o64) in &observed {
            observations_within(of, o32, o64, &mut envelope.clone(), what);
        }
    }
}

#[test]
fn widths_with_whole_vectors_of_padding_step_as_the_reference() {
    // A row is padded to whole 16-lane vectors (src/fast/kernel.rs): 18
    // and 33 columns leave vectors with no sphere in them at every lane
    // width, 1 column has no bond along its row. Contacts on every row.
    let extra = "[contact]\nrows = \"all\"\n[load]\ntop_force = 5.0\n";
    for (nx, ny) in [(18, 3), (33, 2), (1, 4)] {
        let sys = system_sized(extra, nx, ny);
        let st = perturbed(&sys);
        let mut r64 = CpuStepper::<f64>::new(&sys, &st);
        let mut r32 = CpuStepper::<f32>::new(&sys, &st);
        let mut fs: Vec<FastStepper> = Level::ALL
            .into_iter()
            .filter(|l| l.supported())
            .map(|l| fast(&sys, &st, 1, Some(l)))
            .collect();
        let mut envelope = [0.0f64; 4];
        let mut observed = vec![];
        for batch in 0..10 {
            let walls: Vec<f64> = (0..100)
                .map(|k| 0.2 + 1e-4 * (batch * 100 + k) as f64)
                .collect();
            r64.advance(&walls, true).unwrap();
            r32.advance(&walls, true).unwrap();
            let (e, x) = (r64.read_state().unwrap(), r32.read_state().unwrap());
            let d32 = max_dev(&x, &e);
            for k in 0..4 {
                envelope[k] = envelope[k].max(d32[k]);
            }
            let (o64, o32) = (r64.observe(true).unwrap(), r32.observe(true).unwrap());
            for f in &mut fs {
                f.advance(&walls, true).unwrap();
                let what = format!(
                    "{nx}×{ny}, {}, after {} steps",
                    f.describe(),
                    (batch + 1) * 100
                );
                within(&f.read_state().unwrap(), &e, envelope, nx, &what);
                observed.push((what, f.observe(true).unwrap(), o32.clone(), o64.clone()));
            }
        }
        // The measurements against the f32 reference's largest deviation
        // over the run, as in the 10⁴-step test.
        let mut env = vec![];
        for (_, _, o32, o64) in &observed {
            for (k, ((_, y), (_, z))) in scalars(o32).into_iter().zip(scalars(o64)).enumerate() {
                env.resize(env.len().max(k + 1), 0.0f64);
                env[k] = env[k].max((y - z).abs());
            }
        }
        for (what, of, o32, o64) in &observed {
            observations_within(of, o32, o64, &mut env.clone(), what);
        }
    }
}

#[test]
fn every_instruction_set_gives_the_same_bits() {
    let mut skipped = vec![];
    for extra in CASES {
        let sys = system(extra);
        let st = perturbed(&sys);
        let run = |level: Level| {
            let mut f = fast(&sys, &st, 1, Some(level));
            let mut obs = vec![];
            for b in 0..4 {
                let walls: Vec<f64> = (0..50).map(|k| 0.2 + 1e-3 * (b * 50 + k) as f64).collect();
                f.advance(&walls, true).unwrap();
                obs.push(f.observe(true).unwrap());
            }
            (f.read_state().unwrap(), obs)
        };
        let base = run(Level::Baseline);
        for level in Level::ALL {
            if !level.supported() {
                if !skipped.contains(&level.name()) {
                    skipped.push(level.name());
                }
                continue;
            }
            assert_eq!(
                run(level),
                base,
                "{extra:?}: {} differs from the baseline",
                level.name()
            );
        }
    }
    if !skipped.is_empty() {
        eprintln!(
            "\n*** cpu_fast: this CPU lacks {:?}: those instruction sets were NOT tested here ***\n",
            skipped
        );
    }
}

#[test]
fn any_thread_count_gives_the_same_state() {
    for extra in CASES {
        let sys = system(extra);
        let st = perturbed(&sys);
        let run = |threads: usize| {
            let mut f = fast(&sys, &st, threads, None);
            let mut obs = vec![];
            for b in 0..6 {
                let walls: Vec<f64> = (0..40).map(|k| 0.2 + 1e-3 * (b * 40 + k) as f64).collect();
                f.advance(&walls, b % 2 == 0).unwrap();
                if b == 3 {
                    f.rebase(1).unwrap();
                }
                obs.push(f.observe(b % 2 == 0).unwrap());
            }
            (f.read_state().unwrap(), obs)
        };
        let (s1, o1) = run(1);
        for threads in [2, 3, 5] {
            let (s, o) = run(threads);
            for (i, (a, b)) in s.iter().zip(&s1).enumerate() {
                for f in 0..4 {
                    assert!(
                        a[f] == b[f],
                        "{extra:?}, {threads} threads: sphere {i} field {}: {} vs {} on one thread",
                        FIELDS[f],
                        a[f],
                        b[f]
                    );
                }
            }
            for (a, b) in o.iter().zip(&o1) {
                // Only the order of the f64 sums over bands differs.
                for ((name, x), (_, y)) in scalars(a).into_iter().zip(scalars(b)) {
                    assert!(
                        (x - y).abs() <= 1e-12 * y.abs().max(1.0),
                        "{extra:?}, {threads} threads: {name} {x} vs {y} on one thread"
                    );
                }
            }
        }
    }
}

/// Long runs: µ_d, ε and A_r of cpu-fast and of the f64 reference, each a
/// chaotic trajectory of its own, agree within their combined errors.
#[test]
fn long_run_statistics_agree_with_the_reference() {
    let text =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/configs/default.toml"))
            .unwrap();
    // The default run as it is: 40 l0, 17 windows of 2 l0.
    let sets: Vec<String> = vec![];
    let cfg = slidefric_gpu::Config::from_text_with_overrides(&text, "default", &sets).unwrap();
    let sys = System::new(slidefric_gpu::config::resolve(&cfg, None).unwrap()).unwrap();
    let st = study::start_state(&sys);
    let opts = RunOptions::default();
    let mut r = CpuStepper::<f64>::new(&sys, &st);
    let a = study::run(&sys, &mut r, &opts).unwrap().results;
    let mut f = fast(&sys, &st, 1, None);
    let b = study::run(&sys, &mut f, &opts).unwrap().results;
    let pairs = [
        ("µ", a.mu, b.mu),
        ("µ_d", a.mu_d, b.mu_d),
        ("A_r junctions", a.junctions, b.junctions),
        (
            "A_r contact fraction",
            a.contact_fraction,
            b.contact_fraction,
        ),
    ];
    for (name, x, y) in pairs {
        let (mx, my) = (x.mean.unwrap(), y.mean.unwrap());
        let se = (x.sem.unwrap().powi(2) + y.sem.unwrap().powi(2)).sqrt();
        eprintln!(
            "{name}: reference {mx:.5} ± {:.2e}, cpu-fast {my:.5} ± {:.2e}",
            x.sem.unwrap(),
            y.sem.unwrap()
        );
        assert!((mx - my).abs() <= 3.0 * se, "{name}: reference {mx} and cpu-fast {my} differ by more than 3 combined standard errors ({se})");
    }
    // ε is one extreme of one run, with no standard error: its yardstick
    // is the f32 reference's own distance from f64 over the same run
    // (1.32 against 1.55 here, 17 %), FACTOR times, or 10 % of it.
    let mut r32 = CpuStepper::<f32>::new(&sys, &st);
    let c = study::run(&sys, &mut r32, &opts).unwrap().results;
    let (ea, eb, ec) = (a.epsilon.unwrap(), b.epsilon.unwrap(), c.epsilon.unwrap());
    let tol = (FACTOR * (ec - ea).abs()).max(0.1 * ea);
    eprintln!("ε: reference {ea:.5}, cpu-fast {eb:.5}, f32 reference {ec:.5} (tolerance {tol:.3})");
    assert!(
        (ea - eb).abs() <= tol,
        "ε: reference {ea}, cpu-fast {eb}, f32 reference {ec}: |Δ| > {tol}"
    );
}

#[test]
fn adhesion_and_bad_thread_counts_are_refused_with_the_fix() {
    let sys = system("[adhesion]\nbreak_length = 0.02\n");
    let st = sys.initial_state();
    let e = FastStepper::new(&sys, &st, FastOptions::default())
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("adhesion") && e.contains("--backend cpu"), "{e}");
    let sys = system("");
    for t in [0, 6] {
        let opts = FastOptions {
            threads: Some(t),
            level: None,
        };
        let e = FastStepper::new(&sys, &st, opts).err().unwrap().to_string();
        assert!(
            e.contains("--threads") && e.contains(&t.to_string()) && e.contains("1 to 5"),
            "{e}"
        );
    }
}

/// The golden runs of tests/golden.rs (the three single runs) on
/// `--backend cpu-fast`: the same files, and every column of
/// timeseries.csv within FACTOR × the f32 reference's largest deviation
/// from f64 in that column (tests/golden/*/cpu-f32 against cpu-f64), plus
/// 1e-6 of the column's size.
#[test]
fn golden_runs_stay_close_to_their_reference_values() {
    const SETS: &[(&str, &[&str])] = &[
        (
            "default",
            &[
                "run.distance=4",
                "piston.t_a=4",
                "run.settle_distance=0",
                "run.window=0.5",
            ],
        ),
        (
            "sine-verlet",
            &[
                "integrator.scheme=velocity-verlet",
                "base.topography={kind = \"sine\", amplitude = 0.3, wavelength = 7.0}",
                "run.distance=3",
                "piston.t_a=3",
                "run.settle_distance=0",
                "run.window=0.5",
            ],
        ),
        (
            "per-step-96x24",
            &[
                "slider.x=96",
                "slider.y=24",
                "run.distance=1.5",
                "piston.t_a=1",
                "run.settle_distance=0",
                "run.window=0.5",
            ],
        ),
    ];
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let csv = |p: std::path::PathBuf| -> (Vec<String>, Vec<Vec<String>>) {
        let text = std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        let mut lines = text
            .lines()
            .map(|l| l.split(',').map(String::from).collect::<Vec<_>>());
        (lines.next().unwrap(), lines.collect())
    };
    for (case, sets) in SETS {
        let dir = tempfile::tempdir().unwrap();
        let mut cmd = common::bin();
        cmd.args([
            "run",
            "configs/default.toml",
            "--backend",
            "cpu-fast",
            "-q",
            "--out",
        ])
        .arg(dir.path());
        for s in *sets {
            cmd.args(["--set", s]);
        }
        let out = cmd.output().unwrap();
        assert!(
            out.status.success(),
            "{case}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let golden = root.join("tests/golden").join(case);
        for f in ["summary.json", "timeseries.csv"] {
            assert!(dir.path().join(f).exists(), "{case}: cpu-fast wrote no {f}");
        }
        let (head, fast) = csv(dir.path().join("timeseries.csv"));
        let (h64, r64) = csv(golden.join("cpu-f64/timeseries.csv"));
        let (_, r32) = csv(golden.join("cpu-f32/timeseries.csv"));
        assert_eq!(head, h64, "{case}: timeseries.csv columns");
        assert_eq!(fast.len(), r64.len(), "{case}: timeseries.csv rows");
        let mut worst = 0.0f64;
        for (k, name) in head.iter().enumerate() {
            let num = |r: &Vec<String>| r[k].parse::<f64>().ok();
            if num(&r64[0]).is_none() {
                for (i, (a, b)) in fast.iter().zip(&r64).enumerate() {
                    assert_eq!(a[k], b[k], "{case}: row {i} {name}");
                }
                continue;
            }
            let (mut env, mut scale) = (0.0f64, 0.0f64);
            for (a, b) in r32.iter().zip(&r64) {
                env = env.max((num(a).unwrap() - num(b).unwrap()).abs());
                scale = scale.max(num(b).unwrap().abs());
            }
            let tol = FACTOR * env + 1e-6 * scale;
            for (i, (a, b)) in fast.iter().zip(&r64).enumerate() {
                let (x, z) = (num(a).unwrap(), num(b).unwrap());
                assert!(
                    (x - z).abs() <= tol,
                    "{case}: row {i} (t = {}) {name}: cpu-fast {x}, f64 reference {z} (tolerance {tol:.3e}: {FACTOR} × the f32 reference's {env:.3e} + 1e-6 × {scale:.3e})",
                    a[0]
                );
                worst = worst.max((x - z).abs() / tol);
            }
        }
        eprintln!("{case}: cpu-fast's timeseries.csv within {worst:.2} of its tolerance");
    }
}

/// A sweep on cpu-fast (what `sweep --backend auto` does without a GPU):
/// every run completes, on cpu-fast; with `auto` a run with adhesion falls
/// back to the reference, without it that run fails with the fix.
#[test]
fn sweeps_run_on_cpu_fast_and_fall_back_for_adhesion_under_auto() {
    use slidefric_gpu::study::sweep::SweepPlan;
    use slidefric_gpu::study::sweep_exec::{run_sweep, Executor, SweepOptions};
    let sweep = |text: &str, executor: Executor| {
        let dir = tempfile::tempdir().unwrap();
        let plan = SweepPlan::from_text(text, "test", &[], None).unwrap();
        let opts = SweepOptions {
            out: dir.path().to_path_buf(),
            executor,
            batch: true,
            resume: false,
            overwrite: false,
            shard: (1, 1),
            interrupt: None,
            progress: study::Progress::Quiet,
        };
        let o = run_sweep(&plan, &opts).unwrap();
        let backends: Vec<String> = std::fs::read_dir(dir.path().join("runs"))
            .unwrap()
            .flatten()
            .map(|e| std::fs::read_to_string(e.path().join("summary.json")).unwrap())
            .collect();
        (o, backends)
    };
    let fast = |auto| Executor::CpuFast {
        runs: 2,
        cores: 2,
        auto,
    };
    let (o, summaries) = sweep(common::TINY_SWEEP, fast(false));
    assert_eq!((o.completed, o.failed), (6, 0), "{o:?}");
    assert!(
        summaries
            .iter()
            .all(|s| s.contains("\"backend\": \"cpu-fast (f32, ")),
        "{summaries:?}"
    );
    let adhesive = format!("{}\n[adhesion]\nbreak_length = 0.02\n", common::TINY_SWEEP);
    let (o, summaries) = sweep(&adhesive, fast(true));
    assert_eq!((o.completed, o.failed), (6, 0), "{o:?}");
    assert!(
        summaries
            .iter()
            .all(|s| s.contains("\"backend\": \"cpu (f64 reference)\"")),
        "{summaries:?}"
    );
    let (o, summaries) = sweep(&adhesive, fast(false));
    assert_eq!((o.completed, o.failed), (0, 6), "{o:?}");
    assert!(
        summaries.iter().all(|s| s.contains("--backend cpu")),
        "{summaries:?}"
    );
}

/// `--backend auto` says what it took and why: a hardware GPU when there
/// is one, else cpu-fast ahead of a software adapter (lavapipe here), else
/// cpu-fast for want of any adapter; the run records that backend.
#[test]
fn auto_takes_a_hardware_gpu_else_cpu_fast_ahead_of_software_adapters() {
    let dir = tempfile::tempdir().unwrap();
    let out = common::bin()
        .args(["run", "configs/default.toml", "-q"])
        .args(common::QUICK_SETS)
        .arg("--out")
        .arg(dir.path())
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{e}");
    let s = std::fs::read_to_string(dir.path().join("summary.json")).unwrap();
    if e.contains("using the hardware GPU") {
        assert!(!s.contains("\"backend\": \"cpu"), "{s}");
    } else {
        assert!(
            e.contains("is a software adapter") || e.contains("no GPU, using cpu-fast"),
            "{e}"
        );
        assert!(e.contains("using cpu-fast (f32, "), "{e}");
        assert!(s.contains("\"backend\": \"cpu-fast (f32, "), "{s}");
    }
    eprintln!("auto said: {}", e.trim());
}

#[cfg(target_arch = "x86_64")]
#[test]
fn every_vector_type_computes_each_lane_as_the_plain_fallback() {
    // The plain arrays of 4 (lanes.rs) are what aarch64 and other targets
    // run, and no machine here runs them as a stepper: each operation on
    // them must give the bits SSE2 and AVX2 give, lane for lane (shift_in
    // too: lane c gets lane c − 1 at every width, lane 0 the previous
    // vector's last, here −5). 0/0 gives a NaN.
    use slidefric_gpu::fast::lanes::{Avx2, Lanes, Plain4, Sse2, ONES};
    let a: [f32; 16] = [
        0.0, -0.0, 1.0, -1.0, 3.7, -2.5e-3, 1e-30, 1e30, 7.0, 0.5, 2.0, 1e-41, 9.99, -7.25, 0.1,
        64.0,
    ];
    let b: [f32; 16] = [
        -0.0, 0.0, 3.0, 1.0, -3.7, 4.0, 2.0, -1e30, 0.25, 0.5, -2.0, 3.0, 1e-3, 8.0, 0.3, 1.5,
    ];
    let m: [f32; 16] = std::array::from_fn(|i| if i % 3 == 0 { ONES } else { 0.0 });
    /// Every operation on `a`, `b` and mask `m`, as bits per operation and
    /// lane, then the f64 accumulation; and whether all_zero held for a
    /// zero vector and failed for `a`'s.
    fn ops<L: Lanes>(a: &[f32; 16], b: &[f32; 16], m: &[f32; 16]) -> (Vec<u64>, bool) {
        let mut res = [[0.0f32; 16]; 10];
        let mut acc = [0.25f64; 16];
        let mut flags = true;
        // SAFETY: each type runs only where its CPU has it (the caller),
        // and every pointer range lies inside the arrays.
        unsafe {
            let (zero, mut prev) = (L::splat(0.0), L::splat(-5.0));
            for c in (0..16).step_by(L::N) {
                let (x, y) = (L::load(a.as_ptr().add(c)), L::load(b.as_ptr().add(c)));
                let k = L::load(m.as_ptr().add(c));
                let out = [
                    x + y,
                    x - y,
                    x * y,
                    x / y,
                    (x * x).sqrt(),
                    x.max(zero),
                    x.and(k),
                    x.select(y, k),
                    x.shift_in(prev),
                    x.lt(y),
                ];
                for (r, v) in res.iter_mut().zip(out) {
                    v.store(r.as_mut_ptr().add(c));
                }
                x.add_to_f64(acc.as_mut_ptr().add(c));
                flags &= zero.all_zero() && !x.all_zero();
                prev = x;
            }
        }
        // NaN's sign and payload are the CPU's (x86 makes −NaN, the
        // compiler's arrays +NaN): any NaN counts as one value.
        let bits = |f: &f32| {
            if f.is_nan() {
                u64::MAX
            } else {
                f.to_bits() as u64
            }
        };
        let mut bits: Vec<u64> = res.iter().flatten().map(bits).collect();
        bits.extend(acc.iter().map(|d| d.to_bits()));
        (bits, flags)
    }
    let plain = ops::<Plain4>(&a, &b, &m);
    assert!(plain.1, "Plain4's all_zero");
    assert_eq!(
        ops::<Sse2>(&a, &b, &m),
        plain,
        "SSE2 differs from the plain fallback"
    );
    #[target_feature(enable = "avx2")]
    unsafe fn avx2_ops(a: &[f32; 16], b: &[f32; 16], m: &[f32; 16]) -> (Vec<u64>, bool) {
        ops::<Avx2>(a, b, m)
    }
    if is_x86_feature_detected!("avx2") {
        // SAFETY: AVX2 is present.
        let avx = unsafe { avx2_ops(&a, &b, &m) };
        assert_eq!(avx, plain, "AVX2 differs from the plain fallback");
    }
}

/// The sizes of the l0 sweeps (512 × 128 is the resolution sweep's
/// 0.03125 mm point, docs/VALIDATION.md §5): two threads over a wide
/// slider stay in the f32 reference's envelope, as the small cases do.
#[test]
fn a_wide_slider_on_two_threads_stays_in_the_envelope() {
    let sys = system_sized("", 512, 128);
    in_the_envelope(&sys, "512 × 128", 10, false);
}
