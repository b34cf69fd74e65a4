//! The float type of the CPU reference: f64 for the most accurate answer,
//! f32 as the twin of the shaders (issue 3: bit for bit on llvmpipe).

use num_traits::Float;

/// f32 or f64.
pub trait Real: Float + Default + Send + Sync + std::fmt::Debug + 'static {
    /// Rounds an f64 to this type (as the host does when it fills the GPU's
    /// parameter struct).
    fn of(x: f64) -> Self;
    fn to64(self) -> f64;
    /// ⌊self⌋ as an integer (for the base-sphere search).
    fn floor_i64(self) -> i64;
    const NAME: &'static str;
}

impl Real for f32 {
    fn of(x: f64) -> Self {
        x as f32
    }
    fn to64(self) -> f64 {
        self as f64
    }
    fn floor_i64(self) -> i64 {
        // Truncate, then step down for negative non-integers: the same as
        // floor() without a libm call on baseline x86-64.
        let t = self as i64;
        t - ((t as f32) > self) as i64
    }
    const NAME: &'static str = "f32";
}

impl Real for f64 {
    fn of(x: f64) -> Self {
        x
    }
    fn to64(self) -> f64 {
        self
    }
    fn floor_i64(self) -> i64 {
        let t = self as i64;
        t - ((t as f64) > self) as i64
    }
    const NAME: &'static str = "f64";
}
