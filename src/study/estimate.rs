//! Before a run: how much memory it will take and whether the machine has
//! it, so that a slider too large is refused with the figures instead of
//! aborting in the allocator.

use crate::config::{Params, Scheme};
use crate::cpu::CpuStepper;
use crate::error::{Error, Result};

/// Which stepper a memory estimate is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Engine {
    CpuF64,
    CpuF32,
    /// A GPU: the host keeps the start state and a read-back copy; the
    /// device buffers are checked against the device's limits by
    /// [`crate::gpu::GpuStepper::new`].
    Gpu,
}

/// Host bytes one run of `p` needs at its peak: the system (base, initial
/// and start state, the start state's copy for velocity Verlet), the
/// stepper and the measurements.
pub fn host_bytes(p: &Params, engine: Engine) -> u64 {
    let n = p.n_particles();
    let state = n * 32;
    let system = p.base.length as u64 * 16
        + state * 2
        + if p.scheme == Scheme::VelocityVerlet {
            state
        } else {
            0
        };
    let stepper = match engine {
        Engine::CpuF64 => CpuStepper::<f64>::heap_bytes(p),
        Engine::CpuF32 => CpuStepper::<f32>::heap_bytes(p),
        Engine::Gpu => state + n * 16,
    };
    system + stepper + p.nx as u64 * 16
}

/// Resident memory of this process now (`VmRSS`, Linux): before a run
/// allocates, the part of its peak that is the program itself (code,
/// libraries, start-up heap; ~6 MiB for the CPU backends here). None
/// elsewhere.
pub fn own_bytes() -> Option<u64> {
    proc_kib("/proc/self/status", "VmRSS:").map(|kb| kb * 1024)
}

/// The figure [kB] of the line starting with `key` in a /proc file of
/// "Key:   1234 kB" lines (meminfo, a process's status).
pub fn proc_kib(path: &str, key: &str) -> Option<u64> {
    std::fs::read_to_string(path)
        .ok()?
        .lines()
        .find(|l| l.starts_with(key))?
        .split_whitespace()
        .nth(1)?
        .parse()
        .ok()
}

/// Bytes of a CSV row of timeseries.csv and of a `Row` read back for the
/// plots: an upper estimate (20 fields of ≤ 18 characters, 20 f64), not
/// measured.
const ROW_BYTES: u64 = 400;

/// Host bytes the end-of-run figures take at their peak: the RGB bitmap of
/// the largest figure and its PNG encoding, the SVG and the font, and the
/// samples read back from timeseries.csv. The factor 2.5 on the bitmap is
/// fitted to one measurement: the default run's peak (14.0 MiB) less its
/// peak before the figures (6.5 MiB) is 7.5 MiB for 1600 × 650 pixels.
pub fn plot_bytes(p: &Params) -> u64 {
    let (w, h) = crate::output::plot::LARGEST_FIGURE;
    let samples = p.steps / p.sample_every.max(1) as u64 + 1;
    (w as u64 * h as u64 * 3) * 5 / 2 + samples * ROW_BYTES
}

/// The resident peak of a whole `run` of `p` on `engine` in a fresh
/// process (`check` prints it, tests/estimate.rs measures it): the program
/// itself (`own`, [`own_bytes`] in that process before the run), the run's
/// data ([`host_bytes`]) and its figures ([`plot_bytes`]). A GPU driver's
/// own memory is not in it (lavapipe's default run peaked at 100 MiB
/// against 14 MiB on the CPU, measured once).
pub fn peak_bytes(p: &Params, engine: Engine, own: u64) -> u64 {
    own + host_bytes(p, engine) + plot_bytes(p)
}

/// Memory this process may still use: the smaller of the system's
/// available memory (`MemAvailable`) and a cgroup limit, when either is
/// known (Linux); None elsewhere.
pub fn available_bytes() -> Option<u64> {
    let meminfo = proc_kib("/proc/meminfo", "MemAvailable:").map(|kb| kb * 1024);
    let cgroup = std::fs::read_to_string("/sys/fs/cgroup/memory.max")
        .ok()
        .and_then(|t| t.trim().parse::<u64>().ok());
    match (meminfo, cgroup) {
        (Some(a), Some(b)) => Some(a.min(b)),
        (a, b) => a.or(b),
    }
}

/// "1.5 GiB", "800 MiB", "12 KiB".
pub fn human_bytes(b: u64) -> String {
    let b = b as f64;
    if b >= 1024f64.powi(3) {
        format!("{:.1} GiB", b / 1024f64.powi(3))
    } else if b >= 1024f64.powi(2) {
        format!("{:.1} MiB", b / 1024f64.powi(2))
    } else {
        format!("{:.0} KiB", (b / 1024.0).ceil())
    }
}

/// Refuses, before anything is allocated, `concurrent` runs of `p` that
/// would not fit in the memory available (when it is known).
pub fn check_memory(p: &Params, engine: Engine, concurrent: usize) -> Result<()> {
    let need = host_bytes(p, engine).saturating_mul(concurrent.max(1) as u64);
    let Some(avail) = available_bytes() else {
        return Ok(());
    };
    if need > avail {
        let per = host_bytes(p, engine) as f64 / p.n_particles() as f64;
        return Err(Error::config(
            "slider.x × slider.y",
            format!("{} × {}", p.nx, p.ny),
            format!(
                "about {:.3e} spheres in the {} available",
                avail as f64 / per,
                human_bytes(avail)
            ),
            format!(
                "{}{} spheres need about {} ({per:.0} B per sphere on {engine:?}), more than this machine has free; use a smaller slider{}",
                if concurrent > 1 {
                    format!("{concurrent} runs at a time of this size: ")
                } else {
                    String::new()
                },
                p.n_particles(),
                human_bytes(need),
                if concurrent > 1 { ", fewer --threads" } else { "" }
            ),
        ));
    }
    Ok(())
}

/// Particle-steps per second of the f64 CPU reference on this machine for
/// the system of `p`, timed over about `seconds` of stepping (after 50
/// steps of warm-up), for `check`'s wall-time estimate. None for a slider
/// too large to time quickly (over 2²² spheres).
pub fn measure_reference_rate(p: &Params, seconds: f64) -> Result<Option<f64>> {
    if p.n_particles() > 1 << 22 {
        return Ok(None);
    }
    let system = crate::System::new(p.clone())?;
    let state = super::start_state(&system);
    let mut s = CpuStepper::<f64>::new(&system, &state);
    let wall = system.schedule.position(0.0) + p.x_p0;
    let batch = (1_000_000 / p.n_particles()).clamp(1, 1000) as usize;
    let walls = vec![wall; batch];
    use crate::stepper::Stepper;
    for _ in 0..50usize.div_ceil(batch) {
        s.advance(&walls, false)?;
    }
    let start = std::time::Instant::now();
    let mut steps = 0u64;
    while start.elapsed().as_secs_f64() < seconds || steps == 0 {
        s.advance(&walls, false)?;
        steps += batch as u64;
    }
    s.observe(false)?;
    Ok(Some(
        p.n_particles() as f64 * steps as f64 / start.elapsed().as_secs_f64(),
    ))
}
