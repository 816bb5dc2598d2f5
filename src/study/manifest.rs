//! What a run records and reports: which shard it is, manifest.json (the study, the build, the
//! engine, what is durable, timings, provenance, a refinement's rounds), progress, and why a run
//! failed.

use crate::engine::EngineError;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

use super::error::StudyError;

/// Why the shard of this process cannot be told: `--shard`, `--shard-count` or a cluster's variables.
#[derive(Debug, thiserror::Error)]
pub enum ShardError {
    #[error("--shard {0}: expected i/N, e.g. 0/4")]
    Form(String),
    #[error("--shard {spec}: `{part}` is not a shard {what}")]
    NotANumber { spec: String, part: String, what: &'static str },
    #[error("--shard {0}: need 0 ≤ i < N")]
    Range(String),
    #[error("JOB_COMPLETION_INDEX is set: give --shard-count N (the Indexed Job's completions)")]
    NeedsCount,
    #[error("--shard-count needs JOB_COMPLETION_INDEX (or use --shard i/N)")]
    CountAlone,
    #[error("{var} = {value} is not a number")]
    Variable { var: &'static str, value: String },
    #[error(
        "this Slurm array ({count} tasks from {min} to {max}, step {step}) is not a range: the shard of task {id} is \
         not certain; pass --shard i/N explicitly (i = the task's place in the list, N = {count})"
    )]
    NotARange { count: u64, min: u64, max: u64, step: u64, id: u64 },
}

/// Which part of the study this process runs: ids `[lo, hi)` for shard `index` of `count`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    pub index: u32,
    pub count: u32,
}

impl Shard {
    pub const WHOLE: Shard = Shard { index: 0, count: 1 };

    /// Parses `i/N` (0 ≤ i < N).
    pub fn parse(s: &str) -> Result<Self, ShardError> {
        let (i, n) = s.split_once('/').ok_or_else(|| ShardError::Form(s.to_string()))?;
        let number = |part: &str, what: &'static str| {
            part.trim().parse().map_err(|_| ShardError::NotANumber {
                spec: s.to_string(),
                part: part.to_string(),
                what,
            })
        };
        let (i, n): (u32, u32) = (number(i, "index")?, number(n, "count")?);
        if n == 0 || i >= n {
            return Err(ShardError::Range(s.to_string()));
        }
        Ok(Self { index: i, count: n })
    }

    pub fn range(&self, n: u64) -> (u64, u64) {
        (n * self.index as u64 / self.count as u64, n * (self.index as u64 + 1) / self.count as u64)
    }
}

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Timings {
    /// Reading, checking and validating the study before the run, and choosing the engine (0 in
    /// manifests before it was recorded; not part of a merge's sums).
    #[serde(default)]
    pub plan_s: f64,
    pub expand_s: f64,
    pub simulate_s: f64,
    pub write_s: f64,
    /// The report: reading the results back (one pass) and drawing the figures and summary.
    pub figures_s: f64,
    /// The `[linearise]` stage after the run (0 without it, and in manifests before it was a stage).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub linearise_s: f64,
}

fn is_zero(x: &f64) -> bool {
    *x == 0.0
}

/// What `manifest.json` records.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Manifest {
    /// The results table's layout ([`super::results::SCHEMA_VERSION`]; 0 in manifests before it).
    #[serde(default)]
    pub schema_version: u32,
    pub study: super::file::StudyFile,
    pub fingerprint: String,
    pub tool_version: String,
    pub git_revision: String,
    pub engine: String,
    /// The engine's [`Engine::numerics`](crate::engine::Engine::numerics): what a resumed run must
    /// match (empty in manifests written before it was recorded).
    #[serde(default)]
    pub numerics: String,
    pub instances_total: u64,
    pub shard: Shard,
    pub ids: (u64, u64),
    pub batch_size: u64,
    /// Where the batch size came from: `--batch-size`, the folder being resumed, or the engine's rule.
    #[serde(default)]
    pub batch_size_from: String,
    pub batches_done: u64,
    /// The length of `results.csv.part` after those batches: what a resumed run keeps of it (0 in
    /// manifests before the results streamed).
    #[serde(default)]
    pub results_bytes: u64,
    pub complete: bool,
    pub timings: Timings,
    pub steps_per_instance_max: u64,
    /// Who ran this folder's last run, where and when (empty in manifests before it was recorded).
    #[serde(default)]
    pub provenance: Provenance,
    /// A study with `[refine]`: how its refinement went (`ids` are then coarse cells, not instances).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub refine: Option<RefineRecord>,
}

/// A folder's manifest file.
pub const MANIFEST_FILE: &str = "manifest.json";

/// Why a folder's manifest could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum ManifestError {
    #[error("cannot read {}: {source}", path.display())]
    Read { path: PathBuf, source: std::io::Error },
    #[error("{}: unreadable manifest ({source})", path.display())]
    Parse { path: PathBuf, source: serde_json::Error },
    #[error("writing {}: {source}", path.display())]
    Write { path: PathBuf, source: std::io::Error },
}

impl Manifest {
    /// `dir/manifest.json`.
    pub fn path(dir: &Path) -> PathBuf {
        dir.join(MANIFEST_FILE)
    }

    /// Reads `dir/manifest.json`.
    pub fn read(dir: &Path) -> Result<Self, ManifestError> {
        let path = Self::path(dir);
        let text =
            std::fs::read_to_string(&path).map_err(|source| ManifestError::Read { path: path.clone(), source })?;
        serde_json::from_str(&text).map_err(|source| ManifestError::Parse { path, source })
    }

    /// Writes `dir/manifest.json` atomically (pretty-printed JSON).
    pub fn write(&self, dir: &Path) -> Result<(), ManifestError> {
        let path = Self::path(dir);
        let text = serde_json::to_string_pretty(self).expect("a manifest serialises");
        crate::io::write_atomic(&path, text.as_bytes()).map_err(|source| ManifestError::Write { path, source })
    }
}

/// Where a run came from: the command line, the host, start and end (UTC), and the cluster's job
/// identifiers when present (Slurm, Kubernetes Indexed Jobs).
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Provenance {
    pub command: Vec<String>,
    pub host: String,
    pub started_utc: String,
    /// Empty until the run completes.
    pub finished_utc: String,
    /// `SLURM_*` job and array identifiers, and Kubernetes' `JOB_COMPLETION_INDEX` / job name, as set.
    pub cluster: std::collections::BTreeMap<String, String>,
    /// CPU worker threads and where the count came from (`--threads`, `SLURM_CPUS_PER_TASK`, …).
    #[serde(default)]
    pub threads: usize,
    #[serde(default)]
    pub threads_from: String,
}

/// The environment variables that identify a cluster job.
pub const CLUSTER_VARS: &[&str] = &[
    "SLURM_JOB_ID",
    "SLURM_ARRAY_JOB_ID",
    "SLURM_ARRAY_TASK_ID",
    "SLURM_ARRAY_TASK_COUNT",
    "SLURM_ARRAY_TASK_MIN",
    "SLURM_ARRAY_TASK_MAX",
    "SLURM_ARRAY_TASK_STEP",
    "SLURM_CPUS_PER_TASK",
    "SLURM_JOB_NAME",
    "SLURM_CLUSTER_NAME",
    "SLURM_NODELIST",
    "JOB_COMPLETION_INDEX",
    "JOB_NAME",
    "HOSTNAME",
];

impl Provenance {
    /// This process, starting now.
    pub fn now() -> Self {
        let cluster = CLUSTER_VARS
            .iter()
            .filter(|v| **v != "HOSTNAME" || std::env::var("JOB_COMPLETION_INDEX").is_ok())
            .filter_map(|v| std::env::var(v).ok().filter(|x| !x.is_empty()).map(|x| (v.to_string(), x)))
            .collect();
        let (threads, threads_from) = crate::threads::chosen();
        Self {
            threads,
            threads_from,
            command: std::env::args().collect(),
            host: crate::io::host_name(),
            started_utc: crate::io::utc_iso(),
            finished_utc: String::new(),
            cluster,
        }
    }
}

/// Where a run stands, for progress reports: instance-steps, and whether a batch has just been
/// written (with the instances done so far).
#[derive(Clone, Copy, Debug)]
pub struct RunProgress {
    pub steps_done: u64,
    pub steps_total: u64,
    pub batch_written: bool,
    pub instances_done: u64,
    pub instances_total: u64,
}

#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error(transparent)]
    Study(#[from] StudyError),
    #[error("{0}")]
    Refused(String),
    #[error(transparent)]
    Engine(#[from] EngineError),
    #[error("writing {path}: {message}")]
    Output { path: String, message: String },
    #[error(transparent)]
    Manifest(#[from] ManifestError),
    /// The results tables.
    #[error("writing {path}: {source}")]
    Results { path: String, source: super::dataset::DatasetError },
    /// The test hook `MRASWEEP_ABORT_AFTER_BATCHES` stopped the run as an interruption would.
    #[error("aborted after {0} batch(es) (MRASWEEP_ABORT_AFTER_BATCHES)")]
    Aborted(u64),
}

pub(super) fn out_err(p: &Path, e: impl ToString) -> RunError {
    RunError::Output { path: p.display().to_string(), message: e.to_string() }
}

/// What manifest.json records of a refinement.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RefineRecord {
    /// The coarse cells this folder refined, `[lo, hi)` of [`RefinePlan::n_cells`].
    pub cells: (u64, u64),
    /// Instances per round (round 0: the grid nodes of those cells).
    pub rounds: Vec<u64>,
    /// The finest level reached, and the one asked for.
    pub level: u32,
    pub levels: u32,
    /// This folder's budget (a shard's share of the study's; none: no budget) and whether it
    /// stopped the refinement.
    pub budget: Option<u64>,
    pub budget_hit: bool,
}
