//! The SLURM job-array script against a real one-node SLURM on localhost
//! (issue 4 item 7). Needs root and Debian's slurm-wlm + munge, which .ci/run
//! installs before setting SLIDEFRIC_SLURM_TEST=1; otherwise it skips loudly.

mod common;

use std::process::Command;

/// The tiny sweep of the other tests, over the load instead.
fn sweep_text() -> String {
    common::TINY_SWEEP.replace(
        "key = \"piston.v\"\nlog = { from = 0.05, to = 0.5, points = 3 }",
        "key = \"load.g\"\nlin = { from = -0.5, to = -2.0, points = 3 }",
    )
}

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
    std::fs::write(work.path().join("sweep.toml"), sweep_text()).unwrap();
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
