//! Writers for the run outputs: `timeseries.csv`, `summary.json`, and an
//! extended-XYZ trajectory (readable by OVITO and ASE); and the rules for
//! output folders ([`folder`]).

pub mod folder;
pub mod plot;

use crate::error::{Error, Result};
use crate::model::ParticleState;
use crate::observe::Row;
use serde::Serialize;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// A csv error as the library's error for `path`, keeping the I/O cause
/// (disk full, permissions) when there is one.
pub(crate) fn csv_error(path: &Path, e: csv::Error) -> Error {
    match e.into_kind() {
        csv::ErrorKind::Io(io) => Error::write(path, io),
        other => Error::output(path, format!("{other:?}")),
    }
}

/// Writes `timeseries.csv` one row at a time, flushed after each row so an
/// interrupted run leaves a valid file.
pub struct TimeseriesWriter {
    path: PathBuf,
    w: csv::Writer<File>,
}

impl TimeseriesWriter {
    pub fn create(path: &Path) -> Result<Self> {
        let f = File::create(path).map_err(|e| Error::write(path, e))?;
        Ok(TimeseriesWriter {
            path: path.to_path_buf(),
            w: csv::Writer::from_writer(f),
        })
    }

    pub fn write(&mut self, row: &Row) -> Result<()> {
        self.w
            .serialize(row)
            .map_err(|e| csv_error(&self.path, e))?;
        self.w.flush().map_err(|e| Error::write(&self.path, e))
    }
}

/// Writes a trajectory in extended XYZ: one frame per call, species S for
/// slider spheres, positions in l0 (x from the base's origin), the stored
/// velocities, and the time in the comment line.
pub struct XyzWriter {
    path: PathBuf,
    w: BufWriter<File>,
    nx: usize,
}

impl XyzWriter {
    pub fn create(path: &Path, nx: usize) -> Result<Self> {
        let f = File::create(path).map_err(|e| Error::write(path, e))?;
        Ok(XyzWriter {
            path: path.to_path_buf(),
            w: BufWriter::new(f),
            nx,
        })
    }

    pub fn frame(&mut self, t: f64, frame: i64, state: &[ParticleState]) -> Result<()> {
        let n = state.len();
        let mut s = String::with_capacity(64 * (n + 2));
        use std::fmt::Write as _;
        let _ = writeln!(s, "{n}");
        let _ = writeln!(
            s,
            "Properties=species:S:1:pos:R:3:velo:R:3 Time={t:.9} pbc=\"F F F\""
        );
        for (i, p) in state.iter().enumerate() {
            let x = frame as f64 + (i % self.nx) as f64 + p[0];
            let _ = writeln!(s, "S {x:.7} {:.7} 0 {:.7} {:.7} 0", p[1], p[2], p[3]);
        }
        self.w
            .write_all(s.as_bytes())
            .and_then(|()| self.w.flush())
            .map_err(|e| Error::write(&self.path, e))
    }
}

/// Writes `bytes` to `path` through a temporary file beside it, renamed into
/// place only when complete: the old file stays valid until then, and a
/// failed write (disk full) leaves neither a partial file nor the temporary.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(".tmp");
    let tmp = path.with_file_name(name);
    let written = File::create(&tmp).and_then(|mut f| f.write_all(bytes));
    if let Err(e) = written.and_then(|()| std::fs::rename(&tmp, path)) {
        let _ = std::fs::remove_file(&tmp);
        return Err(Error::write(path, e));
    }
    Ok(())
}

/// Writes pretty JSON atomically ([`write_atomic`]).
pub fn write_json(path: &Path, value: &impl Serialize) -> Result<()> {
    let text =
        serde_json::to_string_pretty(value).map_err(|e| Error::output(path, e.to_string()))?;
    write_atomic(path, (text + "\n").as_bytes())
}
