//! Each force law on the GPU against its CPU twin on a grid of inputs,
//! edge cases included: exactly at contact distance, zero overlap, zero
//! relative velocity, the piston just touching (issue 3 item 4a); and the
//! attached load point and the direct effect's factor (MODEL §2, §7 [ext]).

mod gpu_common;

use slidefric_gpu::cpu::laws;
use slidefric_gpu::gpu::shaders;
use wgpu::util::DeviceExt;

/// Evaluates the four laws of common.wgsl on each input (dx, dy, k, d).
const KERNEL: &str = r#"
@group(0) @binding(0) var<uniform> P: StepParams;
@group(0) @binding(1) var<storage, read> base: array<vec2<f32>>;
@group(0) @binding(2) var<storage, read> input: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read_write> output: array<vec4<f32>>;

@compute @workgroup_size(64)
fn laws(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= arrayLength(&input)) {
        return;
    }
    let a = input[i];
    let s = spring_force(a.x, a.y, a.z, a.w);
    let c = contact_force(a.x, a.y, a.z);
    let dp = pair_damping(a.z, a.xy);
    let fp = piston_force(a.z, a.w, a.x);
    let fl = load_point_force(a.z, a.w, a.x);
    let s_v = direct_factor(abs(a.y), a.z, a.x);
    var on = 0.0;
    if (c.on) {
        on = 1.0;
    }
    output[3u * i] = vec4<f32>(s.f, s.ext, s_v);
    output[3u * i + 1u] = vec4<f32>(on, c.f, c.ext);
    output[3u * i + 2u] = vec4<f32>(dp, fp, fl);
}
"#;

fn inputs() -> Vec<[f32; 4]> {
    let comps = [
        -1.2f32,
        -1.0,
        -std::f32::consts::FRAC_1_SQRT_2,
        -0.6,
        -0.5,
        -1e-3,
        0.0,
        1e-3,
        0.5,
        0.6,
        std::f32::consts::FRAC_1_SQRT_2,
        0.8,
        0.99999994,
        1.0,
        1.0000001,
        1.2,
    ];
    let mut v = Vec::new();
    for &dx in &comps {
        for &dy in &comps {
            if dx == 0.0 && dy == 0.0 {
                continue;
            }
            for &(k, d) in &[
                (0.0f32, 1.0f32),
                (1.0, 1.0),
                (1000.0, 1.0),
                (500.0, std::f32::consts::SQRT_2),
                (37.5, dx),
            ] {
                v.push([dx, dy, k, d]);
            }
        }
    }
    v
}

fn cpu(a: [f32; 4]) -> [[f32; 4]; 3] {
    let s = laws::spring_force(a[0], a[1], a[2], a[3]);
    let c = laws::contact_force(a[0], a[1], a[2]);
    let (dpx, dpy) = laws::pair_damping(a[2], a[0], a[1]);
    let fp = laws::piston_force(a[2], a[3], a[0]);
    let fl = laws::load_point_force(a[2], a[3], a[0]);
    let s_v = laws::direct_factor(a[1].abs(), a[2], a[0]);
    let (on, cf, ce) = match c {
        Some(c) => (1.0, [c.fx, c.fy], c.ext),
        None => (0.0, [0.0, 0.0], 0.0),
    };
    [
        [s.fx, s.fy, s.ext, s_v],
        [on, cf[0], cf[1], ce],
        [dpx, dpy, fp, fl],
    ]
}

#[test]
fn force_laws_match_their_cpu_twins_on_a_grid_with_edge_cases() {
    let Some(ctx) = gpu_common::gpu() else { return };
    let dev = &ctx.device;
    let inp = inputs();
    let module = dev.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some("laws test"),
        source: wgpu::ShaderSource::Wgsl(format!("{}\n{KERNEL}", shaders::COMMON).into()),
    });
    let pipe = dev.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
        label: Some("laws test"),
        layout: None,
        module: &module,
        entry_point: Some("laws"),
        compilation_options: Default::default(),
        cache: None,
    });
    let ib = dev.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some("inputs"),
        contents: bytemuck::cast_slice(&inp),
        usage: wgpu::BufferUsages::STORAGE,
    });
    let size = (inp.len() * 3 * 16) as u64;
    let ob = dev.create_buffer(&wgpu::BufferDescriptor {
        label: Some("outputs"),
        size,
        usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
        mapped_at_creation: false,
    });
    let rb = dev.create_buffer(&wgpu::BufferDescriptor {
        label: Some("readback"),
        size,
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    let bg = dev.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("laws test"),
        layout: &pipe.get_bind_group_layout(0),
        entries: &[
            wgpu::BindGroupEntry {
                binding: 2,
                resource: ib.as_entire_binding(),
            },
            wgpu::BindGroupEntry {
                binding: 3,
                resource: ob.as_entire_binding(),
            },
        ],
    });
    let mut enc = dev.create_command_encoder(&Default::default());
    {
        let mut pass = enc.begin_compute_pass(&Default::default());
        pass.set_pipeline(&pipe);
        pass.set_bind_group(0, &bg, &[]);
        pass.dispatch_workgroups((inp.len() as u32).div_ceil(64), 1, 1);
    }
    enc.copy_buffer_to_buffer(&ob, 0, &rb, 0, size);
    ctx.queue.submit([enc.finish()]);
    rb.slice(..).map_async(wgpu::MapMode::Read, |r| r.unwrap());
    dev.poll(wgpu::PollType::wait_indefinitely()).unwrap();
    let out: Vec<[f32; 4]> =
        bytemuck::cast_slice(&rb.slice(..).get_mapped_range().unwrap()).to_vec();
    let exact = ctx.is_llvmpipe();
    let names = [
        ["spring fx", "spring fy", "spring ext", "-"],
        ["contact on", "contact fx", "contact fy", "contact ext"],
        ["damping x", "damping y", "piston", "-"],
    ];
    let mut contacts = 0;
    for (i, a) in inp.iter().enumerate() {
        let want = cpu(*a);
        contacts += want[1][0] as usize;
        for r in 0..3 {
            for c in 0..4 {
                let (w, g) = (want[r][c], out[3 * i + r][c]);
                let ok = if exact {
                    w == g
                } else {
                    (w - g).abs() <= 1e-5 * (1.0 + w.abs())
                };
                assert!(ok, "input {a:?}: {} cpu {w:e} vs gpu {g:e}", names[r][c]);
            }
        }
    }
    // The grid reaches both sides of the contact distance, and |r| = 1
    // exactly is no contact.
    assert!(contacts > 100 && contacts < inp.len());
    assert!(laws::contact_force(1.0f32, 0.0, 5.0).is_none());
    assert_eq!(laws::piston_force(3.0f32, 0.25, 0.25), 0.0);
}
