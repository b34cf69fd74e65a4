//! The command line as a user meets it: the default run, check, bad input,
//! and backend choice with and without a GPU driver.

mod common;

use std::process::Command;

use common::{bin, QUICK_SETS};

/// Environment under which no GPU adapter can be found: Vulkan only, and a
/// Vulkan loader pointed at no driver.
fn no_gpu(c: &mut Command) -> &mut Command {
    c.env("WGPU_BACKEND", "vulkan")
        .env("VK_DRIVER_FILES", "/nonexistent.json")
        .env("VK_ICD_FILENAMES", "/nonexistent.json")
}

#[test]
fn default_run_prints_the_results_and_writes_the_files() {
    let dir = tempfile::tempdir().unwrap();
    let out = bin()
        .args(["run", "--backend", "cpu", "-q", "--out"])
        .arg(dir.path())
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for needle in ["µ_d", "±", "ε", "A_r", "run time", "particle-steps/s"] {
        assert!(stdout.contains(needle), "output lacks {needle}:\n{stdout}");
    }
    assert!(dir.path().join("summary.json").exists() && dir.path().join("timeseries.csv").exists());
}

#[test]
fn check_prints_the_resolved_parameters() {
    let out = bin()
        .args(["check", "configs/default.toml", "--set", "material.q=0.2"])
        .output()
        .unwrap();
    let s = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success());
    for needle in [
        "k1, k2",
        "1.000000e3, 5.000000e2",
        "q, η1, η2         0.2",
        "dt_max",
        "particle-steps",
        "normal load N     2.560000e2",
        "base ",
    ] {
        assert!(s.contains(needle), "check lacks {needle:?}:\n{s}");
    }
}

#[test]
fn bad_config_fails_with_key_value_and_reason() {
    let out = bin()
        .args([
            "check",
            "configs/default.toml",
            "--set",
            "integrator.dt=0.5",
        ])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(
        e.contains("integrator.dt") && e.contains("0.5") && e.contains("needs dt <"),
        "{e}"
    );
    assert!(!e.contains("panicked"), "{e}");
    let out = bin()
        .args([
            "run",
            "--backend",
            "cpu",
            "configs/default.toml",
            "--set",
            "slider.wheels=4",
        ])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("wheels"));
}

#[test]
fn explicit_backend_without_a_driver_fails_with_the_install_hint() {
    let out = no_gpu(&mut bin())
        .args(["run", "--backend", "vulkan", "-q"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(
        e.contains("no Vulkan GPU adapter") && e.contains("mesa-vulkan-drivers"),
        "{e}"
    );
}

#[test]
fn auto_backend_without_a_driver_falls_back_to_cpu_fast_and_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let out = no_gpu(&mut bin())
        .args(["run", "--backend", "auto", "-q"])
        .args(QUICK_SETS)
        .arg("--out")
        .arg(dir.path())
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{e}");
    assert!(e.contains("no GPU, using cpu-fast"), "{e}");
    assert!(
        e.contains("no GPU adapter found") && !e.contains("no any"),
        "{e}"
    );
    let s = std::fs::read_to_string(dir.path().join("summary.json")).unwrap();
    assert!(s.contains("\"backend\": \"cpu-fast (f32, "), "{s}");
}

#[test]
fn adapters_lists_what_the_gpu_tests_use() {
    let out = bin().arg("adapters").output().unwrap();
    assert!(out.status.success());
    let s = String::from_utf8_lossy(&out.stdout);
    // Under SLIDEFRIC_REQUIRE_GPU=1 (.ci/run) an adapter must be listed.
    let required = std::env::var("SLIDEFRIC_REQUIRE_GPU").is_ok_and(|v| v == "1");
    assert!(
        s.contains("workgroup ≤") || (!required && s.contains("no GPU adapter found")),
        "{s}"
    );
    let out = no_gpu(&mut bin()).arg("adapters").output().unwrap();
    assert!(String::from_utf8_lossy(&out.stdout).contains("mesa-vulkan-drivers"));
}

#[test]
fn bench_refuses_bad_strip_shapes_and_compares_the_ones_asked_for() {
    let out = bin()
        .args(["bench", "--backend", "cpu", "--strip", "1,0"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(e.contains("--strip 0") && e.contains("at least 1"), "{e}");
    for bad in ["0", "5"] {
        let out = bin()
            .args(["bench", "--backend", "cpu", "--rows", bad])
            .output()
            .unwrap();
        assert!(!out.status.success());
        let e = String::from_utf8_lossy(&out.stderr);
        assert!(
            e.contains(&format!("--rows {bad}")) && e.contains("1 to 4 rows"),
            "{e}"
        );
    }
    // One row per strip shape on the CPU reference (which ignores it).
    let out = bin()
        .args([
            "bench",
            "--backend",
            "cpu",
            "--sizes",
            "16x4",
            "--seconds",
            "0.05",
            "--batch",
            "10",
            "--strip",
            "1,8",
            "--rows",
            "2,4",
            "--no-cpu",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let o = String::from_utf8_lossy(&out.stdout);
    assert_eq!(
        o.lines().filter(|l| l.starts_with("| 16×4 |")).count(),
        4,
        "{o}"
    );
}

#[test]
fn sweep_refuses_bad_shards_threads_and_precision_naming_the_flag() {
    for (args, want) in [
        (vec!["--shard", "0/2"], "--shard"),
        (vec!["--shard", "3/2"], "--shard"),
        (vec!["--threads", "0"], "--threads 0"),
        (vec!["--precision", "f32"], "--precision f32"),
    ] {
        let dir = tempfile::tempdir().unwrap();
        let out = bin()
            .args([
                "sweep",
                "configs/sweep-load.toml",
                "--backend",
                "cpu",
                "-q",
                "--out",
            ])
            .arg(dir.path())
            .args(&args)
            .output()
            .unwrap();
        assert!(!out.status.success(), "{args:?} was accepted");
        let e = String::from_utf8_lossy(&out.stderr);
        assert!(e.contains(want) && !e.contains("panicked"), "{args:?}: {e}");
        assert!(!dir.path().join("runs").exists(), "{args:?} started runs");
    }
}

/// The part of README.md a newcomer reads first: everything before its
/// `## Contents` heading (the table of contents of docs/). Its commands
/// are the ones [`readme_first_screen_commands_run`] runs.
const README_FIRST_SCREEN_END: &str = "\n## Contents\n";

/// Lines of the first screen's fenced shell blocks that the test does not
/// run, each with the reason. Every other line must be a command of this
/// program, or the test fails.
const README_NOT_RUN: &[(&str, &str)] = &[
    (
        "cargo test --release",
        "the test command itself (it would run this test); .ci/run runs it",
    ),
    (
        "apt-get install --no-install-recommends mesa-vulkan-drivers",
        "needs root and the network; .ci/run installs the package",
    ),
    (
        "python3 -m pip install ./python numpy pandas",
        "needs the network; tests/python.rs builds the module and runs its tests",
    ),
];

/// The fenced blocks of `text` whose info string is `lang`, line by line.
fn fenced_blocks(text: &str, lang: &str) -> Vec<Vec<String>> {
    let mut blocks = vec![];
    let mut current: Option<Vec<String>> = None;
    for line in text.lines() {
        let t = line.trim();
        match (&mut current, t.strip_prefix("```")) {
            (None, Some(info)) if info.trim() == lang => current = Some(vec![]),
            (Some(_), Some("")) => blocks.extend(current.take()),
            (Some(b), _) => b.push(t.to_string()),
            (None, _) => {}
        }
    }
    assert!(
        current.is_none(),
        "README.md: a ```{lang} block is not closed"
    );
    blocks
}

/// Copies the folder `from` into `to`, recursively.
fn copy_dir(from: &std::path::Path, to: &std::path::Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap().flatten() {
        let target = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_dir(&e.path(), &target);
        } else {
            std::fs::copy(e.path(), target).unwrap();
        }
    }
}

/// Every command of README.md's first screen (before `## Contents`) works
/// as written. Each line of a ```sh block there is one command:
/// `cargo run --release -- ARGS` (or `slidefric-gpu ARGS`) runs the built
/// binary with ARGS unchanged (no quick overrides: the README's commands
/// take seconds), in order (`plot` reads the sweep's folder), with the
/// backend they choose (auto), in a scratch folder holding a copy of
/// configs/, where each must exit 0. The lines of [`README_NOT_RUN`] are
/// skipped by name; any other line fails. Then every path `out/…` that the
/// first screen names in backticks must exist. The ```python block is not
/// run (it needs the module built and numpy: tests/python.rs runs the
/// module), but each module it imports must be in the README's pip install
/// line, with numpy (the module's own dependency), and each `sf.NAME(` it
/// calls must be a function of python/slidefric.pyi.
#[test]
fn readme_first_screen_commands_run() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let readme = std::fs::read_to_string(root.join("README.md")).unwrap();
    let Some(end) = readme.find(README_FIRST_SCREEN_END) else {
        panic!("README.md has no `## Contents` heading, which ends its first screen");
    };
    let first = &readme[..end];
    let scratch = tempfile::tempdir().unwrap();
    copy_dir(&root.join("configs"), &scratch.path().join("configs"));
    let mut ran = vec![];
    let mut pip = None;
    for line in fenced_blocks(first, "sh").concat() {
        let cmd = line.split(" # ").next().unwrap().trim();
        if cmd.is_empty() || cmd.starts_with('#') {
            continue;
        }
        if let Some((_, why)) = README_NOT_RUN.iter().find(|(l, _)| *l == cmd) {
            eprintln!("not run: {cmd}: {why}");
            if cmd.starts_with("python3 -m pip install") {
                pip = Some(cmd.to_string());
            }
            continue;
        }
        let args = cmd
            .strip_prefix("cargo run --release -- ")
            .or_else(|| cmd.strip_prefix("slidefric-gpu "))
            .unwrap_or_else(|| {
                panic!(
                    "README.md's first screen has `{cmd}`, which this test does not know: \
                     a command of this program, or a line of README_NOT_RUN with the reason"
                )
            });
        assert!(
            !args.contains(['\'', '"', '$', '|', '>', '<', ';', '&', '*', '`']),
            "`{cmd}`: the test splits commands on spaces only"
        );
        let out = bin()
            .current_dir(scratch.path())
            .args(args.split_whitespace())
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "README.md's `{cmd}` failed ({}):\n{}\n{}",
            out.status,
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
        ran.push(cmd.to_string());
    }
    assert!(
        ran.len() >= 5,
        "ran only {ran:?} from README.md's first screen"
    );
    eprintln!("ran: {ran:#?}");
    // The files it says the commands write.
    let prose = first.replace("```", "");
    let named: Vec<&str> = prose
        .split('`')
        .skip(1)
        .step_by(2)
        .filter(|s| s.starts_with("out/"))
        .collect();
    assert!(
        named.len() >= 5,
        "the first screen names only {named:?} under out/"
    );
    for path in named {
        assert!(
            scratch.path().join(path).exists(),
            "README.md says {path} is written, but the commands above did not write it"
        );
    }
    // The Python example: what it imports is what the install line lists.
    let pip = pip.expect("README.md's first screen has no `python3 -m pip install` line");
    let pip: Vec<&str> = pip.split_whitespace().skip(4).collect();
    let stubs = std::fs::read_to_string(root.join("python/slidefric.pyi")).unwrap();
    let python = fenced_blocks(first, "python").concat();
    assert!(
        !python.is_empty(),
        "README.md's first screen has no Python example"
    );
    assert!(
        pip.contains(&"numpy"),
        "the pip install line lacks numpy: {pip:?}"
    );
    for line in &python {
        if let Some(modules) = line.strip_prefix("import ") {
            for m in modules.split(',') {
                let m = m.split_whitespace().next().unwrap();
                let m = m.split('.').next().unwrap();
                let wanted = if m == "slidefric" { "./python" } else { m };
                assert!(
                    pip.contains(&wanted),
                    "the Python example imports {m}, which the pip install line {pip:?} lacks"
                );
            }
        }
        for call in line.split("sf.").skip(1) {
            let name: String = call
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_')
                .collect();
            if call[name.len()..].starts_with('(') {
                assert!(
                    stubs.contains(&format!("def {name}(")),
                    "the Python example calls sf.{name}, which python/slidefric.pyi lacks"
                );
            }
        }
    }
}

/// The library names its backends and precisions itself (issue 24: no
/// clap in it): every name parses back to its value, in any case, which
/// the command line's parser and Python's `backend=` rely on; an unknown
/// name comes back as the error, for the front end to word.
#[test]
fn backend_and_precision_names_parse_back() {
    use slidefric_gpu::study::device::{Backend, Precision};
    for b in Backend::ALL {
        assert_eq!(b.name().parse::<Backend>(), Ok(b));
        assert_eq!(b.name().to_uppercase().parse::<Backend>(), Ok(b));
    }
    assert_eq!(Backend::CpuFast.name(), "cpu-fast");
    assert_eq!("cpu_fast".parse::<Backend>(), Err("cpu_fast".to_string()));
    for p in Precision::ALL {
        assert_eq!(p.name().parse::<Precision>(), Ok(p));
    }
    assert_eq!("f16".parse::<Precision>(), Err("f16".to_string()));
}
