//! The shared GPU device for the GPU tests, or a loud skip.
#![allow(dead_code)]

use slidefric_gpu::gpu::{Api, GpuContext};
use std::sync::{Arc, OnceLock};

/// The device, or None (with a loud message) when no adapter exists. With
/// SLIDEFRIC_REQUIRE_GPU=1 (CI) a missing adapter fails the test instead.
pub fn gpu() -> Option<Arc<GpuContext>> {
    static CTX: OnceLock<Option<Arc<GpuContext>>> = OnceLock::new();
    CTX.get_or_init(|| match GpuContext::new(Api::Any, None) {
        Ok(c) => Some(Arc::new(c)),
        Err(e) => {
            if std::env::var("SLIDEFRIC_REQUIRE_GPU").is_ok_and(|v| v == "1") {
                panic!("SLIDEFRIC_REQUIRE_GPU=1 but no GPU adapter: {e}");
            }
            eprintln!("\n*** SKIPPING GPU TEST: no GPU adapter ({e}) ***\n");
            None
        }
    })
    .clone()
}
