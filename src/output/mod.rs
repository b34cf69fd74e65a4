//! Writers for the run outputs: `timeseries.csv`, `summary.json`, and an
//! extended-XYZ trajectory (readable by OVITO and ASE).

pub mod plot;

use crate::error::{Error, Result};
use crate::model::ParticleState;
use crate::observe::Row;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// Writes `timeseries.csv` one row at a time, flushed after each row so an
/// interrupted run leaves a valid file.
pub struct TimeseriesWriter {
    path: PathBuf,
    w: csv::Writer<File>,
}

impl TimeseriesWriter {
    pub fn create(path: &Path) -> Result<Self> {
        let w = csv::Writer::from_path(path).map_err(|e| Error::Output {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        Ok(TimeseriesWriter {
            path: path.to_path_buf(),
            w,
        })
    }

    pub fn write(&mut self, row: &Row) -> Result<()> {
        let err = |e: &dyn std::fmt::Display| Error::Output {
            path: self.path.clone(),
            message: e.to_string(),
        };
        self.w.serialize(row).map_err(|e| err(&e))?;
        self.w.flush().map_err(|e| err(&e))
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
        let f = File::create(path).map_err(|e| Error::io(path, e))?;
        Ok(XyzWriter {
            path: path.to_path_buf(),
            w: BufWriter::new(f),
            nx,
        })
    }

    pub fn frame(&mut self, t: f64, frame: i64, state: &[ParticleState]) -> Result<()> {
        let io = |e| Error::io(&self.path, e);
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
        self.w.write_all(s.as_bytes()).map_err(io)?;
        self.w.flush().map_err(|e| Error::io(&self.path, e))
    }
}

/// Writes pretty JSON, through a temporary file so the old file stays valid
/// until the new one is complete.
pub fn write_json(path: &Path, value: &serde_json::Value) -> Result<()> {
    let tmp = path.with_extension("json.tmp");
    let text = serde_json::to_string_pretty(value).map_err(|e| Error::Output {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    std::fs::write(&tmp, text + "\n").map_err(|e| Error::io(&tmp, e))?;
    std::fs::rename(&tmp, path).map_err(|e| Error::io(path, e))
}
