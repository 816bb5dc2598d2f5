//! Running a study: this shard's instances in batches, each batch's rows appended to the results
//! parts and made durable before the manifest counts them, so a rerun into the same folder continues
//! after the last complete batch (after checking the fingerprint). Memory holds one batch and one
//! Parquet row group.

use super::dataset::{DatasetError, ResultsWriter};
use super::error::StudyError;
use super::expand::InstanceSpec;
use super::expand::Plan;
use super::results::Cell;
use super::row::{cells, columns, header};
use crate::engine::{Engine, EngineError, Job, JobResult};
use crate::io::write_atomic;
use serde::{Deserialize, Serialize};
use std::path::Path;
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
    /// Reading, checking and validating the study before the run, and choosing the engine (0 in
    /// manifests before it was recorded; not part of a merge's sums).
    #[serde(default)]
    pub plan_s: f64,
    pub expand_s: f64,
    pub simulate_s: f64,
    pub write_s: f64,
    /// The report: reading the results back (one pass) and drawing the figures and summary.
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
    pub refine: Option<super::refine_run::RefineRecord>,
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

pub use crate::GIT_REVISION;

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
    /// The results tables.
    #[error("writing {path}: {source}")]
    Results { path: String, source: super::dataset::DatasetError },
    /// The test hook `MRASWEEP_ABORT_AFTER_BATCHES` stopped the run as an interruption would.
    #[error("aborted after {0} batch(es) (MRASWEEP_ABORT_AFTER_BATCHES)")]
    Aborted(u64),
}

fn out_err(p: &Path, e: impl ToString) -> RunError {
    RunError::Output { path: p.display().to_string(), message: e.to_string() }
}

/// The output folder's lock file: an exclusive advisory lock (`flock`) held for the whole run, so two
/// runs into one folder (a requeued Slurm task beside a running one) never both write it. The OS
/// releases it when the process ends, however it ends: a killed run never leaves the folder stuck.
/// The file holds the holder's pid, host and start time, for the refusal's message.
pub const LOCK_FILE: &str = ".mrasweep.lock";

/// A held output-folder lock; dropping it releases the folder.
#[derive(Debug)]
pub struct FolderLock {
    _file: std::fs::File,
}

impl FolderLock {
    /// Refuses at once when another run holds `out`, creating nothing (a run checks this before it
    /// plans the study, which at millions of instances takes seconds; it takes the lock itself later).
    pub fn check_free(out: &Path) -> Result<(), RunError> {
        match std::fs::OpenOptions::new().read(true).write(true).open(out.join(LOCK_FILE)) {
            Ok(file) => Self::take(out, file).map(drop),
            Err(_) => Ok(()), // no lock file: nobody holds the folder
        }
    }

    /// Creates `out` if needed and takes its lock, or refuses at once, naming the holder.
    pub fn acquire(out: &Path) -> Result<Self, RunError> {
        use std::io::{Seek, Write};
        if out.exists() && !out.is_dir() {
            return Err(RunError::Refused(format!(
                "--out {} exists and is not a folder: give a folder",
                out.display()
            )));
        }
        std::fs::create_dir_all(out).map_err(|e| out_err(out, e))?;
        let p = out.join(LOCK_FILE);
        let file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&p)
            .map_err(|e| out_err(&p, e))?;
        let mut lock = Self::take(out, file)?;
        let who = format!("pid {} on {}, since {}", std::process::id(), crate::io::host_name(), crate::io::utc_iso());
        let f = &mut lock._file;
        f.set_len(0).and_then(|_| f.rewind()).and_then(|_| f.write_all(who.as_bytes())).map_err(|e| out_err(&p, e))?;
        Ok(lock)
    }

    /// Takes the lock of the open lock file, or refuses naming its holder.
    fn take(out: &Path, mut file: std::fs::File) -> Result<Self, RunError> {
        use std::io::Read;
        match file.try_lock() {
            Ok(()) => Ok(Self { _file: file }),
            Err(std::fs::TryLockError::WouldBlock) => {
                let mut holder = String::new();
                let _ = file.read_to_string(&mut holder);
                let holder = holder.trim();
                Err(RunError::Refused(format!(
                    "--out {} is in use by another run ({}): wait for it, or choose another --out",
                    out.display(),
                    if holder.is_empty() { "holder unknown" } else { holder }
                )))
            }
            Err(std::fs::TryLockError::Error(e)) => Err(out_err(&out.join(LOCK_FILE), e)),
        }
    }
}

/// The batch size a run into `out` uses: `--batch-size` when given; else the folder's, when it holds
/// a manifest (a resume keeps its batches whatever the engine); else the engine's rule.
pub fn choose_batch_size(given: Option<u64>, out: &Path, engine: &dyn Engine) -> (u64, String) {
    if let Some(n) = given {
        return (n, "--batch-size".into());
    }
    let folder = std::fs::read_to_string(out.join("manifest.json"))
        .ok()
        .and_then(|t| serde_json::from_str::<Manifest>(&t).ok())
        .filter(|m| m.batch_size > 0);
    match folder {
        Some(m) => (
            m.batch_size,
            format!(
                "the folder's ({})",
                if m.batch_size_from.is_empty() { "as it was started" } else { &m.batch_size_from }
            ),
        ),
        None => engine.batch_hint(),
    }
}

/// Where a run into a folder starts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Resume {
    /// Nothing there yet.
    Fresh,
    /// An interrupted run: this many batches are done and the results part holds this many bytes.
    After { batches: u64, results_bytes: u64 },
    /// The folder holds the whole shard's results already.
    Complete,
}

/// Reads an existing manifest in `out` and decides whether this run may continue there: the same
/// study, shard and batch size, and — once a batch is done — the same mrasweep build and engine
/// numerics, so one folder never mixes results of two builds or of f32 and f64.
pub fn resume_point(
    out: &Path,
    plan: &Plan,
    shard: Shard,
    batch_size: u64,
    numerics: &str,
) -> Result<Resume, RunError> {
    if out.exists() && !out.is_dir() {
        return Err(RunError::Refused(format!("--out {} exists and is not a folder: give a folder", out.display())));
    }
    let mpath = out.join("manifest.json");
    if !mpath.exists() {
        let holds_more = |d: std::fs::ReadDir| d.flatten().any(|e| e.file_name() != LOCK_FILE);
        if out.exists() && std::fs::read_dir(out).map(holds_more).unwrap_or(false) {
            return Err(RunError::Refused(format!(
                "--out {} exists, is not empty and holds no manifest.json: choose another folder",
                out.display()
            )));
        }
        return Ok(Resume::Fresh);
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
    let complete = m.complete && out.join("results.csv").exists();
    let done = if complete || out.join(super::dataset::CSV_PART).exists() { m.batches_done } else { 0 };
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
    Ok(if complete {
        Resume::Complete
    } else if done > 0 {
        Resume::After { batches: done, results_bytes: m.results_bytes }
    } else {
        Resume::Fresh
    })
}

/// Runs the shard into `out`, holding its [`FolderLock`] (returned, so the caller can keep the folder
/// while it writes the report). `progress(done, total)` counts instance-steps; `abort_after` (tests)
/// stops the process after that many new batches, as an interruption would. A study with
/// `[refine]` runs its grid and then its refinement rounds ([`super::refine_run`]), each round a
/// sequence of batches like any other.
pub fn run_study(
    plan: &Plan,
    shard: Shard,
    (batch_size, batch_size_from): (u64, &str),
    out: &Path,
    engine: &mut dyn Engine,
    progress: &mut dyn FnMut(RunProgress),
    abort_after: Option<u64>,
) -> Result<(Manifest, FolderLock), RunError> {
    let lock = FolderLock::acquire(out)?;
    let resume = resume_point(out, plan, shard, batch_size, &engine.numerics())?;
    let (lo, hi) = match &plan.refine {
        None => shard.range(plan.n_instances),
        Some(rp) => rp.shard_cells(shard),
    };
    let mpath = out.join("manifest.json");
    if resume == Resume::Complete {
        let text = std::fs::read_to_string(&mpath).map_err(|e| out_err(&mpath, e))?;
        let m: Manifest = serde_json::from_str(&text).map_err(|e| out_err(&mpath, e))?;
        return Ok((m, lock));
    }
    let skip = match resume {
        Resume::After { batches, .. } => batches,
        _ => 0,
    };
    let steps_max = plan.variants.iter().map(|v| crate::model::start_sequence::run_steps(&v.1)).max().unwrap_or(0);
    let manifest = Manifest {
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
        batch_size_from: batch_size_from.to_string(),
        batches_done: skip,
        results_bytes: 0,
        complete: false,
        timings: Timings::default(),
        steps_per_instance_max: steps_max,
        provenance: Provenance::now(),
        refine: None,
    };
    let head = header(plan);
    let results_err = |source| RunError::Results { path: out.display().to_string(), source };
    let t_open = Instant::now();
    let mut results = match resume {
        Resume::After { results_bytes, .. } => ResultsWriter::resume(out, columns(plan), &head, results_bytes),
        _ => ResultsWriter::create(out, columns(plan), &head),
    }
    .map_err(results_err)?;
    let mut p = Pipeline {
        plan,
        engine,
        out,
        results: None,
        manifest,
        batch_size,
        skip,
        next: 0,
        progress,
        abort_after,
        new_batches: 0,
        done_steps: 0,
        steps_total: 0,
        instances_done: 0,
        instances_total: 0,
        steps_max,
    };
    p.manifest.results_bytes = results.sync().map_err(results_err)?;
    p.results = Some(results);
    p.write_manifest()?;
    p.manifest.timings.write_s += t_open.elapsed().as_secs_f64();
    match &plan.refine {
        None => {
            let n_batches = (hi - lo).div_ceil(batch_size);
            p.grow(hi - lo);
            let ids = |b: u64| (lo + b * batch_size..(lo + (b + 1) * batch_size).min(hi)).collect();
            p.run(n_batches, &ids, None, true)?;
        }
        Some(rp) => {
            let record = super::refine_run::run_rounds(&mut p, rp, (lo, hi))?;
            p.manifest.refine = Some(record);
        }
    }
    let results = p.results.take().expect("the writer is back after every run of batches");
    let mut manifest = p.manifest;
    let t3 = Instant::now();
    results.finish().map_err(results_err)?;
    manifest.timings.write_s += t3.elapsed().as_secs_f64();
    manifest.complete = true;
    manifest.provenance.finished_utc = crate::io::utc_iso();
    write_atomic(&mpath, serde_json::to_string_pretty(&manifest).expect("serialisable").as_bytes())
        .map_err(|e| out_err(&mpath, e))?;
    Ok((manifest, lock))
}

/// A run's batches: the engine, the results writer (moved to the writer thread while batches run),
/// the manifest that counts what is durable, and where a resumed run starts. Batches are numbered
/// over the whole run, in the order they run; those a resumed folder already holds are skipped.
pub struct Pipeline<'a> {
    pub plan: &'a Plan,
    engine: &'a mut dyn Engine,
    pub out: &'a Path,
    results: Option<ResultsWriter>,
    pub manifest: Manifest,
    pub batch_size: u64,
    /// Batches the folder held when this run started.
    pub skip: u64,
    /// The run-wide number of the next batch.
    next: u64,
    progress: &'a mut dyn FnMut(RunProgress),
    abort_after: Option<u64>,
    new_batches: u64,
    done_steps: u64,
    steps_total: u64,
    instances_done: u64,
    instances_total: u64,
    steps_max: u64,
}

/// A batch on its way to the writer: its run-wide number, its instances and their outcomes.
type Written = (u64, Vec<InstanceSpec>, Vec<JobResult>);

impl Pipeline<'_> {
    fn write_manifest(&self) -> Result<(), RunError> {
        let mpath = self.out.join("manifest.json");
        write_atomic(&mpath, serde_json::to_string_pretty(&self.manifest).expect("serialisable").as_bytes())
            .map_err(|e| out_err(&mpath, e))
    }

    /// Counts `n` more instances into the progress totals (a refinement knows a round's size only
    /// once the round before it is done).
    pub fn grow(&mut self, n: u64) {
        self.instances_total += n;
        self.steps_total += n * self.steps_max;
    }

    fn at(&self, steps_done: u64, batch_written: bool) -> RunProgress {
        RunProgress {
            steps_done: steps_done.min(self.steps_total),
            steps_total: self.steps_total,
            batch_written,
            instances_done: self.instances_done,
            instances_total: self.instances_total,
        }
    }

    /// Runs `n_batches` batches, batch `b`'s ids being `batch_ids(b)`, after those already run.
    /// With `criterion`, returns for every instance it simulated (skipped batches excepted) whether
    /// the criterion holds. `last`: these are the run's last batches (the abort hook never stops
    /// a run after its very last batch).
    ///
    /// The pipeline: while batch k simulates, batch k + 1 is expanded (a scoped thread) and batch
    /// k − 1 is written (the writer thread: rows appended and synced, then acknowledged; the manifest
    /// counts a batch only once it is acknowledged). At most one batch waits for the writer. The test
    /// hook `abort_after` waits for each acknowledgement, so an aborted run has written exactly that
    /// many batches.
    pub fn run(
        &mut self,
        n_batches: u64,
        batch_ids: &(dyn Fn(u64) -> Vec<u64> + Sync),
        criterion: Option<&super::refine_plan::Criterion>,
        last: bool,
    ) -> Result<Vec<(u64, bool)>, RunError> {
        let first = self.next;
        self.next += n_batches;
        // batches a resumed folder holds: counted, not run
        let held = self.skip.saturating_sub(first).min(n_batches);
        for b in 0..held {
            let n = batch_ids(b).len() as u64;
            self.instances_done += n;
            self.done_steps += n * self.steps_max;
        }
        if held == n_batches {
            return Ok(Vec::new());
        }
        let plan = self.plan;
        let out = self.out;
        let results_err = |source| RunError::Results { path: out.display().to_string(), source };
        // a batch's instances, expanded in parallel (an instance refinement adds between grid values
        // is validated here: the plan validated the grid's)
        let expand = |b: u64| -> Result<(Vec<InstanceSpec>, f64), StudyError> {
            use rayon::prelude::*;
            let t = Instant::now();
            let specs = batch_ids(b)
                .into_par_iter()
                .map(|id| {
                    let spec = plan.instance(id)?;
                    if id >= plan.n_instances {
                        crate::params::validate(&spec.cfg).map_err(|e| StudyError::Config {
                            context: format!("refined instance {id} (variant {})", spec.variant),
                            source: e,
                        })?;
                    }
                    Ok(spec)
                })
                .collect::<Result<Vec<_>, _>>()?;
            Ok((specs, t.elapsed().as_secs_f64()))
        };
        let mut values: Vec<(u64, bool)> = Vec::new();
        let mut results = self.results.take().expect("the results writer");
        let parallel = !self.engine.uses_host_threads();
        let types = super::row::input_types(plan);
        let finished = std::thread::scope(|scope| -> Result<ResultsWriter, RunError> {
            let (to_writer, batches) = std::sync::mpsc::sync_channel::<Written>(1);
            let (to_main, acks) = std::sync::mpsc::channel::<Result<(u64, u64, u64, f64), DatasetError>>();
            // beside a GPU the host's cores are free: rows are formatted in parallel, in chunks; beside
            // the CPU engine the writer is one thread sharing the cores with the simulation
            let writer = scope.spawn(move || {
                use rayon::prelude::*;
                let format = |(s, r): (&InstanceSpec, &JobResult)| -> Result<(Vec<u8>, Vec<Cell>), DatasetError> {
                    let c = cells(s, &r.outcome, &types);
                    let (mut line, mut scratch) = (Vec::with_capacity(512), String::new());
                    super::dataset::format_row(&c, &mut line, &mut scratch)?;
                    Ok((line, c))
                };
                for (b, specs, outcomes) in batches {
                    let t = Instant::now();
                    let wrote = if parallel {
                        specs.chunks(4096).zip(outcomes.chunks(4096)).try_for_each(|(s, o)| {
                            let rows: Vec<_> = s.par_iter().zip(o).map(format).collect::<Result<_, _>>()?;
                            rows.iter().try_for_each(|(line, c)| results.push_formatted(line, c))
                        })
                    } else {
                        specs.iter().zip(&outcomes).try_for_each(|(s, r)| results.push(&cells(s, &r.outcome, &types)))
                    }
                    .and_then(|_| results.sync());
                    let failed = wrote.is_err();
                    let n = specs.len() as u64;
                    if to_main.send(wrote.map(|bytes| (b, bytes, n, t.elapsed().as_secs_f64()))).is_err() || failed {
                        break;
                    }
                }
                results
            });
            // a written batch: counted in the manifest, reported, and the abort hook asked
            let written = |p: &mut Self, ack: Result<(u64, u64, u64, f64), DatasetError>| -> Result<(), RunError> {
                let (b, bytes, n, write_s) = ack.map_err(results_err)?;
                p.manifest.timings.write_s += write_s;
                p.manifest.results_bytes = bytes;
                p.manifest.batches_done = b + 1;
                p.write_manifest()?;
                p.instances_done += n;
                let now = p.at(p.done_steps, true);
                (p.progress)(now);
                p.new_batches += 1;
                if p.abort_after == Some(p.new_batches) && !(last && b + 1 == first + n_batches) {
                    return Err(RunError::Aborted(p.new_batches));
                }
                Ok(())
            };
            let mut next = Some(expand(held)).transpose()?;
            for b in held..n_batches {
                let (specs, expand_s) = next.take().expect("expanded ahead");
                self.manifest.timings.expand_s += expand_s;
                let ahead = (b + 1 < n_batches).then(|| scope.spawn(move || expand(b + 1)));
                let t1 = Instant::now();
                let jobs: Vec<Job> =
                    specs.iter().map(|s| Job { cfg: &s.cfg, replay: plan.replay_for(&s.cfg), trace: false }).collect();
                let before = self.done_steps;
                let (total, done, all) = (self.steps_total, self.instances_done, self.instances_total);
                let report = move |d: u64| RunProgress {
                    steps_done: (before + d).min(total),
                    steps_total: total,
                    batch_written: false,
                    instances_done: done,
                    instances_total: all,
                };
                let outcomes = self.engine.run(&jobs, 0, &mut |d, _| (self.progress)(report(d)))?;
                self.manifest.timings.simulate_s += t1.elapsed().as_secs_f64();
                self.done_steps += jobs.iter().map(|j| crate::model::start_sequence::run_steps(j.cfg)).sum::<u64>();
                drop(jobs);
                if let Some(c) = criterion {
                    values.extend(
                        specs
                            .iter()
                            .zip(&outcomes)
                            .map(|(s, r)| (s.id, super::refine_run::holds(c, &r.outcome, &s.cfg))),
                    );
                }
                if let Some(h) = ahead {
                    next = Some(h.join().expect("the expansion thread")?);
                }
                if to_writer.send((first + b, specs, outcomes)).is_err() {
                    break; // the writer stopped on an error: its acknowledgement says which
                }
                if self.abort_after.is_some() {
                    let ack = acks.recv().map_err(|_| out_err(out, "the results writer stopped"))?;
                    written(self, ack)?;
                }
                while let Ok(ack) = acks.try_recv() {
                    written(self, ack)?;
                }
            }
            drop(to_writer);
            let results = writer.join().expect("the results writer");
            while let Ok(ack) = acks.recv() {
                written(self, ack)?;
            }
            if self.manifest.batches_done < first + n_batches {
                return Err(out_err(
                    out,
                    format!("{} of {} batches written", self.manifest.batches_done, first + n_batches),
                ));
            }
            Ok(results)
        })?;
        self.results = Some(finished);
        Ok(values)
    }
}
