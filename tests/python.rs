//! The Python module (python/): builds it, puts it on a scratch Python
//! path and runs python/tests/test_slidefric.py, which checks it against
//! this package's binary bit for bit (runs, a sweep, Ctrl-C and resume,
//! bad input). Needs python3 with numpy; without them the test says so and
//! passes, unless SLIDEFRIC_REQUIRE_PYTHON=1 (CI), when it fails instead.

use std::path::Path;
use std::process::Command;

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

fn required() -> bool {
    std::env::var("SLIDEFRIC_REQUIRE_PYTHON").is_ok_and(|v| v == "1")
}

#[test]
fn the_python_module_gives_the_command_lines_numbers() {
    let numpy = Command::new("python3")
        .args(["-c", "import numpy"])
        .output();
    if !numpy.is_ok_and(|o| o.status.success()) {
        assert!(
            !required(),
            "python3 with numpy is needed (SLIDEFRIC_REQUIRE_PYTHON=1): python3 -m pip install numpy"
        );
        eprintln!("skipped: no python3 with numpy (python3 -m pip install numpy)");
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
    let o = Command::new("python3")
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
