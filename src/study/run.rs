//! Running a study: this shard's instances in batches, each batch's results written atomically, so
//! a rerun into the same folder continues after the last complete batch (after checking the
//! fingerprint). Results stream to disk; memory holds one batch.

use super::expand::{Plan, StudyError};
use super::results::{header, row};
use crate::engine::{Engine, EngineError, Job};
use crate::io::write_atomic;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Which part of the study this process runs: ids `[lo, hi)` for shard `index` of `count`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    pub index: u32,
    pub count: u32,
}

impl Shard {
    pub const WHOLE: Shard = Shard { index: 0, count: 1 };

    /// Parses `i/N` (0 ≤ i < N).
    pub fn parse(s: &str) -> Result<Self, String> {
        let (i, n) = s.split_once('/').ok_or_else(|| format!("--shard {s}: expected i/N, e.g. 0/4"))?;
        let (i, n): (u32, u32) = (
            i.trim().parse().map_err(|_| format!("--shard {s}: `{i}` is not a shard index"))?,
            n.trim().parse().map_err(|_| format!("--shard {s}: `{n}` is not a shard count"))?,
        );
        if n == 0 || i >= n {
            return Err(format!("--shard {s}: need 0 ≤ i < N"));
        }
        Ok(Self { index: i, count: n })
    }

    pub fn range(&self, n: u64) -> (u64, u64) {
        (n * self.index as u64 / self.count as u64, n * (self.index as u64 + 1) / self.count as u64)
    }
}

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Timings {
    pub expand_s: f64,
    pub simulate_s: f64,
    pub write_s: f64,
    pub figures_s: f64,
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
    pub batches_done: u64,
    pub complete: bool,
    pub timings: Timings,
    pub steps_per_instance_max: u64,
    /// Who ran this folder's last run, where and when (empty in manifests before it was recorded).
    #[serde(default)]
    pub provenance: Provenance,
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

pub const GIT_REVISION: &str = match option_env!("MRASWEEP_GIT_REVISION") {
    Some(r) => r,
    None => "unknown",
};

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
    /// The test hook `MRASWEEP_ABORT_AFTER_BATCHES` stopped the run as an interruption would.
    #[error("aborted after {0} batch(es) (MRASWEEP_ABORT_AFTER_BATCHES)")]
    Aborted(u64),
}

fn out_err(p: &Path, e: impl ToString) -> RunError {
    RunError::Output { path: p.display().to_string(), message: e.to_string() }
}

pub fn batch_path(out: &Path, b: u64) -> PathBuf {
    out.join("batches").join(format!("batch-{b:06}.csv"))
}

/// Reads an existing manifest in `out` and decides whether this run may continue there: the same
/// study, shard and batch size, and — once a batch is done — the same mrasweep build and engine
/// numerics, so one folder never mixes results of two builds or of f32 and f64.
/// Returns the number of complete batches to skip.
pub fn resume_point(out: &Path, plan: &Plan, shard: Shard, batch_size: u64, numerics: &str) -> Result<u64, RunError> {
    if out.exists() && !out.is_dir() {
        return Err(RunError::Refused(format!("--out {} exists and is not a folder: give a folder", out.display())));
    }
    let mpath = out.join("manifest.json");
    if !mpath.exists() {
        if out.exists() && std::fs::read_dir(out).map(|mut d| d.next().is_some()).unwrap_or(false) {
            return Err(RunError::Refused(format!(
                "--out {} exists, is not empty and holds no manifest.json: choose another folder",
                out.display()
            )));
        }
        return Ok(0);
    }
    let text = std::fs::read_to_string(&mpath).map_err(|e| out_err(&mpath, e))?;
    let m: Manifest = serde_json::from_str(&text).map_err(|e| {
        RunError::Refused(format!("{}: unreadable manifest ({e}); choose another --out", mpath.display()))
    })?;
    if m.fingerprint != plan.fingerprint {
        return Err(RunError::Refused(format!(
            "--out {} holds results of a different study (fingerprint {} there, {} now): refusing to resume; choose another --out",
            out.display(),
            m.fingerprint,
            plan.fingerprint
        )));
    }
    if m.shard != shard || m.batch_size != batch_size {
        return Err(RunError::Refused(format!(
            "--out {} was started as shard {}/{} with batches of {}; now shard {}/{} with batches of {}",
            out.display(),
            m.shard.index,
            m.shard.count,
            m.batch_size,
            shard.index,
            shard.count,
            batch_size
        )));
    }
    // count consecutive complete batch files from the start
    let mut done = 0;
    while batch_path(out, done).exists() {
        done += 1;
    }
    let then = (m.tool_version.as_str(), m.git_revision.as_str(), m.numerics.as_str());
    let now = (env!("CARGO_PKG_VERSION"), GIT_REVISION, numerics);
    if done > 0 && then != now {
        let show = |(v, r, n): (&str, &str, &str)| {
            format!("mrasweep {v} ({r}) on {}", if n.is_empty() { "an unrecorded engine" } else { n })
        };
        return Err(RunError::Refused(format!(
            "--out {} holds {done} batch(es) from {}; this run is {}: resuming would mix their results. \
             Resume with that build and --backend, or choose another --out",
            out.display(),
            show(then),
            show(now)
        )));
    }
    Ok(done)
}

/// Runs the shard into `out`. `progress(done, total)` counts instance-steps; `abort_after` (tests)
/// stops the process after that many new batches, as an interruption would.
pub fn run_study(
    plan: &Plan,
    shard: Shard,
    batch_size: u64,
    out: &Path,
    engine: &mut dyn Engine,
    progress: &mut dyn FnMut(RunProgress),
    abort_after: Option<u64>,
) -> Result<Manifest, RunError> {
    let skip = resume_point(out, plan, shard, batch_size, &engine.numerics())?;
    let (lo, hi) = shard.range(plan.n_instances);
    let n_batches = (hi - lo).div_ceil(batch_size);
    std::fs::create_dir_all(out.join("batches")).map_err(|e| out_err(out, e))?;
    let steps_max = plan.variants.iter().map(|v| crate::model::start_sequence::run_steps(&v.1)).max().unwrap_or(0);
    let mut manifest = Manifest {
        schema_version: super::results::SCHEMA_VERSION,
        study: plan.file.clone(),
        fingerprint: plan.fingerprint.clone(),
        tool_version: env!("CARGO_PKG_VERSION").into(),
        git_revision: GIT_REVISION.into(),
        engine: engine.describe(),
        numerics: engine.numerics(),
        instances_total: plan.n_instances,
        shard,
        ids: (lo, hi),
        batch_size,
        batches_done: skip,
        complete: false,
        timings: Timings::default(),
        steps_per_instance_max: steps_max,
        provenance: Provenance::now(),
    };
    let write_manifest = |m: &Manifest| {
        let p = out.join("manifest.json");
        write_atomic(&p, serde_json::to_string_pretty(m).expect("serialisable").as_bytes()).map_err(|e| out_err(&p, e))
    };
    write_manifest(&manifest)?;
    let head = header(plan);
    let total_steps: u64 = (hi - lo) * steps_max;
    let mut done_steps = skip.min(n_batches) * batch_size * steps_max;
    let mut new_batches = 0;
    for b in skip..n_batches {
        let (a, z) = (lo + b * batch_size, (lo + (b + 1) * batch_size).min(hi));
        let t0 = Instant::now();
        let specs = (a..z).map(|id| plan.instance(id)).collect::<Result<Vec<_>, _>>()?;
        manifest.timings.expand_s += t0.elapsed().as_secs_f64();
        let t1 = Instant::now();
        let jobs: Vec<Job> =
            specs.iter().map(|s| Job { cfg: &s.cfg, replay: plan.replay_for(&s.cfg), trace: false }).collect();
        let before = done_steps;
        let instances_total = hi - lo;
        let at = |steps_done, batch_written, instances_done| RunProgress {
            steps_done,
            steps_total: total_steps,
            batch_written,
            instances_done,
            instances_total,
        };
        let results = engine.run(&jobs, 0, &mut |d, _| progress(at(before + d, false, a - lo)))?;
        manifest.timings.simulate_s += t1.elapsed().as_secs_f64();
        let t2 = Instant::now();
        let mut text = String::with_capacity(specs.len() * 400 + head.len() + 1);
        text.push_str(&head);
        text.push('\n');
        for (s, r) in specs.iter().zip(&results) {
            text.push_str(&row(s, &r.outcome));
            text.push('\n');
        }
        let p = batch_path(out, b);
        write_atomic(&p, text.as_bytes()).map_err(|e| out_err(&p, e))?;
        done_steps += jobs.iter().map(|j| crate::model::start_sequence::run_steps(&j.cfg)).sum::<u64>();
        manifest.batches_done = b + 1;
        write_manifest(&manifest)?;
        progress(at(done_steps.min(total_steps), true, z - lo));
        manifest.timings.write_s += t2.elapsed().as_secs_f64();
        new_batches += 1;
        if abort_after == Some(new_batches) && b + 1 < n_batches {
            return Err(RunError::Aborted(new_batches));
        }
    }
    // the shard's results.csv: all batches, one header
    let t3 = Instant::now();
    let mut all = String::new();
    all.push_str(&head);
    all.push('\n');
    for b in 0..n_batches {
        let p = batch_path(out, b);
        let text = std::fs::read_to_string(&p).map_err(|e| out_err(&p, e))?;
        let mut lines = text.lines();
        if lines.next() != Some(head.as_str()) {
            return Err(RunError::Refused(format!("{} has another header: the folder mixes studies", p.display())));
        }
        for l in lines {
            all.push_str(l);
            all.push('\n');
        }
    }
    super::dataset::write_results(out, &all)
        .map_err(|e| RunError::Output { path: out.display().to_string(), message: e })?;
    manifest.timings.write_s += t3.elapsed().as_secs_f64();
    manifest.complete = true;
    manifest.provenance.finished_utc = crate::io::utc_iso();
    write_manifest(&manifest)?;
    Ok(manifest)
}
