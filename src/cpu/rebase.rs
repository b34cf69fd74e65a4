//! Mirrors shaders/rebase.wgsl: moving the frame by `shift` columns lowers
//! every ux by `shift`.

use super::Real;

pub fn rebase_state<T: Real>(state: &mut [[T; 4]], shift: i64) {
    let s = T::of(shift as f64);
    for p in state.iter_mut() {
        p[0] = p[0] - s;
    }
}
