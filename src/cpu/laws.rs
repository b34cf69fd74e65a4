//! The force laws (MODEL §2), one small pure function each. Mirrors the
//! functions of the same names in shaders/common.wgsl: same operations in the
//! same grouping, no fused multiply-add, so f32 results match llvmpipe bit
//! for bit.

use super::Real;

/// A spring between sphere i and sphere j with r = r_j − r_i = (dx, dy).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spring<T> {
    /// Force on i.
    pub fx: T,
    pub fy: T,
    /// Extension |r| − d.
    pub ext: T,
}

/// MODEL §2: F_i = k (|r_ij| − d) r̂_ij (a stretched spring pulls i towards j).
#[inline(always)]
pub fn spring_force<T: Real>(dx: T, dy: T, k: T, d: T) -> Spring<T> {
    let len = (dx * dx + dy * dy).sqrt();
    let ext = len - d;
    let s = k * ext / len;
    Spring {
        fx: s * dx,
        fy: s * dy,
        ext,
    }
}

/// MODEL §2: F_i = −η (v_i − v_j) = η (v_j − v_i) on the full relative
/// velocity; (dvx, dvy) = v_j − v_i.
#[inline(always)]
pub fn pair_damping<T: Real>(eta: T, dvx: T, dvy: T) -> (T, T) {
    (eta * dvx, eta * dvy)
}

/// MODEL §2: junction spring F_i = k_sb (|r_ij| − d_sb) r̂_ij with d_sb = l0 = 1,
/// present only while |r_ij| < 1 (compressed), tested as |r_ij|² < 1 so that
/// the square root is taken only for real contacts. r = r_base − r_i.
#[inline(always)]
pub fn contact_force<T: Real>(dx: T, dy: T, k_sb: T) -> Option<Spring<T>> {
    let r2 = dx * dx + dy * dy;
    if r2 < T::one() {
        let len = r2.sqrt();
        let ext = len - T::one();
        let s = k_sb * ext / len;
        Some(Spring {
            fx: s * dx,
            fy: s * dy,
            ext,
        })
    } else {
        None
    }
}

/// MODEL §2: the piston pushes, never pulls: k_p max(x_p + x_p0 − x_i, 0),
/// `wall` = x_p + x_p0.
#[inline(always)]
pub fn piston_force<T: Real>(k_p: T, wall: T, x: T) -> T {
    let c = wall - x;
    if c > T::zero() {
        k_p * c
    } else {
        T::zero()
    }
}

/// MODEL §2 [ext]: the attached load point's spring pulls as well as
/// pushes: k_p (x_p + x_p0 − x_i), `wall` = x_p + x_p0.
#[inline(always)]
pub fn load_point_force<T: Real>(k_p: T, wall: T, x: T) -> T {
    k_p * (wall - x)
}

/// MODEL §7 [ext], the direct effect: s(v) = 1 + α ln(1 + |v_x|/v_ref) of a
/// sphere moving at v_x over the (resting) base.
#[inline(always)]
pub fn direct_factor<T: Real>(alpha: T, inv_v_ref: T, vx: T) -> T {
    T::one() + alpha * (vx.abs() * inv_v_ref).ln1p_twin()
}
