//! The shared GPU device for the GPU tests, or a loud skip.
#![allow(dead_code)]

use slidefric_gpu::gpu::{Api, GpuContext, GpuOptions, GpuStepper};
use slidefric_gpu::model::ParticleState;
use slidefric_gpu::{Stepper, System};
use std::io::Write;
use std::sync::{Arc, OnceLock};

/// Says loudly that a test is skipped. libtest captures `eprintln!` of a
/// passing test, so the message goes to the process's stderr directly and
/// shows in `cargo test`'s normal output.
pub fn skip(why: &str) {
    let mut e = std::io::stderr().lock();
    let _ = writeln!(e, "\n*** SKIPPED {why} ***\n");
}

/// The device, or None (with a loud message) when no adapter exists. With
/// SLIDEFRIC_REQUIRE_GPU=1 (CI) a missing adapter fails the test instead.
pub fn gpu() -> Option<Arc<GpuContext>> {
    static CTX: OnceLock<Option<Arc<GpuContext>>> = OnceLock::new();
    let ctx = CTX.get_or_init(|| match GpuContext::new(Api::Any, None) {
        Ok(c) => Some(Arc::new(c)),
        Err(e) => {
            if std::env::var("SLIDEFRIC_REQUIRE_GPU").is_ok_and(|v| v == "1") {
                panic!("SLIDEFRIC_REQUIRE_GPU=1 but no GPU adapter: {e}");
            }
            skip(&format!("GPU tests: no GPU adapter ({e})"));
            None
        }
    });
    if ctx.is_none() {
        let name = std::thread::current().name().unwrap_or("?").to_string();
        skip(&format!("{name}: no GPU adapter"));
    }
    ctx.clone()
}

/// The GPU stepper on `ctx` with a kernel forced (or not), as a maker.
pub fn maker(
    ctx: &Arc<GpuContext>,
    force_per_step: bool,
    per_sphere_loop: bool,
) -> impl Fn(&System, &[ParticleState]) -> Box<dyn Stepper> {
    let ctx = ctx.clone();
    move |sys, st| {
        let o = GpuOptions {
            force_per_step,
            per_sphere_loop,
            ..Default::default()
        };
        Box::new(GpuStepper::new(ctx.clone(), sys, st, o).unwrap())
    }
}
