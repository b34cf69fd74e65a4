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
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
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
    /// No GPU adapter could be used.
    #[error("{0}")]
    Gpu(String),
    /// Writing a CSV/JSON output failed.
    #[error("output {path}: {message}")]
    Output { path: PathBuf, message: String },
}

impl Error {
    /// Shorthand for a [`Error::Config`].
    pub fn config(
        key: impl Into<String>,
        value: impl std::fmt::Display,
        allowed: impl Into<String>,
        reason: impl Into<String>,
    ) -> Self {
        Error::Config {
            key: key.into(),
            value: value.to_string(),
            allowed: allowed.into(),
            reason: reason.into(),
        }
    }

    /// Wraps an I/O error with the path it concerns.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            source,
        }
    }
}

/// Library result type.
pub type Result<T, E = Error> = std::result::Result<T, E>;
