//! The `slidefric-gpu` command line. No physics here: it parses arguments,
//! loads the config and calls the library.

use anyhow::{bail, Context};
use clap::{Parser, Subcommand};
use slidefric_gpu::config::{
    human_duration, resolve, Config, Params, PistonSchedule, REFERENCE_RATE,
};
use slidefric_gpu::cpu::CpuStepper;
use slidefric_gpu::fast::{FastStepper, Level};
use slidefric_gpu::gpu::{list_adapters, GpuOptions, NO_ADAPTER_HINT};
use slidefric_gpu::model::ParticleState;
use slidefric_gpu::study::device::{cores, Backend, Device, Precision};
use slidefric_gpu::study::estimate::{self, Engine};
use slidefric_gpu::study::sweep::SweepPlan;
use slidefric_gpu::study::sweep_exec::{
    aggregate, merge, plot_run, run_sweep, Executor, MergeOptions, SweepOptions,
};
use slidefric_gpu::study::{self, Progress, RunOptions, Status};
use slidefric_gpu::System;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// Exit status of a run or sweep stopped by Ctrl-C (128 + SIGINT, as a
/// shell reports it); its files are valid and hold everything so far.
const EXIT_INTERRUPTED: u8 = 130;
/// Exit status of a sweep that finished with some runs failed (runs.csv
/// and their summary.json say why).
const EXIT_RUNS_FAILED: u8 = 3;

const DEFAULT_CONFIG: &str = "configs/default.toml";

#[derive(Parser)]
#[command(
    name = "slidefric-gpu",
    version,
    about = "Sliding friction of a spring-lattice slider pushed over a rough base (MODEL.md)"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

/// The library's backends as the command line takes them, each with its
/// line in `--help` (the library speaks no command line, issue 24).
fn backend_arg() -> impl clap::builder::TypedValueParser<Value = Backend> {
    use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};
    let help = |b: Backend| {
        match b {
        Backend::Auto => Some(
            "A hardware GPU, else the fast CPU stepper (ahead of software GPU adapters, which it outruns); says which it took and why",
        ),
        Backend::Cpu => Some("The CPU reference stepper"),
        Backend::CpuFast => Some(
            "The fast CPU stepper (f32, SIMD, --threads), checked against the reference; no junction adhesion",
        ),
        _ => None,
    }
    };
    PossibleValuesParser::new(Backend::ALL.map(|b| {
        let v = PossibleValue::new(b.name());
        match help(b) {
            Some(h) => v.help(h),
            None => v,
        }
    }))
    .map(|name| name.parse::<Backend>().expect("a listed backend"))
}

/// The CPU reference's precisions as the command line takes them.
fn precision_arg() -> impl clap::builder::TypedValueParser<Value = Precision> {
    use clap::builder::{PossibleValuesParser, TypedValueParser};
    PossibleValuesParser::new(Precision::ALL.map(Precision::name))
        .map(|name| name.parse::<Precision>().expect("a listed precision"))
}

#[derive(clap::Args)]
struct DeviceArgs {
    /// Where to run: auto, cpu, cpu-fast, vulkan, metal, dx12, gl.
    #[arg(long, value_parser = backend_arg(), default_value = "auto")]
    backend: Backend,
    /// Pick the GPU adapter whose name contains this (see `adapters`).
    #[arg(long)]
    adapter: Option<String>,
    /// Float precision of the CPU reference (default f64); the GPU path is
    /// always f32.
    #[arg(long, value_parser = precision_arg())]
    precision: Option<Precision>,
}

impl DeviceArgs {
    /// Refuses flags that the chosen backend would ignore.
    fn check(&self) -> anyhow::Result<()> {
        if self.backend == Backend::CpuFast {
            if let Some(a) = &self.adapter {
                bail!("--adapter {a:?}: the cpu-fast backend has no adapters; drop --adapter, or pick a GPU backend (--backend auto|vulkan|metal|dx12|gl)");
            }
            if self.precision == Some(Precision::F64) {
                bail!("--precision f64 with --backend cpu-fast: the fast CPU backend is f32; use --backend cpu for the f64 reference, or drop --precision");
            }
        } else if self.backend == Backend::Cpu {
            if let Some(a) = &self.adapter {
                bail!("--adapter {a:?}: the CPU backend has no adapters; drop --adapter, or pick a GPU backend (--backend auto|vulkan|metal|dx12|gl)");
            }
        } else if self.precision == Some(Precision::F64) {
            bail!(
                "--precision f64 with --backend {}: the GPU path is f32 (and auto takes a GPU when there is one); use --backend cpu for the f64 reference, or drop --precision",
                self.backend.name()
            );
        }
        Ok(())
    }
}

/// Opens the device of `d`, refusing the flags its backend would ignore.
fn open_device(d: &DeviceArgs) -> anyhow::Result<Device> {
    d.check()?;
    let precision = d.precision.unwrap_or(Precision::F64);
    Ok(Device::open(d.backend, d.adapter.as_deref(), precision)?)
}

/// Refuses `--threads` where it would be ignored: it is for cpu-fast
/// (with auto on a GPU it is ignored, with a notice).
fn check_threads(dev: &Device, backend: Backend, threads: Option<usize>) -> anyhow::Result<()> {
    match (dev, threads) {
        (_, Some(0)) => bail!("--threads 0: a run needs at least 1 thread (e.g. --threads 2)"),
        (Device::Fast { .. }, _) | (_, None) => Ok(()),
        (Device::Gpu(c), Some(n)) if backend == Backend::Auto => {
            eprintln!("backend auto: --threads {n} is for cpu-fast; the GPU {} ignores it", c.describe());
            Ok(())
        }
        (_, Some(n)) => bail!(
            "--threads {n}: only the fast CPU backend runs one slider on several threads; use --backend cpu-fast, or drop --threads"
        ),
    }
}

#[derive(clap::Args)]
struct ConfigArgs {
    /// Override a config field, e.g. --set piston.v=0.05 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
}

#[derive(Subcommand)]
enum Cmd {
    /// Run one simulation and write summary.json and timeseries.csv.
    Run {
        /// Config file (TOML). Default: configs/default.toml.
        config: Option<PathBuf>,
        #[command(flatten)]
        device: DeviceArgs,
        /// Output folder. Default: out/<config name>.
        #[arg(long)]
        out: Option<PathBuf>,
        #[command(flatten)]
        cfg: ConfigArgs,
        #[command(flatten)]
        keep: Keep,
        /// Threads for this slider with --backend cpu-fast (default: all
        /// cores for sliders of 4096 spheres or more, else 1).
        #[arg(long)]
        threads: Option<usize>,
        /// No progress output.
        #[arg(long, short)]
        quiet: bool,
    },
    /// Print the resolved non-dimensional parameters and derived numbers.
    Check {
        config: PathBuf,
        #[command(flatten)]
        cfg: ConfigArgs,
    },
    /// Run a parameter sweep ([sweep] table): runs.csv, sweep.json, fits, plots.
    Sweep {
        config: PathBuf,
        #[command(flatten)]
        device: DeviceArgs,
        /// Output folder. Default: out/<config name>.
        #[arg(long)]
        out: Option<PathBuf>,
        #[command(flatten)]
        cfg: ConfigArgs,
        /// Continue the sweep in the output folder: skip its completed runs of
        /// the same config, rerun the rest; runs of another config are refused.
        #[arg(long, conflicts_with = "overwrite")]
        resume: bool,
        /// Replace the sweep already in the output folder (its own files only).
        #[arg(long)]
        overwrite: bool,
        /// Run only shard K of N (1-based), e.g. --shard 2/4; merge afterwards.
        #[arg(long, default_value = "1/1")]
        shard: String,
        /// CPU runs at a time (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
        /// On a GPU, run one system at a time instead of batching small ones.
        #[arg(long)]
        no_batch: bool,
        #[arg(long, short)]
        quiet: bool,
    },
    /// Combine shard folders of one sweep into one result.
    Merge {
        /// Output folder (not one of the shards, nor inside one).
        #[arg(long)]
        out: PathBuf,
        /// Merge although shards or runs are missing (sweep.json then says
        /// "complete": false).
        #[arg(long)]
        partial: bool,
        /// Replace the results of an earlier merge in the output folder.
        #[arg(long)]
        overwrite: bool,
        /// The shard folders.
        #[arg(required = true)]
        shards: Vec<PathBuf>,
    },
    /// Redraw the plots of a run folder or a sweep folder from its files.
    Plot { dir: PathBuf },
    /// Run the validation checks (docs/VALIDATION.md) on the CPU reference
    /// and write their report and figures; exit status 3 when one fails.
    Validate {
        /// The CI set (a few minutes here) instead of the full report.
        #[arg(long)]
        quick: bool,
        /// Where `report.md` and `figures/` go.
        #[arg(long, default_value = "docs/validation")]
        out: PathBuf,
        /// The backend of the checks' runs (the tolerances are stated for
        /// the CPU reference; the f32 backends are checked against the same).
        #[arg(long, value_parser = backend_arg(), default_value = "cpu")]
        backend: Backend,
    },
    /// List every GPU adapter wgpu can see, with the limits that matter.
    Adapters,
    /// Measure particle-steps per second of the CPU reference and a backend
    /// (a GPU, cpu-fast) on the default config or your own.
    Bench(BenchArgs),
}

#[derive(clap::Args)]
struct BenchArgs {
    /// Config file (TOML) to time; default: the embedded configs/default.toml.
    config: Option<PathBuf>,
    #[command(flatten)]
    device: DeviceArgs,
    /// Slider sizes, e.g. 32x8,128x32 (default: 32x8,128x32,512x128,2048x512
    /// for the default config, a config's own size when one is given).
    #[arg(long, value_delimiter = ',')]
    sizes: Vec<String>,
    /// Threads of cpu-fast to time, e.g. 1,2 (default: 1 and all cores).
    #[arg(long, value_delimiter = ',')]
    threads: Vec<usize>,
    /// Minimum seconds per measurement.
    #[arg(long, default_value_t = 2.0)]
    seconds: f64,
    /// Steps between observations (device round trips).
    #[arg(long, default_value_t = 1000)]
    batch: usize,
    /// Skip the CPU reference column.
    #[arg(long)]
    no_cpu: bool,
    /// Columns per invocation of the per-step kernel, e.g. 1,8 to compare
    /// (default: 8 on software adapters, 1 on hardware GPUs).
    #[arg(long, value_delimiter = ',')]
    strip: Vec<u32>,
    /// Rows per invocation of the per-step kernel above row 0, 1 to 4,
    /// e.g. 2,4 to compare (default: 4).
    #[arg(long, value_delimiter = ',')]
    rows: Vec<u32>,
    /// Override a field of the config, e.g. --set material.q=0 (repeatable).
    #[command(flatten)]
    cfg: ConfigArgs,
}

fn load(path: &Path, set: &[String]) -> anyhow::Result<(Config, Params)> {
    let cfg = Config::load(path, set)?;
    let params = resolve(&cfg, path.parent())?;
    Ok((cfg, params))
}

/// A flag that Ctrl-C sets; runs and sweeps stop cleanly within a piece of
/// a batch (~0.1 s, study::PIECE_SECONDS). A second Ctrl-C exits at once:
/// the files hold whole rows, and --resume goes on from the last
/// checkpoint written.
fn ctrl_c_flag() -> anyhow::Result<Arc<AtomicBool>> {
    let interrupt = Arc::new(AtomicBool::new(false));
    let flag = interrupt.clone();
    ctrlc::set_handler(move || {
        if flag.swap(true, Ordering::Relaxed) {
            eprintln!(
                "second Ctrl-C: exiting now; --resume goes on from the last checkpoint written, if any"
            );
            std::process::exit(130);
        }
        eprintln!("Ctrl-C: stopping after this piece (Ctrl-C again to exit at once)");
    })
    .context("installing the Ctrl-C handler")?;
    Ok(interrupt)
}

/// A progress bar on a terminal, log lines otherwise, nothing with -q.
fn progress_mode(quiet: bool) -> Progress {
    if quiet {
        Progress::Quiet
    } else if std::io::stderr().is_terminal() {
        Progress::Bar
    } else {
        Progress::Log
    }
}

fn print_check(p: &Params) {
    println!(
        "slider            {} × {} = {} spheres",
        p.nx,
        p.ny,
        p.n_particles()
    );
    if let Ok(sys) = System::new(p.clone()) {
        let gap = sys.initial_gap();
        println!(
            "bottom row        starts at x = col + {}, y = {:.6} l0: {} {:.3e} l0 from the nearest base sphere",
            p.offset.unwrap_or(0.0),
            sys.initial_height(),
            if gap >= -1e-12 { "gap" } else { "overlap" },
            gap.abs()
        );
    }
    println!("k1, k2            {:.6e}, {:.6e}   [m0/t0²]", p.k1, p.k2);
    println!(
        "q, η1, η2         {}, {:.6e}, {:.6e}   [m0/t0]",
        p.q, p.eta1, p.eta2
    );
    println!(
        "k_sb, k_p         {:.6e}, {:.6e}   (k_sb/k1 = {:.4}, k_p/k1 = {:.4})",
        p.k_sb,
        p.k_p,
        p.k_sb / p.k1,
        p.k_p / p.k1
    );
    let l = p.loading();
    match p.load_point {
        Some(lp) => println!(
            "load point        attached to rows {}–{} of column 0: K = {:.6e} [m0/t0²] ({:.4} k1), pulls and pushes",
            lp.rows[0],
            lp.rows[1] - 1,
            lp.stiffness,
            lp.stiffness / p.k1
        ),
        None => println!(
            "piston            push-only: K = Y k_p = {:.6e} [m0/t0²] while it touches the whole trailing column",
            l.stiffness
        ),
    }
    println!(
        "block on spring   M = {} m0, 2π √(M/K) = {:.4} t0; slider's first elastic mode (longitudinal, free–free) {:.4} t0",
        l.mass, l.block_period, l.first_mode_period
    );
    if let Some(d) = p.direct {
        println!(
            "direct effect     s(v) = 1 + {} ln(1 + |v_x| / {:.4e}) on the contacts' tangential force",
            d.alpha, d.v_ref
        );
    }
    println!("contact rows      {:?}", p.contact_rows);
    println!("g, top load       {:.6e}, {:.6e}", p.g, p.top_force);
    println!("normal load N     {:.6e}   [m0 l0/t0²]", p.normal_load);
    println!(
        "piston v, t_a     {:.6e} l0/t0, {:.6e} t0 (a_p = {:.6e})",
        p.v, p.t_a, p.a_p
    );
    for (k, line) in PistonSchedule::from_params(p).describe().iter().enumerate() {
        let head = if k == 0 { "piston schedule" } else { "" };
        println!("{head:<18}{line}");
    }
    println!("scheme            {:?}", p.scheme);
    println!(
        "dt, dt_max        {:.6e}, {:.6e} t0 (dt/dt_max = {:.3}; ω_max = {:.4}, γ_max = {:.4})",
        p.dt,
        p.dt_max,
        p.dt / p.dt_max,
        p.omega_max,
        p.gamma_max
    );
    println!(
        "steps             {}  (t = {:.6e} t0, piston travel {:.4} l0)",
        p.steps, p.total_time, p.travel
    );
    println!("particle-steps    {:.4e}", p.particle_steps() as f64);
    println!(
        "collect from      t = {:.4} t0; µ_d window d = {} l0; sample every {} steps",
        p.collect_from, p.window, p.sample_every
    );
    println!(
        "base              {} spheres from j = {} (reaches {} l0), {:?}",
        p.base.length,
        p.base.j_min,
        p.base.j_end(),
        p.base.topography
    );
    if let Some(s) = p.scales {
        println!(
            "SI scales         l0 = {:e} m, t0 = {:e} s, m0 = {:e} kg, F0 = {:e} N",
            s.l0,
            s.t0,
            s.m0,
            s.force()
        );
        println!(
            "SI                k1 = {:.6e} N/m, N = {:.6e} N, v = {:.6e} m/s, dt = {:.6e} s",
            p.k1 * s.stiffness(),
            p.normal_load * s.force(),
            p.v * s.velocity(),
            p.dt * s.time()
        );
    }
    for w in &p.warnings {
        println!("warning: {w}");
    }
}

/// Where a config's outputs go by default: out/<config name>.
fn default_out(config: &Path, fallback: &str) -> PathBuf {
    PathBuf::from("out").join(
        config
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| fallback.into()),
    )
}

/// What `run` does with the files of its folder: replace a run there, go
/// on with it, and how often it keeps a checkpoint.
#[derive(clap::Args)]
struct Keep {
    /// Replace the run already in the output folder (only its own files;
    /// a folder with other files is refused).
    #[arg(long)]
    overwrite: bool,
    /// Go on with the interrupted or killed run in the output folder from
    /// its checkpoint: same config, --set and backend; the files come out
    /// as those of a run that never stopped.
    #[arg(long, conflicts_with = "overwrite")]
    resume: bool,
    /// Seconds of wall time between checkpoints (checkpoint.cbor, for
    /// --resume); 0: only when interrupted (Ctrl-C).
    #[arg(
        long,
        default_value_t = 600.0,
        value_name = "SECONDS",
        allow_negative_numbers = true
    )]
    checkpoint_every: f64,
}

fn run_cmd(
    config: Option<PathBuf>,
    device: &DeviceArgs,
    out: Option<PathBuf>,
    set: &[String],
    (keep, threads): (Keep, Option<usize>),
    quiet: bool,
) -> anyhow::Result<ExitCode> {
    if !(keep.checkpoint_every.is_finite() && keep.checkpoint_every >= 0.0) {
        bail!(
            "--checkpoint-every {}: seconds between checkpoints are a finite number ≥ 0 (e.g. 600; 0 keeps one only when interrupted)",
            keep.checkpoint_every
        );
    }
    let path = config.unwrap_or_else(|| PathBuf::from(DEFAULT_CONFIG));
    if !path.exists() {
        bail!(
            "config {} not found{}",
            path.display(),
            if path == Path::new(DEFAULT_CONFIG) {
                " (run from the project folder, or name a config)"
            } else {
                ""
            }
        );
    }
    device.check()?;
    let (cfg, params) = load(&path, set)?;
    for w in &params.warnings {
        eprintln!("warning: {w}");
    }
    if cfg.sweep.is_some() {
        eprintln!(
            "warning: {} has a [sweep] table, which `run` ignores; use `slidefric-gpu sweep`",
            path.display()
        );
    }
    let out = out.unwrap_or_else(|| default_out(&path, "run"));
    let dev = open_device(device)?;
    check_threads(&dev, device.backend, threads)?;
    estimate::check_memory(&params, dev.engine(), 1)?;
    let system = System::new(params)?;
    let state = study::start_state(&system);
    let mut stepper = dev.stepper(&system, &state, GpuOptions::default(), threads)?;
    let interrupt = ctrl_c_flag()?;
    let p = &system.params;
    let progress = progress_mode(quiet);
    if !quiet {
        eprintln!(
            "{} {} ({} × {}, {} steps, {:.3e} particle-steps) on {} → {}",
            if keep.resume { "resuming" } else { "running" },
            path.display(),
            p.nx,
            p.ny,
            p.steps,
            p.particle_steps() as f64,
            stepper.describe(),
            out.display()
        );
    }
    let opts = RunOptions {
        out_dir: Some(out.clone()),
        progress,
        interrupt: Some(interrupt),
        config: Some(cfg),
        keep_rows: false,
        overwrite: keep.overwrite,
        checkpoint_every: Some(keep.checkpoint_every),
        resume: keep.resume,
        ..RunOptions::default()
    };
    let o = study::run(&system, stepper.as_mut(), &opts)?;
    let plotted = plot_run(&out);
    print_results(&o, p, &out, plotted.is_ok());
    if let Err(e) = plotted {
        eprintln!("warning: plots incomplete: {e}");
    }
    for w in &o.warnings {
        eprintln!("warning: {w}");
    }
    if o.status == Status::Interrupted {
        eprintln!(
            "interrupted: the files hold everything up to t = {:.4}; the same command with --resume goes on from there",
            o.steps_done as f64 * p.dt
        );
        return Ok(ExitCode::from(EXIT_INTERRUPTED));
    }
    Ok(ExitCode::SUCCESS)
}

/// The results of a run as `run` prints them.
fn print_results(o: &study::RunOutcome, p: &Params, out: &Path, plotted: bool) {
    let r = &o.results;
    let fmt = |x: Option<f64>| x.map(|v| format!("{v:.5}")).unwrap_or_else(|| "n/a".into());
    let pm = |m: &slidefric_gpu::observe::MeanStd| {
        format!(
            "{} ± {}",
            fmt(m.mean),
            m.sem.map_or_else(|| "n/a".into(), |v| format!("{v:.5}"))
        )
    };
    let blocking = |m: &slidefric_gpu::observe::MeanStd| match (m.block_samples, m.n_eff) {
        (Some(b), Some(n)) => format!("blocks of {b} samples, n_eff {n:.0}"),
        _ => "no blocking plateau".into(),
    };
    // A protocol's run is about the protocol: its results lead.
    if r.protocol.is_some() {
        print_protocol(r);
    }
    println!(
        "µ                 {} (force gauge F_piston / N over the collection; se by {})",
        pm(&r.mu),
        blocking(&r.mu)
    );
    println!("status            {:?}", o.status);
    println!(
        "µ cross-checks    −F_x^base / N {}   dissipation / (N v̄) {}{}",
        pm(&r.mu_load),
        pm(&r.mu_dissipation),
        r.mu_dissipation_integrator_error
            .map(|e| format!(" (of which {e:+.5} the integrator's energy error)"))
            .unwrap_or_default()
    );
    println!(
        "µ_d               {} ± {} (displacement-weighted, MODEL §8; std {}, {} windows of {} l0)",
        fmt(r.mu_d.mean),
        fmt(r.mu_d.sem),
        fmt(r.mu_d.std),
        r.mu_d.n,
        p.window
    );
    println!("µ_normal          {}", pm(&r.mu_normal));
    match (r.load_point_pull_fraction, r.piston_off_fraction) {
        (Some(pull), off) => println!(
            "load point        pulls in {:.0} % and pushes in {:.0} % of the collected samples (attached, MODEL §2)",
            100.0 * pull,
            100.0 * (1.0 - pull - off.unwrap_or(0.0))
        ),
        (None, Some(f)) => println!(
            "piston off        {:.0} % of the collected samples (push-only piston, MODEL §2.4)",
            100.0 * f
        ),
        (None, None) => {}
    }
    println!(
        "ε                 {} l0 (ε/v = {} t0)",
        fmt(r.epsilon),
        fmt(r.epsilon_over_v)
    );
    println!(
        "A_r               {} junctions, contact fraction {}",
        fmt(r.junctions.mean),
        fmt(r.contact_fraction.mean)
    );
    println!(
        "v_cm              {} (se; std {})",
        pm(&r.v_cm),
        fmt(r.v_cm.std)
    );
    println!(
        "energy balance    |ΔE − W + D| / W = {} (flagged above {} for {:?})",
        r.energy
            .balance_error
            .map(|v| format!("{v:.3e}"))
            .unwrap_or_else(|| "n/a".into()),
        study::balance_threshold(p.scheme),
        p.scheme
    );
    println!(
        "run time          {:.2} s, {:.3e} particle-steps/s",
        o.wall_time,
        p.n_particles() as f64 * o.steps_done as f64 / o.wall_time.max(1e-9)
    );
    if r.protocol.is_none() {
        print_protocol(r);
    }
    let plots: Vec<&str> = ["mu_t", "lifetimes", "mu_slip", "mu_s_hold"]
        .into_iter()
        .filter(|s| plotted && out.join(format!("{s}.png")).exists())
        .collect();
    let xyz = match (
        out.join("trajectory.xyz").exists(),
        out.join(slidefric_gpu::output::lab::RSF_CSV).exists(),
    ) {
        (true, true) => ", trajectory.xyz, rsf.csv",
        (true, false) => ", trajectory.xyz",
        (false, true) => ", rsf.csv",
        (false, false) => "",
    };
    println!(
        "written           {}/summary.json, timeseries.csv{xyz}{}",
        out.display(),
        plots
            .iter()
            .map(|s| format!(", {s}.png, {s}.svg"))
            .collect::<String>()
    );
}

/// The junction statistics and the protocol's measurements, where a run
/// has them.
fn print_protocol(r: &slidefric_gpu::observe::Results) {
    use slidefric_gpu::observe::protocol::ProtocolResults;
    let opt = |x: Option<f64>| x.map(|v| format!("{v:.4}")).unwrap_or_else(|| "n/a".into());
    let signed = |x: Option<f64>| {
        x.map(|v| format!("{v:+.4}"))
            .unwrap_or_else(|| "n/a".into())
    };
    let se = |x: Option<f64>| x.map(|v| format!(" ± {v:.2e}")).unwrap_or_default();
    if let Some(j) = &r.junction_stats {
        println!("junctions         {} formed, {} broken", j.formed, j.broken);
    }
    match &r.protocol {
        Some(ProtocolResults::VelocitySteps {
            steps,
            rate_state,
            rate_state_note,
            rate_state_slip,
        }) => {
            for s in steps {
                println!(
                    "velocity step     {:.4} → {:.4} at t = {:.3}: Δµ direct {}, steady {}, evolution distance {} l0",
                    s.v_before, s.v_after, s.t, signed(s.direct_effect), signed(s.steady_change), opt(s.evolution_distance)
                );
            }
            let fit_line = |label: &str, f: &slidefric_gpu::observe::protocol::RateStateFit| {
                println!(
                    "{label}a = {:.4}{}, b = {:.4}{}, D_c = {:.4}{} l0, a − b = {:.4}{} (rms {:.2e}){}",
                    f.a, se(f.a_se), f.b, se(f.b_se), f.d_c, se(f.d_c_se), f.a_minus_b, se(f.a_minus_b_se), f.rms_residual,
                    if f.valid { "" } else { " (flagged)" }
                );
                for w in &f.flags {
                    println!("warning: {w}");
                }
                match (f.k_c, f.k_over_k_c) {
                    (Some(k_c), Some(r)) => {
                        let says = if r < 1.0 {
                            "below 1: steady sliding is unstable, stick–slip is expected"
                        } else {
                            "steady sliding is stable"
                        };
                        println!(
                            "{:18}K_c = N (b − a)/D_c = {k_c:.4e}, K/K_c = {r:.3}: {says}",
                            ""
                        );
                    }
                    (Some(k_c), None) => println!(
                        "{:18}K_c = N (b − a)/D_c = {k_c:.4e} (the push-only piston has no fixed K to compare with)",
                        ""
                    ),
                    _ => {}
                }
            };
            match (rate_state, rate_state_note) {
                (Some(f), _) => fit_line("rate and state    ", f),
                (None, Some(n)) => println!("rate and state    no fit: {n}"),
                (None, None) => {}
            }
            if let Some(f) = rate_state_slip {
                fit_line("  with slip law   ", f);
            }
        }
        Some(ProtocolResults::SlideHoldSlide {
            holds,
            healing,
            healing_note,
            excluded_note,
        }) => {
            for h in holds {
                println!(
                    "hold              t_h = {:.4}: µ_s {} (Δµ {}); during it creep {} l0, µ relaxed by {}, under load in {} of its samples; peak {} t0 after the reload{}",
                    h.hold,
                    opt(h.mu_peak),
                    opt(h.delta_mu),
                    opt(h.creep),
                    opt(h.relaxation),
                    h.under_load
                        .map_or("n/a".into(), |f| format!("{:.0} %", 100.0 * f)),
                    opt(h.reload_to_peak),
                    if h.in_fit { "" } else { " (not in the fit)" }
                );
            }
            if let Some(n) = excluded_note {
                println!("note: {n}");
            }
            match (healing, healing_note) {
                (Some(h), _) => {
                    println!(
                        "healing           dµ_s/d log10 t_h = {:.4} ± {:.2e} (se, {} holds; 68 % [{:.4}, {:.4}], 95 % [{:.4}, {:.4}], Student's t, {} dof){}",
                        h.rate_per_decade, h.rate_se, h.n, h.rate_ci68[0], h.rate_ci68[1], h.rate_ci95[0], h.rate_ci95[1], h.dof,
                        if h.valid { "" } else { " (flagged)" }
                    );
                    for w in &h.flags {
                        println!("warning: {w}");
                    }
                }
                (None, Some(n)) => println!("healing           {n}"),
                (None, None) => {}
            }
        }
        None => {}
    }
}

fn parse_size(s: &str) -> anyhow::Result<(u32, u32)> {
    let (a, b) = s
        .split_once(['x', 'X', '×'])
        .with_context(|| format!("--sizes: {s:?} is not XxY (e.g. 128x32)"))?;
    Ok((
        a.trim()
            .parse()
            .with_context(|| format!("--sizes: bad X in {s:?}"))?,
        b.trim()
            .parse()
            .with_context(|| format!("--sizes: bad Y in {s:?}"))?,
    ))
}

fn bench_cmd(b: &BenchArgs) -> anyhow::Result<()> {
    let (seconds, batch) = (b.seconds, b.batch);
    if seconds.is_nan() || seconds <= 0.0 || batch == 0 {
        bail!("--seconds must be > 0 and --batch ≥ 1 (got {seconds}, {batch})");
    }
    let shapes = bench_shapes(&b.strip, &b.rows)?;
    let sizes: Vec<Option<(u32, u32)>> = match (&b.config, b.sizes.is_empty()) {
        (Some(_), true) => vec![None],
        (None, true) => vec![
            Some((32, 8)),
            Some((128, 32)),
            Some((512, 128)),
            Some((2048, 512)),
        ],
        _ => b
            .sizes
            .iter()
            .map(|s| parse_size(s).map(Some))
            .collect::<anyhow::Result<_>>()?,
    };
    if let Some(p) = &b.config {
        if !p.exists() {
            bail!(
                "config {} not found; give a TOML config, or none for the embedded default",
                p.display()
            );
        }
    }
    let dev = open_device(&b.device)?;
    let threads = bench_threads(&dev, b.device.backend, &b.threads)?;
    let min = std::time::Duration::from_secs_f64(seconds);
    let label = match &dev {
        Device::Gpu(c) => c.describe(),
        Device::Cpu(p) => format!("cpu {p:?}"),
        Device::Fast { .. } => format!("cpu-fast ({})", FastStepper::describe_level(Level::best())),
    };
    println!(
        "slidefric-gpu {} bench: {}{}, junctions on, {batch} steps per observation",
        env!("CARGO_PKG_VERSION"),
        b.config
            .as_ref()
            .map_or("default config".into(), |p| p.display().to_string()),
        b.cfg
            .set
            .iter()
            .map(|s| format!(" --set {s}"))
            .collect::<String>()
    );
    println!("device: {label}");
    println!();
    println!("| slider | spheres | CPU reference f64, 1 thread | {label} | mode | / CPU |");
    println!("|---|---|---|---|---|---|");
    for size in sizes {
        let sys = study::bench::bench_config(b.config.as_deref(), size, &b.cfg.set)?;
        let (nx, ny) = (sys.params.nx, sys.params.ny);
        let st = study::start_state(&sys);
        let cpu = if b.no_cpu {
            None
        } else {
            let mut c = CpuStepper::<f64>::new(&sys, &st);
            Some(study::bench::throughput(&sys, &mut c, batch, min)?)
        };
        let runs: Vec<(GpuOptions, Option<usize>)> = match &dev {
            Device::Gpu(_) | Device::Cpu(_) => shapes
                .iter()
                .map(|&(strip, rows)| {
                    (
                        GpuOptions {
                            strip,
                            rows,
                            ..Default::default()
                        },
                        None,
                    )
                })
                .collect(),
            _ => threads
                .iter()
                .map(|&t| (GpuOptions::default(), t))
                .collect(),
        };
        for (opts, t) in runs {
            let mut g = dev.stepper(&sys, &st, opts, t)?;
            let mode = g.describe();
            let rate = study::bench::throughput(&sys, g.as_mut(), batch, min)?;
            let fmt = |x: Option<f64>| x.map(|v| format!("{v:.3e}")).unwrap_or_else(|| "–".into());
            println!(
                "| {nx}×{ny} | {} | {} | {:.3e} | {} | {} |",
                nx * ny,
                fmt(cpu),
                rate,
                mode.rsplit('[').next().unwrap_or("").trim_end_matches(']'),
                cpu.map(|c| format!("{:.2}", rate / c))
                    .unwrap_or_else(|| "–".into())
            );
        }
    }
    Ok(())
}

/// The per-step kernel shapes `bench` times on a GPU (None: the adapter's
/// default).
fn bench_shapes(strips: &[u32], rows: &[u32]) -> anyhow::Result<Vec<(Option<u32>, Option<u32>)>> {
    if let Some(s) = strips.iter().find(|&&s| s == 0) {
        bail!("--strip {s}: a strip has at least 1 column (e.g. --strip 1,8)");
    }
    let max_rows = slidefric_gpu::gpu::MAX_STRIP_ROWS;
    if let Some(r) = rows.iter().find(|&&r| r == 0 || r > max_rows) {
        bail!("--rows {r}: a strip has 1 to {max_rows} rows (e.g. --rows 2,4)");
    }
    let some = |v: &[u32]| -> Vec<Option<u32>> {
        if v.is_empty() {
            vec![None]
        } else {
            v.iter().map(|&s| Some(s)).collect()
        }
    };
    Ok(some(strips)
        .into_iter()
        .flat_map(|s| some(rows).into_iter().map(move |r| (s, r)))
        .collect())
}

/// The thread counts `bench` times cpu-fast with (default 1 and every
/// core); `--threads` for another backend is refused.
fn bench_threads(
    dev: &Device,
    backend: Backend,
    threads: &[usize],
) -> anyhow::Result<Vec<Option<usize>>> {
    for &t in threads {
        check_threads(dev, backend, Some(t))?;
    }
    if !matches!(dev, Device::Fast { .. }) {
        return Ok(vec![None]);
    }
    let mut t: Vec<usize> = if threads.is_empty() {
        vec![1, cores()]
    } else {
        threads.to_vec()
    };
    t.dedup();
    Ok(t.into_iter().map(Some).collect())
}

/// Prints an error and its causes on one line, each cause once (an I/O
/// error's message already holds its OS error), without a backtrace.
fn report(e: &anyhow::Error) {
    let mut line = e.to_string();
    for cause in e.chain().skip(1) {
        let c = cause.to_string();
        if !line.contains(&c) {
            line = format!("{line}: {c}");
        }
    }
    eprintln!("error: {line}");
}

fn main() -> ExitCode {
    // Mesa's device-select Vulkan layer prints "XDG_RUNTIME_DIR is invalid"
    // twice per instance when there is no desktop session; adapters are
    // ranked here, so the layer is not needed (WGPU-NOTES.md).
    if std::env::var_os("NODEVICE_SELECT").is_none() {
        std::env::set_var("NODEVICE_SELECT", "1");
    }
    let cli = Cli::parse();
    match dispatch(cli.cmd) {
        Ok(code) => code,
        Err(e) => {
            report(&e);
            ExitCode::FAILURE
        }
    }
}

fn check_cmd(config: &Path, set: &[String]) -> anyhow::Result<ExitCode> {
    let c = Config::load(config, set)?;
    if c.sweep.is_some() {
        let plan = SweepPlan::load(config, set)?;
        println!(
            "sweep             {} point(s) × {} replica(s) = {} runs over {}",
            plan.points.len(),
            plan.replicas,
            plan.runs.len(),
            plan.keys.join(", ")
        );
        println!(
            "particle-steps    {:.4e} in all (about {} on one core of the CPU reference)",
            plan.particle_steps() as f64,
            human_duration(plan.particle_steps() as f64 / REFERENCE_RATE)
        );
        for r in &plan.runs {
            match &r.config {
                Ok((_, p)) => println!(
                    "  {}  {:?} seed {}: {}×{}, {} steps, {:.3e} particle-steps",
                    r.id,
                    r.values,
                    r.seed,
                    p.nx,
                    p.ny,
                    p.steps,
                    p.particle_steps() as f64
                ),
                Err(e) => {
                    println!("  {}  {:?} seed {}: error: {e}", r.id, r.values, r.seed)
                }
            }
        }
        if let Some(Ok((_, p))) = plan.runs.first().map(|r| &r.config) {
            println!("\nfirst run:");
            print_check(p);
            return memory_check(p);
        }
        return Ok(ExitCode::SUCCESS);
    }
    let p = resolve(&c, config.parent())?;
    print_check(&p);
    memory_check(&p)
}

/// `validate`: the checks of docs/VALIDATION.md, their report; status 3
/// when one fails.
fn validate_cmd(quick: bool, out: &Path, backend: Backend) -> anyhow::Result<ExitCode> {
    let started = std::time::Instant::now();
    let stepper: Option<study::validate::StepperFactory> = if backend == Backend::Cpu {
        None
    } else {
        let device = open_device(&DeviceArgs {
            backend,
            adapter: None,
            precision: None,
        })?;
        Some(Arc::new(move |sys: &System, st: &[ParticleState]| {
            device
                .stepper(sys, st, GpuOptions::default(), None)
                .map_err(|e| slidefric_gpu::Error::Validation(e.to_string()))
        }))
    };
    let checks = study::validate::validate(&study::validate::ValidateOptions {
        quick,
        out: out.to_path_buf(),
        verbose: true,
        stepper,
    })?;
    let failed = checks.iter().filter(|c| !c.pass).count();
    println!(
        "validate: {} of {} checks hold in {:.1} s; report {}/report.md",
        checks.len() - failed,
        checks.len(),
        started.elapsed().as_secs_f64(),
        out.display()
    );
    if failed > 0 {
        eprintln!("{failed} check(s) FAIL: see the report");
        return Ok(ExitCode::from(3));
    }
    Ok(ExitCode::SUCCESS)
}

/// Prints the memory and wall-time estimates of one run; fails (as `run`
/// would) when the memory is not there.
fn memory_check(p: &Params) -> anyhow::Result<ExitCode> {
    // This process before any stepper: what a run's process holds too.
    let own = estimate::own_bytes().unwrap_or(0);
    let need = estimate::host_bytes(p, Engine::CpuF64);
    let avail = estimate::available_bytes();
    let human = estimate::human_bytes;
    println!(
        "memory            about {} of data on the CPU reference f64 ({} f32, {} host on a GPU){}",
        human(need),
        human(estimate::host_bytes(p, Engine::CpuF32)),
        human(estimate::host_bytes(p, Engine::Gpu)),
        avail
            .map(|a| format!("; {} available", human(a)))
            .unwrap_or_default()
    );
    println!(
        "peak memory       about {} for the whole process on the CPU reference f64 ({} f32 and cpu-fast): the program {}, figures {}; a GPU driver adds its own",
        human(estimate::peak_bytes(p, Engine::CpuF64, own)),
        human(estimate::peak_bytes(p, Engine::CpuF32, own)),
        human(own),
        human(estimate::plot_bytes(p))
    );
    estimate::check_memory(p, Engine::CpuF64, 1)?;
    match estimate::measure_reference_rate(p, 0.2)? {
        Some(rate) => println!(
            "wall time         about {} on one core of the CPU reference (measured here: {rate:.2e} particle-steps/s); `bench` measures this machine's GPU",
            human_duration(p.particle_steps() as f64 / rate)
        ),
        None => println!(
            "wall time         about {} on one core of the CPU reference (at a typical {REFERENCE_RATE:.0e} particle-steps/s); `bench` measures this machine's GPU",
            human_duration(p.reference_seconds())
        ),
    }
    Ok(ExitCode::SUCCESS)
}

/// Where a sweep's runs execute, from the device and the flags; refuses
/// flags the executor would ignore.
fn sweep_executor(
    dev: Device,
    threads: Option<usize>,
    in_shard: usize,
    no_batch: bool,
) -> anyhow::Result<Executor> {
    if matches!(dev, Device::Cpu(Precision::F32)) {
        bail!("--precision f32: sweeps on the CPU run the f64 reference; drop the flag (f32 is for run and bench)");
    }
    let executor = dev.executor(threads, in_shard);
    match &executor {
        Executor::Gpu(c) if threads.is_some() => bail!(
            "--threads: a sweep on a GPU ({}) runs its small sliders together in one ensemble and the rest one at a time, so --threads does nothing there; drop it, or use --backend cpu",
            c.describe()
        ),
        Executor::Cpu { .. } | Executor::CpuFast { .. } if no_batch => bail!(
            "--no-batch: sweeps on the CPU run one run per thread and never batch; drop it (it is for GPU sweeps)"
        ),
        _ => {}
    }
    Ok(executor)
}

#[allow(clippy::too_many_arguments)]
fn sweep_cmd(
    config: &Path,
    device: &DeviceArgs,
    out: Option<PathBuf>,
    set: &[String],
    (resume, overwrite): (bool, bool),
    shard: &str,
    threads: Option<usize>,
    no_batch: bool,
    quiet: bool,
) -> anyhow::Result<ExitCode> {
    device.check()?;
    let plan = SweepPlan::load(config, set)?;
    let (k, n) = shard
        .split_once('/')
        .and_then(|(a, b)| {
            Some((
                a.trim().parse::<usize>().ok()?,
                b.trim().parse::<usize>().ok()?,
            ))
        })
        .with_context(|| format!("--shard {shard:?}: expected K/N, e.g. 2/4"))?;
    let runs = plan.shard(k, n)?;
    let in_shard = runs.len();
    if threads == Some(0) {
        bail!("--threads 0: a sweep runs at least 1 run at a time (e.g. --threads 2)");
    }
    let out = out.unwrap_or_else(|| default_out(config, "sweep"));
    let dev = open_device(device)?;
    dev.announce_sweep(&runs);
    let executor = sweep_executor(dev, threads, in_shard, no_batch)?;
    executor.check_memory(&runs)?;
    let interrupt = ctrl_c_flag()?;
    let progress = progress_mode(quiet);
    if !quiet {
        eprintln!(
            "sweep {}: {} runs ({} in shard {k}/{n}), {:.3e} particle-steps → {}",
            config.display(),
            plan.runs.len(),
            in_shard,
            plan.particle_steps() as f64,
            out.display()
        );
    }
    let started = std::time::Instant::now();
    let o = run_sweep(
        &plan,
        &SweepOptions {
            out: out.clone(),
            executor,
            resume,
            overwrite,
            shard: (k, n),
            interrupt: Some(interrupt),
            progress,
            batch: !no_batch,
        },
    )?;
    println!(
        "sweep: {} completed, {} failed, {} skipped (already done){} in {:.1} s",
        o.completed,
        o.failed,
        o.skipped,
        if o.interrupted { ", interrupted" } else { "" },
        started.elapsed().as_secs_f64()
    );
    println!(
        "written           {}/runs.csv, {}/sweep.json, plots, runs/*/",
        out.display(),
        out.display()
    );
    if o.interrupted {
        eprintln!("interrupted: finished runs are kept; `sweep --resume` continues");
        return Ok(ExitCode::from(EXIT_INTERRUPTED));
    }
    if o.failed > 0 {
        eprintln!(
            "{} run(s) failed: their error is in {}/runs.csv and their summary.json",
            o.failed,
            out.display()
        );
        return Ok(ExitCode::from(EXIT_RUNS_FAILED));
    }
    Ok(ExitCode::SUCCESS)
}

fn dispatch(cmd: Cmd) -> anyhow::Result<ExitCode> {
    match cmd {
        Cmd::Run {
            config,
            device,
            out,
            cfg,
            keep,
            threads,
            quiet,
        } => run_cmd(config, &device, out, &cfg.set, (keep, threads), quiet),
        Cmd::Adapters => {
            let list = list_adapters();
            if list.is_empty() {
                println!("no GPU adapter found; {NO_ADAPTER_HINT}");
            }
            for a in list {
                println!(
                    "{} — {} {}, driver {} {}{}",
                    a.name,
                    a.backend,
                    a.device_type,
                    a.driver,
                    a.driver_info,
                    if a.backend == "Gl" {
                        " (GL: used only with --backend gl)"
                    } else {
                        ""
                    }
                );
                println!(
                    "    workgroup ≤ {} invocations, {} B workgroup memory, {} workgroups per dimension, storage binding ≤ {} B, uniform binding ≤ {} B, buffer ≤ {} B, {} storage buffers per stage, f64 {}",
                    a.max_invocations_per_workgroup, a.max_workgroup_storage_bytes, a.max_workgroups_per_dimension,
                    a.max_storage_binding_bytes, a.max_uniform_binding_bytes, a.max_buffer_bytes, a.max_storage_buffers_per_stage, if a.shader_f64 { "yes" } else { "no" }
                );
            }
            Ok(ExitCode::SUCCESS)
        }
        Cmd::Bench(b) => bench_cmd(&b).map(|()| ExitCode::SUCCESS),
        Cmd::Check { config, cfg } => check_cmd(&config, &cfg.set),
        Cmd::Sweep {
            config,
            device,
            out,
            cfg,
            resume,
            overwrite,
            shard,
            threads,
            no_batch,
            quiet,
        } => sweep_cmd(
            &config,
            &device,
            out,
            &cfg.set,
            (resume, overwrite),
            &shard,
            threads,
            no_batch,
            quiet,
        ),
        Cmd::Merge {
            out,
            partial,
            overwrite,
            shards,
        } => {
            let m = merge(&out, &shards, MergeOptions { partial, overwrite })?;
            println!(
                "merged {} shard folder(s) into {}: {} runs{}",
                shards.len(),
                out.display(),
                m.runs,
                if m.missing > 0 {
                    format!(
                        ", {} missing (--partial: sweep.json says \"complete\": false)",
                        m.missing
                    )
                } else {
                    String::new()
                }
            );
            Ok(ExitCode::SUCCESS)
        }
        Cmd::Validate {
            quick,
            out,
            backend,
        } => validate_cmd(quick, &out, backend),
        Cmd::Plot { dir } => {
            if dir.join("sweep_plan.json").exists() {
                aggregate(&dir)?;
                for e in std::fs::read_dir(dir.join("runs"))
                    .with_context(|| format!("{}/runs", dir.display()))?
                    .flatten()
                {
                    if e.path().join("timeseries.csv").exists() {
                        plot_run(&e.path())?;
                    }
                }
            } else if dir.join("timeseries.csv").exists() {
                plot_run(&dir)?;
            } else {
                bail!(
                    "plot {}: neither a run folder (no timeseries.csv) nor a sweep folder (no sweep_plan.json); give the --out of a run or a sweep",
                    dir.display()
                );
            }
            println!("plots written in {}", dir.display());
            Ok(ExitCode::SUCCESS)
        }
    }
}
