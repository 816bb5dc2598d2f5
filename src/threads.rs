//! The size of the CPU worker pool: `--threads N`, else `MRASWEEP_THREADS`, else Slurm's
//! `SLURM_CPUS_PER_TASK` (an array task's allocation), else the CPUs this process may run on (its
//! affinity mask). Set once at start-up; recorded in manifest.json.

use std::sync::OnceLock;

/// A thread count that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum ThreadsError {
    #[error("--threads 0: need at least 1")]
    Zero,
    #[error("{var} = {value}: expected a whole number of threads ≥ 1")]
    Variable { var: &'static str, value: String },
}

static CHOSEN: OnceLock<(usize, String)> = OnceLock::new();

/// The pool size and where it came from, from an explicit count and the environment.
pub fn resolve(explicit: Option<usize>, env: &dyn Fn(&str) -> Option<String>) -> Result<(usize, String), ThreadsError> {
    if let Some(n) = explicit {
        return if n >= 1 { Ok((n, "--threads".into())) } else { Err(ThreadsError::Zero) };
    }
    for var in ["MRASWEEP_THREADS", "SLURM_CPUS_PER_TASK"] {
        if let Some(v) = env(var).filter(|v| !v.is_empty()) {
            return match v.trim().parse::<usize>() {
                Ok(n) if n >= 1 => Ok((n, var.into())),
                _ => Err(ThreadsError::Variable { var, value: v }),
            };
        }
    }
    let n = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1);
    Ok((n, "the CPUs this process may use (affinity)".into()))
}

/// Sizes rayon's global pool; returns (threads, source).
pub fn init(explicit: Option<usize>) -> Result<(usize, String), ThreadsError> {
    let (n, from) = resolve(explicit, &|k| std::env::var(k).ok())?;
    // a pool already built (tests that call the library twice) keeps its size
    let _ = rayon::ThreadPoolBuilder::new().num_threads(n).build_global();
    let n = rayon::current_num_threads();
    let _ = CHOSEN.set((n, from.clone()));
    Ok((n, from))
}

/// The pool size and its source, as [`init`] chose them (rayon's default when it was not called).
pub fn chosen() -> (usize, String) {
    CHOSEN.get().cloned().unwrap_or_else(|| (rayon::current_num_threads(), "rayon's default".into()))
}
