//! The `slidefric-gpu` command line. No physics here: it parses arguments,
//! loads the config and calls the library.

use anyhow::{bail, Context};
use clap::{Parser, Subcommand, ValueEnum};
use slidefric_gpu::config::{resolve, Config, Params};
use slidefric_gpu::cpu::CpuStepper;
use slidefric_gpu::study::{self, Progress, RunOptions, Status};
use slidefric_gpu::{Stepper, System};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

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

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Backend {
    /// The CPU reference stepper.
    Cpu,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Precision {
    F32,
    F64,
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
        #[arg(long, value_enum, default_value = "cpu")]
        backend: Backend,
        /// Float precision of the CPU reference.
        #[arg(long, value_enum, default_value = "f64")]
        precision: Precision,
        /// Output folder. Default: out/<config name>.
        #[arg(long)]
        out: Option<PathBuf>,
        #[command(flatten)]
        cfg: ConfigArgs,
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
}

fn load(path: &Path, set: &[String]) -> anyhow::Result<(Config, Params)> {
    let cfg = Config::load(path, set)?;
    let params = resolve(&cfg, path.parent())?;
    Ok((cfg, params))
}

fn print_check(p: &Params) {
    println!(
        "slider            {} × {} = {} spheres",
        p.nx,
        p.ny,
        p.n_particles()
    );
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
    println!("contact rows      {:?}", p.contact_rows);
    println!("g, top load       {:.6e}, {:.6e}", p.g, p.top_force);
    println!("normal load N     {:.6e}   [m0 l0/t0²]", p.normal_load);
    println!(
        "piston v, t_a     {:.6e} l0/t0, {:.6e} t0 (a_p = {:.6e})",
        p.v, p.t_a, p.a_p
    );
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

fn run_cmd(
    config: Option<PathBuf>,
    backend: Backend,
    precision: Precision,
    out: Option<PathBuf>,
    set: &[String],
    quiet: bool,
) -> anyhow::Result<()> {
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
    let (cfg, params) = load(&path, set)?;
    for w in &params.warnings {
        eprintln!("warning: {w}");
    }
    let out = out.unwrap_or_else(|| {
        let stem = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "run".into());
        PathBuf::from("out").join(stem)
    });
    let system = System::new(params)?;
    let state = study::start_state(&system);
    let mut stepper: Box<dyn Stepper> = match (backend, precision) {
        (Backend::Cpu, Precision::F64) => Box::new(CpuStepper::<f64>::new(&system, &state)),
        (Backend::Cpu, Precision::F32) => Box::new(CpuStepper::<f32>::new(&system, &state)),
    };
    let interrupt = Arc::new(AtomicBool::new(false));
    {
        let flag = interrupt.clone();
        ctrlc::set_handler(move || flag.store(true, Ordering::Relaxed))
            .context("installing the Ctrl-C handler")?;
    }
    let p = &system.params;
    let progress = if quiet {
        Progress::Quiet
    } else if std::io::stderr().is_terminal() {
        Progress::Bar
    } else {
        Progress::Log
    };
    if !quiet {
        eprintln!(
            "running {} ({} × {}, {} steps, {:.3e} particle-steps) on {} → {}",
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
    };
    let o = study::run(&system, stepper.as_mut(), &opts)?;
    let r = &o.results;
    let fmt = |x: Option<f64>| x.map(|v| format!("{v:.5}")).unwrap_or_else(|| "n/a".into());
    println!("status            {:?}", o.status);
    println!(
        "µ_d               {} ± {} (sem; std {}, {} windows of {} l0)",
        fmt(r.mu_d.mean),
        fmt(r.mu_d.sem),
        fmt(r.mu_d.std),
        r.mu_d.n,
        p.window
    );
    println!(
        "µ(t) means        load {}  normal {}  piston {}",
        fmt(r.mu_load.mean),
        fmt(r.mu_normal.mean),
        fmt(r.mu_piston.mean)
    );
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
        "v_cm              {} ± {} (std)",
        fmt(r.v_cm.mean),
        fmt(r.v_cm.std)
    );
    println!(
        "energy balance    |ΔE − W + D| / W = {}",
        r.energy
            .balance_error
            .map(|v| format!("{v:.3e}"))
            .unwrap_or_else(|| "n/a".into())
    );
    println!(
        "run time          {:.2} s, {:.3e} particle-steps/s",
        o.wall_time,
        p.n_particles() as f64 * o.steps_done as f64 / o.wall_time.max(1e-9)
    );
    println!(
        "written           {}/summary.json, {}/timeseries.csv",
        out.display(),
        out.display()
    );
    if o.status == Status::Interrupted {
        eprintln!(
            "interrupted: the files hold everything up to t = {:.4}",
            o.steps_done as f64 * p.dt
        );
    }
    Ok(())
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    match cli.cmd {
        Cmd::Run {
            config,
            backend,
            precision,
            out,
            cfg,
            quiet,
        } => run_cmd(config, backend, precision, out, &cfg.set, quiet),
        Cmd::Check { config, cfg } => {
            let (_, p) = load(&config, &cfg.set)?;
            print_check(&p);
            Ok(())
        }
    }
}
