//! Running a study into a folder: its lock, the batch size, whether the folder may be resumed, and
//! the run itself — this shard's instances in batches through the [`Pipeline`] (a refined study's
//! grid and rounds through [`super::refine_run`]), each batch's rows appended to the results parts
//! and made durable before the manifest counts them, so a rerun into the same folder continues after
//! the last complete batch (after checking the fingerprint). Memory holds one batch and one Parquet
//! row group.

use super::dataset::ResultsWriter;
use super::expand::Plan;
use super::manifest::out_err;
pub use super::manifest::{
    CLUSTER_VARS, MANIFEST_FILE, Manifest, ManifestError, Provenance, RefineRecord, RunError, RunProgress, Shard,
    ShardError, Timings,
};
use super::pipeline::Pipeline;
use super::row::{columns, header};
pub use crate::GIT_REVISION;
use crate::engine::Engine;
use std::path::Path;
use std::time::Instant;

/// The output folder's lock file: an exclusive advisory lock (`flock`) held for the whole run, so two
/// runs into one folder (a requeued Slurm task beside a running one) never both write it. The OS
/// releases it when the process ends, however it ends: a killed run never leaves the folder stuck.
/// The file holds the holder's pid, host and start time, for the refusal's message.
pub const LOCK_FILE: &str = ".mrasweep.lock";

/// A held output-folder lock; dropping it releases the folder — and removes the lock file once the
/// run it guarded is complete, so a finished folder holds its results only.
#[derive(Debug)]
pub struct FolderLock {
    _file: std::fs::File,
    path: std::path::PathBuf,
    /// This run created the lock file (and perhaps the folder): a refusal removes what it created.
    created: (bool, bool),
    /// Remove the lock file when released (set once the run is complete).
    remove: bool,
}

impl Drop for FolderLock {
    fn drop(&mut self) {
        if self.remove {
            let _ = std::fs::remove_file(&self.path);
        }
    }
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
        if out.exists() && !out.is_dir() {
            return Err(RunError::Refused(format!(
                "--out {} exists and is not a folder: give a folder",
                out.display()
            )));
        }
        let created_dir = !out.exists();
        std::fs::create_dir_all(out).map_err(|e| out_err(out, e))?;
        let p = out.join(LOCK_FILE);
        let created_file = !p.exists();
        let file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&p)
            .map_err(|e| out_err(&p, e))?;
        let mut lock = Self::take(out, file)?;
        lock.created = (created_dir, created_file);
        Ok(lock)
    }

    /// Writes the holder (pid, host, start time) into the lock file, for another run's refusal:
    /// done once this run is accepted, so that a refused run changes nothing.
    pub fn stamp(&mut self) -> Result<(), RunError> {
        use std::io::{Seek, Write};
        let who = format!("pid {} on {}, since {}", std::process::id(), crate::io::host_name(), crate::io::utc_iso());
        let f = &mut self._file;
        f.set_len(0)
            .and_then(|_| f.rewind())
            .and_then(|_| f.write_all(who.as_bytes()))
            .map_err(|e| out_err(&self.path, e))
    }

    /// A refused run: removes the lock file and the folder if this run created them, leaving the
    /// folder as it found it.
    fn refused(mut self) {
        let (dir, file) = self.created;
        self.remove = file;
        let folder = self.path.parent().map(Path::to_path_buf);
        drop(self);
        if let (true, Some(d)) = (dir, folder) {
            let _ = std::fs::remove_dir(d); // only if empty
        }
    }

    /// Marks the guarded run complete: the lock file goes when the lock is released.
    pub fn complete(&mut self) {
        self.remove = true;
    }

    /// Takes the lock of the open lock file, or refuses naming its holder.
    fn take(out: &Path, mut file: std::fs::File) -> Result<Self, RunError> {
        use std::io::Read;
        match file.try_lock() {
            Ok(()) => Ok(Self { _file: file, path: out.join(LOCK_FILE), created: (false, false), remove: false }),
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
    // a folder without a readable manifest is not resumed (the run's resume check refuses an
    // unreadable one, naming it): its batch size does not apply
    let folder = Manifest::read(out).ok().filter(|m| m.batch_size > 0);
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
/// study, shard and batch size, and — once a batch is done and more are to come — the same mrasweep
/// build and engine numerics, so one folder never mixes results of two builds or of f32 and f64.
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
    if !Manifest::path(out).exists() {
        let holds_more = |d: std::fs::ReadDir| d.flatten().any(|e| e.file_name() != LOCK_FILE);
        if out.exists() && std::fs::read_dir(out).map(holds_more).unwrap_or(false) {
            return Err(RunError::Refused(format!(
                "--out {} exists, is not empty and holds no manifest.json: choose another folder",
                out.display()
            )));
        }
        return Ok(Resume::Fresh);
    }
    let m = match Manifest::read(out) {
        Ok(m) => m,
        Err(e @ ManifestError::Parse { .. }) => return Err(RunError::Refused(format!("{e}; choose another --out"))),
        Err(e) => return Err(e.into()),
    };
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
    // a complete folder mixes nothing: any build of this study redraws its report from its rows
    if done > 0 && then != now && !complete {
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
    let mut lock = FolderLock::acquire(out)?;
    let resume = match resume_point(out, plan, shard, batch_size, &engine.numerics()) {
        Ok(r) => r,
        Err(e) => {
            lock.refused();
            return Err(e);
        }
    };
    lock.stamp()?;
    let (lo, hi) = match &plan.refine {
        None => shard.range(plan.n_instances),
        Some(rp) => rp.shard_cells(shard),
    };
    if resume == Resume::Complete {
        let m = already_complete(out, plan)?;
        lock.complete();
        return Ok((m, lock));
    }
    let skip = match resume {
        Resume::After { batches, .. } => batches,
        _ => 0,
    };
    if skip > 0 {
        say_resuming(plan, out, skip, batch_size, hi - lo);
    }
    let steps_max = plan.variants.iter().map(|v| crate::model::start_sequence::run_steps(&v.1)).max().unwrap_or(0);
    let manifest = Manifest {
        batches_done: skip,
        ..Manifest::start(plan, engine, shard, (lo, hi), (batch_size, batch_size_from), steps_max)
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
    manifest.write(out)?;
    lock.complete();
    Ok((manifest, lock))
}

/// A folder that holds this study's complete results: nothing runs, its manifest takes the study
/// file's presentation keys (the same fingerprint: at most labels, titles and panel order differ),
/// and the report is drawn again.
fn already_complete(out: &Path, plan: &Plan) -> Result<Manifest, RunError> {
    let mut m = Manifest::read(out)?;
    eprintln!(
        "{}: holds this study's complete results already; nothing to run (the report is rewritten)",
        out.display()
    );
    // the same fingerprint: at most the presentation keys differ (labels, titles, panel
    // order), and the report is drawn with the file's
    if m.study != plan.file {
        m.study = plan.file.clone();
        m.write(out)?;
    }
    Ok(m)
}

/// Says how far the earlier run into `out` got.
fn say_resuming(plan: &Plan, out: &Path, skip: u64, batch_size: u64, n: u64) {
    let done = match &plan.refine {
        None => (skip * batch_size).min(n).to_string(),
        Some(_) => format!("{skip} batches of {batch_size}"),
    };
    let of = if plan.refine.is_none() { format!(" of {}", n) } else { String::new() };
    eprintln!(
        "resuming: {done}{of} instances done in {} by an earlier run of this study; running the rest",
        out.display()
    );
}

impl Manifest {
    /// The manifest of a run starting now: the study, the build, the engine, this shard's ids and
    /// its batches, nothing durable yet.
    fn start(
        plan: &Plan,
        engine: &dyn Engine,
        shard: Shard,
        ids: (u64, u64),
        (batch_size, batch_size_from): (u64, &str),
        steps_max: u64,
    ) -> Self {
        Manifest {
            schema_version: super::results::SCHEMA_VERSION,
            study: plan.file.clone(),
            fingerprint: plan.fingerprint.clone(),
            tool_version: env!("CARGO_PKG_VERSION").into(),
            git_revision: GIT_REVISION.into(),
            engine: engine.describe(),
            numerics: engine.numerics(),
            instances_total: plan.n_instances,
            shard,
            ids,
            batch_size,
            batch_size_from: batch_size_from.to_string(),
            batches_done: 0,
            results_bytes: 0,
            complete: false,
            timings: Timings::default(),
            steps_per_instance_max: steps_max,
            provenance: Provenance::now(),
            refine: None,
        }
    }
}
