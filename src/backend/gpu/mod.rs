//! The GPU path: WGSL compute shaders (`shaders/`) integrate every instance of a batch in lockstep,
//! one invocation per (sample, controller) instance, in `f32`.
//!
//! The host packs the same `Setup`/`Instance` values the CPU path integrates (drawn by the same
//! sampler upstream) into the `#[repr(C)]` structs of [`layout`], uploads them once per batch, and
//! dispatches `step_chunk` repeatedly: each dispatch advances every running instance by a chunk of
//! steps (adapted so that one dispatch stays well under a watchdog's limit), the state stays on the
//! device, and an instance that ends stops itself. A study with a sampled controller
//! (`Schedule::sampled`) runs `step_chunk_sampled`, the twin of `sim::sampled`, instead. Only the outcomes (and requested traces) come
//! back, through one readback helper. The outcome is made by the CPU's own
//! `Accumulator::finish`, so both paths mean the same by every field.
//!
//! Each chunk first copies the states and outcomes aside. A driver may cut the loops of a long
//! invocation (llvmpipe, the software driver CI runs on, ends every loop once an invocation has
//! iterated 65535 times in all, silently): `step_chunk` detects that, and the chunk is rerun from
//! the copy with half the steps, the learnt cap kept for later chunks. Results do not depend on
//! how a run is cut into chunks or batches (tested bit for bit).

pub mod device;
pub mod layout;
pub mod shader;

use self::device::{AdapterRequest, Gpu};
use self::layout::{
    trace_row, ControlGpu, InstanceGpu, OutcomeGpu, SetupGpu, StateGpu, LAW_LOS_PID, LAW_PATTERN,
    TRACE_ROW,
};
use self::shader::PlantBuild;
use crate::backend::cpu::{CpuBackend, Precision};
use crate::backend::{Backend, BackendError, BatchResult, Group, TraceRequest};
use crate::sim::{Instance, Setup};
use std::ops::Range;
use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::{Arc, Mutex, OnceLock};
use std::time::{Duration, Instant};
use wgpu::util::DeviceExt;

/// Environment variable fixing the steps per `step_chunk` dispatch (default: adaptive).
pub const STEPS_PER_DISPATCH_ENV: &str = "AUVMC_GPU_STEPS_PER_DISPATCH";
/// Environment variable capping the instances per batch.
pub const BATCH_ENV: &str = "AUVMC_GPU_BATCH";

/// The most steps one dispatch may take, whatever the measured speed.
pub const MAX_STEPS_PER_DISPATCH: u32 = 1000;
/// Steps of the first dispatch of a batch; later ones adapt to [`DispatchConfig::target`].
pub const FIRST_STEPS_PER_DISPATCH: u32 = 16;
/// Device memory one batch may take by default (instances, states, outcomes and their copies;
/// traces apart).
pub const BATCH_MEMORY_BYTES: u64 = 256 << 20;

/// The modules besides the one built at start (the pattern law without lift), as the law family
/// and the plant of `shader::source_for`, in the order of `GpuBackend::variants`.
const VARIANTS: [(u32, PlantBuild); 5] = [
    (LAW_PATTERN, PlantBuild::Lift),
    (LAW_LOS_PID, PlantBuild::Linear),
    (LAW_LOS_PID, PlantBuild::Lift),
    (LAW_PATTERN, PlantBuild::SixDof),
    (LAW_LOS_PID, PlantBuild::SixDof),
];

/// How a batch is cut into dispatches.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DispatchConfig {
    /// Wall time aimed at per dispatch: far under the ~2 s watchdog of desktop drivers.
    pub target: Duration,
    /// Fixed steps per dispatch instead of the adaptive choice (a chunk whose loops the driver
    /// cuts is still rerun in halves).
    pub fixed_steps: Option<u32>,
    /// Most instances per batch (after the device limits).
    pub max_batch: Option<usize>,
}

impl Default for DispatchConfig {
    fn default() -> Self {
        DispatchConfig {
            target: Duration::from_millis(200),
            fixed_steps: None,
            max_batch: None,
        }
    }
}

impl DispatchConfig {
    /// The defaults, overridden by [`STEPS_PER_DISPATCH_ENV`] and [`BATCH_ENV`].
    pub fn from_env() -> Self {
        let num = |k: &str| {
            std::env::var(k)
                .ok()
                .and_then(|v| v.trim().parse::<u64>().ok())
                .filter(|&v| v > 0)
        };
        DispatchConfig {
            fixed_steps: num(STEPS_PER_DISPATCH_ENV)
                .map(|v| v.min(MAX_STEPS_PER_DISPATCH as u64) as u32),
            max_batch: num(BATCH_ENV).map(|v| v as usize),
            ..Default::default()
        }
    }
}

struct Probe {
    layout: wgpu::BindGroupLayout,
    rng: wgpu::ComputePipeline,
    math: wgpu::ComputePipeline,
}

/// One setup's part of a batch ([`GpuBackend::run_batch`]): its packed setup, its instances
/// and their trace requests, and where they start in the caller's list.
struct Part<'a> {
    setup: SetupGpu,
    instances: &'a [Instance<f64>],
    trace_of: &'a [Option<u32>],
    offset: usize,
}

/// What decides the module and the loop a setup runs: setups with the same key can share a
/// batch. A law file's module is its law and the parameters it draws (`LawRef::drawn`).
#[derive(Debug, Clone, Copy, PartialEq)]
struct ModuleKey {
    family: u32,
    file: Option<(*const crate::law::Compiled, [u8; crate::law::MAX_PARAMS])>,
    plant: PlantBuild,
    sampled: bool,
}

impl ModuleKey {
    /// The key of `setup` (packed as `packed`) with `instances`.
    fn of(setup: &Setup<f64>, packed: &SetupGpu, instances: &[Instance<f64>]) -> Self {
        ModuleKey {
            family: shader::family(packed.law),
            file: match setup.controller.law {
                crate::control::Law::File(l) => Some((l.compiled as *const _, l.drawn)),
                _ => None,
            },
            plant: PlantBuild::of(
                packed.six_dof_plant != 0,
                instances.iter().any(|i| i.vehicle.has_lift()),
            ),
            sampled: packed.sample_steps > 0,
        }
    }
}

/// What a law file's module is built from (`shader::source_for_file`): the checked law, the
/// parameters it draws, the plant's lift terms, where it reads the other parameters and, where
/// they are constants of the module, their values (bit for bit).
#[derive(Debug, Clone)]
struct LawModule {
    /// Interned: one per law text, compared by address.
    law: &'static crate::law::Compiled,
    drawn: [u8; crate::law::MAX_PARAMS],
    plant: PlantBuild,
    params: shader::Params,
    baked: Vec<u64>,
}

impl PartialEq for LawModule {
    fn eq(&self, o: &Self) -> bool {
        std::ptr::eq(self.law, o.law)
            && self.drawn == o.drawn
            && self.plant == o.plant
            && self.params == o.params
            && self.baked == o.baked
    }
}

impl LawModule {
    fn of(law: &crate::law::LawRef, plant: PlantBuild, params: shader::Params) -> Self {
        LawModule {
            law: law.compiled,
            drawn: law.drawn,
            plant,
            params,
            baked: match params {
                shader::Params::Baked => law.params.iter().map(|p| p.to_bits()).collect(),
                shader::Params::FromSetup => Vec::new(),
            },
        }
    }
}

/// The wgpu backend.
pub struct GpuBackend {
    gpu: Gpu,
    layout: wgpu::BindGroupLayout,
    init: wgpu::ComputePipeline,
    /// `step_chunk`: the continuous controller (the ideal loop, with saturation and current).
    step: wgpu::ComputePipeline,
    /// `step_chunk_sampled`: a sampled controller (`Schedule::sampled`).
    step_sampled: wgpu::ComputePipeline,
    /// `init`, `step_chunk`, `step_chunk_sampled` of the other modules (`shader::source_for`),
    /// each compiled when a batch first needs it: [`VARIANTS`] in order.
    variants: [OnceLock<Result<[wgpu::ComputePipeline; 3], String>>; 5],
    probe: OnceLock<Result<Probe, String>>,
    /// `init`, `step_chunk`, `step_chunk_sampled` of each law-file module built so far
    /// (`shader::source_for_file`), by what it is built from.
    #[allow(clippy::type_complexity)]
    law_kernels: Mutex<Vec<(LawModule, Arc<[wgpu::ComputePipeline; 3]>)>>,
    config: DispatchConfig,
    /// An edit of every simulator module's source ([`GpuBackend::with_source_patch`]; `None`:
    /// the shaders as they are).
    patch: Option<fn(String) -> String>,
    /// Most steps per dispatch that the driver runs without cutting loops (learnt, only shrinks).
    loop_cap: AtomicU32,
    /// One batch at a time (error scopes are per thread; the queue is shared).
    lock: Mutex<()>,
}

fn storage_entry(binding: u32, read_only: bool) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Storage { read_only },
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    }
}

/// A WGSL module, its one bind group layout and a compute pipeline per entry point: the set-up
/// shared by the simulator and the probe kernels.
fn compute_kernels<const N: usize>(
    d: &wgpu::Device,
    checks: wgpu::ShaderRuntimeChecks,
    label: &str,
    source: String,
    entries: &[wgpu::BindGroupLayoutEntry],
    entry_points: [&str; N],
) -> (wgpu::BindGroupLayout, [wgpu::ComputePipeline; N]) {
    let layout = d.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some(label),
        entries,
    });
    let pipelines = module_pipelines(d, checks, label, source, &layout, entry_points);
    (layout, pipelines)
}

/// A WGSL module's compute pipelines, one per entry point, on the bind group layout `layout`.
fn module_pipelines<const N: usize>(
    d: &wgpu::Device,
    checks: wgpu::ShaderRuntimeChecks,
    label: &str,
    source: String,
    layout: &wgpu::BindGroupLayout,
    entry_points: [&str; N],
) -> [wgpu::ComputePipeline; N] {
    // SAFETY: `create_shader_module_trusted` trusts the module with what the checks it leaves out
    // would have caught; `shader::runtime_checks` leaves out at most loop bounding, and every loop
    // of the project's own shaders ends by construction (see `shader::RUNTIME_CHECKS`).
    let module = unsafe {
        d.create_shader_module_trusted(
            wgpu::ShaderModuleDescriptor {
                label: Some(label),
                source: wgpu::ShaderSource::Wgsl(source.into()),
            },
            checks,
        )
    };
    let pl = d.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some(label),
        bind_group_layouts: &[Some(layout)],
        immediate_size: 0,
    });
    entry_points.map(|entry| {
        d.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some(entry),
            layout: Some(&pl),
            module: &module,
            entry_point: Some(entry),
            compilation_options: Default::default(),
            cache: None,
        })
    })
}

fn scope_error(e: Option<wgpu::Error>) -> Result<(), BackendError> {
    match e {
        None => Ok(()),
        Some(wgpu::Error::OutOfMemory { .. }) => {
            Err(BackendError::OutOfMemory("device allocation failed".into()))
        }
        Some(e) => Err(BackendError::Gpu(e.to_string())),
    }
}

/// Runs `f` inside out-of-memory and validation error scopes and maps what they catch.
fn scoped<R>(
    device: &wgpu::Device,
    f: impl FnOnce() -> Result<R, BackendError>,
) -> Result<R, BackendError> {
    let oom = device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
    let val = device.push_error_scope(wgpu::ErrorFilter::Validation);
    let r = f();
    let v = pollster::block_on(val.pop());
    let o = pollster::block_on(oom.pop());
    scope_error(o)?;
    scope_error(v)?;
    r
}

/// Rows a trace of `steps` steps with a row every `every` needs: the multiples of `every`, the
/// last step point and an early stop point.
pub fn trace_rows(steps: u32, every: u32) -> u32 {
    steps / every.max(1) + 3
}

impl GpuBackend {
    /// The backend on the adapter of [`AdapterRequest::from_env`] (any adapter, software
    /// included; [`device::ADAPTER_ENV`] picks one by name). [`BackendError::NoAdapter`] when
    /// there is none.
    pub fn new() -> Result<GpuBackend, BackendError> {
        Self::with_request(&AdapterRequest::from_env(), DispatchConfig::from_env())
    }

    /// The backend on the adapter `request` asks for.
    pub fn with_request(
        request: &AdapterRequest,
        config: DispatchConfig,
    ) -> Result<GpuBackend, BackendError> {
        let gpu = device::open(request)?;
        let d = &gpu.device;
        let (layout, init, step, step_sampled) = scoped(d, || {
            let (layout, [init, step, step_sampled]) = compute_kernels(
                d,
                shader::runtime_checks(gpu.info.device_type),
                "auvmc sim",
                shader::source(),
                &[
                    storage_entry(0, true),
                    storage_entry(1, true),
                    storage_entry(2, false),
                    storage_entry(3, false),
                    storage_entry(4, false),
                    storage_entry(5, false),
                ],
                ["init", "step_chunk", "step_chunk_sampled"],
            );
            Ok((layout, init, step, step_sampled))
        })?;
        gpu.faults.check()?;
        Ok(GpuBackend {
            gpu,
            layout,
            init,
            step,
            step_sampled,
            variants: Default::default(),
            probe: OnceLock::new(),
            law_kernels: Mutex::new(Vec::new()),
            config,
            patch: None,
            loop_cap: AtomicU32::new(MAX_STEPS_PER_DISPATCH),
            lock: Mutex::new(()),
        })
    }

    /// The same device with every simulator module built from `patch` of its source: a backend
    /// whose shaders are broken on purpose, for the tests that `auvmc verify` catches a defect.
    pub fn with_source_patch(
        &self,
        patch: fn(String) -> String,
    ) -> Result<GpuBackend, BackendError> {
        let d = &self.gpu.device;
        let [init, step, step_sampled] = scoped(d, || {
            Ok(module_pipelines(
                d,
                shader::runtime_checks(self.gpu.info.device_type),
                "auvmc sim (patched)",
                patch(shader::source()),
                &self.layout,
                ["init", "step_chunk", "step_chunk_sampled"],
            ))
        })?;
        Ok(GpuBackend {
            init,
            step,
            step_sampled,
            patch: Some(patch),
            ..self.with_dispatch(self.config)
        })
    }

    /// The same device and pipelines with another dispatch configuration (and a fresh loop cap).
    pub fn with_dispatch(&self, config: DispatchConfig) -> GpuBackend {
        GpuBackend {
            gpu: self.gpu.clone(),
            layout: self.layout.clone(),
            init: self.init.clone(),
            step: self.step.clone(),
            step_sampled: self.step_sampled.clone(),
            variants: Default::default(),
            probe: OnceLock::new(),
            law_kernels: Mutex::new(Vec::new()),
            config,
            patch: self.patch,
            loop_cap: AtomicU32::new(MAX_STEPS_PER_DISPATCH),
            lock: Mutex::new(()),
        }
    }

    /// The adapter in use.
    pub fn adapter_info(&self) -> &wgpu::AdapterInfo {
        &self.gpu.info
    }

    /// Whether the adapter is a software rasteriser (lavapipe/llvmpipe, WARP, SwiftShader).
    pub fn is_software(&self) -> bool {
        self.gpu.info.device_type == wgpu::DeviceType::Cpu
    }

    /// The most steps per dispatch that the driver has run without cutting loops so far (starts
    /// at [`MAX_STEPS_PER_DISPATCH`]; llvmpipe settles at a few hundred).
    pub fn steps_per_dispatch_cap(&self) -> u32 {
        self.loop_cap.load(Ordering::Relaxed)
    }

    /// The device limits in use.
    pub fn limits(&self) -> &wgpu::Limits {
        &self.gpu.limits
    }

    /// The most instances one batch takes: the storage-binding and buffer-size limits, the
    /// dispatch-size limit and the memory budget (or [`DispatchConfig::max_batch`]).
    pub fn max_batch(&self) -> usize {
        let l = &self.gpu.limits;
        let (inst, state, outcome) = (
            std::mem::size_of::<InstanceGpu>() as u64,
            std::mem::size_of::<StateGpu>() as u64,
            std::mem::size_of::<OutcomeGpu>() as u64,
        );
        let largest = inst.max(state).max(outcome);
        // Instances; states and their per-chunk copy; outcomes, their copy and the readback.
        let total = inst + 2 * state + 3 * outcome;
        let by_binding = l.max_storage_buffer_binding_size.min(l.max_buffer_size) / largest;
        let by_dispatch =
            l.max_compute_workgroups_per_dimension as u64 * shader::WORKGROUP_SIZE as u64;
        let by_memory = BATCH_MEMORY_BYTES / total;
        let n = by_binding.min(by_dispatch).min(by_memory).max(1) as usize;
        self.config.max_batch.map_or(n, |m| m.min(n).max(1))
    }

    /// Cuts `n` instances into batches that fit [`GpuBackend::max_batch`] and whose trace buffer
    /// fits the binding limit.
    fn plan(
        &self,
        n: usize,
        steps: u32,
        trace_of: &[Option<u32>],
    ) -> Result<Vec<Range<usize>>, BackendError> {
        let max_batch = self.max_batch();
        let limit = self
            .gpu
            .limits
            .max_storage_buffer_binding_size
            .min(self.gpu.limits.max_buffer_size);
        let row_bytes = (TRACE_ROW * 4) as u64;
        let mut out = Vec::new();
        let mut start = 0;
        while start < n {
            let (mut end, mut slots, mut cap) = (start, 0u64, 0u64);
            while end < n && end - start < max_batch {
                let (s, c) = match trace_of[end] {
                    Some(every) => (slots + 1, cap.max(trace_rows(steps, every) as u64)),
                    None => (slots, cap),
                };
                if s * c * row_bytes > limit {
                    if end == start {
                        return Err(BackendError::OutOfMemory(format!(
                            "one trace of {c} rows ({} bytes) exceeds the storage binding limit of {limit} bytes: record it less often",
                            c * row_bytes
                        )));
                    }
                    break;
                }
                (slots, cap) = (s, c);
                end += 1;
            }
            out.push(start..end);
            start = end;
        }
        Ok(out)
    }

    /// Copies `size` bytes of `src` to a mappable buffer after the commands of `encoder`, submits,
    /// waits and returns the bytes: the one readback path (outcomes, traces, the control word).
    fn submit_and_read(
        &self,
        mut encoder: wgpu::CommandEncoder,
        src: &wgpu::Buffer,
        size: u64,
    ) -> Result<Vec<u8>, BackendError> {
        let d = &self.gpu.device;
        let staging = d.create_buffer(&wgpu::BufferDescriptor {
            label: Some("auvmc readback"),
            size,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        encoder.copy_buffer_to_buffer(src, 0, &staging, 0, size);
        self.gpu.queue.submit([encoder.finish()]);
        let (tx, rx) = std::sync::mpsc::channel();
        staging.slice(..).map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        d.poll(wgpu::PollType::wait_indefinitely()).map_err(|e| {
            self.gpu
                .faults
                .check()
                .err()
                .unwrap_or_else(|| BackendError::DeviceLost(format!("waiting for the device: {e}")))
        })?;
        self.gpu.faults.check()?;
        match rx.recv_timeout(Duration::from_secs(5)) {
            Ok(Ok(())) => {}
            Ok(Err(e)) => {
                return Err(self
                    .gpu
                    .faults
                    .check()
                    .err()
                    .unwrap_or_else(|| BackendError::Gpu(format!("readback failed: {e}"))))
            }
            Err(_) => return Err(BackendError::DeviceLost("readback never completed".into())),
        }
        let bytes = staging
            .slice(..)
            .get_mapped_range()
            .map_err(|e| BackendError::Gpu(format!("readback mapping: {e}")))?
            .to_vec();
        staging.unmap();
        Ok(bytes)
    }

    fn storage(&self, label: &str, contents: &[u8], extra: wgpu::BufferUsages) -> wgpu::Buffer {
        self.gpu
            .device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(label),
                contents,
                usage: wgpu::BufferUsages::STORAGE | extra,
            })
    }

    /// Integrates one batch: `parts`, each a setup with its instances, in one dispatch sequence
    /// (every part on whole workgroups of its own, see `instance_of` in `shaders/sim.wgsl`).
    /// Every part runs the same module (law family, law file, lift) and loop (sampled or not); the
    /// outcomes and traces of each part go to its entry of `out`.
    fn run_batch(
        &self,
        parts: &[Part<'_>],
        file: Option<(crate::law::LawRef, shader::Params)>,
        out: &mut [BatchResult],
    ) -> Result<(), BackendError> {
        let d = &self.gpu.device;
        let q = &self.gpu.queue;
        let n: usize = parts.iter().map(|p| p.instances.len()).sum();
        let plant = PlantBuild::of(
            parts[0].setup.six_dof_plant != 0,
            parts
                .iter()
                .any(|p| p.instances.iter().any(|i| i.vehicle.has_lift())),
        );
        let file_kernels = match &file {
            Some((l, p)) => Some(self.file_kernels(l, plant, *p)?),
            None => None,
        };
        let kernels = match &file_kernels {
            Some(k) => [&k[0], &k[1], &k[2]],
            None => self.kernels(parts[0].setup.law, plant)?,
        };
        let mut slots = Vec::new();
        let mut packed: Vec<InstanceGpu> = Vec::with_capacity(n);
        for (pi, part) in parts.iter().enumerate() {
            for (i, (inst, tr)) in part.instances.iter().zip(part.trace_of).enumerate() {
                let mut g = InstanceGpu::from_instance(inst);
                if let Some(every) = tr {
                    g.trace_slot = slots.len() as u32;
                    g.trace_every = (*every).max(1);
                    slots.push((pi, i, packed.len()));
                }
                packed.push(g);
            }
        }
        let widest = parts.iter().map(|p| p.instances.len()).max().unwrap_or(1);
        let groups_per_setup = (widest as u32).div_ceil(shader::WORKGROUP_SIZE).max(1);
        let trace_cap = parts
            .iter()
            .flat_map(|p| {
                p.trace_of
                    .iter()
                    .flatten()
                    .map(|&e| trace_rows(p.setup.steps, e))
            })
            .max()
            .unwrap_or(1);
        let mut first = 0u32;
        let setups: Vec<SetupGpu> = parts
            .iter()
            .map(|p| {
                let mut s = p.setup;
                s.n_instances = p.instances.len() as u32;
                s.first_instance = first;
                s.groups_per_setup = groups_per_setup;
                s.trace_cap = trace_cap;
                s.chunk_steps = 0;
                first += s.n_instances;
                s
            })
            .collect();
        let sampled = setups[0].sample_steps > 0;
        debug_assert!(setups.iter().all(|s| (s.sample_steps > 0) == sampled));
        let steps_max = setups.iter().map(|s| s.steps).max().unwrap_or(0);
        let trace_len = (slots.len().max(1) * trace_cap as usize * TRACE_ROW) as u64 * 4;
        let copy = wgpu::BufferUsages::COPY_SRC;
        let groups = groups_per_setup * parts.len() as u32;
        let (setup_buf, outcomes, traces, control) = scoped(d, || {
            let setup_buf = self.storage(
                "auvmc setups",
                bytemuck::cast_slice(&setups),
                wgpu::BufferUsages::COPY_DST,
            );
            let inst_buf = self.storage(
                "auvmc instances",
                bytemuck::cast_slice(&packed),
                wgpu::BufferUsages::empty(),
            );
            let mk = |label: &str, size: u64, usage: wgpu::BufferUsages| {
                d.create_buffer(&wgpu::BufferDescriptor {
                    label: Some(label),
                    size,
                    usage: wgpu::BufferUsages::STORAGE | usage,
                    mapped_at_creation: false,
                })
            };
            let states = mk(
                "auvmc states",
                (n * std::mem::size_of::<StateGpu>()) as u64,
                copy | wgpu::BufferUsages::COPY_DST,
            );
            let outcomes = mk(
                "auvmc outcomes",
                (n * std::mem::size_of::<OutcomeGpu>()) as u64,
                copy | wgpu::BufferUsages::COPY_DST,
            );
            let traces = mk("auvmc traces", trace_len, copy);
            let control = mk(
                "auvmc control",
                std::mem::size_of::<ControlGpu>() as u64,
                copy | wgpu::BufferUsages::COPY_DST,
            );
            let bind = d.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("auvmc batch"),
                layout: &self.layout,
                entries: &[&setup_buf, &inst_buf, &states, &outcomes, &traces, &control]
                    .iter()
                    .enumerate()
                    .map(|(i, b)| wgpu::BindGroupEntry {
                        binding: i as u32,
                        resource: b.as_entire_binding(),
                    })
                    .collect::<Vec<_>>(),
            });
            let mut enc = d.create_command_encoder(&Default::default());
            {
                let mut pass = enc.begin_compute_pass(&Default::default());
                pass.set_pipeline(kernels[0]);
                pass.set_bind_group(0, &bind, &[]);
                pass.dispatch_workgroups(groups, 1, 1);
            }
            q.submit([enc.finish()]);
            Ok((setup_buf, outcomes, traces, (control, bind, states)))
        })?;
        let (control, bind, states) = control;
        let offset = parts[0].offset;

        // Step chunks until every instance has stopped (at most steps + 1 step points each). Each
        // chunk first copies states and outcomes aside, so that a chunk whose loops the driver cut
        // (see `step_chunk`) is rerun, shorter, from where it began.
        let (state_bytes, outcome_bytes) = (
            (n * std::mem::size_of::<StateGpu>()) as u64,
            (n * std::mem::size_of::<OutcomeGpu>()) as u64,
        );
        let (states_copy, outcomes_copy) = scoped(d, || {
            let mk = |label: &str, size: u64| {
                d.create_buffer(&wgpu::BufferDescriptor {
                    label: Some(label),
                    size,
                    usage: wgpu::BufferUsages::COPY_SRC | wgpu::BufferUsages::COPY_DST,
                    mapped_at_creation: false,
                })
            };
            Ok((
                mk("auvmc states copy", state_bytes),
                mk("auvmc outcomes copy", outcome_bytes),
            ))
        })?;
        let chunk_offset = std::mem::offset_of!(SetupGpu, chunk_steps) as u64;
        let total = steps_max as u64 + 1;
        let mut done = 0u64;
        let mut chunk = self.config.fixed_steps.unwrap_or(FIRST_STEPS_PER_DISPATCH);
        let mut retry: Option<u32> = None;
        loop {
            // Adaptive chunks stay under the learnt cap; a fixed chunk is only shortened for the
            // retry of a cut one.
            let cap = if self.config.fixed_steps.is_some() {
                retry.unwrap_or(u32::MAX)
            } else {
                self.loop_cap.load(Ordering::Relaxed).max(1)
            };
            let steps = (chunk.min(cap) as u64).min(total - done).max(1) as u32;
            // Only each setup's `chunk_steps` changes between chunks.
            let size = std::mem::size_of::<SetupGpu>() as u64;
            for k in 0..setups.len() as u64 {
                q.write_buffer(
                    &setup_buf,
                    k * size + chunk_offset,
                    bytemuck::bytes_of(&steps),
                );
            }
            let mut enc = d.create_command_encoder(&Default::default());
            enc.copy_buffer_to_buffer(&states, 0, &states_copy, 0, state_bytes);
            enc.copy_buffer_to_buffer(&outcomes, 0, &outcomes_copy, 0, outcome_bytes);
            enc.clear_buffer(&control, 0, None);
            {
                let mut pass = enc.begin_compute_pass(&Default::default());
                pass.set_pipeline(if sampled { kernels[2] } else { kernels[1] });
                pass.set_bind_group(0, &bind, &[]);
                pass.dispatch_workgroups(groups, 1, 1);
            }
            let t0 = Instant::now();
            let words = scoped(d, || {
                self.submit_and_read(enc, &control, std::mem::size_of::<ControlGpu>() as u64)
            })?;
            let wall = t0.elapsed();
            let ctl: ControlGpu = bytemuck::pod_read_unaligned(&words);
            if ctl.truncated > 0 {
                if steps == 1 {
                    return Err(BackendError::Gpu(format!(
                        "the driver cuts the loops of a single step ({} invocations)",
                        ctl.truncated
                    )));
                }
                let mut enc = d.create_command_encoder(&Default::default());
                enc.copy_buffer_to_buffer(&states_copy, 0, &states, 0, state_bytes);
                enc.copy_buffer_to_buffer(&outcomes_copy, 0, &outcomes, 0, outcome_bytes);
                q.submit([enc.finish()]);
                self.loop_cap.fetch_min(steps / 2, Ordering::Relaxed);
                retry = Some(steps / 2);
                if self.config.fixed_steps.is_none() {
                    chunk = steps / 2;
                }
                continue;
            }
            retry = None;
            done += steps as u64;
            if ctl.running == 0 {
                break;
            }
            if done >= total {
                // Cannot happen (every run stops at step `steps`): say where they are.
                let bytes = self.submit_and_read(
                    d.create_command_encoder(&Default::default()),
                    &states,
                    state_bytes,
                )?;
                let st: Vec<StateGpu> = bytemuck::pod_collect_to_vec(&bytes);
                let ks: Vec<String> = st
                    .iter()
                    .enumerate()
                    .filter(|(_, s)| s.k < steps_max)
                    .take(5)
                    .map(|(i, s)| format!("#{} at step {}", offset + i, s.k))
                    .collect();
                return Err(BackendError::Gpu(format!(
                    "{} instances still running after {done} step points ({})",
                    ctl.running,
                    ks.join(", ")
                )));
            }
            if self.config.fixed_steps.is_none() {
                let per_step = wall.as_secs_f64() / steps as f64;
                let want = (self.config.target.as_secs_f64() / per_step.max(1e-9)) as u64;
                chunk = want.clamp(1, (chunk as u64 * 4).min(MAX_STEPS_PER_DISPATCH as u64)) as u32;
            }
        }

        let bytes = self.submit_and_read(
            d.create_command_encoder(&Default::default()),
            &outcomes,
            outcome_bytes,
        )?;
        let raw: Vec<OutcomeGpu> = bytemuck::pod_collect_to_vec(&bytes);
        for (pi, part) in parts.iter().enumerate() {
            let base = setups[pi].first_instance as usize;
            for (i, o) in raw[base..base + part.instances.len()].iter().enumerate() {
                let outcome = o
                    .to_outcome(&setups[pi])
                    .map_err(|e| BackendError::Gpu(format!("instance {}: {e}", part.offset + i)))?;
                out[pi].outcomes.push(outcome);
            }
        }
        if !slots.is_empty() {
            let bytes = self.submit_and_read(
                d.create_command_encoder(&Default::default()),
                &traces,
                trace_len,
            )?;
            let floats: Vec<f32> = bytemuck::pod_collect_to_vec(&bytes);
            let cap = trace_cap as usize;
            for (slot, &(pi, i, g)) in slots.iter().enumerate() {
                let rows = raw[g].trace_len as usize;
                let base = slot * cap * TRACE_ROW;
                let mut trace: Vec<_> = (0..rows.min(cap))
                    .map(|r| trace_row(&floats[base + r * TRACE_ROW..base + (r + 1) * TRACE_ROW]))
                    .collect();
                if let Ok(o) = raw[g].to_outcome(&setups[pi]) {
                    crate::sim::finish_trace(&o, &mut trace);
                }
                out[pi].traces.push((parts[pi].offset + i, trace));
            }
        }
        Ok(())
    }

    /// `init`, `step_chunk`, `step_chunk_sampled` for a setup of law `law` (`SetupGpu::law`) whose
    /// plant has the lift terms or not (`lift`): the module of the law's family
    /// ([`shader::family`]), built at its first use.
    fn kernels(
        &self,
        law: u32,
        plant: PlantBuild,
    ) -> Result<[&wgpu::ComputePipeline; 3], BackendError> {
        let law = shader::family(law);
        let Some(v) = VARIANTS.iter().position(|&b| b == (law, plant)) else {
            return Ok([&self.init, &self.step, &self.step_sampled]);
        };
        let d = &self.gpu.device;
        let k = self.variants[v].get_or_init(|| {
            scoped(d, || {
                Ok(module_pipelines(
                    d,
                    shader::runtime_checks(self.gpu.info.device_type),
                    &format!("auvmc sim law {law} plant {plant:?}"),
                    self.patch.map_or_else(
                        || shader::source_for(law, plant),
                        |p| p(shader::source_for(law, plant)),
                    ),
                    &self.layout,
                    ["init", "step_chunk", "step_chunk_sampled"],
                ))
            })
            .map_err(|e| e.to_string())
        });
        match k {
            Ok([i, s, ss]) => Ok([i, s, ss]),
            Err(e) => Err(BackendError::Gpu(e.clone())),
        }
    }

    /// The kernels of a law-file controller's module (its law, which parameters it draws per
    /// instance and where it reads the others: `params`), built at its first use.
    fn file_kernels(
        &self,
        law: &crate::law::LawRef,
        plant: PlantBuild,
        params: shader::Params,
    ) -> Result<Arc<[wgpu::ComputePipeline; 3]>, BackendError> {
        let key = LawModule::of(law, plant, params);
        let mut cache = self.law_kernels.lock().unwrap_or_else(|e| e.into_inner());
        if let Some((_, k)) = cache.iter().find(|(m, _)| *m == key) {
            return Ok(k.clone());
        }
        let src = shader::source_for_file(law, plant, params);
        let d = &self.gpu.device;
        let k = scoped(d, || {
            Ok(module_pipelines(
                d,
                shader::runtime_checks(self.gpu.info.device_type),
                &format!("auvmc sim law file {} plant {plant:?}", law.compiled.file),
                src.clone(),
                &self.layout,
                ["init", "step_chunk", "step_chunk_sampled"],
            ))
        })?;
        let k = Arc::new(k);
        cache.push((key, k.clone()));
        Ok(k)
    }

    fn probe(&self) -> Result<&Probe, BackendError> {
        let d = &self.gpu.device;
        let p = self.probe.get_or_init(|| {
            scoped(d, || {
                let (layout, [rng, math]) = compute_kernels(
                    d,
                    shader::runtime_checks(self.gpu.info.device_type),
                    "auvmc probe",
                    shader::probe_source(),
                    &[storage_entry(6, true), storage_entry(7, false)],
                    ["probe_rng", "probe_math"],
                );
                Ok(Probe { rng, math, layout })
            })
            .map_err(|e| e.to_string())
        });
        p.as_ref().map_err(|e| BackendError::Gpu(e.clone()))
    }

    fn run_probe(&self, rng: bool, input: &[[u32; 4]]) -> Result<Vec<[u32; 4]>, BackendError> {
        let _guard = self.lock.lock().unwrap_or_else(|e| e.into_inner());
        if input.is_empty() {
            return Ok(Vec::new());
        }
        let p = self.probe()?;
        let bytes = self.one_pass(
            "auvmc probe",
            &p.layout,
            if rng { &p.rng } else { &p.math },
            bytemuck::cast_slice(input),
            (input.len() * 16) as u64,
            input.len() as u32,
        )?;
        Ok(bytemuck::pod_collect_to_vec(&bytes))
    }

    /// One dispatch of a self-test kernel (`pipeline` of `layout`, binding 6 its input, 7 its
    /// output of `out_size` bytes) over `threads` threads, and the output read back.
    fn one_pass(
        &self,
        label: &str,
        layout: &wgpu::BindGroupLayout,
        pipeline: &wgpu::ComputePipeline,
        input: &[u8],
        out_size: u64,
        threads: u32,
    ) -> Result<Vec<u8>, BackendError> {
        let d = &self.gpu.device;
        let (enc, out) = scoped(d, || {
            let inp = self.storage(&format!("{label} in"), input, wgpu::BufferUsages::empty());
            let out = d.create_buffer(&wgpu::BufferDescriptor {
                label: Some(&format!("{label} out")),
                size: out_size,
                usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
                mapped_at_creation: false,
            });
            let bind = d.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some(label),
                layout,
                entries: &[
                    wgpu::BindGroupEntry {
                        binding: 6,
                        resource: inp.as_entire_binding(),
                    },
                    wgpu::BindGroupEntry {
                        binding: 7,
                        resource: out.as_entire_binding(),
                    },
                ],
            });
            let mut enc = d.create_command_encoder(&Default::default());
            {
                let mut pass = enc.begin_compute_pass(&Default::default());
                pass.set_pipeline(pipeline);
                pass.set_bind_group(0, &bind, &[]);
                pass.dispatch_workgroups(threads.div_ceil(shader::WORKGROUP_SIZE), 1, 1);
            }
            Ok((enc, out))
        })?;
        self.submit_and_read(enc, &out, out_size)
    }

    /// Self-test of the law back end: `prog` (a law's tape) compiled to WGSL
    /// ([`shader::law_probe_source`]) and evaluated on the device for each case of `cases`
    /// (`N_INPUTS + MAX_PARAMS + MAX_STATES` numbers each: inputs, parameters, states); gives the
    /// roots of every case in turn.
    pub fn probe_law(
        &self,
        prog: &crate::law::ir::Program,
        cases: &[f32],
    ) -> Result<Vec<f32>, BackendError> {
        use crate::law::{MAX_PARAMS, MAX_STATES, N_INPUTS};
        let _guard = self.lock.lock().unwrap_or_else(|e| e.into_inner());
        let stride = N_INPUTS + MAX_PARAMS + MAX_STATES;
        let n_cases = cases.len() / stride;
        let n_out = prog.roots.len().max(1);
        if n_cases == 0 {
            return Ok(Vec::new());
        }
        let bytes = self.probe_kernel(
            "auvmc law probe",
            shader::law_probe_source(prog),
            "probe_law",
            bytemuck::cast_slice(&cases[..n_cases * stride]),
            (n_cases * n_out * 4) as u64,
            n_cases as u32,
        )?;
        Ok(bytemuck::pod_collect_to_vec(&bytes))
    }

    /// Builds the one-kernel module `source` (its input at binding 6, its output at 7) and runs
    /// `entry` once over `threads` invocations: the bytes of its output (`out_size`).
    fn probe_kernel(
        &self,
        label: &str,
        source: String,
        entry: &'static str,
        input: &[u8],
        out_size: u64,
        threads: u32,
    ) -> Result<Vec<u8>, BackendError> {
        let d = &self.gpu.device;
        let (layout, [pipeline]) = scoped(d, || {
            Ok(compute_kernels(
                d,
                shader::runtime_checks(self.gpu.info.device_type),
                label,
                source,
                &[storage_entry(6, true), storage_entry(7, false)],
                [entry],
            ))
        })?;
        self.one_pass(label, &layout, &pipeline, input, out_size, threads)
    }

    /// The WGSL 6-DOF plant (`shaders/six_dof.wgsl`) at `cases` (each a state, commands and a
    /// current: [`shader::SIX_DOF_CASE`] numbers): the state derivative of each, 15 numbers.
    pub fn probe_six_dof(
        &self,
        plant: &layout::SixDofGpu,
        cases: &[f32],
    ) -> Result<Vec<f32>, BackendError> {
        let _guard = self.lock.lock().unwrap_or_else(|e| e.into_inner());
        let n_cases = cases.len() / shader::SIX_DOF_CASE;
        if n_cases == 0 {
            return Ok(Vec::new());
        }
        let mut input = bytemuck::bytes_of(plant).to_vec();
        input.extend_from_slice(bytemuck::cast_slice(
            &cases[..n_cases * shader::SIX_DOF_CASE],
        ));
        let bytes = self.probe_kernel(
            "auvmc six-dof probe",
            shader::six_dof_probe_source(),
            "probe_six_dof",
            &input,
            (n_cases * 15 * 4) as u64,
            n_cases as u32,
        )?;
        Ok(bytemuck::pod_collect_to_vec(&bytes))
    }

    /// Self-test: Threefry-2x32-20 on the device. Each input is `(key0, key1, counter0,
    /// counter1)`; each output `(word0, word1, bits of unit_open(word0), bits of normal(words))`.
    pub fn probe_rng(&self, input: &[[u32; 4]]) -> Result<Vec<[u32; 4]>, BackendError> {
        self.run_probe(true, input)
    }

    /// Self-test: scalar function `f` of `shaders/probe.wgsl` (0 sin, 1 cos, 2 tan, 3 exp, 4 ln,
    /// 5 ln_1p, 6 atan2, 7 tanh, 8 powf, 9 sqrt, 10 builtin tanh, 11 builtin pow, 12 sinc,
    /// 13 tanc, 14 neg_log1m_over) at each `(f, x, y)`.
    pub fn probe_math(&self, input: &[(u32, f32, f32)]) -> Result<Vec<f32>, BackendError> {
        let raw: Vec<[u32; 4]> = input
            .iter()
            .map(|&(f, x, y)| [f, x.to_bits(), y.to_bits(), 0])
            .collect();
        Ok(self
            .run_probe(false, &raw)?
            .iter()
            .map(|w| f32::from_bits(w[0]))
            .collect())
    }
}

impl Backend for GpuBackend {
    fn name(&self) -> &'static str {
        "gpu"
    }

    fn device(&self) -> String {
        device::describe(&self.gpu.info)
    }

    fn run(
        &self,
        setup: &Setup<f64>,
        instances: &[Instance<f64>],
        traces: &[TraceRequest],
    ) -> Result<BatchResult, BackendError> {
        let _guard = self.lock.lock().unwrap_or_else(|e| e.into_inner());
        self.gpu.faults.check()?;
        let mut out = BatchResult::default();
        if instances.is_empty() {
            return Ok(out);
        }
        let packed = SetupGpu::from_setup(setup);
        let file = match setup.controller.law {
            crate::control::Law::File(l) => Some(l),
            _ => None,
        };
        // The first request of an index counts, as on the CPU path.
        let trace_of: Vec<Option<u32>> = (0..instances.len())
            .map(|i| {
                traces
                    .iter()
                    .find(|t| t.index == i)
                    .map(|t| t.every_steps.max(1))
            })
            .collect();
        for r in self.plan(instances.len(), packed.steps, &trace_of)? {
            let part = Part {
                setup: packed,
                instances: &instances[r.clone()],
                trace_of: &trace_of[r.clone()],
                offset: r.start,
            };
            let file = file.map(|l| (l, shader::Params::Baked));
            self.run_batch(&[part], file, std::slice::from_mut(&mut out))?;
        }
        self.gpu.faults.check()?;
        Ok(out)
    }

    /// Consecutive groups that share a module ([`ModuleKey`]) run as one batch while the batch
    /// fits [`GpuBackend::max_batch`] (counting each group's workgroups whole); a group too large
    /// for a batch of its own runs as [`Backend::run`] cuts it.
    fn run_groups(&self, groups: &[Group<'_>]) -> Result<Vec<BatchResult>, BackendError> {
        let max_batch = self.max_batch();
        let wg = shader::WORKGROUP_SIZE as usize;
        let mut out: Vec<BatchResult> = groups.iter().map(|_| BatchResult::default()).collect();
        let packed: Vec<SetupGpu> = groups
            .iter()
            .map(|g| SetupGpu::from_setup(g.setup))
            .collect();
        let keys: Vec<ModuleKey> = groups
            .iter()
            .zip(&packed)
            .map(|(g, p)| ModuleKey::of(g.setup, p, g.instances))
            .collect();
        let mut start = 0;
        while start < groups.len() {
            let widest = |a: usize, b: usize| {
                groups[a..b]
                    .iter()
                    .map(|g| g.instances.len().div_ceil(wg).max(1) * wg)
                    .max()
                    .unwrap_or(wg)
            };
            let mut end = start + 1;
            while end < groups.len()
                && keys[end] == keys[start]
                && widest(start, end + 1) * (end + 1 - start) <= max_batch
            {
                end += 1;
            }
            if end == start + 1 && groups[start].instances.len() > max_batch {
                let g = groups[start];
                out[start] = self.run(g.setup, g.instances, &[])?;
                start = end;
                continue;
            }
            let _guard = self.lock.lock().unwrap_or_else(|e| e.into_inner());
            self.gpu.faults.check()?;
            let none: Vec<Option<u32>> = vec![None; widest(start, end)];
            let parts: Vec<Part<'_>> = groups[start..end]
                .iter()
                .zip(&packed[start..end])
                .filter(|(g, _)| !g.instances.is_empty())
                .map(|(g, p)| Part {
                    setup: *p,
                    instances: g.instances,
                    trace_of: &none[..g.instances.len()],
                    offset: 0,
                })
                .collect();
            // A law file's module: its values as constants when every group has the same,
            // else read from each group's setup.
            let file = match groups[start].setup.controller.law {
                crate::control::Law::File(l) => {
                    let same = groups[start..end]
                        .iter()
                        .all(|g| g.setup.controller.law == groups[start].setup.controller.law);
                    Some((
                        l,
                        if same {
                            shader::Params::Baked
                        } else {
                            shader::Params::FromSetup
                        },
                    ))
                }
                _ => None,
            };
            if !parts.is_empty() {
                let mut res: Vec<BatchResult> =
                    parts.iter().map(|_| BatchResult::default()).collect();
                self.run_batch(&parts, file, &mut res)?;
                let mut res = res.into_iter();
                for (k, g) in groups[start..end].iter().enumerate() {
                    if !g.instances.is_empty() {
                        out[start + k] = res.next().expect("one result per part");
                    }
                }
            }
            self.gpu.faults.check()?;
            start = end;
        }
        Ok(out)
    }
}

/// `--backend auto`: the GPU path on a hardware adapter (or the one [`device::ADAPTER_ENV`]
/// names), else the CPU path in `precision`. The line says which, for the user.
pub fn auto(precision: Precision) -> (Box<dyn Backend>, String) {
    auto_or(CpuBackend::new(precision))
}

/// [`auto`] with the CPU backend to fall back on (e.g. with a thread count).
pub fn auto_or(cpu: CpuBackend) -> (Box<dyn Backend>, String) {
    match GpuBackend::with_request(
        &AdapterRequest::hardware_from_env(),
        DispatchConfig::from_env(),
    ) {
        Ok(g) => {
            let line = format!("backend: gpu on {}", g.device());
            (Box::new(g), line)
        }
        Err(e) => {
            let line = format!("backend: cpu ({}), because {e}", cpu.device());
            (Box::new(cpu), line)
        }
    }
}

/// `--backend gpu`: the GPU path on any adapter (software included), or the error.
pub fn gpu() -> Result<(Box<dyn Backend>, String), BackendError> {
    let g = GpuBackend::new()?;
    let line = format!("backend: gpu on {}", g.device());
    Ok((Box::new(g), line))
}
