//! Runs many instances: `cpu` (rayon, f64), `cpu-f32` (the same code in f32, the shader's closest
//! twin) and `gpu` (wgpu, WGSL). One interface; each returns the same per-instance outcome.

pub mod cpu;
pub mod gpu;
pub mod rate_probe;

use crate::model::{Outcome, Replay, TraceRow};
use crate::params::Config;
use thiserror::Error;

/// One instance to run.
#[derive(Clone, Copy)]
pub struct Job<'a> {
    pub cfg: &'a Config,
    pub replay: &'a Replay,
    /// Record a decimated trace of this instance.
    pub trace: bool,
}

pub struct JobResult {
    pub outcome: Outcome,
    pub trace: Vec<TraceRow>,
}

#[derive(Debug, Error)]
pub enum EngineError {
    #[error(
        "no GPU adapter found (install a Vulkan driver, e.g. Mesa lavapipe: apt-get install mesa-vulkan-drivers libvulkan1)"
    )]
    NoAdapter,
    #[error("GPU device request failed on {adapter}: {message}")]
    Device { adapter: String, message: String },
    #[error("GPU error during {during}: {message}")]
    Gpu { during: String, message: String },
    #[error("{0}")]
    Unsupported(String),
}

/// Which engine runs a batch.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Backend {
    /// A wgpu adapter when one exists, else the f64 CPU engine (with a notice).
    Auto,
    Gpu,
    Cpu,
    CpuF32,
}

/// Progress callback: (instance-steps done, instance-steps in total).
pub type Progress<'a> = &'a mut dyn FnMut(u64, u64);

pub trait Engine {
    /// What runs the batch, e.g. "cpu (f64, rayon, 2 threads)" or the adapter's name and backend.
    fn describe(&self) -> String;
    /// What decides the numbers this engine computes, apart from its speed: engines with equal
    /// `numerics` give bit-identical outcomes (a study resumes only on equal numerics).
    fn numerics(&self) -> String {
        self.describe()
    }
    /// Runs the jobs; results in job order. Traces keep one row every `trace_every` samples.
    fn run(&mut self, jobs: &[Job], trace_every: u32, progress: Progress) -> Result<Vec<JobResult>, EngineError>;
    /// The batch size a study run should use on this engine, and the rule that gave it (recorded in
    /// the manifest).
    fn batch_hint(&self) -> (u64, String) {
        (4096, "the default for an engine without a rule".into())
    }
    /// The most jobs this engine wants per `run` inside a study's batch, where it streams: the study
    /// feeds it a batch in chunks of this many, each expanded to its configurations just before it
    /// runs, so a batch in flight costs its outcomes rather than its configurations and instances.
    /// `None` (the default): the whole batch in one `run` (a GPU's dispatch). Chunks change no bit of
    /// any outcome (each instance's outcome is its own: tests/blocks.rs).
    fn chunk_hint(&self) -> Option<usize> {
        None
    }
    /// Whether the engine computes on the host's worker threads (rayon): then host work beside it
    /// (formatting results) runs on its own thread rather than in parallel.
    fn uses_host_threads(&self) -> bool {
        false
    }
    /// Device kernel time of the last `run`, where the engine can measure it apart from setup.
    fn kernel_seconds(&self) -> Option<f64> {
        None
    }
}

/// The engine for a `--backend` choice. `auto` follows a rule, never a timing (the same command gives
/// the same rows on a loaded machine as on an idle one): a real GPU — a discrete, integrated or
/// virtual adapter — if wgpu finds one, otherwise the native f64 CPU engine; a CPU adapter (lavapipe,
/// llvmpipe, WARP, SwiftShader) only when asked for with `gpu`. One notice line on stderr says which
/// and why.
pub fn engine_for(backend: Backend) -> Result<Box<dyn Engine>, EngineError> {
    match backend {
        Backend::Cpu => Ok(Box::new(cpu::CpuEngine::<f64>::new())),
        Backend::CpuF32 => Ok(Box::new(cpu::CpuEngine::<f32>::new())),
        Backend::Gpu => Ok(Box::new(gpu::GpuEngine::new()?)),
        Backend::Auto => match gpu::GpuEngine::new() {
            Ok(g) if is_real_gpu(g.adapter_info().device_type) => Ok(Box::new(g)),
            Ok(g) => {
                eprintln!(
                    "notice: the only GPU adapter is a CPU adapter ({}): running on the native f64 CPU engine \
                     (--backend gpu runs the adapter)",
                    g.adapter_info().name
                );
                Ok(Box::new(cpu::CpuEngine::<f64>::new()))
            }
            Err(e) => {
                eprintln!("notice: no usable GPU adapter ({e}); running on the native f64 CPU engine");
                Ok(Box::new(cpu::CpuEngine::<f64>::new()))
            }
        },
    }
}

/// Whether an adapter of this type is a GPU of its own (not one emulated on the host's cores).
pub fn is_real_gpu(t: wgpu::DeviceType) -> bool {
    matches!(t, wgpu::DeviceType::DiscreteGpu | wgpu::DeviceType::IntegratedGpu | wgpu::DeviceType::VirtualGpu)
}

/// Total instance-steps of a batch (for progress and throughput).
pub fn total_steps(jobs: &[Job]) -> u64 {
    jobs.iter().map(|j| crate::model::start_sequence::run_steps(j.cfg)).sum()
}
