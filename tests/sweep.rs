//! Sweeps (issue 4): expansion, shard + merge, resume, failures, and small
//! real sweeps on the CPU and the GPU.

mod gpu_common;

use slidefric_gpu::study::sweep::SweepPlan;
use slidefric_gpu::study::sweep_exec::{merge, run_sweep, Executor, MergeOptions, SweepOptions};
use slidefric_gpu::study::Progress;
mod common;

use std::path::Path;

use common::{snapshot, TINY_SWEEP as TINY};

fn plan(text: &str) -> SweepPlan {
    SweepPlan::from_text(text, "test", &[], None).unwrap()
}

fn opts(out: &Path) -> SweepOptions {
    SweepOptions {
        out: out.to_path_buf(),
        executor: Executor::Cpu { threads: 2 },
        batch: true,
        resume: false,
        overwrite: false,
        shard: (1, 1),
        interrupt: None,
        progress: Progress::Quiet,
    }
}

#[test]
fn expansion_of_ranges_replicas_and_products() {
    let p = plan(TINY);
    assert_eq!(p.runs.len(), 6);
    let v: Vec<f64> = p.points.iter().map(|x| x[0]).collect();
    for (a, b) in v.iter().zip([0.05, 0.05 * 10f64.sqrt(), 0.5]) {
        assert!((a / b - 1.0).abs() < 1e-12, "{v:?}");
    }
    assert_eq!(
        p.runs.iter().map(|r| r.seed).collect::<Vec<_>>(),
        [11, 12, 11, 12, 11, 12]
    );
    let (_, p1) = p.runs[5].config.as_ref().unwrap();
    assert!((p1.v - 0.5).abs() < 1e-12 && p1.base.seed == 12);
    let two = plan(&TINY.replace("replicas = 2", "replicas = 1").replace(
        "points = 3 }",
        "points = 3 }\n[[sweep.param]]\nkey = \"load.g\"\nlin = { from = -1.0, to = -2.0, points = 2 }",
    ));
    assert_eq!(two.points.len(), 6);
    assert_eq!(two.points[1], vec![0.05, -2.0]);
    let (_, q) = two.runs[1].config.as_ref().unwrap();
    assert_eq!(q.g, -2.0);
    assert_eq!(
        two.shard(2, 4)
            .unwrap()
            .iter()
            .map(|r| r.index)
            .collect::<Vec<_>>(),
        [1, 5]
    );
    // No swept key: one point, an ensemble over base seeds.
    let ens = plan(&TINY.replace("replicas = 2", "replicas = 3").replace(
        "[[sweep.param]]\nkey = \"piston.v\"\nlog = { from = 0.05, to = 0.5, points = 3 }\n",
        "",
    ));
    assert!(ens.keys.is_empty());
    assert_eq!(ens.points, [Vec::<f64>::new()]);
    assert_eq!(
        ens.runs.iter().map(|r| r.seed).collect::<Vec<_>>(),
        [11, 12, 13]
    );
}

#[test]
fn resolution_sweep_keeps_the_physical_size_and_recomputes_units() {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/configs/sweep-resolution.toml"
    ))
    .unwrap();
    let p = plan(&text);
    let sizes: Vec<(u32, u32, f64)> = p
        .runs
        .iter()
        .step_by(2)
        .map(|r| {
            let (_, q) = r.config.as_ref().unwrap();
            (q.nx, q.ny, q.k1)
        })
        .collect();
    assert_eq!((sizes[0].0, sizes[0].1), (16, 4));
    assert_eq!((sizes[1].0, sizes[1].1), (32, 8));
    assert_eq!((sizes[2].0, sizes[2].1), (64, 16));
    // k1' = (9/2π) E t0² / (ρ l0²): four times stiffer at half the l0.
    assert!((sizes[1].2 / sizes[0].2 - 4.0).abs() < 1e-9);
    let e = SweepPlan::from_text(&TINY.replace("piston.v", "resolution.l0"), "t", &[], None)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("sweep.param.key") && e.contains(r#"units = "si""#),
        "{e}"
    );
}

#[test]
fn shards_merged_equal_the_whole_sweep_and_resume_skips_done_runs() {
    let p = plan(TINY);
    let whole = tempfile::tempdir().unwrap();
    let o = run_sweep(&p, &opts(whole.path())).unwrap();
    assert_eq!((o.completed, o.failed), (6, 0));
    let s1 = tempfile::tempdir().unwrap();
    let s2 = tempfile::tempdir().unwrap();
    run_sweep(
        &p,
        &SweepOptions {
            shard: (1, 2),
            ..opts(s1.path())
        },
    )
    .unwrap();
    run_sweep(
        &p,
        &SweepOptions {
            shard: (2, 2),
            ..opts(s2.path())
        },
    )
    .unwrap();
    let merged = tempfile::tempdir().unwrap();
    merge(
        merged.path(),
        &[s1.path().to_path_buf(), s2.path().to_path_buf()],
        MergeOptions::default(),
    )
    .unwrap();
    assert_eq!(
        common::sweep_results(whole.path()),
        common::sweep_results(merged.path())
    );
    let sweep: serde_json::Value =
        serde_json::from_str(&common::sweep_results(whole.path()).1).unwrap();
    assert!(
        sweep["fits"]["rate_state"]["a_minus_b"].is_number(),
        "{}",
        sweep["fits"]
    );
    assert_eq!(sweep["points"][0]["runs"], 2);
    assert!(
        whole.path().join("mu_v.png").exists()
            && whole.path().join("runs/run_0003/mu_t.svg").exists()
    );

    // Resume: nothing to do; then one run removed is the only one redone.
    let o = run_sweep(
        &p,
        &SweepOptions {
            resume: true,
            ..opts(whole.path())
        },
    )
    .unwrap();
    assert_eq!((o.completed, o.skipped), (0, 6));
    std::fs::remove_dir_all(whole.path().join("runs/run_0004")).unwrap();
    let o = run_sweep(
        &p,
        &SweepOptions {
            resume: true,
            ..opts(whole.path())
        },
    )
    .unwrap();
    assert_eq!((o.completed, o.skipped), (1, 5));
    assert_eq!(
        common::sweep_results(whole.path()),
        common::sweep_results(merged.path())
    );
}

#[test]
fn a_failing_point_is_recorded_and_the_sweep_goes_on() {
    let text = TINY
        .replace(
            "key = \"piston.v\"\nlog = { from = 0.05, to = 0.5, points = 3 }",
            "key = \"integrator.dt\"\nvalues = [0.002, 5.0]",
        )
        .replace("replicas = 2", "replicas = 1");
    let dir = tempfile::tempdir().unwrap();
    let o = run_sweep(&plan(&text), &opts(dir.path())).unwrap();
    assert_eq!((o.completed, o.failed), (1, 1));
    let csv = std::fs::read_to_string(dir.path().join("runs.csv")).unwrap();
    let failed = csv
        .lines()
        .find(|l| l.contains(",failed,"))
        .expect("failed row");
    assert!(
        failed.contains("integrator.dt") && failed.contains("unstable"),
        "{failed}"
    );
}

#[test]
fn interrupted_sweep_keeps_finished_runs_and_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let flag = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(true));
    let o = run_sweep(
        &plan(TINY),
        &SweepOptions {
            interrupt: Some(flag),
            ..opts(dir.path())
        },
    )
    .unwrap();
    assert!(o.interrupted && o.completed == 0);
    assert!(dir.path().join("runs.csv").exists());
    let o = run_sweep(
        &plan(TINY),
        &SweepOptions {
            resume: true,
            ..opts(dir.path())
        },
    )
    .unwrap();
    assert_eq!(o.completed, 6);
}

#[test]
fn small_sweep_on_the_gpu_matches_the_cpu_statistically() {
    let Some(ctx) = gpu_common::gpu() else { return };
    let text = TINY.replace("points = 3", "points = 2");
    let (g, c) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let o = run_sweep(
        &plan(&text),
        &SweepOptions {
            executor: Executor::Gpu(ctx.clone()),
            ..opts(g.path())
        },
    )
    .unwrap();
    assert_eq!(o.completed, 4);
    run_sweep(&plan(&text), &opts(c.path())).unwrap();
    let read = |d: &Path| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(d.join("sweep.json")).unwrap()).unwrap()
    };
    let (sg, sc) = (read(g.path()), read(c.path()));
    for k in 0..2 {
        let (a, b) = (&sg["points"][k]["mu_d"], &sc["points"][k]["mu_d"]);
        let (ma, mb) = (a["mean"].as_f64().unwrap(), b["mean"].as_f64().unwrap());
        let spread = a["std"].as_f64().unwrap() + b["std"].as_f64().unwrap() + 0.02;
        assert!(
            (ma - mb).abs() < 3.0 * spread,
            "point {k}: gpu {ma} vs cpu {mb}"
        );
    }
    let s = std::fs::read_to_string(g.path().join("runs/run_0000/summary.json")).unwrap();
    assert!(s.contains("gpu: "));
}

#[test]
fn batched_gpu_sweep_equals_one_run_at_a_time() {
    let Some(ctx) = gpu_common::gpu() else { return };
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let p = plan(TINY);
    let oa = run_sweep(
        &p,
        &SweepOptions {
            executor: Executor::Gpu(ctx.clone()),
            ..opts(a.path())
        },
    )
    .unwrap();
    let ob = run_sweep(
        &p,
        &SweepOptions {
            executor: Executor::Gpu(ctx.clone()),
            batch: false,
            ..opts(b.path())
        },
    )
    .unwrap();
    assert_eq!((oa.completed, ob.completed), (6, 6));
    assert_eq!(
        common::sweep_results(a.path()),
        common::sweep_results(b.path())
    );
    let s = std::fs::read_to_string(a.path().join("runs/run_0002/summary.json")).unwrap();
    assert!(s.contains("ensemble of 6"), "ran batched");
}

#[test]
fn resume_refuses_runs_of_another_config_and_stale_runs() {
    let dir = tempfile::tempdir().unwrap();
    let four = TINY.replace("replicas = 2", "replicas = 4");
    let o = run_sweep(&plan(&four), &opts(dir.path())).unwrap();
    assert_eq!(o.completed, 12);
    let before = snapshot(dir.path());
    // Two replicas: run_0002 is now point 1, replica 0 (another v and seed),
    // and run_0006 … run_0011 are no runs of the plan.
    let e = run_sweep(
        &plan(TINY),
        &SweepOptions {
            resume: true,
            ..opts(dir.path())
        },
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("runs/run_0002 ran another config")
            && e.contains("base.seed: 13 → 11")
            && e.contains("piston.v")
            && e.contains("not a run of this sweep")
            && e.contains("--overwrite"),
        "{e}"
    );
    assert_eq!(snapshot(dir.path()), before, "nothing was changed");
    // Without --resume the folder is refused; with --overwrite it is redone.
    let e = run_sweep(&plan(TINY), &opts(dir.path()))
        .unwrap_err()
        .to_string();
    assert!(e.contains("already holds a sweep"), "{e}");
    let o = run_sweep(
        &plan(TINY),
        &SweepOptions {
            overwrite: true,
            ..opts(dir.path())
        },
    )
    .unwrap();
    assert_eq!((o.completed, o.skipped), (6, 0));
    assert!(!dir.path().join("runs/run_0006").exists());
    // A run whose summary was tampered with is not aggregated.
    let p = dir.path().join("runs/run_0001/summary.json");
    let text = std::fs::read_to_string(&p).unwrap();
    let h = serde_json::from_str::<serde_json::Value>(&text).unwrap()["config_hash"]
        .as_str()
        .unwrap()
        .to_string();
    std::fs::write(&p, text.replace(&h, "0000000000000000")).unwrap();
    let e = slidefric_gpu::study::sweep_exec::aggregate(dir.path())
        .unwrap_err()
        .to_string();
    assert!(e.contains("run_0001") && e.contains("ran config"), "{e}");
}

#[test]
fn merge_checks_the_shard_set_and_never_touches_its_inputs() {
    let p = plan(TINY);
    let (s1, s2, other) = (
        tempfile::tempdir().unwrap(),
        tempfile::tempdir().unwrap(),
        tempfile::tempdir().unwrap(),
    );
    for (d, k) in [(&s1, 1), (&s2, 2)] {
        run_sweep(
            &p,
            &SweepOptions {
                shard: (k, 2),
                ..opts(d.path())
            },
        )
        .unwrap();
    }
    let heavier = SweepPlan::from_text(TINY, "t", &["load.g=-2.0".into()], None).unwrap();
    run_sweep(
        &heavier,
        &SweepOptions {
            shard: (2, 2),
            ..opts(other.path())
        },
    )
    .unwrap();
    let inputs = (snapshot(s1.path()), snapshot(s2.path()));
    let shards = |v: &[&tempfile::TempDir]| -> Vec<std::path::PathBuf> {
        v.iter().map(|d| d.path().to_path_buf()).collect()
    };
    let out = tempfile::tempdir().unwrap();
    // Into a shard, one of two shards, shards of two sweeps: refused.
    let e = merge(s1.path(), &shards(&[&s1, &s2]), MergeOptions::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("never writes into its inputs"), "{e}");
    let e = merge(out.path(), &shards(&[&s1]), MergeOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("2/2 not given") && e.contains("3 of 6 runs"),
        "{e}"
    );
    let e = merge(out.path(), &shards(&[&s1, &other]), MergeOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("another sweep") && e.contains("base_config.load"),
        "{e}"
    );
    // --partial merges half a sweep and says so.
    let m = merge(
        out.path(),
        &shards(&[&s1]),
        MergeOptions {
            partial: true,
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!((m.runs, m.missing), (3, 3));
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.path().join("sweep.json")).unwrap())
            .unwrap();
    assert_eq!(
        (s["complete"].as_bool(), s["runs_missing"].as_u64()),
        (Some(false), Some(3))
    );
    // The whole set over it needs --overwrite, and then equals the sweep.
    let e = merge(out.path(), &shards(&[&s1, &s2]), MergeOptions::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("already holds sweep results"), "{e}");
    merge(
        out.path(),
        &shards(&[&s1, &s2]),
        MergeOptions {
            overwrite: true,
            ..Default::default()
        },
    )
    .unwrap();
    let whole = tempfile::tempdir().unwrap();
    run_sweep(&p, &opts(whole.path())).unwrap();
    assert_eq!(
        common::sweep_results(whole.path()),
        common::sweep_results(out.path())
    );
    assert_eq!(
        (snapshot(s1.path()), snapshot(s2.path())),
        inputs,
        "inputs untouched"
    );
}

fn read_json(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{path:?}: {e}"));
    serde_json::from_str(&text).unwrap()
}

/// runs.csv as a header and rows of cells.
fn read_csv(dir: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let mut r = csv::Reader::from_path(dir.join("runs.csv")).unwrap();
    let header = r.headers().unwrap().iter().map(String::from).collect();
    let rows = r
        .records()
        .map(|rec| rec.unwrap().iter().map(String::from).collect())
        .collect();
    (header, rows)
}

/// Mean and std/√n of independent values, computed here.
fn mean_sem(v: &[f64]) -> (f64, Option<f64>) {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0);
    (m, (v.len() > 1).then(|| (var / n).sqrt()))
}

fn close(a: f64, b: f64, what: &str) {
    assert!(
        (a - b).abs() <= 1e-10 * b.abs().max(1e-12),
        "{what}: {a} vs {b}"
    );
}

/// Issue 21 item 1: the headline µ (results.mu) in runs.csv and
/// sweep.json; a point's error is the spread over its replicas (with one
/// replica the run's own blocking sem); the rate fit is weighted by them.
#[test]
fn points_carry_the_headline_mu_with_the_replica_spread_and_the_fit_uses_it() {
    let dir = tempfile::tempdir().unwrap();
    run_sweep(&plan(TINY), &opts(dir.path())).unwrap();
    let runs: Vec<serde_json::Value> = (0..6)
        .map(|i| read_json(&dir.path().join(format!("runs/run_{i:04}/summary.json"))))
        .collect();
    let mu_of = |i: usize| runs[i]["results"]["mu"]["mean"].as_f64().unwrap();
    let (header, rows) = read_csv(dir.path());
    let col = |name: &str| {
        header
            .iter()
            .position(|h| h == name)
            .unwrap_or_else(|| panic!("no column {name} in {header:?}"))
    };
    assert!(col("error") < col("mu_mean") && col("mu_block_samples") < col("mu_d_mean"));
    assert_eq!(header.last().map(String::as_str), Some("wall_time_s"));
    for (i, row) in rows.iter().enumerate() {
        let mu = &runs[i]["results"]["mu"];
        assert_eq!(row[col("mu_mean")].parse::<f64>().unwrap(), mu_of(i));
        let cell = |c: &str| row[col(c)].parse::<f64>().ok();
        assert_eq!(cell("mu_sem"), mu["sem"].as_f64(), "row {i}");
        assert_eq!(
            cell("mu_block_samples"),
            mu["block_samples"].as_f64(),
            "row {i}"
        );
        assert_eq!(
            cell("mu_d_mean"),
            runs[i]["results"]["mu_d"]["mean"].as_f64()
        );
    }
    let sweep = read_json(&dir.path().join("sweep.json"));
    let (mut v, mut mu, mut se) = (vec![], vec![], vec![]);
    for k in 0..3 {
        let p = &sweep["points"][k];
        let (m, s) = mean_sem(&[mu_of(2 * k), mu_of(2 * k + 1)]);
        let s = s.unwrap();
        close(p["mu"]["mean"].as_f64().unwrap(), m, "point mean");
        close(p["mu"]["sem"].as_f64().unwrap(), s, "point sem");
        assert!(p["mu_single_run_sem"].is_null() && p["mu_d"]["mean"].is_number());
        assert!(p["error_bars"].as_str().unwrap().contains("replicas"));
        v.push(p["values"][0].as_f64().unwrap());
        mu.push(m);
        se.push(s);
    }
    let rf = slidefric_gpu::observe::fit::rate_fit(&v, &mu, Some(&se), None).unwrap();
    let got = &sweep["fits"]["rate_state"];
    assert!(
        (got["a_minus_b"].as_f64().unwrap() - rf.a_minus_b).abs() < 1e-9 * rf.a_minus_b.abs(),
        "{got} vs {rf:?}"
    );
    assert!((got["a_minus_b_se"].as_f64().unwrap() / rf.a_minus_b_se - 1.0).abs() < 1e-9);

    // One replica: the run's own blocking standard error, said so.
    let one = tempfile::tempdir().unwrap();
    let text = TINY.replace("replicas = 2", "replicas = 1");
    run_sweep(&plan(&text), &opts(one.path())).unwrap();
    let sweep = read_json(&one.path().join("sweep.json"));
    for k in 0..3 {
        let p = &sweep["points"][k];
        let s = read_json(&one.path().join(format!("runs/run_{k:04}/summary.json")));
        assert_eq!(
            p["mu_single_run_sem"], s["results"]["mu"]["sem"],
            "point {k}"
        );
        assert!(p["mu"]["sem"].is_null());
        assert!(p["error_bars"].as_str().unwrap().contains("one replica"));
    }
}

/// A velocity-step config, small: 4 base seeds of a 32 × 8 slider with one
/// step up and one down, a couple of seconds a run.
const STEPS: &str = r#"
[slider]
x = 32
y = 8
[material]
k1 = 1000.0
q = 0.1
[piston]
k_p_over_k1 = 0.05
v = 0.3
t_a = 5.0
[piston.velocity_steps]
v = [1.0, 0.3]
at_distance = [8.0, 24.0]
[base]
jitter = 0.2
seed = 1
[adhesion]
break_length = 0.01
beta = 0.5
tau_c = 1.0
[run]
settle_distance = 1.0
window = 2.0
sample_interval = 0.02
[sweep]
replicas = 4
"#;

/// A slide–hold–slide config, small: 4 base seeds, holds of 1 to 30 t0.
const HOLDS: &str = r#"
[slider]
x = 16
y = 4
[material]
k1 = 1000.0
q = 0.1
[piston]
k_p_over_k1 = 0.05
v = 0.1
t_a = 5.0
[piston.slide_hold_slide]
holds = [1.0, 3.0, 10.0, 30.0]
slide = 2.0
[base]
jitter = 0.2
seed = 3
[adhesion]
break_length = 0.01
beta = 0.5
tau_c = 1.0
[run]
settle_distance = 1.0
window = 2.0
sample_interval = 0.1
[sweep]
replicas = 4
"#;

/// Runs a seed sweep and checks its `seed_fits` against the runs'
/// summary.json: each seed's values, its validity by the rule `valid`,
/// and the mean ± std/√n over the valid ones of each of `params` (each
/// (name in sweep.json, the summary's fit field, its se field)).
fn check_seed_fits(
    text: &str,
    fit_key: &str,
    params: &[(&str, &str, &str)],
    valid: fn(&serde_json::Value) -> bool,
) -> serde_json::Value {
    let dir = tempfile::tempdir().unwrap();
    let o = run_sweep(&plan(text), &opts(dir.path())).unwrap();
    assert_eq!(o.completed, 4);
    let sweep = read_json(&dir.path().join("sweep.json"));
    assert_eq!(sweep["points"].as_array().unwrap().len(), 1);
    assert_eq!(
        sweep["fits"],
        serde_json::json!({}),
        "one point: no fit across points"
    );
    let sf = &sweep["points"][0]["seed_fits"];
    assert_eq!(sf["runs"], 4, "{sf}");
    let mut good: Vec<Vec<f64>> = vec![vec![]; params.len()];
    let mut n_valid = 0;
    for i in 0..4 {
        let s = read_json(&dir.path().join(format!("runs/run_{i:04}/summary.json")));
        let fit = &s["results"]["protocol"][fit_key];
        let seed = &sf["seeds"][i];
        assert_eq!(seed["run"], format!("run_{i:04}"));
        assert_eq!(seed["seed"], s["params"]["base"]["seed"]);
        let ok = !fit.is_null() && valid(fit);
        assert_eq!(seed["valid"], ok, "seed {i}: {seed} from {fit}");
        assert_eq!(seed["notes"].is_null(), ok, "notes say why not: {seed}");
        for (k, (name, field, se)) in params.iter().enumerate() {
            let want = fit.get(field).cloned().unwrap_or(serde_json::Value::Null);
            assert_eq!(seed.get(*name), Some(&want), "{name} of seed {i}");
            let want_se = fit.get(se).cloned().unwrap_or(serde_json::Value::Null);
            assert_eq!(seed.get(format!("{name}_se")), Some(&want_se));
            if ok {
                good[k].push(want.as_f64().unwrap());
            }
        }
        n_valid += usize::from(ok);
    }
    assert_eq!(
        (sf["valid"].as_u64(), sf["not_valid"].as_u64()),
        (Some(n_valid as u64), Some(4 - n_valid as u64))
    );
    assert_eq!(sf["notes"].as_array().unwrap().len(), 4 - n_valid);
    for (k, (name, ..)) in params.iter().enumerate() {
        let m = &sf["mean"][name];
        if good[k].is_empty() {
            assert!(m.is_null(), "{name}: {m}");
            continue;
        }
        let (mean, sem) = mean_sem(&good[k]);
        assert_eq!(m["n"].as_u64(), Some(good[k].len() as u64));
        close(m["mean"].as_f64().unwrap(), mean, name);
        match sem {
            Some(sem) => close(m["sem"].as_f64().unwrap(), sem, name),
            None => assert!(m["sem"].is_null()),
        }
    }
    assert!(dir.path().join("seed_fits.png").exists() && dir.path().join("seed_fits.svg").exists());
    assert!(!dir.path().join("mu_v.png").exists());
    // A slide–hold–slide over seeds also plots µ_s(t_h) with error bars
    // over the seeds (issue 22 item 7).
    let hold_plot = dir.path().join("mu_s_hold.svg");
    if fit_key == "healing" {
        let svg = std::fs::read_to_string(&hold_plot).unwrap();
        assert!(svg.contains("mean ± se over 4 seeds"), "mu_s_hold.svg");
    } else {
        assert!(!hold_plot.exists());
    }
    sf.clone()
}

/// Issue 21 item 5: a sweep over base seeds of a velocity-step config
/// reports each seed's rate-and-state fit and their mean ± se over the
/// seeds whose fit is valid, recomputed here from the runs' summary.json.
#[test]
fn a_seed_sweep_of_velocity_steps_reports_each_fit_and_their_mean() {
    // The fit's own verdict, and independently of it: a > 0, D_c inside
    // its range, every error given.
    let valid = |f: &serde_json::Value| {
        f["valid"] == true
            && f["a"].as_f64().unwrap() > 0.0
            && f["b"].as_f64().is_some_and(f64::is_finite)
            && f["d_c_at_bound"] == false
            && ["a_se", "b_se", "d_c_se", "a_minus_b_se"]
                .iter()
                .all(|k| f[k].is_number())
    };
    let sf = check_seed_fits(
        STEPS,
        "rate_state",
        &[
            ("a", "a", "a_se"),
            ("b", "b", "b_se"),
            ("d_c", "d_c", "d_c_se"),
            ("a_minus_b", "a_minus_b", "a_minus_b_se"),
        ],
        valid,
    );
    assert_eq!(sf["protocol"], "velocity-steps");
}

/// The same for slide–hold–slide: the healing rate of each seed.
#[test]
fn a_seed_sweep_of_slide_hold_slide_reports_each_healing_rate_and_their_mean() {
    let valid =
        |h: &serde_json::Value| h["valid"] == true && h["rate_per_decade"].as_f64().unwrap() > 0.0;
    let sf = check_seed_fits(
        HOLDS,
        "healing",
        &[
            ("rate_per_decade", "rate_per_decade", "rate_se"),
            ("intercept", "intercept", "intercept_se"),
        ],
        valid,
    );
    assert_eq!(sf["protocol"], "slide-hold-slide");
}
