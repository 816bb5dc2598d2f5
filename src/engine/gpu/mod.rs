//! The WGSL engine: one invocation per instance, a chunk of samples per dispatch, batches split to
//! respect the device's limits. One context owns device, queue and pipeline; `run` does
//! write → dispatch (repeatedly) → copy → map → read.

pub mod layout;
pub mod probe;
pub mod shader;
pub mod variant;
pub mod waves;

use super::{Engine, EngineError, Job, JobResult, Progress};
use crate::model::twin::Twin;
use crate::model::{Instance, TraceRow};
use layout::{GpuDispatch, GpuParams, GpuReplayRow, GpuState, NO_TRACE, TRACE_COLS};
use std::collections::HashMap;
use std::sync::{Arc, Mutex};
use variant::{SPECIALISE_MIN_STEPS, Variant};
use wgpu::util::DeviceExt;

pub const WORKGROUP_SIZE: u32 = 64;
/// Samples each invocation advances per dispatch.
pub const DEFAULT_CHUNK_STEPS: u32 = 2000;

/// What `mrasweep devices` shows of an adapter.
pub fn describe_adapter(info: &wgpu::AdapterInfo) -> String {
    let cpu = if info.device_type == wgpu::DeviceType::Cpu { " — a CPU adapter" } else { "" };
    format!(
        "{} ({:?}, {:?}, driver {} {}){cpu}",
        info.name, info.backend, info.device_type, info.driver, info.driver_info
    )
}

fn new_instance() -> wgpu::Instance {
    wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env())
}

/// The backends to look on: `WGPU_BACKEND` when set, else the primary ones (Vulkan, Metal, DX12),
/// then GL only where those find nothing (probing GL on a headless machine prints EGL noise).
fn enumerate(inst: &wgpu::Instance) -> Vec<wgpu::Adapter> {
    if let Some(b) = wgpu::Backends::from_env() {
        return pollster::block_on(inst.enumerate_adapters(b));
    }
    let primary = pollster::block_on(inst.enumerate_adapters(wgpu::Backends::PRIMARY));
    if primary.is_empty() { pollster::block_on(inst.enumerate_adapters(wgpu::Backends::GL)) } else { primary }
}

/// Every adapter wgpu finds (respecting `WGPU_BACKEND`).
pub fn list_adapters() -> Vec<wgpu::AdapterInfo> {
    enumerate(&new_instance()).iter().map(|a| a.get_info()).collect()
}

/// The adapter to use: `WGPU_ADAPTER_NAME` (substring, case-insensitive) when set, else the most
/// capable kind (discrete > integrated > virtual > CPU).
fn pick_adapter(inst: &wgpu::Instance) -> Result<wgpu::Adapter, EngineError> {
    let adapters = enumerate(inst);
    let rank = |t: wgpu::DeviceType| match t {
        wgpu::DeviceType::DiscreteGpu => 0,
        wgpu::DeviceType::IntegratedGpu => 1,
        wgpu::DeviceType::VirtualGpu => 2,
        wgpu::DeviceType::Cpu => 3,
        wgpu::DeviceType::Other => 4,
    };
    // Vulkan before GL for the same kind: compute shaders are first-class there.
    let backend_rank = |b: wgpu::Backend| if b == wgpu::Backend::Gl { 1 } else { 0 };
    let wanted = std::env::var("WGPU_ADAPTER_NAME").ok().map(|s| s.to_lowercase());
    let mut candidates: Vec<wgpu::Adapter> = adapters
        .into_iter()
        .filter(|a| a.get_downlevel_capabilities().flags.contains(wgpu::DownlevelFlags::COMPUTE_SHADERS))
        .filter(|a| wanted.as_ref().is_none_or(|w| a.get_info().name.to_lowercase().contains(w)))
        .collect();
    candidates.sort_by_key(|a| {
        let i = a.get_info();
        (rank(i.device_type), backend_rank(i.backend))
    });
    candidates.into_iter().next().ok_or(EngineError::NoAdapter)
}

/// One batch's inputs: per-instance constants and initial states, the shared replay sequence, and
/// the trace layout (rows per traced instance, traced instances, decimation) and the pipeline.
#[derive(Clone, Copy)]
struct Batch<'a> {
    params: &'a [GpuParams],
    states: &'a [GpuState],
    replay: &'a [GpuReplayRow],
    trace_rows: u32,
    traced: u32,
    trace_every: u32,
    pipeline: &'a wgpu::ComputePipeline,
}

/// Batches dispatched in the same passes: each batch's kernel variant and job indices.
use waves::Wave;

/// Final states and trace buffer of each batch of a wave, and the wave's kernel time.
struct WaveOutput {
    batches: Vec<(Vec<GpuState>, Vec<f32>)>,
    kernel_s: Option<f64>,
}

pub struct GpuEngine {
    device: wgpu::Device,
    queue: wgpu::Queue,
    module: wgpu::ShaderModule,
    pipeline_layout: wgpu::PipelineLayout,
    /// One pipeline per kernel variant met so far (see [`variant`]).
    pipelines: HashMap<Variant, wgpu::ComputePipeline>,
    layout: wgpu::BindGroupLayout,
    info: wgpu::AdapterInfo,
    timestamps: bool,
    errors: Arc<Mutex<Vec<String>>>,
    /// Samples per dispatch.
    pub chunk_steps: u32,
    /// A group of instances sharing a kernel variant gets its own pipeline from this much work
    /// (instance-samples) on; smaller groups share the generic one (tests set 0 or `u64::MAX`).
    pub specialise_min_steps: u64,
    /// Caps the batch size below the device limits (tests use it to exercise batch splitting).
    pub max_batch_override: Option<usize>,
    /// Kernel time of the last `run`, from timestamp queries (None where the adapter has none).
    pub last_kernel_s: Option<f64>,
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

impl GpuEngine {
    pub fn new() -> Result<Self, EngineError> {
        let inst = new_instance();
        let adapter = pick_adapter(&inst)?;
        let info = adapter.get_info();
        let name = describe_adapter(&info);
        let timestamps = adapter.features().contains(wgpu::Features::TIMESTAMP_QUERY);
        let limits = adapter.limits();
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("mrasweep"),
            required_features: if timestamps { wgpu::Features::TIMESTAMP_QUERY } else { wgpu::Features::empty() },
            required_limits: limits,
            ..Default::default()
        }))
        .map_err(|e| EngineError::Device { adapter: name.clone(), message: e.to_string() })?;
        let errors = Arc::new(Mutex::new(Vec::new()));
        let sink = errors.clone();
        device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| sink.lock().unwrap().push(e.to_string())));

        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("mrasweep instance"),
            source: wgpu::ShaderSource::Wgsl(shader::shader_source().into()),
        });
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("mrasweep bindings"),
            entries: &[
                storage_entry(0, true),
                storage_entry(1, false),
                storage_entry(2, false),
                storage_entry(3, true),
                wgpu::BindGroupLayoutEntry {
                    binding: 4,
                    visibility: wgpu::ShaderStages::COMPUTE,
                    ty: wgpu::BindingType::Buffer {
                        ty: wgpu::BufferBindingType::Uniform,
                        has_dynamic_offset: false,
                        min_binding_size: None,
                    },
                    count: None,
                },
            ],
        });
        let pl = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("mrasweep pipeline layout"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(EngineError::Gpu { during: format!("shader creation on {name}"), message: e.to_string() });
        }
        Ok(Self {
            device,
            queue,
            module,
            pipeline_layout: pl,
            pipelines: HashMap::new(),
            layout,
            info,
            timestamps,
            errors,
            chunk_steps: DEFAULT_CHUNK_STEPS,
            specialise_min_steps: SPECIALISE_MIN_STEPS,
            max_batch_override: None,
            last_kernel_s: None,
        })
    }

    pub fn adapter_info(&self) -> &wgpu::AdapterInfo {
        &self.info
    }

    /// Largest batch the device's limits allow (workgroups per dimension, bytes per binding).
    pub fn max_batch(&self) -> usize {
        let l = self.device.limits();
        let per_binding = l.max_storage_buffer_binding_size as usize;
        let by_params = per_binding / std::mem::size_of::<GpuParams>();
        let by_state = per_binding / std::mem::size_of::<GpuState>();
        let by_groups = l.max_compute_workgroups_per_dimension as usize * WORKGROUP_SIZE as usize;
        let limit = by_params.min(by_state).min(by_groups).max(1);
        self.max_batch_override.map_or(limit, |m| m.min(limit))
    }

    /// Maps a MAP_READ buffer and copies its bytes out.
    fn read_buffer(&self, buf: &wgpu::Buffer, what: &str) -> Result<Vec<u8>, EngineError> {
        let err = |during: String, e: &dyn std::fmt::Display| EngineError::Gpu { during, message: e.to_string() };
        let (tx, rx) = std::sync::mpsc::channel();
        buf.map_async(wgpu::MapMode::Read, .., move |r| {
            let _ = tx.send(r);
        });
        self.device.poll(wgpu::PollType::wait_indefinitely()).map_err(|e| err(format!("reading {what}"), &e))?;
        rx.recv().map_err(|e| err(format!("reading {what}"), &e))?.map_err(|e| err(format!("mapping {what}"), &e))?;
        let bytes = buf.get_mapped_range(..).map_err(|e| err(format!("mapping {what}"), &e))?.to_vec();
        buf.unmap();
        Ok(bytes)
    }

    fn check(&self, during: &str) -> Result<(), EngineError> {
        let mut errs = self.errors.lock().unwrap();
        if errs.is_empty() {
            return Ok(());
        }
        let message = errs.join("; ");
        errs.clear();
        Err(EngineError::Gpu { during: during.into(), message })
    }

    /// The pipeline of `v`, compiled on first use.
    fn pipeline(&mut self, v: &Variant) -> Result<wgpu::ComputePipeline, EngineError> {
        if let Some(p) = self.pipelines.get(v) {
            return Ok(p.clone());
        }
        let scope = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let constants = v.constants();
        let p = self.device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some("mrasweep run_chunk"),
            layout: Some(&self.pipeline_layout),
            module: &self.module,
            entry_point: Some("run_chunk"),
            compilation_options: wgpu::PipelineCompilationOptions { constants: &constants, ..Default::default() },
            cache: None,
        });
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(EngineError::Gpu {
                during: format!("creating the pipeline for kernel variant {v:?} on {}", describe_adapter(&self.info)),
                message: e.to_string(),
            });
        }
        self.pipelines.insert(*v, p.clone());
        Ok(p)
    }

    /// Which pipeline each instance runs on and how the batches pack into waves
    /// ([`waves::plan_waves`]). Returns the waves and every job's instance (built once here; the
    /// waves take them).
    fn plan_waves(&self, jobs: &[Job]) -> (Vec<Wave>, Vec<Option<Instance<f32>>>) {
        let instances: Vec<Instance<f32>> = jobs.iter().map(|j| Instance::new(j.cfg, Vec::new())).collect();
        let kernels: Vec<(Variant, u64)> = jobs
            .iter()
            .zip(&instances)
            .map(|(j, m)| (Variant::of(&GpuParams { trace_slot: NO_TRACE, ..m.params() }, j.trace), m.n_steps as u64))
            .collect();
        let waves = waves::plan_waves(&kernels, self.specialise_min_steps, self.max_batch());
        (waves, instances.into_iter().map(Some).collect())
    }

    /// Runs a wave: batches (each within the limits, together no larger than one batch) whose
    /// dispatches share each chunk's compute pass, so groups of different kernel variants run side by
    /// side on the device rather than one after another.
    fn run_wave(&self, wave: &[Batch], progress: &mut dyn FnMut(u64)) -> Result<WaveOutput, EngineError> {
        let n_all: usize = wave.iter().map(|b| b.params.len()).sum();
        let scope = self.device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        let on_device: Vec<OnDevice> = wave.iter().map(|b| self.upload(b)).collect();
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(EngineError::Gpu {
                during: format!("allocating buffers for {n_all} instances"),
                message: e.to_string(),
            });
        }
        let chunk = self.chunk_steps.max(1);
        let chunks = on_device.iter().map(|d| d.max_steps.div_ceil(chunk)).max().unwrap_or(0);
        let queries = (self.timestamps && chunks > 0).then(|| self.timestamp_queries(chunks));
        let scope = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        for c in 0..chunks {
            self.dispatch_chunk(wave, &on_device, queries.as_ref(), (c, chunks))?;
            let done = (c + 1) as u64 * chunk as u64;
            progress(on_device.iter().map(|d| done.min(d.max_steps as u64) * d.n as u64).sum());
        }
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(EngineError::Gpu { during: "dispatch".into(), message: e.to_string() });
        }
        let mut batches = Vec::with_capacity(on_device.len());
        for d in &on_device {
            let states: Vec<GpuState> = bytemuck::pod_collect_to_vec(&self.read_buffer(&d.read_state, "states")?);
            let trace: Vec<f32> = bytemuck::pod_collect_to_vec(&self.read_buffer(&d.read_trace, "trace")?);
            batches.push((states, trace));
        }
        let kernel_s = match &queries {
            Some(q) => {
                let ts: Vec<u64> = bytemuck::pod_collect_to_vec(&self.read_buffer(&q.read, "timestamps")?);
                let period_ns = self.queue.get_timestamp_period() as f64;
                Some(ts.chunks(2).map(|p| p[1].saturating_sub(p[0]) as f64).sum::<f64>() * period_ns * 1e-9)
            }
            None if self.timestamps => Some(0.0),
            None => None,
        };
        Ok(WaveOutput { batches, kernel_s })
    }

    /// A storage buffer holding `contents`.
    fn storage(&self, label: &str, contents: &[u8], extra: wgpu::BufferUsages) -> wgpu::Buffer {
        self.device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some(label),
            contents,
            usage: wgpu::BufferUsages::STORAGE | extra,
        })
    }

    /// A buffer the host maps to read `size` bytes back.
    fn readback(&self, label: &str, size: u64) -> wgpu::Buffer {
        self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        })
    }

    /// A batch's buffers on the device (params, states, trace, replay, the dispatch uniform) and its
    /// bind group.
    fn upload(&self, b: &Batch) -> OnDevice {
        let n = b.params.len() as u32;
        let params_buf = self.storage("params", bytemuck::cast_slice(b.params), wgpu::BufferUsages::empty());
        let state_buf = self.storage("states", bytemuck::cast_slice(b.states), wgpu::BufferUsages::COPY_SRC);
        let trace_len = (b.traced.max(1) as usize) * (b.trace_rows.max(1) as usize) * TRACE_COLS;
        let trace_buf =
            self.storage("trace", bytemuck::cast_slice(&vec![f32::NAN; trace_len]), wgpu::BufferUsages::COPY_SRC);
        let replay_rows: Vec<GpuReplayRow> =
            if b.replay.is_empty() { vec![bytemuck::Zeroable::zeroed()] } else { b.replay.to_vec() };
        let replay_buf = self.storage("replay", bytemuck::cast_slice(&replay_rows), wgpu::BufferUsages::empty());
        let dispatch = GpuDispatch {
            n_instances: n,
            chunk_steps: self.chunk_steps,
            trace_every: b.trace_every.max(1),
            trace_rows: b.trace_rows,
            replay_len: b.replay.len() as u32,
            pad0: 0,
            pad1: 0,
            pad2: 0,
        };
        let uniform = self.device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("dispatch"),
            contents: bytemuck::bytes_of(&dispatch),
            usage: wgpu::BufferUsages::UNIFORM,
        });
        let bind = self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("mrasweep bind group"),
            layout: &self.layout,
            entries: &[
                wgpu::BindGroupEntry { binding: 0, resource: params_buf.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 1, resource: state_buf.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 2, resource: trace_buf.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 3, resource: replay_buf.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 4, resource: uniform.as_entire_binding() },
            ],
        });
        let state_bytes = std::mem::size_of_val(b.states) as u64;
        let trace_bytes = (trace_len * 4) as u64;
        OnDevice {
            bind,
            state_buf,
            trace_buf,
            read_state: self.readback("states readback", state_bytes),
            read_trace: self.readback("trace readback", trace_bytes),
            state_bytes,
            trace_bytes,
            n,
            max_steps: b.params.iter().map(|p| p.n_steps).max().unwrap_or(0),
        }
    }

    /// Two timestamps per chunk (the pass's start and end), resolved and read back after the last.
    fn timestamp_queries(&self, chunks: u32) -> Queries {
        let set = self.device.create_query_set(&wgpu::QuerySetDescriptor {
            label: Some("kernel time"),
            ty: wgpu::QueryType::Timestamp,
            count: 2 * chunks,
        });
        let resolve = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("timestamps"),
            size: 16 * chunks as u64,
            usage: wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
            mapped_at_creation: false,
        });
        Queries { set, resolve, read: self.readback("timestamps readback", 16 * chunks as u64) }
    }

    /// Chunk `c` of `chunks`: one compute pass dispatching every batch not yet done; after the last,
    /// the states, traces and timestamps copied for reading back. Waits for the device.
    fn dispatch_chunk(
        &self,
        wave: &[Batch],
        on_device: &[OnDevice],
        queries: Option<&Queries>,
        (c, chunks): (u32, u32),
    ) -> Result<(), EngineError> {
        let chunk = self.chunk_steps.max(1);
        let mut enc = self.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("chunk") });
        {
            let tw = queries.map(|q| wgpu::ComputePassTimestampWrites {
                query_set: &q.set,
                beginning_of_pass_write_index: Some(2 * c),
                end_of_pass_write_index: Some(2 * c + 1),
            });
            let mut pass =
                enc.begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some("run_chunk"), timestamp_writes: tw });
            for (b, d) in wave.iter().zip(on_device) {
                if c * chunk < d.max_steps {
                    pass.set_pipeline(b.pipeline);
                    pass.set_bind_group(0, &d.bind, &[]);
                    pass.dispatch_workgroups(d.n.div_ceil(WORKGROUP_SIZE), 1, 1);
                }
            }
        }
        if c + 1 == chunks {
            for d in on_device {
                enc.copy_buffer_to_buffer(&d.state_buf, 0, &d.read_state, 0, d.state_bytes);
                enc.copy_buffer_to_buffer(&d.trace_buf, 0, &d.read_trace, 0, d.trace_bytes);
            }
            if let Some(q) = queries {
                enc.resolve_query_set(&q.set, 0..2 * chunks, &q.resolve, 0);
                enc.copy_buffer_to_buffer(&q.resolve, 0, &q.read, 0, 16 * chunks as u64);
            }
        }
        self.queue.submit([enc.finish()]);
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| EngineError::Gpu { during: format!("chunk {} of {chunks}", c + 1), message: e.to_string() })?;
        self.check(&format!("chunk {} of {chunks}", c + 1))
    }
}

/// A batch's buffers on the device, its bind group, and what reading it back needs.
struct OnDevice {
    bind: wgpu::BindGroup,
    state_buf: wgpu::Buffer,
    trace_buf: wgpu::Buffer,
    read_state: wgpu::Buffer,
    read_trace: wgpu::Buffer,
    state_bytes: u64,
    trace_bytes: u64,
    n: u32,
    max_steps: u32,
}

/// The kernel-time queries of a wave: the query set, its resolve buffer and its readback.
struct Queries {
    set: wgpu::QuerySet,
    resolve: wgpu::Buffer,
    read: wgpu::Buffer,
}

impl Engine for GpuEngine {
    fn describe(&self) -> String {
        format!("gpu: {}", describe_adapter(&self.info))
    }

    fn kernel_seconds(&self) -> Option<f64> {
        self.last_kernel_s
    }

    /// 2^18 instances per batch on a real GPU (an H100 holds ≈ 2.7e5 threads at once: one batch
    /// fills it), 2^14 on a CPU adapter (its threads are the host's cores); within the device's limits.
    fn batch_hint(&self) -> (u64, String) {
        let cpu = self.info.device_type == wgpu::DeviceType::Cpu;
        let want: usize = if cpu { 1 << 14 } else { 1 << 18 };
        let n = want.min(self.max_batch()) as u64;
        let why = if cpu { "a CPU adapter: 2^14" } else { "a GPU: 2^18, one dispatch fills the device" };
        (n, format!("gpu: {why}{}", if (n as usize) < want { ", cut to the device's limits" } else { "" }))
    }

    fn run(&mut self, jobs: &[Job], trace_every: u32, progress: Progress) -> Result<Vec<JobResult>, EngineError> {
        // the shader binds one replay sequence per dispatch: jobs replaying different sequences run
        // as one sub-run per sequence (those replaying none go with the first)
        let same = |a: &crate::model::Replay, b: &crate::model::Replay| std::ptr::eq(a, b) || a == b;
        let mut sequences: Vec<&crate::model::Replay> = Vec::new();
        for j in jobs.iter().filter(|j| !j.replay.is_empty()) {
            if !sequences.iter().any(|r| same(r, j.replay)) {
                sequences.push(j.replay);
            }
        }
        if sequences.len() > 1 {
            let total = super::total_steps(jobs);
            let mut results: Vec<Option<JobResult>> = (0..jobs.len()).map(|_| None).collect();
            let (mut done, mut kernel) = (0u64, Some(0.0));
            for (g, r) in sequences.iter().enumerate() {
                let idx: Vec<usize> = (0..jobs.len())
                    .filter(|&i| if jobs[i].replay.is_empty() { g == 0 } else { same(jobs[i].replay, r) })
                    .collect();
                let sub: Vec<Job> = idx.iter().map(|&i| jobs[i]).collect();
                let before = done;
                let out = self.run(&sub, trace_every, &mut |d, _| progress(before + d, total))?;
                done += super::total_steps(&sub);
                kernel = kernel.zip(self.last_kernel_s).map(|(a, b)| a + b);
                for (i, r) in idx.into_iter().zip(out) {
                    results[i] = Some(r);
                }
            }
            self.last_kernel_s = kernel;
            return Ok(results.into_iter().map(|r| r.expect("every job is in one group")).collect());
        }
        let replay = sequences.first().copied();
        let replay_rows: Vec<GpuReplayRow> = replay
            .map(|r| {
                r.iter()
                    .map(|&(k0, a, b)| GpuReplayRow { k0, u_alpha_v: a as f32, u_beta_v: b as f32, pad: 0 })
                    .collect()
            })
            .unwrap_or_default();
        let total = super::total_steps(jobs);
        let mut done_before = 0u64;
        let mut results: Vec<Option<JobResult>> = (0..jobs.len()).map(|_| None).collect();
        let mut kernel_total: Option<f64> = Some(0.0);
        let (waves, mut planned) = self.plan_waves(jobs);
        for wave in waves {
            struct Prepared {
                idx: Vec<usize>,
                tracing: bool,
                instances: Vec<Instance<f32>>,
                params: Vec<GpuParams>,
                states: Vec<GpuState>,
                trace_rows: u32,
                pipeline: wgpu::ComputePipeline,
            }
            let mut prepared = Vec::with_capacity(wave.len());
            for (v, idx) in wave {
                let tracing = v.tracing;
                let instances: Vec<Instance<f32>> =
                    idx.iter().map(|&i| planned[i].take().expect("each job is in one batch")).collect();
                let params: Vec<GpuParams> = instances
                    .iter()
                    .enumerate()
                    .map(|(slot, m)| GpuParams {
                        trace_slot: if tracing { slot as u32 } else { NO_TRACE },
                        ..m.params()
                    })
                    .collect();
                let states: Vec<GpuState> = instances.iter().map(|m| m.state()).collect();
                let trace_rows = if tracing {
                    instances.iter().map(|m| m.n_steps.div_ceil(trace_every.max(1))).max().unwrap_or(0)
                } else {
                    0
                };
                let pipeline = self.pipeline(&v)?;
                prepared.push(Prepared { idx, tracing, instances, params, states, trace_rows, pipeline });
            }
            let batches: Vec<Batch> = prepared
                .iter()
                .map(|p| Batch {
                    params: &p.params,
                    states: &p.states,
                    replay: &replay_rows,
                    trace_rows: p.trace_rows,
                    traced: if p.tracing { p.idx.len() as u32 } else { 0 },
                    trace_every,
                    pipeline: &p.pipeline,
                })
                .collect();
            let WaveOutput { batches: out, kernel_s } =
                self.run_wave(&batches, &mut |d| progress(done_before + d, total))?;
            kernel_total = kernel_total.zip(kernel_s).map(|(a, b)| a + b);
            for (p, (states, trace)) in prepared.iter_mut().zip(out) {
                done_before += p.instances.iter().map(|m| m.n_steps as u64).sum::<u64>();
                for ((&i, m), (s, gp)) in p.idx.iter().zip(p.instances.iter_mut()).zip(states.iter().zip(&p.params)) {
                    m.take_gpu_state(s);
                    let rows = if p.tracing {
                        trace_rows_of(&trace, gp.trace_slot, p.trace_rows, trace_every, m)
                    } else {
                        Vec::new()
                    };
                    results[i] = Some(JobResult { outcome: m.outcome(), trace: rows });
                }
            }
        }
        let results: Vec<JobResult> = results.into_iter().map(|r| r.expect("every job ran")).collect();
        self.last_kernel_s = kernel_total;
        Ok(results)
    }
}

/// The trace rows of one traced instance, up to the sample it reached.
fn trace_rows_of(trace: &[f32], slot: u32, rows: u32, every: u32, m: &Instance<f32>) -> Vec<TraceRow> {
    let every = every.max(1);
    let t_s = m.t_s_s;
    let mut out = Vec::new();
    for r in 0..rows {
        let k = r * every;
        if k >= m.k {
            break;
        }
        let b = ((slot * rows + r) as usize) * TRACE_COLS;
        out.push(layout::trace_row(
            &trace[b..b + TRACE_COLS],
            k as f64 * t_s,
            m.start.t0_step as f64 * t_s,
            m.judging.t_r_actual_s,
        ));
    }
    out
}
