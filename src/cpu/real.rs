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
    /// ln(1 + self) for self ≥ 0 (junction ageing, MODEL §7): f64's own;
    /// for f32 by basic operations only, as ln1p_twin in
    /// shaders/common.wgsl (llvmpipe's log is not IEEE-exact).
    fn ln1p_twin(self) -> Self;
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
    /// 1 + u = m 2^e with m in [√½, √2) (exponent from the bits); ln m =
    /// 2 atanh z, z = (m − 1)/(m + 1), |z| ≤ 0.172, by its series to z⁹
    /// (error below 1e-8): one rounding per operation, in the order of the
    /// WGSL.
    fn ln1p_twin(self) -> Self {
        let x = 1.0 + self;
        let bits = x.to_bits();
        let mut e = ((bits >> 23) & 0xff) as i32 - 127;
        let mut m = f32::from_bits((bits & 0x007f_ffff) | 0x3f80_0000);
        if m > std::f32::consts::SQRT_2 {
            m *= 0.5;
            e += 1;
        }
        let z = (m - 1.0) / (m + 1.0);
        let z2 = z * z;
        let mut p: f32 = 0.111_111_11;
        p = p * z2 + 0.142_857_15;
        p = p * z2 + 0.2;
        p = p * z2 + 0.333_333_34;
        p = p * z2 + 1.0;
        (e as f32) * std::f32::consts::LN_2 + (2.0 * z) * p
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
    fn ln1p_twin(self) -> Self {
        self.ln_1p()
    }
    const NAME: &'static str = "f64";
}
