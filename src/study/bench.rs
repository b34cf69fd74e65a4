//! Throughput measurement for `slidefric-gpu bench` (the criterion benches
//! in benches/ measure the same way): settle a slider (the default config,
//! or the user's) on the base, then time batches of steps until a minimum
//! wall time has passed.

use crate::config::{resolve, Config};
use crate::error::Result;
use crate::stepper::Stepper;
use crate::System;
use std::time::{Duration, Instant};

/// The default config (configs/default.toml, embedded) at another size,
/// with the overrides `sets` (KEY=VALUE).
pub fn bench_system(nx: u32, ny: u32, sets: &[String]) -> Result<System> {
    bench_config(None, Some((nx, ny)), sets)
}

/// The config at `path` (the embedded default when `None`), at size
/// `size` when given, else its own, with the overrides `sets`: what
/// `slidefric-gpu bench` times.
pub fn bench_config(
    path: Option<&std::path::Path>,
    size: Option<(u32, u32)>,
    sets: &[String],
) -> Result<System> {
    let mut sets = sets.to_vec();
    if let Some((nx, ny)) = size {
        sets.extend([format!("slider.x={nx}"), format!("slider.y={ny}")]);
    }
    let (cfg, dir) = match path {
        None => {
            let text = include_str!("../../configs/default.toml");
            let cfg = Config::from_text_with_overrides(text, "configs/default.toml", &sets)?;
            (cfg, None)
        }
        Some(p) => (Config::load(p, &sets)?, p.parent()),
    };
    System::new(resolve(&cfg, dir)?)
}

/// Particle-steps per second of `stepper` on `system`, steps in batches of
/// `batch` with one observation (a device round trip) per batch, as a run
/// with that sample interval would do.
pub fn throughput(
    system: &System,
    stepper: &mut dyn Stepper,
    batch: usize,
    min_time: Duration,
) -> Result<f64> {
    let wall = system.params.x_p_init + system.params.x_p0;
    let walls = vec![wall; batch];
    // Settle onto the base so junctions are active, and warm up.
    let n_spheres = system.params.n_particles() as usize;
    let settle = 3000.min(20_000_000 / n_spheres).max(batch);
    for _ in 0..settle / batch {
        stepper.advance(&walls, false)?;
    }
    stepper.observe(true)?;
    let n = system.params.n_particles() as f64;
    let start = Instant::now();
    let mut steps = 0usize;
    while start.elapsed() < min_time || steps == 0 {
        stepper.advance(&walls, steps == 0)?;
        stepper.observe(steps == 0)?;
        steps += batch;
    }
    Ok(n * steps as f64 / start.elapsed().as_secs_f64())
}
