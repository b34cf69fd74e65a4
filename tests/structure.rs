//! The shape of the code (issue 11): each module imports only from the
//! layers before it, no function in src/ is longer than a screen or two,
//! and DEVELOPERS.md's Layout names every source file.

use std::path::{Path, PathBuf};

const SRC: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/src");

/// The layers, in order: a module may import from its own and earlier ones.
const LAYERS: &[&[&str]] = &[
    &["error"],
    &["config"],
    &["model"],
    &["cpu", "fast", "gpu", "stepper", "observe"],
    &["output"],
    &["study"],
    &["lib", "main"],
];

/// The longest a function may be, from its signature to its closing brace.
const MAX_FN_LINES: usize = 120;

fn sources(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap().flatten() {
        let p = e.path();
        if p.is_dir() {
            sources(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

fn all_sources() -> Vec<PathBuf> {
    let mut v = vec![];
    sources(Path::new(SRC), &mut v);
    v.sort();
    v
}

/// The top-level module of a source file: its folder under src/, or its
/// name for a file directly in src/.
fn module_of(path: &Path) -> String {
    let rel = path.strip_prefix(SRC).unwrap();
    let first = rel
        .components()
        .next()
        .unwrap()
        .as_os_str()
        .to_string_lossy();
    first.trim_end_matches(".rs").to_string()
}

fn layer(module: &str) -> usize {
    LAYERS
        .iter()
        .position(|l| l.contains(&module))
        .unwrap_or_else(|| panic!("module {module} is in no layer of tests/structure.rs"))
}

#[test]
fn modules_import_only_from_earlier_layers() {
    let mut bad = vec![];
    for path in all_sources() {
        let me = module_of(&path);
        let text = std::fs::read_to_string(&path).unwrap();
        for (n, line) in text.lines().enumerate() {
            let code = line.split("//").next().unwrap_or("");
            for part in code.split("crate::").skip(1) {
                let used: String = part
                    .chars()
                    .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                    .collect();
                let used = match used.as_str() {
                    // Re-exports at the crate root.
                    "Config" | "Params" => "config".to_string(),
                    "System" => "model".to_string(),
                    "Stepper" => "stepper".to_string(),
                    "Error" | "Result" => "error".to_string(),
                    other => other.to_string(),
                };
                if layer(&used) > layer(&me) {
                    bad.push(format!("{}:{}: {me} imports {used}", path.display(), n + 1));
                }
            }
        }
    }
    assert!(
        bad.is_empty(),
        "imports against the layers:\n{}",
        bad.join("\n")
    );
}

/// The sibling modules that `path` names through `super::` (its
/// directory's other files; a directory's mod.rs, the parent, is not a
/// sibling: its re-exports are the directory's surface).
fn sibling_imports(path: &Path, siblings: &[String]) -> Vec<String> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut out: Vec<String> = Vec::new();
    for line in text.lines() {
        let code = line.split("//").next().unwrap_or("");
        for part in code.split("super::").skip(1) {
            // `super::{a, b::c}` names several.
            let names: Vec<String> = match part.strip_prefix('{') {
                Some(group) => group
                    .split('}')
                    .next()
                    .unwrap_or("")
                    .split(',')
                    .map(|n| n.trim().split("::").next().unwrap_or("").to_string())
                    .collect(),
                None => vec![part
                    .chars()
                    .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                    .collect()],
            };
            for n in names {
                if siblings.contains(&n) && !out.contains(&n) {
                    out.push(n);
                }
            }
        }
    }
    out
}

/// No two modules of a directory import each other, directly or round a
/// longer circle (issue 24: gpu/ensemble.rs and gpu/stepper.rs did, for
/// `Mode` and `observation` one way and the ensemble the other).
#[test]
fn sibling_modules_form_no_import_circle() {
    let mut dirs: Vec<PathBuf> = all_sources()
        .iter()
        .filter_map(|p| p.parent().map(Path::to_path_buf))
        .collect();
    dirs.sort();
    dirs.dedup();
    let mut bad = Vec::new();
    for dir in dirs {
        let files: Vec<PathBuf> = all_sources()
            .into_iter()
            .filter(|p| p.parent() == Some(dir.as_path()))
            .filter(|p| !p.ends_with("mod.rs") && !p.ends_with("lib.rs") && !p.ends_with("main.rs"))
            .collect();
        let names: Vec<String> = files
            .iter()
            .map(|p| p.file_stem().unwrap().to_string_lossy().into_owned())
            .collect();
        let edges: Vec<Vec<String>> = files.iter().map(|p| sibling_imports(p, &names)).collect();
        // Depth-first search from each module for a way back to it.
        for (start, name) in names.iter().enumerate() {
            let mut stack: Vec<(usize, Vec<String>)> = vec![(start, vec![name.clone()])];
            let mut seen = vec![false; names.len()];
            while let Some((at, trail)) = stack.pop() {
                for next in &edges[at] {
                    let k = names.iter().position(|n| n == next).unwrap();
                    if k == start {
                        bad.push(format!("{}: {} → {name}", dir.display(), trail.join(" → ")));
                    } else if !seen[k] {
                        seen[k] = true;
                        let mut t = trail.clone();
                        t.push(next.clone());
                        stack.push((k, t));
                    }
                }
            }
        }
    }
    bad.sort();
    bad.dedup();
    assert!(bad.is_empty(), "import circles:\n{}", bad.join("\n"));
}

/// The library speaks no command line (issue 24): clap is named only in
/// the binary, src/main.rs, and not in the Python front end either.
#[test]
fn only_the_binary_names_clap() {
    let mut files = all_sources();
    let py = Path::new(SRC).join("../python/src");
    sources(&py, &mut files);
    let bad: Vec<String> = files
        .iter()
        .filter(|p| !p.ends_with("main.rs") || p.starts_with(&py))
        .flat_map(|p| {
            let text = std::fs::read_to_string(p).unwrap();
            text.lines()
                .enumerate()
                .filter(|(_, l)| l.split("//").next().unwrap_or("").contains("clap"))
                .map(|(n, l)| format!("{}:{}: {}", p.display(), n + 1, l.trim()))
                .collect::<Vec<_>>()
        })
        .collect();
    assert!(
        bad.is_empty(),
        "clap outside the binary:\n{}",
        bad.join("\n")
    );
}

/// The stepper trait is the interface the backends implement: it names
/// none of them (issue 24; it imported `cpu::Slot`).
#[test]
fn the_stepper_interface_imports_no_backend() {
    let text = std::fs::read_to_string(Path::new(SRC).join("stepper.rs")).unwrap();
    let bad: Vec<&str> = text
        .lines()
        .filter(|l| {
            let code = l.split("//").next().unwrap_or("");
            ["crate::cpu", "crate::fast", "crate::gpu"]
                .iter()
                .any(|m| code.contains(m))
        })
        .collect();
    assert!(
        bad.is_empty(),
        "src/stepper.rs imports a backend:\n{}",
        bad.join("\n")
    );
}

#[test]
fn no_function_is_longer_than_a_screen_or_two() {
    let mut long = vec![];
    for path in all_sources() {
        let text = std::fs::read_to_string(&path).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        for (i, line) in lines.iter().enumerate() {
            let t = line.trim_start();
            let is_fn = [
                "fn ",
                "pub fn ",
                "pub(crate) fn ",
                "const fn ",
                "pub const fn ",
                "async fn ",
            ]
            .iter()
            .any(|p| t.starts_with(p));
            if !is_fn || t.ends_with(';') {
                continue;
            }
            // rustfmt puts the closing brace at the signature's indentation.
            let indent = line.len() - t.len();
            let close = " ".repeat(indent) + "}";
            let end = lines[i + 1..]
                .iter()
                .position(|l| *l == close)
                .map(|k| i + 1 + k);
            if let Some(end) = end {
                let n = end - i + 1;
                if n > MAX_FN_LINES {
                    let name: String = t.split('(').next().unwrap_or(t).to_string();
                    long.push(format!(
                        "{}:{}: {name} has {n} lines",
                        path.display(),
                        i + 1
                    ));
                }
            }
        }
    }
    assert!(
        long.is_empty(),
        "functions over {MAX_FN_LINES} lines:\n{}",
        long.join("\n")
    );
}

#[test]
fn developers_md_names_every_source_file() {
    let dev =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/DEVELOPERS.md")).unwrap();
    let layout = dev
        .split("## Layout")
        .nth(1)
        .and_then(|s| s.split("\n## ").next())
        .expect("DEVELOPERS.md has a Layout section");
    // A file folder/name.rs is named as `name.rs` in the bullet of
    // `folder/`; a file of src/ itself anywhere in the section.
    let bullet = |folder: &str| -> &str {
        let start = layout
            .find(&format!("* `{folder}/`"))
            .unwrap_or(layout.len());
        let rest = &layout[start..];
        let end = rest
            .get(1..)
            .and_then(|r| r.find("\n* "))
            .map_or(rest.len(), |e| e + 1);
        &rest[..end]
    };
    let missing: Vec<String> = all_sources()
        .iter()
        .map(|p| p.strip_prefix(SRC).unwrap().display().to_string())
        .filter(|rel| match rel.rsplit_once('/') {
            Some((folder, name)) => !bullet(folder).contains(&format!("`{name}`")),
            None => !layout.contains(&format!("`{rel}`")),
        })
        .collect();
    assert!(
        missing.is_empty(),
        "DEVELOPERS.md's Layout does not name: {}",
        missing.join(", ")
    );
}
