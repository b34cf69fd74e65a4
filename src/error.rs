//! One error type for the library. Every user-facing failure says what was
//! wrong, with what value, and how to fix it.

use std::path::PathBuf;

/// Errors returned by the library.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A config value that is out of range or inconsistent with another one.
    #[error("config: {key} = {value}: {reason} (allowed: {allowed})")]
    Config {
        key: String,
        value: String,
        allowed: String,
        reason: String,
    },
    /// The config text could not be parsed (syntax, unknown key, wrong type).
    #[error("config {path}: {message}")]
    Parse { path: String, message: String },
    /// A `--set key=value` override that the config schema refuses.
    #[error("--set {assignment}: {message}")]
    Override { assignment: String, message: String },
    /// A file or folder could not be read, written or created.
    #[error("{action} {path}: {source}{}", io_hint(source))]
    Io {
        action: &'static str,
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The simulation left the range where its results mean anything.
    #[error("simulation unstable at t = {t:.6} (step {step}): {reason}; reduce integrator.dt (or integrator.dt_safety) or raise material.q")]
    Unstable { t: f64, step: u64, reason: String },
    /// The slider reached the end of the base.
    #[error("the slider reached the end of the base at t = {t:.3} (leading edge at x = {x:.1} l0, base ends at {end} l0); give a longer base.length or a shorter run")]
    BaseOverrun { t: f64, x: f64, end: i64 },
    /// A slider sphere met more base spheres than it has junction slots.
    #[error("slider sphere {sphere} (column {col}, row {row}) met more base spheres than its {slots} junction slots at step {step} (MODEL §7); raise adhesion.slots")]
    JunctionSlots {
        sphere: u64,
        col: u64,
        row: u64,
        step: u64,
        slots: u32,
    },
    /// No GPU adapter could be used.
    #[error("{0}")]
    Gpu(String),
    /// Writing a CSV/JSON output failed, or an output folder cannot be used.
    #[error("output {path}: {message}")]
    Output { path: PathBuf, message: String },
    /// `merge` cannot combine the folders it was given (its inputs, the
    /// shard folders; a bad `--out` is an [`Error::Output`]).
    #[error("merge: {0}")]
    Merge(String),
    /// A run's checkpoint cannot be read, does not belong to the run asked
    /// for, or does not fit the stepper.
    #[error("checkpoint {path}: {message}")]
    Checkpoint { path: PathBuf, message: String },
    /// A validation check could not be evaluated (not: it failed).
    #[error("validate: {0}")]
    Validation(String),
}

/// What to do about the common I/O failures, appended to their message.
fn io_hint(e: &std::io::Error) -> &'static str {
    match e.raw_os_error() {
        Some(28) => " (the disk is full: free some space or choose another --out)",
        Some(27) => " (a file size limit was reached: see `ulimit -f`)",
        Some(30) => " (read-only file system: choose another --out)",
        Some(122) => " (disk quota exceeded: free some space or choose another --out)",
        _ => match e.kind() {
            std::io::ErrorKind::PermissionDenied => " (permission denied: choose another --out)",
            _ => "",
        },
    }
}

/// `s` cut to `max` characters with " …" after, for quoting user input
/// (a `--set` value may be megabytes long) in a one-line message.
pub fn shorten(s: &str, max: usize) -> String {
    if s.chars().count() <= max {
        s.to_string()
    } else {
        s.chars().take(max).collect::<String>() + " …"
    }
}

impl Error {
    /// Shorthand for an [`Error::Checkpoint`].
    pub fn checkpoint(path: impl Into<PathBuf>, message: impl Into<String>) -> Self {
        Error::Checkpoint {
            path: path.into(),
            message: message.into(),
        }
    }

    /// Shorthand for a [`Error::Config`]; the value is quoted to 240
    /// characters.
    pub fn config(
        key: impl Into<String>,
        value: impl std::fmt::Display,
        allowed: impl Into<String>,
        reason: impl Into<String>,
    ) -> Self {
        Error::Config {
            key: shorten(&key.into(), 240),
            value: shorten(&value.to_string(), 240),
            allowed: allowed.into(),
            reason: reason.into(),
        }
    }

    /// Reading `path` failed.
    pub fn read(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            action: "cannot read",
            path: path.into(),
            source,
        }
    }

    /// Whether it is a write that found no room: a full disk (ENOSPC) or
    /// a file-size limit (EFBIG).
    pub fn is_disk_full(&self) -> bool {
        use std::io::ErrorKind::{FileTooLarge, StorageFull};
        matches!(self, Error::Io { source, .. } if matches!(source.kind(), StorageFull | FileTooLarge))
    }

    /// Writing (or renaming into place) `path` failed.
    pub fn write(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            action: "cannot write",
            path: path.into(),
            source,
        }
    }

    /// Creating the folder `path` failed.
    pub fn mkdir(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            action: "cannot create the folder",
            path: path.into(),
            source,
        }
    }

    /// Removing `path` (clearing an output folder) failed.
    pub fn remove(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            action: "cannot remove",
            path: path.into(),
            source,
        }
    }

    /// Shorthand for an [`Error::Output`].
    pub fn output(path: impl Into<PathBuf>, message: impl Into<String>) -> Self {
        Error::Output {
            path: path.into(),
            message: message.into(),
        }
    }
}

/// Library result type.
pub type Result<T, E = Error> = std::result::Result<T, E>;
