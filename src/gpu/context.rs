//! The wgpu instance, adapter choice, device and the limits that matter.

use crate::error::{Error, Result};
use serde::Serialize;

/// Which graphics API to look for adapters on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Api {
    /// Every API; the best hardware adapter, then a software one.
    Any,
    Vulkan,
    Metal,
    Dx12,
    Gl,
}

impl Api {
    fn backends(self) -> wgpu::Backends {
        match self {
            Api::Any => wgpu::Backends::all(),
            Api::Vulkan => wgpu::Backends::VULKAN,
            Api::Metal => wgpu::Backends::METAL,
            Api::Dx12 => wgpu::Backends::DX12,
            Api::Gl => wgpu::Backends::GL,
        }
    }

    fn name(self) -> &'static str {
        match self {
            Api::Any => "GPU",
            Api::Vulkan => "Vulkan",
            Api::Metal => "Metal",
            Api::Dx12 => "DX12",
            Api::Gl => "GL",
        }
    }
}

/// What `slidefric-gpu adapters` prints about one adapter.
#[derive(Debug, Clone, Serialize)]
pub struct AdapterReport {
    pub name: String,
    pub backend: String,
    pub device_type: String,
    pub driver: String,
    pub driver_info: String,
    pub max_invocations_per_workgroup: u32,
    pub max_workgroup_storage_bytes: u32,
    pub max_workgroups_per_dimension: u32,
    pub max_storage_binding_bytes: u64,
    pub max_uniform_binding_bytes: u64,
    pub max_buffer_bytes: u64,
    pub max_storage_buffers_per_stage: u32,
    pub shader_f64: bool,
}

fn report(a: &wgpu::Adapter) -> AdapterReport {
    let i = a.get_info();
    let l = a.limits();
    AdapterReport {
        name: i.name,
        backend: format!("{:?}", i.backend),
        device_type: format!("{:?}", i.device_type),
        driver: i.driver,
        driver_info: i.driver_info,
        max_invocations_per_workgroup: l.max_compute_invocations_per_workgroup,
        max_workgroup_storage_bytes: l.max_compute_workgroup_storage_size,
        max_workgroups_per_dimension: l.max_compute_workgroups_per_dimension,
        max_storage_binding_bytes: l.max_storage_buffer_binding_size,
        max_uniform_binding_bytes: l.max_uniform_buffer_binding_size,
        max_buffer_bytes: l.max_buffer_size,
        max_storage_buffers_per_stage: l.max_storage_buffers_per_shader_stage,
        shader_f64: a.features().contains(wgpu::Features::SHADER_F64),
    }
}

/// An instance for `api`. `Api::Any` searches the native APIs (Vulkan,
/// Metal, DX12) and not GL: wgpu's GLES path through EGL is a software
/// fallback with no f64, and several GL contexts in one process (parallel
/// tests) abort with "Could not lock adapter context". GL is used when asked
/// for (`--backend gl`, or WGPU_BACKEND=gl, which also narrows `Api::Any`).
fn adapters(api: Api) -> (wgpu::Instance, Vec<wgpu::Adapter>) {
    let mut desc = wgpu::InstanceDescriptor::new_without_display_handle_from_env();
    desc.backends = match api {
        Api::Any => wgpu::Backends::from_env().unwrap_or(wgpu::Backends::PRIMARY),
        other => other.backends(),
    };
    let backends = desc.backends;
    let inst = wgpu::Instance::new(desc);
    let list = pollster::block_on(inst.enumerate_adapters(backends));
    (inst, list)
}

/// Every adapter wgpu can see on the APIs `--backend auto` searches, then
/// those of GL (used only with `--backend gl`).
pub fn list_adapters() -> Vec<AdapterReport> {
    let mut v: Vec<AdapterReport> = adapters(Api::Any).1.iter().map(report).collect();
    if wgpu::Backends::from_env().is_none() {
        v.extend(adapters(Api::Gl).1.iter().map(report));
    }
    v
}

/// Preference order for `auto`: discrete, integrated, virtual, other, then
/// software (CPU) adapters; native APIs before GL.
fn rank(a: &wgpu::Adapter) -> (u8, u8) {
    let i = a.get_info();
    let t = match i.device_type {
        wgpu::DeviceType::DiscreteGpu => 0,
        wgpu::DeviceType::IntegratedGpu => 1,
        wgpu::DeviceType::VirtualGpu => 2,
        wgpu::DeviceType::Other => 3,
        wgpu::DeviceType::Cpu => 4,
    };
    let b = if i.backend == wgpu::Backend::Gl { 1 } else { 0 };
    (t, b)
}

/// The hint printed when no adapter is found.
pub const NO_ADAPTER_HINT: &str =
    "for software Vulkan on Debian/Ubuntu: apt-get install mesa-vulkan-drivers \
(lavapipe); on other systems install your GPU's Vulkan driver, or use --backend cpu";

/// What to do when no adapter of `api` is found, for the system this
/// program was built for.
pub fn no_adapter_hint(api: Api) -> String {
    let os = std::env::consts::OS;
    match api {
        Api::Metal if !matches!(os, "macos" | "ios") => format!(
            "Metal exists only on macOS and iOS, and this is {os}: use --backend vulkan (or auto), or --backend cpu"
        ),
        Api::Dx12 if os != "windows" => format!(
            "DX12 exists only on Windows, and this is {os}: use --backend vulkan (or auto), or --backend cpu"
        ),
        Api::Gl if os == "linux" => "GL needs an OpenGL ES 3.1 driver through EGL (Debian/Ubuntu: apt-get install libegl-mesa0 libgl1-mesa-dri); Vulkan is the better choice: --backend vulkan, or --backend cpu".into(),
        Api::Vulkan | Api::Any if os == "linux" => NO_ADAPTER_HINT.into(),
        Api::Vulkan | Api::Any if os == "macos" => "install the Vulkan SDK's MoltenVK for --backend vulkan, or use --backend metal, or --backend cpu".into(),
        _ => "install or update your GPU's driver, or use --backend cpu".into(),
    }
}

/// A device ready for the steppers.
pub struct GpuContext {
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    pub info: wgpu::AdapterInfo,
    pub limits: wgpu::Limits,
}

impl GpuContext {
    /// Picks an adapter on `api` (optionally by a case-insensitive substring
    /// of its name) and opens a device with the adapter's own limits.
    pub fn new(api: Api, name: Option<&str>) -> Result<Self> {
        Self::with_limits(api, name, |_| {})
    }

    /// As [`GpuContext::new`], with the device's limits edited first (lowered:
    /// a smaller device, for the tests that every limit is checked).
    pub fn with_limits(
        api: Api,
        name: Option<&str>,
        edit: impl FnOnce(&mut wgpu::Limits),
    ) -> Result<Self> {
        let (_inst, mut list) = adapters(api);
        if let Some(n) = name {
            let all: Vec<String> = list.iter().map(|a| a.get_info().name).collect();
            list.retain(|a| a.get_info().name.to_lowercase().contains(&n.to_lowercase()));
            if list.is_empty() {
                return Err(Error::Gpu(format!(
                    "--adapter {n:?}: no {} adapter has that in its name (found: {}); see `slidefric-gpu adapters`",
                    if api == Api::Any { "GPU" } else { api.name() },
                    if all.is_empty() { "none".into() } else { all.join(", ") }
                )));
            }
        }
        list.sort_by_key(rank);
        let Some(adapter) = list.into_iter().next() else {
            let what = match api {
                Api::Any => "no GPU adapter found".to_string(),
                other => format!("no {} GPU adapter found", other.name()),
            };
            return Err(Error::Gpu(format!("{what}; {}", no_adapter_hint(api))));
        };
        let mut limits = adapter.limits();
        edit(&mut limits);
        let info = adapter.get_info();
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("slidefric-gpu device"),
            required_features: wgpu::Features::empty(),
            required_limits: limits.clone(),
            experimental_features: wgpu::ExperimentalFeatures::default(),
            memory_hints: wgpu::MemoryHints::Performance,
            trace: wgpu::Trace::Off,
        }))
        .map_err(|e| Error::Gpu(format!("{}: requesting a device failed: {e}", info.name)))?;
        Ok(GpuContext {
            device,
            queue,
            info,
            limits,
        })
    }

    /// "llvmpipe (LLVM 15.0.6, 256 bits) (Vulkan, Cpu)".
    pub fn describe(&self) -> String {
        format!(
            "{} ({:?}, {:?})",
            self.info.name, self.info.backend, self.info.device_type
        )
    }

    /// Encodes commands with `f` and submits them: the encoder boilerplate
    /// of every stage in one place.
    pub fn submit(&self, label: &str, f: impl FnOnce(&mut wgpu::CommandEncoder)) {
        let mut enc = self
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some(label) });
        f(&mut enc);
        self.queue.submit([enc.finish()]);
    }

    /// Waits until the work submitted so far is done.
    pub fn wait(&self) -> Result<()> {
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map(|_| ())
            .map_err(|e| Error::Gpu(format!("waiting for the device: {e}")))
    }

    /// Maps the first `size` bytes of `buf` (MAP_READ), copies them out and
    /// unmaps: the whole map/poll dance of wgpu 30 in one place.
    pub fn read_buffer(&self, buf: &wgpu::Buffer, size: u64) -> Result<Vec<u8>> {
        let slice = buf.slice(..size);
        let (tx, rx) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| Error::Gpu(format!("waiting for the device: {e}")))?;
        rx.recv()
            .map_err(|e| Error::Gpu(format!("buffer map callback lost: {e}")))?
            .map_err(|e| Error::Gpu(format!("mapping a buffer failed: {e}")))?;
        let data = slice
            .get_mapped_range()
            .map_err(|e| Error::Gpu(format!("reading a mapped buffer failed: {e}")))?
            .to_vec();
        buf.unmap();
        Ok(data)
    }

    /// Whether the adapter is a software one (runs on the CPU), which
    /// `--backend auto` ranks behind the fast CPU stepper.
    pub fn is_software(&self) -> bool {
        self.info.device_type == wgpu::DeviceType::Cpu
    }

    /// Whether this is Mesa's software rasterizer, where f32 arithmetic
    /// matches the CPU twin bit for bit (WGPU-NOTES).
    pub fn is_llvmpipe(&self) -> bool {
        self.info.name.contains("llvmpipe") || self.info.driver.contains("llvmpipe")
    }
}
