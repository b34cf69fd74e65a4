//! Speed of the CPU reference stepper in particle-steps per second (criterion
//! reports it as elements/s), base contacts on, for three slider sizes.
//! Run: cargo bench --bench cpu_stepper

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use slidefric_gpu::config::{resolve, Config};
use slidefric_gpu::cpu::{CpuStepper, Real};
use slidefric_gpu::{study, Stepper, System};
use std::time::Duration;

const SIZES: [(u32, u32); 3] = [(32, 8), (128, 32), (512, 128)];

fn system(nx: u32, ny: u32, q: f64) -> System {
    let text =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/configs/default.toml"))
            .unwrap();
    let sets = vec![
        format!("slider.x={nx}"),
        format!("slider.y={ny}"),
        format!("material.q={q}"),
    ];
    let cfg = Config::from_text_with_overrides(&text, "default.toml", &sets).unwrap();
    System::new(resolve(&cfg, None).unwrap()).unwrap()
}

/// A stepper that has settled onto the base, so junctions are in play.
fn settled<T: Real>(sys: &System) -> CpuStepper<T> {
    let mut s = CpuStepper::<T>::new(sys, &study::start_state(sys));
    s.advance(&vec![sys.params.x_p_init + 1.0; 3000], false)
        .unwrap();
    s
}

fn bench_precision<T: Real>(c: &mut Criterion, q: f64, label: &str) {
    let mut g = c.benchmark_group(format!("cpu_{}_{label}", T::NAME));
    g.sample_size(10)
        .measurement_time(Duration::from_secs(3))
        .warm_up_time(Duration::from_secs(1));
    for (nx, ny) in SIZES {
        let sys = system(nx, ny, q);
        let n = (nx * ny) as u64;
        let steps = (2_000_000 / n).max(10) as usize;
        let walls = vec![sys.params.x_p_init + 1.0; steps];
        let mut s = settled::<T>(&sys);
        let obs = s.observe(true).unwrap();
        assert!(obs.flush.bottom_dx.len() == nx as usize);
        g.throughput(Throughput::Elements(n * steps as u64));
        g.bench_with_input(
            BenchmarkId::from_parameter(format!("{nx}x{ny}")),
            &walls,
            |b, w| b.iter(|| s.advance(w, false).unwrap()),
        );
    }
    g.finish();
}

fn benches(c: &mut Criterion) {
    // State (two copies), accumulators and sample vectors, per sphere.
    for (name, bytes) in [("f64", 8usize), ("f32", 4)] {
        eprintln!(
            "cpu {name}: {} bytes per particle",
            bytes * (4 + 4 + 4 + 12)
        );
    }
    bench_precision::<f64>(c, 0.1, "damped");
    bench_precision::<f64>(c, 0.0, "undamped");
    bench_precision::<f32>(c, 0.1, "damped");
}

criterion_group!(cpu, benches);
criterion_main!(cpu);
