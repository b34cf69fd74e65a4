//! The Python module `slidefric`: a notebook resolves configs, runs one
//! slider and runs sweeps through the library the command line uses, and
//! gets the results as dicts with numpy arrays (`pandas.DataFrame(...)`
//! takes them as they are). No physics here. Errors are raised as
//! `slidefric.SlidefricError` with the message the command line prints;
//! Ctrl-C (KeyboardInterrupt) stops a run or sweep after its current batch,
//! keeps what it had written, and is raised again once it has stopped.

use numpy::IntoPyArray;
use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyKeyboardInterrupt};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use slidefric_gpu::config::{resolve, Config, Params};
use slidefric_gpu::gpu::GpuOptions;
use slidefric_gpu::observe::Row;
use slidefric_gpu::study::device::{Backend, Device, Precision};
use slidefric_gpu::study::estimate;
use slidefric_gpu::study::sweep::SweepPlan;
use slidefric_gpu::study::sweep_exec::{plot_run, run_sweep, Executor, SweepOptions, SweepOutcome};
use slidefric_gpu::study::{self, Progress, RunOptions, RunOutcome, Status};
use slidefric_gpu::System;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

create_exception!(
    slidefric,
    SlidefricError,
    PyException,
    "A config, flag, file or run that slidefric refuses; the message names the key, the value and the fix."
);

/// The library's message in this module's words: the command line's flags
/// become the keywords that say the same (`--overwrite` → overwrite=True).
fn error(e: impl std::fmt::Display) -> PyErr {
    let mut m = e.to_string();
    for (flag, keyword) in [
        ("--overwrite", "overwrite=True"),
        ("--resume", "resume=True"),
        ("--out", "out"),
        ("--threads", "threads"),
        ("--shard", "shard"),
        ("--adapter", "adapter"),
        ("--set ", "set "),
        ("--backend ", "backend="),
        ("--precision ", "precision="),
    ] {
        m = m.replace(flag, keyword);
    }
    SlidefricError::new_err(m)
}

/// A Python value as the TOML value of a `--set key=value` override.
fn toml_value(key: &str, v: &Bound<'_, PyAny>) -> PyResult<toml::Value> {
    if v.is_instance_of::<PyBool>() {
        return Ok(toml::Value::Boolean(v.extract()?));
    }
    if v.is_instance_of::<PyInt>() {
        return Ok(toml::Value::Integer(v.extract().map_err(|_| {
            error(format!("set[{key:?}] = {v}: an integer beyond 64 bits"))
        })?));
    }
    if v.is_instance_of::<PyFloat>() {
        return Ok(toml::Value::Float(v.extract()?));
    }
    if v.is_instance_of::<PyString>() {
        return Ok(toml::Value::String(v.extract()?));
    }
    if v.is_instance_of::<PyList>() || v.is_instance_of::<PyTuple>() {
        let items: PyResult<Vec<_>> = v.try_iter()?.map(|x| toml_value(key, &x?)).collect();
        return Ok(toml::Value::Array(items?));
    }
    if let Ok(d) = v.cast::<PyDict>() {
        let mut t = toml::Table::new();
        for (k, x) in d.iter() {
            let k: String = k
                .extract()
                .map_err(|_| error(format!("set[{key:?}]: a table's keys are strings, not {k}")))?;
            t.insert(k, toml_value(key, &x)?);
        }
        return Ok(toml::Value::Table(t));
    }
    Err(error(format!(
        "set[{key:?}] = {v}: a {} is not a config value; give a bool, int, float, str, list or dict",
        v.get_type().name()?
    )))
}

/// `set` as the command line's `--set` overrides: a dict of dotted keys
/// (`{"piston.v": 0.3}`) or a list of "key=value" strings.
fn overrides(set: Option<&Bound<'_, PyAny>>) -> PyResult<Vec<String>> {
    let Some(set) = set else {
        return Ok(vec![]);
    };
    if let Ok(d) = set.cast::<PyDict>() {
        let mut out = vec![];
        for (k, v) in d.iter() {
            let k: String = k.extract().map_err(|_| {
                error(format!(
                    "set: its keys are dotted config keys such as \"piston.v\", not {k}"
                ))
            })?;
            out.push(format!("{k}={}", toml_value(&k, &v)?));
        }
        return Ok(out);
    }
    set.extract::<Vec<String>>().map_err(|_| {
        error("set: give a dict such as {\"piston.v\": 0.3} or a list of \"key=value\" strings")
    })
}

/// The project's default config, for a call that names none.
const DEFAULT_CONFIG: &str = include_str!("../../configs/default.toml");

/// The config of `config` (a file) or `text` (TOML, a whole config as a
/// file holds), or configs/default.toml when neither is given, with `set`
/// applied.
fn load(
    config: Option<PathBuf>,
    text: Option<&str>,
    set: Option<&Bound<'_, PyAny>>,
) -> PyResult<(Config, Params)> {
    let set = overrides(set)?;
    let cfg = match (&config, text) {
        (Some(_), Some(_)) => {
            return Err(error(
                "config and text: give one of them (a file, or TOML text)",
            ))
        }
        (Some(path), None) => Config::load(path, &set),
        (None, Some(text)) => Config::from_text_with_overrides(text, "text", &set),
        (None, None) => {
            Config::from_text_with_overrides(DEFAULT_CONFIG, "configs/default.toml", &set)
        }
    }
    .map_err(error)?;
    let dir = config.as_deref().and_then(Path::parent);
    let params = resolve(&cfg, dir).map_err(error)?;
    Ok((cfg, params))
}

/// A serde value as Python objects, through `json.loads`.
fn to_python<'py>(py: Python<'py>, v: &impl serde::Serialize) -> PyResult<Bound<'py, PyAny>> {
    let text = serde_json::to_string(v).map_err(error)?;
    PyModule::import(py, "json")?.call_method1("loads", (text,))
}

fn parse_backend(name: &str) -> PyResult<Backend> {
    name.parse::<Backend>().map_err(|_| {
        error(format!(
            "backend={name:?}: not a backend; use \"cpu\" (the f64 reference), \"cpu-fast\", \"auto\", \"vulkan\", \"metal\", \"dx12\" or \"gl\""
        ))
    })
}

/// The name of `b` as a keyword takes it ("cpu-fast").
fn name(b: Backend) -> String {
    b.name().to_string()
}

/// `precision` of backend `b`: f64 for the reference unless given, f32
/// for the rest, which have no other.
fn parse_precision(b: Backend, precision: Option<&str>) -> PyResult<Precision> {
    match (precision, b) {
        (None, Backend::Cpu) | (Some("f64"), Backend::Cpu) => Ok(Precision::F64),
        (None, _) | (Some("f32"), _) => Ok(Precision::F32),
        (Some("f64"), _) => Err(error(format!(
            "precision=\"f64\" with backend={:?}: only the CPU reference is f64; use backend=\"cpu\", or drop precision",
            name(b)
        ))),
        (Some(other), _) => Err(error(format!("precision={other:?}: use \"f64\" or \"f32\""))),
    }
}

/// Opens the device of `b`, refusing an adapter it would ignore.
fn open(b: Backend, adapter: Option<&str>, precision: Precision) -> PyResult<Device> {
    if let (None, Some(a)) = (b.api(), adapter) {
        return Err(error(format!(
            "adapter={a:?}: the {} backend has no adapters; drop adapter, or pick a GPU backend",
            name(b)
        )));
    }
    Device::open(b, adapter, precision).map_err(error)
}

/// A count argument (`threads`, a shard's numbers): a positive int.
fn count(key: &str, v: Option<&Bound<'_, PyAny>>) -> PyResult<Option<usize>> {
    let Some(v) = v else {
        return Ok(None);
    };
    match v.extract::<i64>() {
        Ok(n) if n >= 1 && !v.is_instance_of::<PyBool>() => Ok(Some(n as usize)),
        _ => Err(error(format!(
            "{key}={v}: a whole number ≥ 1 (e.g. {key}=2)"
        ))),
    }
}

/// What `work` returned, and the KeyboardInterrupt that came while it ran.
struct Watched<T> {
    out: T,
    interrupt: Option<PyErr>,
}

/// Runs `work` on a thread of its own while this one watches for Ctrl-C:
/// the first KeyboardInterrupt raises the flag, so the work stops at its
/// next batch; later ones while it stops are swallowed. The caller raises
/// the interrupt again if the work did stop for it.
fn interruptible<T: Send>(
    py: Python<'_>,
    flag: Arc<AtomicBool>,
    work: impl FnOnce() -> T + Send,
) -> PyResult<Watched<T>> {
    std::thread::scope(|s| {
        let h = s.spawn(work);
        let mut interrupt = None;
        while !h.is_finished() {
            if let Err(e) = py.check_signals() {
                flag.store(true, Ordering::Relaxed);
                interrupt.get_or_insert(e);
            }
            py.detach(|| std::thread::sleep(Duration::from_millis(20)));
        }
        let out = h
            .join()
            .map_err(|_| error("the run's thread panicked (a bug: please report it)"))?;
        Ok(Watched { out, interrupt })
    })
}

/// The rows of a run as the columns of its `timeseries.csv`, in its order.
fn columns<'py>(py: Python<'py>, rows: &[Row]) -> PyResult<Bound<'py, PyDict>> {
    let mut w = csv::Writer::from_writer(vec![]);
    for r in rows {
        w.serialize(r).map_err(error)?;
    }
    let bytes = w.into_inner().map_err(error)?;
    table(py, csv::Reader::from_reader(bytes.as_slice()), "timeseries")
}

/// A CSV file as columns ([`table`]).
fn table_file<'py>(py: Python<'py>, path: &Path) -> PyResult<Bound<'py, PyDict>> {
    let origin = path.display().to_string();
    let r = csv::Reader::from_path(path).map_err(|e| error(format!("{origin}: {e}")))?;
    table(py, r, &origin)
}

/// What a column holds, decided by its name (what the column means), never
/// by its cells: a column of counts whose every cell happens to be 1.0 is
/// still int64, and one of µ whose cells happen to be whole is float64.
#[derive(Clone, Copy, PartialEq, Debug)]
enum Kind {
    /// int64: the columns of [`INT_COLUMNS`].
    Int,
    /// bool: the columns of [`BOOL_COLUMNS`].
    Bool,
    /// A list of str, None for an empty cell: [`TEXT_COLUMNS`].
    Text,
    /// float64: every other column (measurements, times, energies, forces,
    /// and a sweep's swept values, which its plan holds as numbers of any
    /// key).
    Float,
}

/// Whole numbers. runs.csv: `index` (the run's place in the plan),
/// `point` (its point), `replica`, `seed` (its base seed),
/// `mu_block_samples` (the samples per block of the headline µ's blocking
/// standard error), `mu_d_windows` (how many windows its µ_d averages) and
/// `steps` (steps done), the last three empty for a run that failed before
/// them (and `mu_block_samples` for a series too short for a plateau);
/// timeseries.csv: `junctions` (how many slider–base junctions at the
/// sampled step).
const INT_COLUMNS: [&str; 8] = [
    "index",
    "point",
    "replica",
    "seed",
    "mu_block_samples",
    "mu_d_windows",
    "steps",
    "junctions",
];

/// true / false. timeseries.csv: `collecting` (the row lies in the
/// data-collection phase).
const BOOL_COLUMNS: [&str; 1] = ["collecting"];

/// Words. runs.csv: `id` (the run's folder under runs/), `status` and
/// `error` (empty unless it failed).
const TEXT_COLUMNS: [&str; 3] = ["id", "status", "error"];

fn kind(column: &str) -> Kind {
    if INT_COLUMNS.contains(&column) {
        Kind::Int
    } else if BOOL_COLUMNS.contains(&column) {
        Kind::Bool
    } else if TEXT_COLUMNS.contains(&column) {
        Kind::Text
    } else {
        Kind::Float
    }
}

/// A whole number as runs.csv writes one: "12", or "1.2e1" (its numbers
/// are written as `{:e}` of an f64, exact for these).
fn whole(v: &str) -> Option<i64> {
    v.parse().ok().or_else(|| {
        let x: f64 = v.parse().ok()?;
        // i64::MAX as f64 is 2^63, just past the last i64.
        (x.fract() == 0.0 && (i64::MIN as f64..i64::MAX as f64).contains(&x)).then_some(x as i64)
    })
}

fn truth(v: &str) -> Option<bool> {
    match v {
        "true" => Some(true),
        "false" => Some(false),
        _ => None,
    }
}

/// Column `name` of `origin` as a numpy array of `T`, each cell read by
/// `parse` (`what` names what it must be); the empty cells hold `fill`
/// (the caller masks them). A cell that is not one is an error that names
/// the file, column, row and cell.
fn filled<'py, T: numpy::Element + Copy>(
    py: Python<'py>,
    (origin, name): (&str, &str),
    col: &[String],
    (parse, what): (fn(&str) -> Option<T>, &str),
    fill: T,
) -> PyResult<Bound<'py, PyAny>> {
    let v = col
        .iter()
        .enumerate()
        .map(|(i, v)| {
            if v.is_empty() {
                return Ok(fill);
            }
            parse(v).ok_or_else(|| {
                error(format!(
                    "{origin}: column {name:?}, row {}: {v:?} is not {what}",
                    i + 1
                ))
            })
        })
        .collect::<PyResult<Vec<T>>>()?;
    Ok(v.into_pyarray(py).into_any())
}

/// A CSV table as columns, each of the kind its name says ([`Kind`]): an
/// int64, bool or float64 numpy array, a numpy masked array of one where
/// some cells are empty (a failed run's µ_d and steps in runs.csv), or a
/// list of str with None for empty cells.
fn table<'py, R: std::io::Read>(
    py: Python<'py>,
    mut r: csv::Reader<R>,
    origin: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let bad = |e: csv::Error| error(format!("{origin}: {e}"));
    let header: Vec<String> = r.headers().map_err(bad)?.iter().map(String::from).collect();
    let mut cells: Vec<Vec<String>> = vec![vec![]; header.len()];
    for rec in r.records() {
        for (c, v) in cells.iter_mut().zip(rec.map_err(bad)?.iter()) {
            c.push(v.to_string());
        }
    }
    let masked = PyModule::import(py, "numpy.ma")?.getattr("masked_array")?;
    let d = PyDict::new(py);
    for (name, col) in header.iter().zip(cells) {
        let at = (origin, name.as_str());
        let array = match kind(name) {
            Kind::Int => filled::<i64>(py, at, &col, (whole, "a whole number"), 0)?,
            Kind::Bool => filled::<bool>(py, at, &col, (truth, "true or false"), false)?,
            Kind::Float => {
                let number = |v: &str| v.parse::<f64>().ok();
                filled::<f64>(py, at, &col, (number, "a number"), 0.0)?
            }
            Kind::Text => {
                let v: Vec<Option<String>> = col
                    .into_iter()
                    .map(|v| (!v.is_empty()).then_some(v))
                    .collect();
                d.set_item(name, v)?;
                continue;
            }
        };
        let mask: Vec<bool> = col.iter().map(String::is_empty).collect();
        if mask.contains(&true) {
            let kw = PyDict::new(py);
            kw.set_item("mask", mask.into_pyarray(py))?;
            d.set_item(name, masked.call((array,), Some(&kw))?)?
        } else {
            d.set_item(name, array)?
        }
    }
    Ok(d)
}

/// Gives each of `warnings` to Python's `warnings.warn`, which a notebook
/// shows under its cell.
fn warn(py: Python<'_>, warnings: &[String]) -> PyResult<()> {
    let w = PyModule::import(py, "warnings")?;
    for m in warnings {
        w.call_method1("warn", (format!("slidefric: {m}"),))?;
    }
    Ok(())
}

/// The resolved parameters of a config, as a dict (reduced units).
///
/// resolve(config=None, *, text=None, set=None)
///
/// config: a TOML file; text: TOML text instead; neither:
/// configs/default.toml (built into the module).
/// set: overrides, {"piston.v": 0.3} or ["piston.v=0.3"].
#[pyfunction]
#[pyo3(name = "resolve", signature = (config=None, *, text=None, set=None))]
fn resolve_config<'py>(
    py: Python<'py>,
    config: Option<PathBuf>,
    text: Option<&str>,
    set: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let (_, p) = load(config, text, set)?;
    to_python(py, &p)
}

/// Where a run goes and what it keeps: `run`'s keywords after the config.
struct Where<'a> {
    backend: &'a str,
    precision: Option<&'a str>,
    adapter: Option<&'a str>,
    threads: Option<usize>,
    out: Option<PathBuf>,
    overwrite: bool,
    resume: bool,
    checkpoint_every: Option<f64>,
}

impl Where<'_> {
    /// Refuses what the command line refuses, in the keywords' words.
    fn check(&self) -> PyResult<(Backend, Precision)> {
        let b = parse_backend(self.backend)?;
        if let Some(c) = self.checkpoint_every {
            if self.out.is_none() {
                return Err(error("checkpoint_every: a checkpoint goes into the run's folder; give out=\"…\" too, or drop checkpoint_every"));
            }
            if !(c.is_finite() && c >= 0.0) {
                return Err(error(format!(
                    "checkpoint_every={c}: seconds between checkpoints are a finite number ≥ 0 (e.g. 600; 0 keeps one only when interrupted)"
                )));
            }
        }
        if (self.resume || self.overwrite) && self.out.is_none() {
            return Err(error(
                "resume / overwrite: they act on a run's folder; give out=\"…\"",
            ));
        }
        if self.resume && self.overwrite {
            return Err(error(
                "resume and overwrite: give one (resume goes on, overwrite starts again)",
            ));
        }
        let precision = parse_precision(b, self.precision)?;
        if let (Some(n), false) = (self.threads, matches!(b, Backend::CpuFast | Backend::Auto)) {
            return Err(error(format!(
                "threads={n}: only backend=\"cpu-fast\" (or \"auto\" when it takes cpu-fast) runs one slider on several threads; drop threads"
            )));
        }
        Ok((b, precision))
    }
}

/// Runs one slider and returns a dict: "status" ("completed"),
/// "steps_done", "wall_time", "warnings" (the config's and the run's, also
/// given to `warnings.warn`), "summary" (the whole summary.json: the
/// backend it ran on, µ_d with its error, ε, A_r, energy, …) and
/// "timeseries" (each column of timeseries.csv as a numpy array: float64,
/// but junctions int64 and collecting bool; with out, read back from the
/// file, so after a resume it holds the whole run).
///
/// run(config=None, *, text=None, set=None, backend="cpu", precision=None,
///     adapter=None, threads=None, out=None, overwrite=False, resume=False,
///     checkpoint_every=None)
///
/// backend: "cpu" (the f64 reference; precision="f32" for its f32 twin),
/// "cpu-fast", "auto", "vulkan", …; out: a folder for summary.json,
/// timeseries.csv and the plots, with a checkpoint every checkpoint_every
/// seconds (600 unless given) that resume=True goes on from; without it
/// nothing is written. Ctrl-C stops the run after its current batch, keeps
/// its files and raises KeyboardInterrupt.
#[pyfunction]
#[pyo3(signature = (config=None, *, text=None, set=None, backend="cpu", precision=None,
    adapter=None, threads=None, out=None, overwrite=false, resume=false, checkpoint_every=None))]
#[allow(clippy::too_many_arguments)]
fn run<'py>(
    py: Python<'py>,
    config: Option<PathBuf>,
    text: Option<&str>,
    set: Option<&Bound<'py, PyAny>>,
    backend: &str,
    precision: Option<&str>,
    adapter: Option<&str>,
    threads: Option<&Bound<'py, PyAny>>,
    out: Option<PathBuf>,
    overwrite: bool,
    resume: bool,
    checkpoint_every: Option<f64>,
) -> PyResult<Bound<'py, PyDict>> {
    let w = Where {
        backend,
        precision,
        adapter,
        threads: count("threads", threads)?,
        out,
        overwrite,
        resume,
        checkpoint_every,
    };
    let (b, precision) = w.check()?;
    let (cfg, params) = load(config, text, set)?;
    let mut warnings = params.warnings.clone();
    if cfg.sweep.is_some() {
        warnings
            .push("this config has a [sweep] table, which run ignores; use slidefric.sweep".into());
    }
    let dev = open(b, w.adapter, precision)?;
    if let (Some(n), Device::Gpu(c)) = (w.threads, &dev) {
        warnings.push(format!(
            "threads={n} is for cpu-fast; the GPU {} ignores it",
            c.describe()
        ));
    }
    estimate::check_memory(&params, dev.engine(), 1).map_err(error)?;
    let flag = Arc::new(AtomicBool::new(false));
    let opts = RunOptions {
        out_dir: w.out.clone(),
        progress: Progress::Quiet,
        interrupt: Some(flag.clone()),
        config: Some(cfg),
        keep_rows: w.out.is_none(),
        overwrite,
        checkpoint_every: w.out.as_ref().map(|_| checkpoint_every.unwrap_or(600.0)),
        resume,
        ..RunOptions::default()
    };
    let watched = interruptible(py, flag, || -> slidefric_gpu::Result<RunOutcome> {
        let system = System::new(params)?;
        let state = study::start_state(&system);
        let mut stepper = dev.stepper(&system, &state, GpuOptions::default(), w.threads)?;
        study::run(&system, stepper.as_mut(), &opts)
    })?;
    let outcome = watched.out.map_err(error)?;
    if let Some(d) = &w.out {
        if let Err(e) = plot_run(d) {
            warnings.push(format!("plots incomplete: {e}"));
        }
    }
    warnings.extend(outcome.warnings.iter().cloned());
    warn(py, &warnings)?;
    if outcome.status == Status::Interrupted {
        return Err(watched
            .interrupt
            .unwrap_or_else(|| PyKeyboardInterrupt::new_err("the run was interrupted")));
    }
    let d = PyDict::new(py);
    d.set_item("status", to_python(py, &outcome.status)?)?;
    d.set_item("steps_done", outcome.steps_done)?;
    d.set_item("wall_time", outcome.wall_time)?;
    d.set_item("warnings", warnings)?;
    d.set_item("summary", to_python(py, &outcome.summary)?)?;
    let ts = match &w.out {
        Some(dir) => table_file(py, &dir.join("timeseries.csv"))?,
        None => columns(py, &outcome.rows)?,
    };
    d.set_item("timeseries", ts)?;
    Ok(d)
}

/// Runs a sweep (a config with a [sweep] table) into `out` and returns a
/// dict: "completed", "failed", "skipped" (already done, with resume),
/// "runs" (runs.csv as columns: index, point, replica, seed,
/// mu_d_windows and steps as int64 arrays, the other numbers as float64,
/// masked where a failed run has none; id, status and error as lists of
/// str) and "sweep" (sweep.json: the points with µ_d ± its error, the
/// fits).
///
/// sweep(config, *, out, set=None, backend="cpu", threads=None,
///       resume=False, overwrite=False, shard=(1, 1))
///
/// threads: runs at a time on the CPU backends; shard=(k, n): the k-th of
/// n parts, as `sweep --shard k/n`. Ctrl-C stops it after the current
/// runs' batches, keeps the finished runs and raises KeyboardInterrupt;
/// resume=True goes on.
#[pyfunction]
#[pyo3(signature = (config, *, out, set=None, backend="cpu", threads=None, resume=false,
    overwrite=false, shard=None))]
#[allow(clippy::too_many_arguments)]
fn sweep<'py>(
    py: Python<'py>,
    config: PathBuf,
    out: PathBuf,
    set: Option<&Bound<'py, PyAny>>,
    backend: &str,
    threads: Option<&Bound<'py, PyAny>>,
    resume: bool,
    overwrite: bool,
    shard: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    if resume && overwrite {
        return Err(error(
            "resume and overwrite: give one (resume goes on, overwrite starts again)",
        ));
    }
    let threads = count("threads", threads)?;
    let shard = match shard {
        None => (1, 1),
        Some(s) => s
            .extract::<(i64, i64)>()
            .ok()
            .filter(|&(k, n)| k >= 1 && n >= 1)
            .map(|(k, n)| (k as usize, n as usize))
            .ok_or_else(|| {
                error(format!(
                    "shard={s}: a pair (k, n) of whole numbers with 1 ≤ k ≤ n, e.g. shard=(2, 4)"
                ))
            })?,
    };
    let plan = SweepPlan::load(&config, &overrides(set)?).map_err(error)?;
    let runs = plan.shard(shard.0, shard.1).map_err(error)?;
    let b = parse_backend(backend)?;
    let dev = open(b, None, parse_precision(b, None)?)?;
    dev.announce_sweep(&runs);
    let executor = dev.executor(threads, runs.len());
    if let (Some(n), Executor::Gpu(c)) = (threads, &executor) {
        return Err(error(format!(
            "threads={n}: a sweep on a GPU ({}) runs its small sliders together in one ensemble and the rest one at a time, so threads does nothing there; drop it, or use backend=\"cpu\"",
            c.describe()
        )));
    }
    executor.check_memory(&runs).map_err(error)?;
    let flag = Arc::new(AtomicBool::new(false));
    let opts = SweepOptions {
        out: out.clone(),
        executor,
        resume,
        overwrite,
        shard,
        interrupt: Some(flag.clone()),
        progress: Progress::Quiet,
        batch: true,
    };
    let watched = interruptible(py, flag, || run_sweep(&plan, &opts))?;
    let o: SweepOutcome = watched.out.map_err(error)?;
    if o.interrupted {
        return Err(watched
            .interrupt
            .unwrap_or_else(|| PyKeyboardInterrupt::new_err("the sweep was interrupted")));
    }
    let d = PyDict::new(py);
    d.set_item("completed", o.completed)?;
    d.set_item("failed", o.failed)?;
    d.set_item("skipped", o.skipped)?;
    d.set_item("runs", table_file(py, &out.join("runs.csv"))?)?;
    let text = std::fs::read_to_string(out.join("sweep.json")).map_err(error)?;
    d.set_item(
        "sweep",
        PyModule::import(py, "json")?.call_method1("loads", (text,))?,
    )?;
    Ok(d)
}

#[pymodule]
fn slidefric(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("SlidefricError", m.py().get_type::<SlidefricError>())?;
    m.add_function(wrap_pyfunction!(resolve_config, m)?)?;
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(sweep, m)?)?;
    Ok(())
}
