// tree.wgsl — the fixed pairwise sum of part[0..256] into part[0], called
// by all 256 invocations of a workgroup (uniform control flow). The stage
// file (reduce.wgsl, step_ensemble.wgsl) declares
// `var<workgroup> part: array<vec4<f32>, 256>`. Mirrors the tree of
// src/cpu/reduce.rs (reduce_tree).
fn tree(t: u32) {
    for (var stride = 128u; stride > 0u; stride = stride / 2u) {
        if (t < stride) {
            part[t] = part[t] + part[t + stride];
        }
        workgroupBarrier();
    }
}
