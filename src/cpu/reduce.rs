//! Mirrors shaders/reduce.wgsl: the fixed pairwise tree over blocks of 256
//! that the GPU uses for its sums, in f32. The CPU stepper itself sums in
//! f64; this twin exists so the GPU reduction can be checked bit for bit.

/// Sums `v` the way reduce.wgsl does: blocks of 256, each by a pairwise tree
/// (t += t + stride for stride = 128 … 1), repeated until one value is left.
pub fn reduce_tree(v: &[[f32; 4]]) -> [f32; 4] {
    let mut cur: Vec<[f32; 4]> = v.to_vec();
    if cur.is_empty() {
        return [0.0; 4];
    }
    loop {
        let mut next = Vec::with_capacity(cur.len().div_ceil(256));
        for chunk in cur.chunks(256) {
            let mut part = [[0f32; 4]; 256];
            part[..chunk.len()].copy_from_slice(chunk);
            let mut stride = 128;
            while stride > 0 {
                for t in 0..stride {
                    let other = part[t + stride];
                    for (a, b) in part[t].iter_mut().zip(other) {
                        *a += b;
                    }
                }
                stride /= 2;
            }
            next.push(part[0]);
        }
        if next.len() == 1 {
            return next[0];
        }
        cur = next;
    }
}
