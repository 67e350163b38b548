//! Device setup through wgpu 30 (design.md §Backends and fallback): pick an adapter — a discrete
//! or integrated GPU first, a software one such as lavapipe (`llvmpipe`) if that is all there is —
//! and open a device with the adapter's own limits (large rollout buffers). Every failure is a
//! [`DeviceError`] naming its cause; wgpu's default "panic on uncaptured error" handler is replaced
//! by one that records the error for the next [`GpuContext::check`].

use super::layout::Program;
use std::collections::HashMap;
use std::sync::{Arc, Mutex};

/// Why no usable GPU device could be opened.
#[derive(Debug, thiserror::Error)]
pub enum DeviceError {
    #[error("no GPU adapter found ({why})")]
    NoAdapter { why: String },
    #[error("adapter {adapter} could not open a device: {cause}")]
    RequestDevice {
        adapter: String,
        cause: ::wgpu::RequestDeviceError,
    },
    #[error("GPU error on {adapter}: {message}")]
    Gpu { adapter: String, message: String },
    /// The process's shared device could not be opened ([`GpuContext::shared`]): why, as the
    /// first attempt said.
    #[error("{0}")]
    Shared(String),
}

/// An open device with its queue and a description of the adapter. Clones share the device,
/// its error log and its programs.
#[derive(Clone)]
pub struct GpuContext {
    pub device: ::wgpu::Device,
    pub queue: ::wgpu::Queue,
    pub info: ::wgpu::AdapterInfo,
    pub limits: ::wgpu::Limits,
    /// Optional features the device was opened with, where the adapter has them: `SHADER_F64`
    /// (the lander's env level computes in f64, as Gymnasium does) and `PASSTHROUGH_SHADERS`
    /// (SPIR-V with `NoContraction`, docs/design.md §L).
    pub features: ::wgpu::Features,
    errors: Arc<Mutex<Vec<String>>>,
    /// Programs built on this device, by their sources ([`GpuContext::program`]).
    programs: Arc<Mutex<HashMap<u64, Arc<Program>>>>,
    _instance: ::wgpu::Instance,
}

/// Preference order of device types: real GPUs, then virtual, then software.
fn rank(t: ::wgpu::DeviceType) -> u32 {
    use ::wgpu::DeviceType::*;
    match t {
        DiscreteGpu => 0,
        IntegratedGpu => 1,
        VirtualGpu => 2,
        Cpu => 3,
        Other => 4,
    }
}

/// "name (backend, device type)", e.g. "llvmpipe (LLVM 15.0.6, 256 bits) (Vulkan, Cpu)".
pub fn describe(info: &::wgpu::AdapterInfo) -> String {
    format!("{} ({:?}, {:?})", info.name, info.backend, info.device_type)
}

impl GpuContext {
    /// Open the best adapter of the primary backends (Vulkan, Metal, DX12).
    pub fn open() -> Result<GpuContext, DeviceError> {
        pollster::block_on(Self::open_async())
    }

    /// The process's one device, opened on first use (or why it could not be): every backend a
    /// process builds — the runs of a sweep, of a `--batch-seeds` group, the Python envs —
    /// shares it and the programs compiled on it ([`GpuContext::program`]), so the shaders are
    /// built once per process (on lavapipe the lander program's pipelines are slow to build even
    /// from Mesa's cache). Tests that want a device of their own call [`GpuContext::open`].
    pub fn shared() -> Result<GpuContext, DeviceError> {
        static SHARED: std::sync::OnceLock<Result<GpuContext, String>> = std::sync::OnceLock::new();
        SHARED
            .get_or_init(|| Self::open().map_err(|e| e.to_string()))
            .clone()
            .map_err(DeviceError::Shared)
    }

    async fn open_async() -> Result<GpuContext, DeviceError> {
        let mut desc = ::wgpu::InstanceDescriptor::new_without_display_handle_from_env();
        // GL is left out: its compute support is partial and it would only shadow the Vulkan
        // driver of the same device.
        desc.backends = ::wgpu::Backends::PRIMARY;
        let instance = ::wgpu::Instance::new(desc);
        let mut adapters = instance.enumerate_adapters(::wgpu::Backends::PRIMARY).await;
        if adapters.is_empty() {
            let icd = std::env::var("VK_ICD_FILENAMES")
                .or_else(|_| std::env::var("VK_DRIVER_FILES"))
                .map(|v| format!("VK_ICD_FILENAMES={v}"))
                .unwrap_or_else(|_| "VK_ICD_FILENAMES unset".to_string());
            return Err(DeviceError::NoAdapter {
                why: format!(
                    "wgpu found no Vulkan/Metal/DX12 adapter; {icd}; install a GPU driver, or \
                     lavapipe (apt-get install mesa-vulkan-drivers libvulkan1) for a software one"
                ),
            });
        }
        adapters.sort_by_key(|a| {
            let i = a.get_info();
            (rank(i.device_type), i.backend != ::wgpu::Backend::Vulkan)
        });
        let adapter = adapters.swap_remove(0);
        let info = adapter.get_info();
        let limits = adapter.limits();
        let features = adapter.features()
            & (::wgpu::Features::SHADER_F64 | ::wgpu::Features::PASSTHROUGH_SHADERS);
        let (device, queue) = adapter
            .request_device(&::wgpu::DeviceDescriptor {
                label: Some("vec-train"),
                required_features: features,
                required_limits: limits.clone(),
                experimental_features: ::wgpu::ExperimentalFeatures::disabled(),
                memory_hints: ::wgpu::MemoryHints::Performance,
                trace: ::wgpu::Trace::Off,
            })
            .await
            .map_err(|cause| DeviceError::RequestDevice {
                adapter: describe(&info),
                cause,
            })?;
        let errors = Arc::new(Mutex::new(Vec::new()));
        let sink = errors.clone();
        device.on_uncaptured_error(Arc::new(move |e: ::wgpu::Error| {
            if let Ok(mut v) = sink.lock() {
                v.push(e.to_string());
            }
        }));
        let lost = errors.clone();
        device.set_device_lost_callback(move |reason, msg| {
            if let Ok(mut v) = lost.lock() {
                v.push(format!("device lost ({reason:?}): {msg}"));
            }
        });
        Ok(GpuContext {
            device,
            queue,
            info,
            limits,
            features,
            errors,
            programs: Arc::default(),
            _instance: instance,
        })
    }

    /// The program `key` names (a hash of its sources and how they are compiled), built by
    /// `build` the first time this device is asked for it. llvmpipe takes tens of seconds to
    /// build the lander program even from Mesa's shader cache, and one process may build several
    /// backends on one device (tests; evaluation beside training).
    pub fn program(
        &self,
        key: u64,
        build: impl FnOnce() -> Result<Program, DeviceError>,
    ) -> Result<Arc<Program>, DeviceError> {
        if let Some(p) = self.lock_programs()?.get(&key) {
            return Ok(p.clone());
        }
        let p = Arc::new(build()?);
        self.lock_programs()?.insert(key, p.clone());
        Ok(p)
    }

    fn lock_programs(
        &self,
    ) -> Result<std::sync::MutexGuard<'_, HashMap<u64, Arc<Program>>>, DeviceError> {
        self.programs.lock().map_err(|_| DeviceError::Gpu {
            adapter: self.describe(),
            message: "program cache poisoned".into(),
        })
    }

    /// Whether shaders can be given as SPIR-V with `NoContraction` decorations
    /// ([`super::layout::Program::from_source_exact`]): a Vulkan device with passthrough shaders.
    pub fn exact_spirv(&self) -> bool {
        self.info.backend == ::wgpu::Backend::Vulkan
            && self
                .features
                .contains(::wgpu::Features::PASSTHROUGH_SHADERS)
    }

    /// The adapter line printed at start-up.
    /// Whether the adapter is a software rasterizer (lavapipe), which runs the shaders on the
    /// CPU's own cores.
    pub fn is_software(&self) -> bool {
        self.info.device_type == ::wgpu::DeviceType::Cpu
    }

    pub fn describe(&self) -> String {
        describe(&self.info)
    }

    /// The first GPU error recorded since the last check, as a [`DeviceError`].
    pub fn check(&self) -> Result<(), DeviceError> {
        let mut v = self.errors.lock().map_err(|_| DeviceError::Gpu {
            adapter: self.describe(),
            message: "error log poisoned".into(),
        })?;
        if v.is_empty() {
            return Ok(());
        }
        let message = v.join("; ");
        v.clear();
        Err(DeviceError::Gpu {
            adapter: self.describe(),
            message,
        })
    }

    /// Block until the queue is idle.
    pub fn wait(&self) -> Result<(), DeviceError> {
        self.device
            .poll(::wgpu::PollType::wait_indefinitely())
            .map_err(|e| DeviceError::Gpu {
                adapter: self.describe(),
                message: format!("poll: {e}"),
            })?;
        self.check()
    }
}
