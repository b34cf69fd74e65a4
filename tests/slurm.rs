//! The SLURM job-array script against a real one-node SLURM on localhost
//! (issue 4 item 7). Needs root and Debian's slurm-wlm + munge, which .ci/run
//! installs before setting SLIDEFRIC_SLURM_TEST=1; otherwise it skips loudly.

mod common;

use std::process::Command;

const SWEEP: &str = r#"
[slider]
x = 8
y = 2
[material]
k1 = 500.0
q = 0.2
[piston]
t_a = 2.0
[run]
distance = 2.5
settle_distance = 0.2
window = 0.5
[sweep]
replicas = 2
[[sweep.param]]
key = "load.g"
lin = { from = -0.5, to = -2.0, points = 3 }
"#;

#[test]
fn sbatch_array_and_merge_equal_the_unsharded_sweep() {
    if std::env::var("SLIDEFRIC_SLURM_TEST").as_deref() != Ok("1") {
        // Straight to stderr: libtest would capture eprintln! of a passing test.
        use std::io::Write;
        let _ = writeln!(
            std::io::stderr().lock(),
            "\n*** SKIPPED the SLURM test: set SLIDEFRIC_SLURM_TEST=1 with slurm-wlm and munge installed (.ci/run does) ***\n"
        );
        return;
    }
    let work = tempfile::tempdir().unwrap();
    std::fs::write(work.path().join("sweep.toml"), SWEEP).unwrap();
    let bin = env!("CARGO_BIN_EXE_slidefric-gpu");
    let st = Command::new("bash")
        .arg(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/slurm/run.sh"))
        .arg(work.path())
        .arg(bin)
        .status()
        .unwrap();
    assert!(st.success(), "the SLURM run failed");
    // Jobs can be reported complete while their steps failed (SLURM-NOTES):
    // check what they wrote, shard by shard.
    for k in 1..=3 {
        assert!(
            work.path().join(format!("out/shard-{k}/runs.csv")).exists(),
            "shard {k} wrote nothing"
        );
    }
    let whole = work.path().join("whole");
    let out = Command::new(bin)
        .args(["sweep", "--backend", "cpu", "-q", "--out"])
        .arg(&whole)
        .arg(work.path().join("sweep.toml"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(
        common::sweep_results(&work.path().join("out")),
        common::sweep_results(&whole)
    );
}
