// reduce.wgsl — sums of per-sphere vec4 terms for the samples (MODEL §8):
// each workgroup of 256 adds 256 consecutive elements by a fixed pairwise
// tree (tree.wgsl) and writes one partial; repeated until one value is left. The order
// is fixed, so the sums are deterministic.
// Dispatch: ceil(count / 256) workgroups of 256 (2-D beyond 65535:
// workgroup index = wid.x + wid.y · R.grid_x).
// Mirrors src/cpu/reduce.rs.
//
//   @binding(0) R    uniform ReduceParams (count, in_offset, out_offset,
//                    grid_x, in_stride: element e is src[in_offset + e · in_stride])
//   @binding(1) src  storage read  array<vec4<f32>>
//   @binding(2) dst  storage rw    array<vec4<f32>>

struct ReduceParams {
    count: u32,
    in_offset: u32,
    out_offset: u32,
    grid_x: u32,
    in_stride: u32,
    pad0: u32,
    pad1: u32,
    pad2: u32,
}

@group(0) @binding(0) var<uniform> R: ReduceParams;
@group(0) @binding(1) var<storage, read> src: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read_write> dst: array<vec4<f32>>;

var<workgroup> part: array<vec4<f32>, 256>;

@compute @workgroup_size(256)
fn reduce(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_index) t: u32) {
    let w = wid.x + wid.y * R.grid_x;
    let e = w * 256u + t;
    var v = vec4<f32>(0.0);
    if (e < R.count) {
        v = src[R.in_offset + e * R.in_stride];
    }
    part[t] = v;
    workgroupBarrier();
    tree(t);
    if (t == 0u && w * 256u < R.count) {
        dst[R.out_offset + w] = part[0];
    }
}
