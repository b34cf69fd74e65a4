//! Output folders. A folder's files always come from one run (or one sweep,
//! or one merge): a folder that already holds results is refused unless the
//! user asks to replace them, and then only the files this program writes
//! are removed, never anything else.

use crate::error::{Error, Result};
use std::path::{Component, Path, PathBuf};

/// The checkpoint of a run that was stopped (study/checkpoint.rs).
pub const CHECKPOINT_FILE: &str = "checkpoint.cbor";

/// The files a run writes into its folder.
pub const RUN_FILES: &[&str] = &[
    "summary.json",
    "timeseries.csv",
    "trajectory.xyz",
    CHECKPOINT_FILE,
    "mu_t.png",
    "mu_t.svg",
    "lifetimes.png",
    "lifetimes.svg",
    "mu_slip.png",
    "mu_slip.svg",
    "mu_s_hold.png",
    "mu_s_hold.svg",
    super::lab::RSF_CSV,
];

/// The files a sweep or a merge writes at the top of its folder, beside
/// `runs/` (one run folder per run).
pub const SWEEP_FILES: &[&str] = &[
    "sweep_plan.json",
    "runs.csv",
    "sweep.json",
    "mu_v.png",
    "mu_v.svg",
    "load.png",
    "load.svg",
    "mu_l0.png",
    "mu_l0.svg",
    "seed_fits.png",
    "seed_fits.svg",
    "mu_s_hold.png",
    "mu_s_hold.svg",
];

/// The folder of runs inside a sweep folder.
pub const RUNS_DIR: &str = "runs";

/// The names in `dir`, sorted; none when it does not exist.
fn names(dir: &Path) -> Result<Vec<String>> {
    match std::fs::read_dir(dir) {
        Ok(rd) => {
            let mut v: Vec<String> = rd
                .flatten()
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .collect();
            v.sort();
            Ok(v)
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(vec![]),
        Err(e) if dir.is_file() => Err(Error::output(
            dir,
            format!("is a file, not a folder ({e}); choose another --out"),
        )),
        Err(e) => Err(match file_above(dir) {
            Some(f) => file_in_the_way(dir, &f),
            None => Error::read(dir, e),
        }),
    }
}

/// The nearest existing folder above `dir`, or the file where a folder
/// above it should be.
fn existing_above(dir: &Path) -> Option<PathBuf> {
    absolute(dir)
        .ancestors()
        .skip(1)
        .find(|a| a.exists())
        .map(Path::to_path_buf)
}

fn file_above(dir: &Path) -> Option<PathBuf> {
    existing_above(dir).filter(|a| !a.is_dir())
}

fn file_in_the_way(dir: &Path, file: &Path) -> Error {
    Error::output(
        dir,
        format!(
            "cannot create the folder there: {} is a file, not a folder; choose another --out",
            file.display()
        ),
    )
}

/// The file system type of `path` (the longest mount point above it in
/// /proc/self/mounts); None off Linux.
fn fs_type(path: &Path) -> Option<String> {
    let mounts = std::fs::read_to_string("/proc/self/mounts").ok()?;
    let path = path.canonicalize().ok()?;
    mounts
        .lines()
        .filter_map(|l| {
            let mut f = l.split_whitespace();
            let (_, at, kind) = (f.next()?, f.next()?, f.next()?);
            // Spaces and tabs in mount points are written as octal escapes.
            let at = at.replace("\\040", " ").replace("\\011", "\t");
            path.starts_with(&at).then(|| (at.len(), kind.to_string()))
        })
        .max_by_key(|(len, _)| *len)
        .map(|(_, kind)| kind)
}

/// File systems of the kernel's own objects, where no folder of files can
/// be made (mkdir there fails with "No such file or directory" or
/// "Operation not permitted").
const VIRTUAL_FS: &[&str] = &[
    "proc",
    "sysfs",
    "cgroup",
    "cgroup2",
    "devpts",
    "securityfs",
    "debugfs",
    "tracefs",
    "pstore",
    "bpf",
    "configfs",
    "efivarfs",
    "fusectl",
    "mqueue",
    "binfmt_misc",
];

/// Why `dir` cannot be created, in words: a file in the way, or a kernel
/// file system that holds no folders, before the system's own words
/// (which for /proc are "No such file or directory").
fn cannot_create(dir: &Path, e: std::io::Error) -> Error {
    let Some(above) = existing_above(dir) else {
        return Error::mkdir(dir, e);
    };
    if !above.is_dir() {
        return file_in_the_way(dir, &above);
    }
    match fs_type(&above) {
        Some(kind) if VIRTUAL_FS.contains(&kind.as_str()) => Error::output(
            dir,
            format!(
                "cannot create the folder there: {} is a {kind} file system, the kernel's view of its own objects, where no folder of files can be made (mkdir says: {e}); choose an --out on a disk",
                above.display()
            ),
        ),
        _ => Error::mkdir(dir, e),
    }
}

/// A temporary file of an atomic write that a killed process left behind.
fn is_tmp(name: &str) -> bool {
    name.ends_with(".tmp") || name.contains(".tmp.")
}

fn listing(names: &[String]) -> String {
    const SHOWN: usize = 6;
    let mut s = names
        .iter()
        .take(SHOWN)
        .cloned()
        .collect::<Vec<_>>()
        .join(", ");
    if names.len() > SHOWN {
        s += &format!(" and {} more", names.len() - SHOWN);
    }
    s
}

/// Whether `dir` holds only what one run writes.
fn is_run_folder(dir: &Path) -> Result<bool> {
    Ok(names(dir)?
        .iter()
        .all(|n| RUN_FILES.contains(&n.as_str()) || is_tmp(n)))
}

fn remove(path: &Path) -> Result<()> {
    let r = if path.is_dir() {
        std::fs::remove_dir_all(path)
    } else {
        std::fs::remove_file(path)
    };
    r.map_err(|e| Error::remove(path, e))
}

/// Removes the file `path` if there is one.
pub fn remove_if_present(path: &Path) -> Result<()> {
    match std::fs::remove_file(path) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(Error::remove(path, e)),
        _ => Ok(()),
    }
}

fn create(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| cannot_create(dir, e))
}

/// Prepares the folder of one run: creates it, or, when it already holds
/// files, refuses unless `overwrite`, and then removes the files of the run
/// that was there. Files that no run writes are never removed: their folder
/// is refused even with `overwrite`.
pub fn prepare_run(dir: &Path, overwrite: bool) -> Result<()> {
    let present = names(dir)?;
    if present.is_empty() {
        return create(dir);
    }
    if !overwrite {
        let fix = if present.iter().any(|n| n == CHECKPOINT_FILE) {
            "its run was stopped before the end: pass --resume to go on from its checkpoint, or --overwrite to start it again"
        } else {
            "choose another --out, or pass --overwrite to replace that run"
        };
        return Err(Error::output(
            dir,
            format!(
                "already holds {}: a folder's files must come from one run; {fix}",
                listing(&present)
            ),
        ));
    }
    let foreign: Vec<String> = present
        .iter()
        .filter(|n| !(RUN_FILES.contains(&n.as_str()) || is_tmp(n)))
        .cloned()
        .collect();
    if !foreign.is_empty() {
        return Err(Error::output(
            dir,
            format!(
                "holds files that slidefric-gpu does not write ({}); --overwrite replaces only a run's own files, so choose another --out",
                listing(&foreign)
            ),
        ));
    }
    for n in present {
        remove(&dir.join(n))?;
    }
    Ok(())
}

/// Checks the folder of a run to be resumed (`run --resume`): it exists
/// and holds only what one run writes.
pub fn resume_run(dir: &Path) -> Result<()> {
    let present = names(dir)?;
    if present.is_empty() {
        return Err(Error::output(
            dir,
            "holds no run to resume; run without --resume",
        ));
    }
    if !is_run_folder(dir)? {
        return Err(Error::output(
            dir,
            format!(
                "holds {}, not only a run's files: --resume continues the run of a run folder; choose its --out",
                listing(&present)
            ),
        ));
    }
    Ok(())
}

/// The sweep or merge outputs present in `dir` (its [`SWEEP_FILES`],
/// `runs/` and temporaries), and the other entries.
fn sweep_entries(dir: &Path) -> Result<(Vec<String>, Vec<String>)> {
    let (mut ours, mut other) = (vec![], vec![]);
    for n in names(dir)? {
        if SWEEP_FILES.contains(&n.as_str()) || n == RUNS_DIR || is_tmp(&n) {
            ours.push(n);
        } else {
            other.push(n);
        }
    }
    Ok((ours, other))
}

/// Removes a sweep's outputs from `dir` after checking that `runs/` holds
/// only run folders.
fn clear_sweep(dir: &Path, ours: &[String]) -> Result<()> {
    let runs = dir.join(RUNS_DIR);
    for n in names(&runs)? {
        let d = runs.join(&n);
        if !(d.is_dir() && is_run_folder(&d)?) {
            return Err(Error::output(
                &d,
                "is not a run folder of slidefric-gpu (it holds other files); --overwrite removes only a sweep's own files, so choose another --out",
            ));
        }
    }
    for n in ours {
        remove(&dir.join(n))?;
    }
    Ok(())
}

/// How a sweep treats a folder that already holds one.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reuse {
    /// Refuse a folder with anything in it.
    Refuse,
    /// Continue the sweep that is there (the caller checks its runs).
    Resume,
    /// Remove the sweep that is there and start again.
    Overwrite,
}

/// Prepares a sweep folder. Returns whether a sweep to resume is there.
pub fn prepare_sweep(dir: &Path, reuse: Reuse) -> Result<bool> {
    let (ours, other) = sweep_entries(dir)?;
    if ours.is_empty() && other.is_empty() {
        create(&dir.join(RUNS_DIR))?;
        return Ok(false);
    }
    if !other.is_empty() {
        return Err(Error::output(
            dir,
            format!(
                "holds files that a sweep does not write ({}); a folder's files must come from one sweep, so choose another --out",
                listing(&other)
            ),
        ));
    }
    match reuse {
        Reuse::Refuse => Err(Error::output(
            dir,
            format!(
                "already holds a sweep ({}); pass --resume to continue it, --overwrite to start it again, or choose another --out",
                listing(&ours)
            ),
        )),
        Reuse::Resume => {
            if !dir.join("sweep_plan.json").exists() {
                return Err(Error::output(
                    dir,
                    "has sweep files but no sweep_plan.json, so there is nothing to resume; pass --overwrite to start again or choose another --out",
                ));
            }
            create(&dir.join(RUNS_DIR))?;
            Ok(true)
        }
        Reuse::Overwrite => {
            clear_sweep(dir, &ours)?;
            create(&dir.join(RUNS_DIR))?;
            Ok(false)
        }
    }
}

/// Prepares the output folder of a merge, which may also hold other things
/// (the shard folders themselves, as configs/slurm/sweep-array.sbatch
/// does): refuses earlier merge or sweep outputs unless `overwrite`.
pub fn prepare_merge(dir: &Path, overwrite: bool) -> Result<()> {
    let (ours, _) = sweep_entries(dir)?;
    if !ours.is_empty() {
        if !overwrite {
            return Err(Error::output(
                dir,
                format!(
                    "already holds sweep results ({}); pass --overwrite to replace them, or choose another --out",
                    listing(&ours)
                ),
            ));
        }
        clear_sweep(dir, &ours)?;
    }
    create(&dir.join(RUNS_DIR))
}

/// `p` as an absolute path with symbolic links and `..` resolved as far as
/// it exists, so that two names of one folder compare equal.
pub fn absolute(p: &Path) -> PathBuf {
    let full = if p.is_absolute() {
        p.to_path_buf()
    } else {
        std::env::current_dir().unwrap_or_default().join(p)
    };
    let mut tail: Vec<std::ffi::OsString> = vec![];
    let mut cur = full.clone();
    loop {
        if let Ok(mut c) = cur.canonicalize() {
            for part in tail.iter().rev() {
                match Path::new(part).components().next() {
                    Some(Component::ParentDir) => {
                        c.pop();
                    }
                    Some(Component::CurDir) => {}
                    _ => c.push(part),
                }
            }
            return c;
        }
        match (cur.file_name(), cur.parent()) {
            (Some(n), Some(parent)) => {
                tail.push(n.to_os_string());
                cur = parent.to_path_buf();
            }
            _ => return full,
        }
    }
}

/// The leaves where two JSON values differ, as `path: a → b`, at most
/// `limit` of them.
pub fn json_diff(a: &serde_json::Value, b: &serde_json::Value, limit: usize) -> Vec<String> {
    fn walk(
        path: &str,
        a: &serde_json::Value,
        b: &serde_json::Value,
        out: &mut Vec<String>,
        limit: usize,
    ) {
        use serde_json::Value::{Array, Object};
        if out.len() >= limit || a == b {
            return;
        }
        let join = |k: &str| {
            if path.is_empty() {
                k.to_string()
            } else {
                format!("{path}.{k}")
            }
        };
        match (a, b) {
            (Object(x), Object(y)) => {
                let mut keys: Vec<&String> = x.keys().chain(y.keys()).collect();
                keys.sort();
                keys.dedup();
                let null = serde_json::Value::Null;
                for k in keys {
                    walk(
                        &join(k),
                        x.get(k).unwrap_or(&null),
                        y.get(k).unwrap_or(&null),
                        out,
                        limit,
                    );
                }
            }
            (Array(x), Array(y)) if x.len() == y.len() => {
                for (i, (p, q)) in x.iter().zip(y).enumerate() {
                    walk(&format!("{path}[{i}]"), p, q, out, limit);
                }
            }
            _ => {
                let show = |v: &serde_json::Value| match v {
                    serde_json::Value::Null => "(absent)".to_string(),
                    Array(x) if x.len() > 4 => format!("[{} values]", x.len()),
                    other => other.to_string(),
                };
                out.push(format!("{path}: {} → {}", show(a), show(b)));
            }
        }
    }
    let mut out = vec![];
    walk("", a, b, &mut out, limit);
    out
}
