//! Writers for the run outputs: `timeseries.csv`, `summary.json`, and an
//! extended-XYZ trajectory (readable by OVITO and ASE); and the rules for
//! output folders ([`folder`]).

pub mod folder;
pub mod lab;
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

/// Writes `timeseries.csv` one row at a time, each written whole to the
/// file as soon as it is made, so an interrupted run leaves a valid file.
/// A row the disk has no room for is cut off again, so that the file holds
/// whole rows (pandas reads it) and the run fails with the cause.
pub struct TimeseriesWriter {
    path: PathBuf,
    file: File,
    /// Whether the header is still to be written (before the first row).
    header: bool,
    /// Bytes of the file that are whole rows.
    whole: u64,
}

impl TimeseriesWriter {
    pub fn create(path: &Path) -> Result<Self> {
        let file = File::create(path).map_err(|e| Error::write(path, e))?;
        Ok(TimeseriesWriter {
            path: path.to_path_buf(),
            file,
            header: true,
            whole: 0,
        })
    }

    /// Goes on with the file of a run that stopped when it was `len`
    /// bytes long (header and rows): what came after is cut off.
    pub fn resume(path: &Path, len: u64) -> Result<Self> {
        Ok(TimeseriesWriter {
            path: path.to_path_buf(),
            file: reopen(path, len)?,
            header: false,
            whole: len,
        })
    }

    pub fn write(&mut self, row: &Row) -> Result<()> {
        // The row (and the header before the first) made in memory.
        let mut csv = csv::WriterBuilder::new()
            .has_headers(self.header)
            .from_writer(Vec::new());
        csv.serialize(row).map_err(|e| csv_error(&self.path, e))?;
        let bytes = csv
            .into_inner()
            .map_err(|e| Error::output(&self.path, e.to_string()))?;
        if let Err(e) = self.file.write_all(&bytes) {
            // Back to the last whole row (a full disk has room for that).
            use std::io::{Seek, SeekFrom};
            let _ = self.file.set_len(self.whole);
            let _ = self.file.seek(SeekFrom::Start(self.whole));
            return Err(Error::write(&self.path, e));
        }
        self.whole += bytes.len() as u64;
        self.header = false;
        Ok(())
    }

    /// The file's length so far, its rows on the disk (this syncs them,
    /// for a checkpoint that records the length).
    pub fn synced_len(&self) -> Result<u64> {
        synced_len(&self.path, &self.file)
    }
}

fn synced_len(path: &Path, f: &File) -> Result<u64> {
    f.sync_data().map_err(|e| Error::write(path, e))?;
    Ok(f.metadata().map_err(|e| Error::read(path, e))?.len())
}

/// Refuses to go on with `path` from a checkpoint that recorded it `len`
/// bytes long when it is missing or shorter (it was changed after the
/// run stopped). A resumed run checks every file before it cuts any.
pub fn check_resumable(path: &Path, len: u64) -> Result<()> {
    let have = match std::fs::metadata(path) {
        Ok(m) => m.len(),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            return Err(Error::checkpoint(
                path,
                "is missing, and the checkpoint goes on from it: the run cannot go on; pass --overwrite instead of --resume to start it again",
            ))
        }
        Err(e) => return Err(Error::read(path, e)),
    };
    if have < len {
        return Err(Error::checkpoint(
            path,
            format!(
                "is {have} bytes long and the checkpoint recorded {len}: it was cut or replaced after the run stopped, so the run cannot go on; pass --overwrite instead of --resume to start again"
            ),
        ));
    }
    Ok(())
}

/// `path` opened for writing at its end after cutting it to `len` bytes
/// (checked first by [`check_resumable`]).
fn reopen(path: &Path, len: u64) -> Result<File> {
    use std::io::{Seek, SeekFrom};
    check_resumable(path, len)?;
    let mut f = std::fs::OpenOptions::new()
        .write(true)
        .open(path)
        .map_err(|e| Error::read(path, e))?;
    f.set_len(len)
        .and_then(|()| f.seek(SeekFrom::End(0)).map(|_| ()))
        .map_err(|e| Error::write(path, e))?;
    Ok(f)
}

/// Writes a trajectory in extended XYZ: one frame per call, the slider's
/// spheres (species `slider`, `kind` 0) then the fixed base's (species
/// `base`, `kind` 1), positions in l0 (x from the base's origin, z = 0.0),
/// velocities at the frame's time (the caller's), and the time in the
/// comment line. `Z` is 0 for every sphere, so ASE reads them as dummy
/// atoms (its species must be elements) and keeps `kind`; OVITO takes the
/// species as the particle types. Numbers have the digits that round-trip
/// the run's precision ([`real`]).
pub struct XyzWriter {
    path: PathBuf,
    w: BufWriter<File>,
    nx: usize,
    /// The base spheres' (x, z), written into every frame.
    base: Vec<(f64, f64)>,
}

/// `v` with the fewest digits that read back as the same number of the
/// run's precision (f32: ≤ 9 significant digits, f64: ≤ 17), in plain
/// notation unless it is very small or very large.
pub fn real(v: f64, f64_state: bool) -> String {
    let a = v.abs();
    let plain = v == 0.0 || (1e-4..1e15).contains(&a);
    match (f64_state, plain) {
        (true, true) => format!("{v}"),
        (true, false) => format!("{v:e}"),
        (false, true) => format!("{}", v as f32),
        (false, false) => format!("{:e}", v as f32),
    }
}

impl XyzWriter {
    /// A trajectory of a slider `nx` wide over `base` (the spheres j_min …).
    pub fn create(path: &Path, nx: usize, base: &crate::model::Base) -> Result<Self> {
        let f = File::create(path).map_err(|e| Error::write(path, e))?;
        Ok(Self::over(path, f, nx, base))
    }

    /// Goes on with the trajectory of a run that stopped when it was `len`
    /// bytes long, as [`TimeseriesWriter::resume`].
    pub fn resume(path: &Path, len: u64, nx: usize, base: &crate::model::Base) -> Result<Self> {
        Ok(Self::over(path, reopen(path, len)?, nx, base))
    }

    /// The file's length so far, its frames on the disk, as
    /// [`TimeseriesWriter::synced_len`].
    pub fn synced_len(&self) -> Result<u64> {
        synced_len(&self.path, self.w.get_ref())
    }

    fn over(path: &Path, f: File, nx: usize, base: &crate::model::Base) -> Self {
        let base = (0..base.len())
            .map(|b| ((base.j_min + b as i64) as f64 + base.dx[b], base.z[b]))
            .collect();
        XyzWriter {
            path: path.to_path_buf(),
            w: BufWriter::new(f),
            nx,
            base,
        }
    }

    /// Frame at time `t`: `state` in frame `frame`, its velocities at t,
    /// kept in f64 (`f64_state`) or f32. Slider x is frame + col + ux, exact
    /// in f64, so it is written with f64's digits in either precision.
    pub fn frame(
        &mut self,
        t: f64,
        frame: i64,
        state: &[ParticleState],
        f64_state: bool,
    ) -> Result<()> {
        let n = state.len() + self.base.len();
        let mut s = String::with_capacity(64 * (n + 2));
        use std::fmt::Write as _;
        let _ = writeln!(s, "{n}");
        let _ = writeln!(
            s,
            "Properties=species:S:1:pos:R:3:velo:R:3:Z:I:1:kind:I:1 Time={} pbc=\"F F F\"",
            real(t, true)
        );
        let r = |v: f64| real(v, f64_state);
        for (i, p) in state.iter().enumerate() {
            let x = frame as f64 + (i % self.nx) as f64 + p[0];
            let _ = writeln!(
                s,
                "slider {} {} 0.0 {} {} 0.0 0 0",
                real(x, true),
                r(p[1]),
                r(p[2]),
                r(p[3])
            );
        }
        for &(x, z) in &self.base {
            let _ = writeln!(
                s,
                "base {} {} 0.0 0.0 0.0 0.0 0 1",
                real(x, true),
                real(z, true)
            );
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
    write_through_tmp(path, bytes, false)
}

/// [`write_atomic`], and on the disk when it returns: the temporary is
/// synced before the rename and the folder after it, so that a power cut
/// leaves the old file or the new one (a checkpoint must survive the
/// machine that wrote it).
pub fn write_durable(path: &Path, bytes: &[u8]) -> Result<()> {
    write_through_tmp(path, bytes, true)
}

fn write_through_tmp(path: &Path, bytes: &[u8], sync: bool) -> Result<()> {
    let tmp = tmp_path(path);
    let written = File::create(&tmp).and_then(|mut f| {
        f.write_all(bytes)?;
        if sync {
            f.sync_all()?;
        }
        Ok(())
    });
    if let Err(e) = written.and_then(|()| std::fs::rename(&tmp, path)) {
        let _ = std::fs::remove_file(&tmp);
        return Err(Error::write(path, e));
    }
    if sync {
        sync_folder(path).map_err(|e| Error::write(path, e))?;
    }
    Ok(())
}

/// The temporary beside `path` that [`write_atomic`] renames into place.
pub fn tmp_path(path: &Path) -> PathBuf {
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(".tmp");
    path.with_file_name(name)
}

/// Syncs the folder holding `path`, which makes a rename into it durable
/// (a no-op where folders cannot be opened, as on Windows).
fn sync_folder(path: &Path) -> std::io::Result<()> {
    #[cfg(unix)]
    {
        let dir = match path.parent() {
            Some(d) if !d.as_os_str().is_empty() => d,
            _ => Path::new("."),
        };
        File::open(dir)?.sync_all()?;
    }
    #[cfg(not(unix))]
    let _ = path;
    Ok(())
}

/// Writes `bytes` over the file at `path` in place, not through a
/// temporary: for a disk too full for one, where cutting the old file
/// first frees the room the new one takes (no larger than the old). Not
/// atomic: only [`crate::study::summary::Summary::write`]'s last resort.
pub fn write_in_place(path: &Path, bytes: &[u8]) -> Result<()> {
    let mut f = std::fs::OpenOptions::new()
        .write(true)
        .truncate(true)
        .open(path)
        .map_err(|e| Error::write(path, e))?;
    f.write_all(bytes)
        .and_then(|()| f.sync_data())
        .map_err(|e| Error::write(path, e))
}

/// Writes pretty JSON atomically ([`write_atomic`]).
pub fn write_json(path: &Path, value: &impl Serialize) -> Result<()> {
    let text =
        serde_json::to_string_pretty(value).map_err(|e| Error::output(path, e.to_string()))?;
    write_atomic(path, (text + "\n").as_bytes())
}
