//! Runs many instances: `cpu` (rayon, f64), `cpu-f32` (the same code in f32, the shader's closest
//! twin) and `gpu` (wgpu, WGSL). One interface; each returns the same per-instance outcome.

pub mod cpu;
pub mod gpu;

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
    /// Device kernel time of the last `run`, where the engine can measure it apart from setup.
    fn kernel_seconds(&self) -> Option<f64> {
        None
    }
}

/// The engine for a `--backend` choice. `auto` takes a real GPU; with only a CPU adapter it takes
/// whichever of the adapter and the native f64 CPU engine a short probe measures faster, with none
/// the CPU engine, and says which and why in one line on stderr.
pub fn engine_for(backend: Backend) -> Result<Box<dyn Engine>, EngineError> {
    match backend {
        Backend::Cpu => Ok(Box::new(cpu::CpuEngine::<f64>::new())),
        Backend::CpuF32 => Ok(Box::new(cpu::CpuEngine::<f32>::new())),
        Backend::Gpu => Ok(Box::new(gpu::GpuEngine::new()?)),
        Backend::Auto => match gpu::GpuEngine::new() {
            // a CPU adapter (lavapipe, llvmpipe, WARP, SwiftShader) emulates a GPU on the cores the
            // native engine uses: a short probe decides which of the two is faster in this build
            Ok(mut g) if g.adapter_info().device_type == wgpu::DeviceType::Cpu => {
                let name = g.adapter_info().name.clone();
                let (cpu_rate, gpu_rate) = crate::bench::probe_rates(&mut g)?;
                let use_cpu = cpu_rate >= gpu_rate;
                eprintln!(
                    "notice: the only GPU adapter is a CPU adapter ({name}); probe in instance-steps/s: native f64 CPU \
                     engine = {cpu_rate:.2e}, adapter = {gpu_rate:.2e}: running on the {}",
                    if use_cpu { "native f64 CPU engine" } else { "adapter" }
                );
                if use_cpu { Ok(Box::new(cpu::CpuEngine::<f64>::new())) } else { Ok(Box::new(g)) }
            }
            Ok(g) => Ok(Box::new(g)),
            Err(e) => {
                eprintln!("notice: no usable GPU adapter ({e}); running on the CPU");
                Ok(Box::new(cpu::CpuEngine::<f64>::new()))
            }
        },
    }
}

/// Total instance-steps of a batch (for progress and throughput).
pub fn total_steps(jobs: &[Job]) -> u64 {
    jobs.iter().map(|j| crate::model::start_sequence::run_steps(&j.cfg)).sum()
}
