//! GPU stepper against the CPU reference in particle-steps per second
//! (criterion's elements/s), base contacts on, one observation per 1000
//! steps as in a run, and with junction adhesion and ageing on (MODEL §7)
//! up to 512 × 128. Skips with a message when no adapter exists.
//! Run: cargo bench --bench gpu_stepper

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use slidefric_gpu::cpu::CpuStepper;
use slidefric_gpu::gpu::{Api, GpuContext, GpuOptions, GpuStepper};
use slidefric_gpu::study::bench::bench_system;
use slidefric_gpu::{study, Stepper};
use std::sync::Arc;
use std::time::Duration;

const SIZES: [(u32, u32); 4] = [(32, 8), (128, 32), (512, 128), (2048, 512)];
const BATCH: usize = 1000;

fn benches(c: &mut Criterion) {
    let ctx = match GpuContext::new(Api::Any, None) {
        Ok(c) => Arc::new(c),
        Err(e) => {
            eprintln!("*** gpu_stepper bench skipped: {e}");
            return;
        }
    };
    eprintln!("gpu: {}", ctx.describe());
    let mut g = c.benchmark_group("stepper");
    g.sample_size(10)
        .measurement_time(Duration::from_secs(4))
        .warm_up_time(Duration::from_secs(1));
    for (nx, ny) in SIZES {
        let sys = bench_system(nx, ny, &[]).unwrap();
        let n = (nx * ny) as u64;
        let wall = sys.params.x_p_init + sys.params.x_p0;
        let walls = vec![wall; BATCH];
        let st = study::start_state(&sys);
        let settle = (20_000_000 / n as usize).clamp(BATCH, 3000) / BATCH;
        g.throughput(Throughput::Elements(n * BATCH as u64));
        let mut gpu = GpuStepper::new(ctx.clone(), &sys, &st, GpuOptions::default()).unwrap();
        eprintln!(
            "gpu {nx}x{ny} ({:?}): {:.1} bytes per particle on the device",
            gpu.mode(),
            gpu.device_bytes() as f64 / n as f64
        );
        for _ in 0..settle {
            gpu.advance(&walls, false).unwrap();
        }
        if n <= 65536 {
            let sets = [
                "adhesion.break_length=0.01".to_string(),
                "adhesion.beta=0.5".to_string(),
            ];
            let adh = bench_system(nx, ny, &sets).unwrap();
            let st = study::start_state(&adh);
            let mut gpu = GpuStepper::new(ctx.clone(), &adh, &st, GpuOptions::default()).unwrap();
            for _ in 0..settle {
                gpu.advance(&walls, false).unwrap();
            }
            g.bench_with_input(
                BenchmarkId::new("gpu_adhesion", format!("{nx}x{ny}")),
                &walls,
                |b, w| {
                    b.iter(|| {
                        gpu.advance(w, false).unwrap();
                        gpu.observe(false).unwrap()
                    })
                },
            );
        }
        g.bench_with_input(
            BenchmarkId::new("gpu", format!("{nx}x{ny}")),
            &walls,
            |b, w| {
                b.iter(|| {
                    gpu.advance(w, false).unwrap();
                    gpu.observe(false).unwrap()
                })
            },
        );
        let mut cpu = CpuStepper::<f64>::new(&sys, &st);
        for _ in 0..settle {
            cpu.advance(&walls, false).unwrap();
        }
        if n <= 65536 {
            g.bench_with_input(
                BenchmarkId::new("cpu_f64", format!("{nx}x{ny}")),
                &walls,
                |b, w| {
                    b.iter(|| {
                        cpu.advance(w, false).unwrap();
                        cpu.observe(false).unwrap()
                    })
                },
            );
        }
    }
    g.finish();
}

criterion_group!(gpu, benches);
criterion_main!(gpu);
