//! The Python module (python/): builds it, puts it on a scratch Python
//! path and runs python/tests/test_slidefric.py, which checks it against
//! this package's binary bit for bit (runs, a sweep, Ctrl-C and resume,
//! bad input, the columns' dtypes).
//!
//! Needs python3 (≥ 3.9) with numpy: `python3` on PATH, or the interpreter
//! SLIDEFRIC_PYTHON names. Without one the test cannot run, and Rust's
//! harness has no runtime skip, so it makes the skip visible two ways: its
//! name says that it skips (`cargo test` prints `test
//! python_module_matches_the_binary_or_skips_without_numpy ... ok`), and it
//! writes a `*** SKIPPED … ***` line past libtest's capture, so it shows in
//! `cargo test`'s normal output beside the GPU tests' skips. With
//! SLIDEFRIC_REQUIRE_PYTHON=1 (CI) it fails instead.

use std::io::Write;
use std::path::Path;
use std::process::Command;

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

fn required() -> bool {
    std::env::var("SLIDEFRIC_REQUIRE_PYTHON").is_ok_and(|v| v == "1")
}

/// The interpreter: SLIDEFRIC_PYTHON, else `python3` on PATH.
fn python() -> String {
    std::env::var("SLIDEFRIC_PYTHON")
        .ok()
        .filter(|p| !p.is_empty())
        .unwrap_or_else(|| "python3".into())
}

/// Why `python` cannot run the script (None: it can).
fn missing(python: &str) -> Option<String> {
    let check = "import sys\n\
        assert sys.version_info >= (3, 9), 'Python ' + sys.version.split()[0] + ' is older than 3.9'\n\
        import numpy";
    let fix = "python3 -m pip install numpy, or point SLIDEFRIC_PYTHON at a Python that has it";
    match Command::new(python).args(["-c", check]).output() {
        Err(e) => Some(format!(
            "no {python} to run ({e}); install python3 ≥ 3.9 with numpy, or set SLIDEFRIC_PYTHON"
        )),
        Ok(o) if o.status.success() => None,
        Ok(o) => {
            let said = String::from_utf8_lossy(&o.stderr);
            let last = said.lines().last().unwrap_or("it failed").trim();
            Some(if last.contains("No module named 'numpy'") {
                format!("{python} has no numpy ({fix})")
            } else {
                format!("{python} cannot run the test: {last} ({fix})")
            })
        }
    }
}

/// Says loudly that the test skipped. libtest captures `eprintln!` of a
/// passing test, so the line goes to the process's stderr directly, where
/// `cargo test` shows it (as tests/gpu_common's skip does).
fn skip(why: &str) {
    let _ = writeln!(
        std::io::stderr().lock(),
        "\n*** SKIPPED the Python module's test: {why}; SLIDEFRIC_REQUIRE_PYTHON=1 makes this a failure ***\n"
    );
}

#[test]
fn python_module_matches_the_binary_or_skips_without_numpy() {
    let python = python();
    if let Some(why) = missing(&python) {
        assert!(!required(), "SLIDEFRIC_REQUIRE_PYTHON=1 but {why}");
        skip(&why);
        return;
    }
    // The same profile as this test's, so that the library is not built
    // twice (the README's test command is --release).
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let release = !cfg!(debug_assertions);
    let mut build = Command::new(cargo);
    build
        .current_dir(ROOT)
        .args(["build", "-q", "-p", "slidefric-py"]);
    if release {
        build.arg("--release");
    }
    let o = build.output().unwrap();
    assert!(
        o.status.success(),
        "building the Python module failed:\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let bin = Path::new(env!("CARGO_BIN_EXE_slidefric-gpu"));
    use std::env::consts::{DLL_PREFIX, DLL_SUFFIX};
    let built = bin.with_file_name(format!("{DLL_PREFIX}slidefric{DLL_SUFFIX}"));
    let module = if cfg!(windows) {
        "slidefric.pyd"
    } else {
        "slidefric.so"
    };
    let scratch = tempfile::tempdir().unwrap();
    let path = scratch.path().join("path");
    let out = scratch.path().join("out");
    std::fs::create_dir_all(&path).unwrap();
    std::fs::create_dir_all(&out).unwrap();
    std::fs::copy(&built, path.join(module)).unwrap();
    let o = Command::new(&python)
        .arg(Path::new(ROOT).join("python/tests/test_slidefric.py"))
        .arg(bin)
        .arg(&out)
        .env("PYTHONPATH", &path)
        .env("NODEVICE_SELECT", "1")
        .output()
        .unwrap();
    let said = format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(
        o.status.success(),
        "python/tests/test_slidefric.py failed:\n{said}"
    );
    let ran = said
        .lines()
        .any(|l| l.ends_with(" passed") && !l.starts_with("0 "));
    assert!(ran, "the script ran no test:\n{said}");
}
