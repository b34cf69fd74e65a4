//! The Python module `slidefric`: a notebook resolves configs, runs one
//! slider and runs sweeps through the library the command line uses, and
//! gets the results as dicts with numpy arrays (`pandas.DataFrame(...)`
//! takes them as they are). No physics here. Errors are raised as
//! `slidefric.SlidefricError` with the message the command line prints;
//! Ctrl-C (KeyboardInterrupt) stops a run or sweep after its current batch,
//! keeps what it had written, and is raised again once it has stopped.

use numpy::IntoPyArray;
use pyo3::create_exception;
use pyo3::exceptions::PyException;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use slidefric_gpu::config::{resolve, Config, Params};
use slidefric_gpu::gpu::GpuOptions;
use slidefric_gpu::observe::Row;
use slidefric_gpu::study::device::{Backend, Device, Precision};
use slidefric_gpu::study::estimate;
use slidefric_gpu::study::sweep::SweepPlan;
use slidefric_gpu::study::sweep_exec::{plot_run, run_sweep, SweepOptions, SweepOutcome};
use slidefric_gpu::study::{self, Progress, RunOptions, RunOutcome};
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

fn error(e: impl std::fmt::Display) -> PyErr {
    SlidefricError::new_err(e.to_string())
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
    <Backend as clap::ValueEnum>::from_str(name, true).map_err(|_| {
        error(format!(
            "backend={name:?}: not a backend; use \"cpu\" (the f64 reference), \"cpu-fast\", \"auto\", \"vulkan\", \"metal\", \"dx12\" or \"gl\""
        ))
    })
}

/// Opens the device of `backend`, refusing what it would ignore.
fn open(backend: &str, adapter: Option<&str>, precision: &str) -> PyResult<Device> {
    let b = parse_backend(backend)?;
    let precision = match precision {
        "f64" => Precision::F64,
        "f32" => Precision::F32,
        other => {
            return Err(error(format!(
                "precision={other:?}: use \"f64\" or \"f32\""
            )))
        }
    };
    if b.api().is_none() && adapter.is_some() {
        return Err(error(format!(
            "adapter={adapter:?}: the {backend} backend has no adapters; drop adapter, or pick a GPU backend"
        )));
    }
    Device::open(b, adapter, precision).map_err(error)
}

/// Runs `work` on a thread of its own while this one watches for Ctrl-C:
/// on KeyboardInterrupt the flag is raised, the work stops at its next
/// batch and the interrupt is raised again once it has.
fn interruptible<T: Send>(
    py: Python<'_>,
    flag: Arc<AtomicBool>,
    work: impl FnOnce() -> T + Send,
) -> PyResult<T> {
    std::thread::scope(|s| {
        let h = s.spawn(work);
        let mut interrupted = None;
        while !h.is_finished() {
            if interrupted.is_none() {
                if let Err(e) = py.check_signals() {
                    flag.store(true, Ordering::Relaxed);
                    interrupted = Some(e);
                }
            }
            py.detach(|| std::thread::sleep(Duration::from_millis(20)));
        }
        let out = h
            .join()
            .map_err(|_| error("the run's thread panicked (a bug: please report it)"))?;
        match interrupted {
            Some(e) => Err(e),
            None => Ok(out),
        }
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

/// A CSV table as columns: a float64 array where every value is a number,
/// a bool array where every one is true or false, else a list of str
/// (empty cells as None).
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
    let d = PyDict::new(py);
    for (name, col) in header.iter().zip(cells) {
        let numbers: Option<Vec<f64>> = col.iter().map(|v| v.parse().ok()).collect();
        let bools: Option<Vec<bool>> = col.iter().map(|v| v.parse().ok()).collect();
        match (numbers, bools) {
            (Some(v), _) => d.set_item(name, v.into_pyarray(py))?,
            (None, Some(v)) => d.set_item(name, v.into_pyarray(py))?,
            (None, None) => {
                let v: Vec<Option<String>> = col
                    .into_iter()
                    .map(|v| (!v.is_empty()).then_some(v))
                    .collect();
                d.set_item(name, v)?
            }
        }
    }
    Ok(d)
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

/// Runs one slider and returns a dict: "status" ("completed"), "steps_done", "wall_time", "warnings", "summary" (the
/// whole summary.json: µ_d with its error, ε, A_r, energy, …) and
/// "timeseries" (each column of timeseries.csv as a numpy array).
///
/// run(config=None, *, text=None, set=None, backend="cpu", precision="f64",
///     adapter=None, threads=None, out=None, overwrite=False, resume=False,
///     checkpoint_every=600.0)
///
/// backend: "cpu" (the f64 reference), "cpu-fast", "auto", "vulkan", …;
/// out: a folder for summary.json, timeseries.csv and the plots, with a
/// checkpoint every `checkpoint_every` seconds that `resume=True` goes on
/// from; without it nothing is written.
#[pyfunction]
#[pyo3(signature = (config=None, *, text=None, set=None, backend="cpu", precision=None,
    adapter=None, threads=None, out=None, overwrite=false, resume=false, checkpoint_every=600.0))]
#[allow(clippy::too_many_arguments)]
fn run<'py>(
    py: Python<'py>,
    config: Option<PathBuf>,
    text: Option<&str>,
    set: Option<&Bound<'py, PyAny>>,
    backend: &str,
    precision: Option<&str>,
    adapter: Option<&str>,
    threads: Option<usize>,
    out: Option<PathBuf>,
    overwrite: bool,
    resume: bool,
    checkpoint_every: f64,
) -> PyResult<Bound<'py, PyDict>> {
    if !(checkpoint_every.is_finite() && checkpoint_every >= 0.0) {
        return Err(error(format!(
            "checkpoint_every={checkpoint_every}: seconds between checkpoints are a finite number ≥ 0 (0 keeps one only when interrupted)"
        )));
    }
    if (resume || overwrite) && out.is_none() {
        return Err(error(
            "resume / overwrite: they act on a run's folder; give out=\"…\"",
        ));
    }
    if resume && overwrite {
        return Err(error(
            "resume and overwrite: give one (resume goes on, overwrite starts again)",
        ));
    }
    if threads == Some(0) {
        return Err(error("threads=0: a run needs at least 1 thread"));
    }
    let default_precision = if parse_backend(backend)? == Backend::Cpu {
        "f64"
    } else {
        "f32"
    };
    let precision = precision.unwrap_or(default_precision);
    if precision == "f64" && parse_backend(backend)? != Backend::Cpu {
        return Err(error(format!(
            "precision=\"f64\" with backend={backend:?}: only the CPU reference is f64; use backend=\"cpu\""
        )));
    }
    if threads.is_some() && parse_backend(backend)? != Backend::CpuFast {
        return Err(error(format!(
            "threads={}: only backend=\"cpu-fast\" runs one slider on several threads",
            threads.unwrap_or(0)
        )));
    }
    let (cfg, params) = load(config, text, set)?;
    let dev = open(backend, adapter, precision)?;
    estimate::check_memory(&params, dev.engine(), 1).map_err(error)?;
    let flag = Arc::new(AtomicBool::new(false));
    let opts = RunOptions {
        out_dir: out.clone(),
        progress: Progress::Quiet,
        interrupt: Some(flag.clone()),
        config: Some(cfg),
        keep_rows: true,
        overwrite,
        checkpoint_every: out.as_ref().map(|_| checkpoint_every),
        resume,
    };
    let outcome = interruptible(py, flag, || -> slidefric_gpu::Result<RunOutcome> {
        let system = System::new(params)?;
        let state = study::start_state(&system);
        let mut stepper = dev.stepper(&system, &state, GpuOptions::default(), threads)?;
        let o = study::run(&system, stepper.as_mut(), &opts)?;
        if let Some(d) = &opts.out_dir {
            if let Err(e) = plot_run(d) {
                eprintln!("warning: plots incomplete: {e}");
            }
        }
        Ok(o)
    })?
    .map_err(error)?;
    let d = PyDict::new(py);
    d.set_item("status", to_python(py, &outcome.status)?)?;
    d.set_item("steps_done", outcome.steps_done)?;
    d.set_item("wall_time", outcome.wall_time)?;
    d.set_item("warnings", outcome.warnings.clone())?;
    d.set_item("summary", to_python(py, &outcome.summary)?)?;
    d.set_item("timeseries", columns(py, &outcome.rows)?)?;
    Ok(d)
}

/// Runs a sweep (a config with a [sweep] table) into `out` and returns a
/// dict: "completed", "failed", "skipped" (already done, with resume),
/// "runs" (runs.csv as columns: a numpy array where every value is a
/// number, else a list) and "sweep" (sweep.json: the points with µ_d ± its
/// error, the fits).
///
/// sweep(config, *, set=None, out, backend="cpu", threads=None,
///       resume=False, overwrite=False, shard=(1, 1))
#[pyfunction]
#[pyo3(signature = (config, *, out, set=None, backend="cpu", threads=None, resume=false,
    overwrite=false, shard=(1, 1)))]
#[allow(clippy::too_many_arguments)]
fn sweep<'py>(
    py: Python<'py>,
    config: PathBuf,
    out: PathBuf,
    set: Option<&Bound<'py, PyAny>>,
    backend: &str,
    threads: Option<usize>,
    resume: bool,
    overwrite: bool,
    shard: (usize, usize),
) -> PyResult<Bound<'py, PyDict>> {
    if resume && overwrite {
        return Err(error(
            "resume and overwrite: give one (resume goes on, overwrite starts again)",
        ));
    }
    if threads == Some(0) {
        return Err(error("threads=0: a sweep runs at least 1 run at a time"));
    }
    let sets = overrides(set)?;
    let plan = SweepPlan::load(&config, &sets).map_err(error)?;
    let in_shard = plan.shard(shard.0, shard.1).map_err(error)?.len();
    let b = parse_backend(backend)?;
    if threads.is_some() && b.api().is_some() && b != Backend::Auto {
        return Err(error(format!(
            "threads with backend={backend:?}: a GPU sweep batches its small sliders, so threads does nothing there; drop it"
        )));
    }
    let precision = if b == Backend::Cpu { "f64" } else { "f32" };
    let executor = open(backend, None, precision)?.executor(threads, in_shard);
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
    let o: SweepOutcome = interruptible(py, flag, || run_sweep(&plan, &opts))?.map_err(error)?;
    let d = PyDict::new(py);
    d.set_item("completed", o.completed)?;
    d.set_item("failed", o.failed)?;
    d.set_item("skipped", o.skipped)?;
    let runs = out.join("runs.csv");
    let reader =
        csv::Reader::from_path(&runs).map_err(|e| error(format!("{}: {e}", runs.display())))?;
    d.set_item("runs", table(py, reader, &runs.display().to_string())?)?;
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
