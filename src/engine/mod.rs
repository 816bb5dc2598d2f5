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

/// The engine for a `--backend` choice. `auto` takes a real GPU; with only a CPU adapter it takes
/// whichever of the adapter and the native f64 CPU engine a short probe measures faster, with none
/// the CPU engine, and says which and why in one line on stderr.
pub fn engine_for(backend: Backend) -> Result<Box<dyn Engine>, EngineError> {
    match backend {
        Backend::Cpu => Ok(Box::new(cpu::CpuEngine::<f64>::new())),
        Backend::CpuF32 => Ok(Box::new(cpu::CpuEngine::<f32>::new())),
        Backend::Gpu => Ok(Box::new(gpu::GpuEngine::new()?)),
        Backend::Auto => {
            // the decision for a machine whose adapters are all CPU adapters (or none) is kept: the
            // next run on the same build and the same drivers takes the CPU engine at once
            let cache = auto_choice::Cache::here();
            if let Some(why) = cache.as_ref().and_then(|c| c.cpu_was_chosen()) {
                eprintln!("notice: running on the native f64 CPU engine ({why})");
                return Ok(Box::new(cpu::CpuEngine::<f64>::new()));
            }
            match gpu::GpuEngine::new() {
                // a CPU adapter (lavapipe, llvmpipe, WARP, SwiftShader) emulates a GPU on the cores the
                // native engine uses: a short probe decides which of the two is faster in this build
                Ok(mut g) if g.adapter_info().device_type == wgpu::DeviceType::Cpu => {
                    let name = g.adapter_info().name.clone();
                    let (cpu_rate, gpu_rate) = rate_probe::probe_rates(&mut g)?;
                    let use_cpu = cpu_rate >= gpu_rate;
                    eprintln!(
                        "notice: the only GPU adapter is a CPU adapter ({name}); probe in instance-steps/s: native f64 CPU \
                         engine = {cpu_rate:.2e}, adapter = {gpu_rate:.2e}: running on the {}",
                        if use_cpu { "native f64 CPU engine" } else { "adapter" }
                    );
                    if use_cpu {
                        if let Some(c) = &cache {
                            c.store(&format!(
                                "CPU adapter {name}: native {cpu_rate:.2e} ≥ adapter {gpu_rate:.2e} instance-steps/s"
                            ));
                        }
                        Ok(Box::new(cpu::CpuEngine::<f64>::new()))
                    } else {
                        Ok(Box::new(g))
                    }
                }
                Ok(g) => Ok(Box::new(g)),
                Err(e) => {
                    eprintln!("notice: no usable GPU adapter ({e}); running on the CPU");
                    if let Some(c) = &cache {
                        c.store(&format!("no usable GPU adapter: {e}"));
                    }
                    Ok(Box::new(cpu::CpuEngine::<f64>::new()))
                }
            }
        }
    }
}

/// `--backend auto`'s remembered choice of the CPU engine, in the user's cache folder
/// (`$XDG_CACHE_HOME/mrasweep` or `~/.cache/mrasweep`), keyed by everything that could change it
/// without a probe seeing it: this build (version, revision, profile), the GPU device nodes, the
/// Vulkan and EGL driver manifests (names, sizes, times) and the variables that pick drivers. A real
/// GPU is never remembered (using it costs its start-up anyway); `MRASWEEP_AUTO_CACHE=off` disables it.
mod auto_choice {
    use std::path::PathBuf;

    pub struct Cache {
        path: PathBuf,
        key: String,
    }

    /// Folders whose entries identify the GPUs and drivers a process can open.
    const WATCHED: &[&str] = &[
        "/dev/dri",
        "/dev",
        "/usr/share/vulkan/icd.d",
        "/etc/vulkan/icd.d",
        "/usr/local/share/vulkan/icd.d",
        "/usr/share/glvnd/egl_vendor.d",
        "/etc/glvnd/egl_vendor.d",
    ];
    const VARS: &[&str] = &[
        "VK_ICD_FILENAMES",
        "VK_DRIVER_FILES",
        "VK_ADD_DRIVER_FILES",
        "WGPU_BACKEND",
        "WGPU_ADAPTER_NAME",
        "WGPU_POWER_PREF",
        "LIBGL_ALWAYS_SOFTWARE",
        "__EGL_VENDOR_LIBRARY_FILENAMES",
        "CUDA_VISIBLE_DEVICES",
        "MRASWEEP_SIMD",
    ];

    fn key() -> String {
        use std::fmt::Write;
        let mut k = format!(
            "mrasweep {} {} {}\n",
            env!("CARGO_PKG_VERSION"),
            crate::GIT_REVISION,
            if cfg!(debug_assertions) { "debug" } else { "release" }
        );
        for v in VARS {
            let _ = writeln!(k, "{v}={}", std::env::var(v).unwrap_or_default());
        }
        for dir in WATCHED {
            let mut entries: Vec<String> = std::fs::read_dir(dir)
                .into_iter()
                .flatten()
                .flatten()
                .filter(|e| {
                    let n = e.file_name().to_string_lossy().into_owned();
                    // in /dev only the GPU nodes
                    *dir != "/dev" || n.starts_with("nvidia") || n == "kfd" || n == "dxg"
                })
                .map(|e| {
                    let m = e.metadata().ok();
                    let t = m
                        .as_ref()
                        .and_then(|m| m.modified().ok())
                        .and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok());
                    format!(
                        "{} {} {}",
                        e.file_name().to_string_lossy(),
                        m.map_or(0, |m| m.len()),
                        t.map_or(0, |t| t.as_secs())
                    )
                })
                .collect();
            entries.sort();
            let _ = writeln!(k, "{dir}: {}", entries.join(", "));
        }
        k
    }

    impl Cache {
        /// The cache for this process, when the cache folder is known and not disabled.
        pub fn here() -> Option<Self> {
            if std::env::var("MRASWEEP_AUTO_CACHE").is_ok_and(|v| v == "off") {
                return None;
            }
            let base =
                std::env::var_os("XDG_CACHE_HOME").filter(|v| !v.is_empty()).map(PathBuf::from).or_else(|| {
                    std::env::var_os("HOME").filter(|v| !v.is_empty()).map(|h| PathBuf::from(h).join(".cache"))
                })?;
            Some(Self { path: base.join("mrasweep").join("auto-backend.txt"), key: key() })
        }

        /// Why the CPU engine was chosen, when it was under the same key.
        pub fn cpu_was_chosen(&self) -> Option<String> {
            let text = std::fs::read_to_string(&self.path).ok()?;
            let (why, key) = text.split_once('\n')?;
            (key == self.key).then(|| {
                format!(
                    "--backend auto chose it before on this build and these drivers: {why}; cached in {}",
                    self.path.display()
                )
            })
        }

        /// Remembers that the CPU engine was chosen, and why (a failure to write is not an error).
        pub fn store(&self, why: &str) {
            if let Some(d) = self.path.parent()
                && std::fs::create_dir_all(d).is_ok()
            {
                let _ =
                    crate::io::write_atomic(&self.path, format!("{}\n{}", why.replace('\n', " "), self.key).as_bytes());
            }
        }
    }
}

/// Total instance-steps of a batch (for progress and throughput).
pub fn total_steps(jobs: &[Job]) -> u64 {
    jobs.iter().map(|j| crate::model::start_sequence::run_steps(j.cfg)).sum()
}
