//! The trajectory means what it says (issue 12 item 4): velocities at the
//! frame's time, numbers that round-trip the run's precision, slider and
//! base as distinct species that ASE and OVITO read.

mod common;

use slidefric_gpu::config::{Params, Scheme};
use slidefric_gpu::cpu::CpuStepper;
use slidefric_gpu::output::real;
use slidefric_gpu::study::{self, RunOptions};
use slidefric_gpu::System;

/// One frame: (species, [x, y, z, vx, vy, vz]) per sphere.
type Frame = Vec<(String, [f64; 6])>;

fn frames(text: &str) -> Vec<Frame> {
    let mut lines = text.lines();
    let mut out = Vec::new();
    while let Some(n) = lines.next() {
        let n: usize = n.parse().unwrap();
        let header = lines.next().unwrap();
        assert!(
            header.starts_with("Properties=species:S:1:pos:R:3:velo:R:3:Z:I:1:kind:I:1 Time="),
            "{header}"
        );
        let f = (0..n)
            .map(|_| {
                let l: Vec<&str> = lines.next().unwrap().split_whitespace().collect();
                assert_eq!(l.len(), 9, "{l:?}");
                let v: Vec<f64> = l[1..7].iter().map(|s| s.parse().unwrap()).collect();
                (l[0].to_string(), v.try_into().unwrap())
            })
            .collect();
        out.push(f);
    }
    out
}

/// The first `steps` steps of SMALL with `scheme`, `f64` or f32 (the
/// twin), a frame every `every` steps.
fn trajectory(scheme: Scheme, f64_state: bool, steps: u64, every: u64) -> (Params, Vec<Frame>) {
    let dir = tempfile::tempdir().unwrap();
    let mut p = common::params(common::SMALL);
    p.scheme = scheme;
    p.trajectory_every = every;
    p.steps = steps;
    p.total_time = steps as f64 * p.dt;
    let sys = System::new(p.clone()).unwrap();
    let st = study::start_state(&sys);
    let opts = RunOptions {
        out_dir: Some(dir.path().to_path_buf()),
        ..RunOptions::default()
    };
    if f64_state {
        study::run(&sys, &mut CpuStepper::<f64>::new(&sys, &st), &opts).unwrap();
    } else {
        study::run(&sys, &mut CpuStepper::<f32>::new(&sys, &st), &opts).unwrap();
    }
    let text = std::fs::read_to_string(dir.path().join("trajectory.xyz")).unwrap();
    (p, frames(&text))
}

#[test]
fn a_slider_at_rest_has_zero_velocity_in_frame_0() {
    // The slider starts at rest (MODEL §1). Velocity Verlet keeps
    // v(−dt/2) = −F dt/2 (gravity: |g| dt/2 ≈ 6e-4 here), which the
    // trajectory wrote until issue 12.
    for scheme in [Scheme::VelocityVerlet, Scheme::EulerTrapezoid] {
        let (p, f) = trajectory(scheme, true, 20, 10);
        assert_eq!(f.len(), 3, "frames at steps 0, 10, 20");
        for (i, (sp, v)) in f[0].iter().enumerate().take(p.n_particles() as usize) {
            assert_eq!(sp, "slider");
            assert!(
                v[3].abs() < 1e-12 && v[4].abs() < 1e-12,
                "{scheme:?}: sphere {i} at t = 0 has v = ({}, {})",
                v[3],
                v[4]
            );
        }
    }
}

#[test]
fn verlet_frame_velocities_are_the_centred_difference_of_positions() {
    // Velocity Verlet: x(t + dt) − x(t − dt) = (v(t − dt/2) + v(t + dt/2)) dt,
    // so the on-step v(t) is exactly the centred difference of the frames
    // around it, while the stored half-step velocity is off by F dt/2.
    let (p, f) = trajectory(Scheme::VelocityVerlet, true, 400, 1);
    let n = p.n_particles() as usize;
    let mut worst: f64 = 0.0;
    let mut scale: f64 = 0.0;
    for k in 200..398 {
        for ((next, prev), now) in f[k + 1].iter().zip(&f[k - 1]).zip(&f[k]).take(n) {
            for d in 0..2 {
                let c = (next.1[d] - prev.1[d]) / (2.0 * p.dt);
                let v = now.1[3 + d];
                worst = worst.max((c - v).abs());
                scale = scale.max(v.abs());
            }
        }
    }
    assert!(scale > 1e-3, "the slider does not move: the test is void");
    // Positions of O(10) l0 in 17 digits over 2 dt ≈ 2.4e-3: ~1e-12.
    assert!(
        worst < 1e-10,
        "on-step v vs centred difference: {worst:e} (|v| up to {scale:e})"
    );
}

#[test]
fn numbers_round_trip_the_runs_precision() {
    let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
    for _ in 0..20_000 {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        let v = f64::from_bits((x >> 2) | (x & (1 << 63))) % 1e6;
        if !v.is_finite() {
            continue;
        }
        let s64 = real(v, true);
        assert_eq!(s64.parse::<f64>().unwrap(), v, "f64 {v:e} written {s64}");
        let v32 = v as f32;
        let s32 = real(v32 as f64, false);
        assert_eq!(
            s32.parse::<f32>().unwrap(),
            v32,
            "f32 {v32:e} written {s32}"
        );
        let digits = s32
            .split('e')
            .next()
            .unwrap()
            .chars()
            .filter(|c| c.is_ascii_digit())
            .collect::<String>();
        assert!(
            digits.trim_start_matches('0').len() <= 9,
            "f32 {v32:e} written with more than 9 digits: {s32}"
        );
    }
}

#[test]
fn f32_runs_write_their_state_exactly_and_the_base_as_its_own_species() {
    let (p, f) = trajectory(Scheme::EulerTrapezoid, false, 300, 100);
    let sys = System::new(p.clone()).unwrap();
    let n = p.n_particles() as usize;
    let frame = &f[2];
    assert_eq!(frame.len(), n + sys.base.len());
    // The base: every sphere once, at (j + δx_j, Z(j)), at rest.
    for (b, (sp, v)) in frame[n..].iter().enumerate() {
        assert_eq!(sp, "base");
        let x = (sys.base.j_min + b as i64) as f64 + sys.base.dx[b];
        assert_eq!((v[0], v[1], v[3], v[4]), (x, sys.base.z[b], 0.0, 0.0));
    }
    // The slider's numbers are f32 values of the twin's state, exact.
    let st = study::start_state(&sys);
    let mut twin = CpuStepper::<f32>::new(&sys, &st);
    use slidefric_gpu::Stepper;
    let walls: Vec<f64> = (0..200)
        .map(|k| sys.schedule.position(k as f64 * p.dt) + p.x_p0)
        .collect();
    twin.advance(&walls, false).unwrap();
    for (i, (s, (sp, v))) in twin.state_raw().iter().zip(&frame[..n]).enumerate() {
        assert_eq!(sp, "slider");
        let x = (i % p.nx as usize) as f32 + s[0];
        assert_eq!(v[0] as f32, x, "sphere {i} x");
        assert_eq!(
            (v[1] as f32, v[3] as f32, v[4] as f32),
            (s[1], s[2], s[3]),
            "sphere {i}"
        );
    }
}
