//! Adapter and device acquisition, apart from the work: which adapter, with which limits, and how
//! device loss and uncaptured errors are caught instead of aborting the process.

use crate::backend::BackendError;
use std::sync::{Arc, Mutex};

/// Environment variable that picks the adapter: a case-insensitive substring of its name.
pub const ADAPTER_ENV: &str = "AUVMC_ADAPTER";

/// Which adapter to take.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct AdapterRequest {
    /// A case-insensitive substring of the adapter name; `None`: the best by device type
    /// (discrete, integrated, virtual, other, software), i.e. high performance preferred.
    pub name: Option<String>,
    /// Whether a software (CPU) adapter such as lavapipe/llvmpipe or WARP may be chosen without
    /// being named.
    pub allow_software: bool,
}

impl AdapterRequest {
    /// Any adapter, software included (what `--backend gpu` and the tests want), named by
    /// [`ADAPTER_ENV`] when that is set.
    pub fn from_env() -> Self {
        AdapterRequest {
            name: env_name(),
            allow_software: true,
        }
    }

    /// A hardware adapter only, unless [`ADAPTER_ENV`] names one (what `--backend auto` wants: a
    /// software rasteriser is slower than the CPU path).
    pub fn hardware_from_env() -> Self {
        AdapterRequest {
            name: env_name(),
            allow_software: false,
        }
    }
}

fn env_name() -> Option<String> {
    std::env::var(ADAPTER_ENV)
        .ok()
        .map(|s| s.trim().to_string())
        .filter(|s| !s.is_empty())
}

/// The wgpu instance over the native backends (Vulkan, Metal, DX12; `WGPU_BACKEND` narrows them).
pub fn instance() -> wgpu::Instance {
    let mut desc = wgpu::InstanceDescriptor::new_without_display_handle();
    let native = wgpu::Backends::VULKAN | wgpu::Backends::METAL | wgpu::Backends::DX12;
    desc.backends = wgpu::Backends::from_env().map_or(native, |b| b & native);
    wgpu::Instance::new(desc)
}

/// Every adapter the instance sees.
pub fn adapters(instance: &wgpu::Instance) -> Vec<wgpu::Adapter> {
    pollster::block_on(instance.enumerate_adapters(wgpu::Backends::all()))
}

/// One line about an adapter: name, backend, type and driver.
pub fn describe(info: &wgpu::AdapterInfo) -> String {
    let driver = [info.driver.as_str(), info.driver_info.as_str()]
        .iter()
        .filter(|s| !s.is_empty())
        .cloned()
        .collect::<Vec<_>>()
        .join(" ");
    let mut s = format!("{} ({:?}, {:?}", info.name, info.backend, info.device_type);
    if !driver.is_empty() {
        s.push_str(", ");
        s.push_str(&driver);
    }
    s.push(')');
    s
}

/// Every adapter as one line each (for `--list-adapters` and error messages).
pub fn list_adapters() -> Vec<String> {
    adapters(&instance())
        .iter()
        .map(|a| describe(&a.get_info()))
        .collect()
}

fn rank(t: wgpu::DeviceType) -> u32 {
    match t {
        wgpu::DeviceType::DiscreteGpu => 0,
        wgpu::DeviceType::IntegratedGpu => 1,
        wgpu::DeviceType::VirtualGpu => 2,
        wgpu::DeviceType::Other => 3,
        wgpu::DeviceType::Cpu => 4,
    }
}

fn backend_rank(b: wgpu::Backend) -> u32 {
    match b {
        wgpu::Backend::Vulkan => 0,
        wgpu::Backend::Metal => 0,
        wgpu::Backend::Dx12 => 1,
        _ => 2,
    }
}

/// The adapter that `request` asks for, or [`BackendError::NoAdapter`] saying which were seen.
pub fn select_adapter(
    instance: &wgpu::Instance,
    request: &AdapterRequest,
) -> Result<wgpu::Adapter, BackendError> {
    let all = adapters(instance);
    let seen = || -> String {
        if all.is_empty() {
            " (wgpu sees no Vulkan, Metal or DX12 adapter)".to_string()
        } else {
            format!(
                "; adapters seen: {}",
                all.iter()
                    .map(|a| describe(&a.get_info()))
                    .collect::<Vec<_>>()
                    .join("; ")
            )
        }
    };
    let compute = |a: &wgpu::Adapter| {
        a.get_downlevel_capabilities()
            .flags
            .contains(wgpu::DownlevelFlags::COMPUTE_SHADERS)
    };
    let mut candidates: Vec<&wgpu::Adapter> = all.iter().filter(|a| compute(a)).collect();
    if let Some(name) = &request.name {
        let want = name.to_lowercase();
        candidates.retain(|a| a.get_info().name.to_lowercase().contains(&want));
        if candidates.is_empty() {
            return Err(BackendError::NoAdapter(format!(
                ": {ADAPTER_ENV}=\"{name}\" matches no adapter with compute shaders{}",
                seen()
            )));
        }
    } else if !request.allow_software {
        candidates.retain(|a| a.get_info().device_type != wgpu::DeviceType::Cpu);
        if candidates.is_empty() {
            return Err(BackendError::NoAdapter(format!(
                " (software adapters are skipped unless {ADAPTER_ENV} names one){}",
                seen()
            )));
        }
    }
    candidates.sort_by_key(|a| {
        let i = a.get_info();
        (rank(i.device_type), backend_rank(i.backend))
    });
    candidates
        .first()
        .map(|a| (*a).clone())
        .ok_or_else(|| BackendError::NoAdapter(seen()))
}

/// What the device caught outside error scopes: device loss and uncaptured errors.
#[derive(Debug, Default)]
pub struct Faults {
    pub lost: Mutex<Option<String>>,
    pub uncaptured: Mutex<Vec<String>>,
}

impl Faults {
    /// The first fault recorded, as a backend error.
    pub fn check(&self) -> Result<(), BackendError> {
        if let Some(m) = self.lost.lock().unwrap().clone() {
            return Err(BackendError::DeviceLost(m));
        }
        let mut u = self.uncaptured.lock().unwrap();
        if let Some(m) = u.first().cloned() {
            u.clear();
            return Err(if m.to_lowercase().contains("out of memory") {
                BackendError::OutOfMemory(m)
            } else {
                BackendError::Gpu(m)
            });
        }
        Ok(())
    }
}

/// An open device (handles: clones share the device).
#[derive(Clone)]
pub struct Gpu {
    pub adapter: wgpu::Adapter,
    pub info: wgpu::AdapterInfo,
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    /// The limits the device was created with (those of the adapter that matter here).
    pub limits: wgpu::Limits,
    pub faults: Arc<Faults>,
}

/// The limits to ask for: WebGPU's downlevel defaults raised to the adapter's values for buffer
/// sizes, storage buffers per stage and workgroup counts.
pub fn required_limits(adapter: &wgpu::Limits) -> wgpu::Limits {
    let mut l = wgpu::Limits::downlevel_defaults();
    l.max_storage_buffer_binding_size = adapter.max_storage_buffer_binding_size;
    l.max_buffer_size = adapter.max_buffer_size;
    l.max_compute_workgroups_per_dimension = adapter.max_compute_workgroups_per_dimension;
    l.max_storage_buffers_per_shader_stage = adapter.max_storage_buffers_per_shader_stage.min(16);
    l.max_bindings_per_bind_group = adapter.max_bindings_per_bind_group.min(1000);
    l
}

/// Opens a device on the adapter that `request` asks for.
pub fn open(request: &AdapterRequest) -> Result<Gpu, BackendError> {
    let instance = instance();
    let adapter = select_adapter(&instance, request)?;
    let info = adapter.get_info();
    let limits = required_limits(&adapter.limits());
    if limits.max_storage_buffers_per_shader_stage < 8 {
        return Err(BackendError::NoAdapter(format!(
            ": {} offers {} storage buffers per stage, 8 are needed",
            describe(&info),
            limits.max_storage_buffers_per_shader_stage
        )));
    }
    let desc = wgpu::DeviceDescriptor {
        label: Some("auvmc"),
        required_limits: limits.clone(),
        ..Default::default()
    };
    let (device, queue) = pollster::block_on(adapter.request_device(&desc))
        .map_err(|e| BackendError::Gpu(format!("{}: {e}", describe(&info))))?;
    let faults = Arc::new(Faults::default());
    let f = faults.clone();
    device.set_device_lost_callback(move |reason, msg| {
        *f.lost.lock().unwrap() = Some(format!("{reason:?}: {msg}"));
    });
    let f = faults.clone();
    device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
        f.uncaptured.lock().unwrap().push(e.to_string());
    }));
    Ok(Gpu {
        adapter,
        info,
        device,
        queue,
        limits,
        faults,
    })
}
