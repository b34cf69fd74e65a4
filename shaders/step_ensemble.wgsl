// step_ensemble.wgsl — independent small sliders (same X × Y ≤ 1024
// spheres, their own parameters, bases and piston walls) advanced in the
// same dispatch, a single small slider being an ensemble of one: workgroup
// s holds system s's state in workgroup memory and runs its whole round of
// steps, an invocation per sphere (gather_wg.wgsl, the arithmetic of
// common.wgsl, so the same bits as step.wgsl and the CPU twin on
// llvmpipe); then `reduce_ensemble` sums each observed system's terms in
// the order of reduce.wgsl and resets its accumulators.
// Dispatch: one workgroup of WG ≥ X·Y invocations per system (WG and CAP =
// X·Y are pipeline overrides); reduce_ensemble one workgroup of 256 per
// system.
// Mirrors src/cpu/step.rs (step_particle), src/cpu/reduce.rs and
// src/cpu/rebase.rs (the shift applied before the steps).
//
// Bindings: ensemble_bindings.wgsl.

override WG: u32 = 256u;
// Spheres per system (src/gpu: at most WORKGROUP_CAP = 1024).
override CAP: u32 = 1024u;
var<workgroup> cur: array<vec4<f32>, CAP>;
var<workgroup> part: array<vec4<f32>, 256>;
var<workgroup> partial: array<vec4<f32>, 4>;

@compute @workgroup_size(WG)
fn step_ensemble(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_index) i: u32) {
    let sys = wid.x;
    P = PS[sys];
    let n = P.n;
    let off = sys * n;
    let live = i < n;
    let nx = P.nx;
    let col = i % nx;
    let row = i / nx;
    let left = col > 0u;
    let right = col + 1u < nx;
    let down = row > 0u;
    let up = row + 1u < P.ny;
    var a = no_acc();
    var t = vec2<f32>(0.0);
    if (live) {
        let s = state[off + i];
        cur[i] = vec4<f32>(s.x - P.shift, s.y, s.z, s.w);
        a = acc[off + i];
        if (col == 0u) {
            t = trail[sys * P.ny + row];
        }
    }
    workgroupBarrier();
    for (var k = 0u; k < P.n_steps; k++) {
        let sample = P.sample != 0u && k == 0u;
        var next = vec4<f32>(0.0);
        if (live) {
            let r = step_wg(i, off + i, col, row, left, right, down, up, a, t, walls[sys * WALLS_CAP + k], P.step0 + k, sample);
            next = r.next;
            a = r.acc;
            t = r.trail;
        }
        workgroupBarrier();
        if (live) {
            cur[i] = next;
        }
        workgroupBarrier();
    }
    if (live) {
        state[off + i] = cur[i];
        acc[off + i] = a;
        if (col == 0u) {
            trail[sys * P.ny + row] = t;
        }
    }
}

fn element(seg: u32, e: u32) -> vec4<f32> {
    switch (seg) {
        case 0u: { let f = obs0[e]; return vec4<f32>(f.base_fx, f.base_fy, f.piston_f, f.junctions); }
        case 1u: { let g = obs1[e]; return vec4<f32>(g.kinetic, g.lattice, g.contact, g.gravity); }
        case 2u: { let m = obs2[e]; return vec4<f32>(m.ux, m.vx, m.bottom_contact, m.pad); }
        case 3u: { return acc_work(acc[e]); }
        default: { return acc_impulse(acc[e]); }
    }
}

@compute @workgroup_size(256)
fn reduce_ensemble(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_index) t: u32) {
    let sys = wid.x;
    let p = PS[sys];
    let n = p.n;
    let off = sys * n;
    let stride_out = 5u + p.nx + p.ny;
    let o = sys * stride_out;
    let blocks = (n + 255u) / 256u;
    let observe = p.observe != 0u;
    for (var seg = 0u; seg < 5u; seg++) {
        for (var b = 0u; b < blocks; b++) {
            let e = b * 256u + t;
            var v = vec4<f32>(0.0);
            if (observe && e < n) {
                v = element(seg, off + e);
            }
            part[t] = v;
            workgroupBarrier();
            tree(t);
            if (t == 0u) {
                partial[b] = part[0];
            }
            workgroupBarrier();
        }
        if (blocks > 1u) {
            var v = vec4<f32>(0.0);
            if (t < blocks) {
                v = partial[t];
            }
            part[t] = v;
            workgroupBarrier();
            tree(t);
            if (t == 0u) {
                partial[0] = part[0];
            }
            workgroupBarrier();
        }
        if (observe && t == 0u) {
            out[o + seg] = partial[0];
        }
        workgroupBarrier();
    }
    if (observe) {
        for (var c = t; c < p.nx; c += 256u) {
            out[o + 5u + c] = element(3u, off + c);
        }
        for (var r = t; r < p.ny; r += 256u) {
            let tr = trail[sys * p.ny + r];
            out[o + 5u + p.nx + r] = vec4<f32>(tr.x, tr.y, 0.0, 0.0);
        }
    }
    workgroupBarrier();
    if (observe) {
        for (var e = t; e < n; e += 256u) {
            acc[off + e] = no_acc();
        }
        for (var r = t; r < p.ny; r += 256u) {
            trail[sys * p.ny + r] = vec2<f32>(bitcast<f32>(0xff800000u), bitcast<f32>(0x7f800000u));
        }
    }
}
