//! Speed of the fast CPU stepper (src/fast/, issue 14) in particle-steps per
//! second (criterion's elements/s): the default config (q = 0.1, base
//! contacts on) settled on the base, at the sizes of issue 14, on one
//! thread and on every core, with the widest instruction set this CPU has
//! and with the baseline. Run: cargo bench --bench cpu_fast

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use slidefric_gpu::fast::{FastOptions, FastStepper, Level};
use slidefric_gpu::study::bench::bench_system;
use slidefric_gpu::{study, Stepper};
use std::time::Duration;

const SIZES: [(u32, u32); 4] = [(32, 8), (128, 32), (512, 128), (2048, 512)];

fn benches(c: &mut Criterion) {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let mut threads = vec![1, cores];
    threads.dedup();
    for level in [Level::best(), Level::Baseline] {
        for &t in &threads {
            let mut g = c.benchmark_group(format!("cpu_fast_{}_{t}t", level.name()));
            g.sample_size(10)
                .measurement_time(Duration::from_secs(3))
                .warm_up_time(Duration::from_secs(1));
            for (nx, ny) in SIZES {
                let sys = bench_system(nx, ny, &[]).unwrap();
                let n = (nx * ny) as u64;
                let steps = (4_000_000 / n).clamp(10, 2000) as usize;
                let walls = vec![sys.params.x_p_init + sys.params.x_p0; steps];
                let opts = FastOptions {
                    threads: Some(t.min(ny as usize)),
                    level: Some(level),
                };
                let mut s = FastStepper::new(&sys, &study::start_state(&sys), opts).unwrap();
                let settle = vec![walls[0]; 3000.min(20_000_000 / n as usize)];
                s.advance(&settle, false).unwrap();
                g.throughput(Throughput::Elements(n * steps as u64));
                g.bench_with_input(
                    BenchmarkId::from_parameter(format!("{nx}x{ny}")),
                    &walls,
                    |b, w| {
                        b.iter(|| {
                            s.advance(w, false).unwrap();
                            s.observe(false).unwrap()
                        })
                    },
                );
            }
            g.finish();
            if level == Level::Baseline {
                break;
            }
        }
        if level == Level::Baseline {
            break;
        }
    }
}

criterion_group!(fast, benches);
criterion_main!(fast);
