//! A run's batches through the engine: expanded, simulated, written behind by a writer thread, each
//! counted in the manifest once it is durable; a resumed run skips the batches its folder holds.
//!
//! What a batch costs in flight: its instances' ids and outcomes. An engine that streams
//! ([`crate::engine::Engine::chunk_hint`], the CPU engines) is fed the batch in chunks, each expanded
//! to its configurations just before it runs and dropped after; an engine that takes the whole batch
//! at once (a GPU's dispatch) gets it expanded ahead, while the batch before it simulates. The writer
//! expands each row's inputs again from its id.

use super::dataset::{DatasetError, ResultsWriter};
use super::error::StudyError;
use super::expand::{InstanceSpec, Plan};
use super::manifest::{Manifest, RunError, RunProgress, out_err};
use super::refine_plan::Criterion;
use super::results::Cell;
use super::row::cells;
use crate::engine::{Engine, Job};
use crate::model::Outcome;
use std::path::Path;
use std::time::Instant;

/// A run's batches: the engine, the results writer (moved to the writer thread while batches run),
/// the manifest that counts what is durable, and where a resumed run starts. Batches are numbered
/// over the whole run, in the order they run; those a resumed folder already holds are skipped.
pub struct Pipeline<'a> {
    pub plan: &'a Plan,
    pub(super) engine: &'a mut dyn Engine,
    pub out: &'a Path,
    pub(super) results: Option<ResultsWriter>,
    pub manifest: Manifest,
    pub batch_size: u64,
    /// Batches the folder held when this run started.
    pub skip: u64,
    /// The run-wide number of the next batch.
    pub(super) next: u64,
    pub(super) progress: &'a mut dyn FnMut(RunProgress),
    pub(super) abort_after: Option<u64>,
    pub(super) new_batches: u64,
    pub(super) done_steps: u64,
    pub(super) steps_total: u64,
    pub(super) instances_done: u64,
    pub(super) instances_total: u64,
    pub(super) steps_max: u64,
}

/// A batch on its way to the writer: its run-wide number, its instances' ids and their outcomes.
type Written = (u64, Vec<u64>, Vec<Outcome>);

impl Pipeline<'_> {
    pub(super) fn write_manifest(&self) -> Result<(), RunError> {
        Ok(self.manifest.write(self.out)?)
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
    /// k − 1 is written (the writer thread, [`write_batches`]: rows appended and synced, then
    /// acknowledged; the manifest counts a batch only once it is acknowledged, [`Self::acknowledged`]).
    /// At most one batch waits for the writer. The test hook `abort_after` waits for each
    /// acknowledgement, so an aborted run has written exactly that many batches.
    pub fn run(
        &mut self,
        n_batches: u64,
        batch_ids: &(dyn Fn(u64) -> Vec<u64> + Sync),
        criterion: Option<&Criterion>,
        last: bool,
    ) -> Result<Vec<(u64, bool)>, RunError> {
        let first = self.next;
        self.next += n_batches;
        let held = self.count_held(first, n_batches, batch_ids);
        if held == n_batches {
            return Ok(Vec::new());
        }
        let plan = self.plan;
        let out = self.out;
        let end = Batches { first, n: n_batches, last };
        let expand = |b: u64| expand_batch(plan, batch_ids(b));
        // a streaming engine's chunk; `None`: the whole batch, expanded ahead
        let chunk = self.engine.chunk_hint();
        let mut values: Vec<(u64, bool)> = Vec::new();
        let results = self.results.take().expect("the results writer");
        let parallel = !self.engine.uses_host_threads();
        let finished = std::thread::scope(|scope| -> Result<ResultsWriter, RunError> {
            let (to_writer, batches) = std::sync::mpsc::sync_channel::<Written>(1);
            let (to_main, acks) = std::sync::mpsc::channel::<Result<Ack, DatasetError>>();
            let writer = scope.spawn(move || write_batches(results, plan, parallel, batches, to_main));
            let mut next = if chunk.is_none() { Some(expand(held)).transpose()? } else { None };
            for b in held..n_batches {
                let (ids, outcomes) = match chunk {
                    None => {
                        let (specs, expand_s) = next.take().expect("expanded ahead");
                        self.manifest.timings.expand_s += expand_s;
                        let ahead = (b + 1 < n_batches).then(|| scope.spawn(move || expand(b + 1)));
                        let outcomes = self.simulate(&specs, criterion, &mut values)?;
                        if let Some(h) = ahead {
                            next = Some(h.join().expect("the expansion thread")?);
                        }
                        (specs.iter().map(|s| s.id).collect::<Vec<u64>>(), outcomes)
                    }
                    Some(n) => {
                        let ids = batch_ids(b);
                        let mut outcomes = Vec::with_capacity(ids.len());
                        for part in ids.chunks(n.max(1)) {
                            let (specs, expand_s) = expand_batch(plan, part.to_vec())?;
                            self.manifest.timings.expand_s += expand_s;
                            outcomes.extend(self.simulate(&specs, criterion, &mut values)?);
                        }
                        (ids, outcomes)
                    }
                };
                if to_writer.send((first + b, ids, outcomes)).is_err() {
                    break; // the writer stopped on an error: its acknowledgement says which
                }
                if self.abort_after.is_some() {
                    let ack = acks.recv().map_err(|_| out_err(out, "the results writer stopped"))?;
                    self.acknowledged(ack, end)?;
                }
                while let Ok(ack) = acks.try_recv() {
                    self.acknowledged(ack, end)?;
                }
            }
            drop(to_writer);
            let results = writer.join().expect("the results writer");
            while let Ok(ack) = acks.recv() {
                self.acknowledged(ack, end)?;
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

    /// Counts the batches among `first … first + n_batches` that a resumed folder holds (they are
    /// not run) into the progress; returns how many.
    fn count_held(&mut self, first: u64, n_batches: u64, batch_ids: &dyn Fn(u64) -> Vec<u64>) -> u64 {
        let held = self.skip.saturating_sub(first).min(n_batches);
        for b in 0..held {
            let n = batch_ids(b).len() as u64;
            self.instances_done += n;
            self.done_steps += n * self.steps_max;
        }
        held
    }

    /// Simulates a batch (or a streaming engine's chunk of one) on the engine, reporting its progress
    /// as it goes; with `criterion`, records for each instance whether it holds.
    fn simulate(
        &mut self,
        specs: &[InstanceSpec],
        criterion: Option<&Criterion>,
        values: &mut Vec<(u64, bool)>,
    ) -> Result<Vec<Outcome>, RunError> {
        let plan = self.plan;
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
        let progress = &mut self.progress;
        let outcomes = self.engine.run(&jobs, 0, &mut |d, _| progress(report(d)))?;
        self.manifest.timings.simulate_s += t1.elapsed().as_secs_f64();
        self.done_steps += jobs.iter().map(|j| crate::model::start_sequence::run_steps(j.cfg)).sum::<u64>();
        if let Some(c) = criterion {
            values.extend(specs.iter().zip(&outcomes).map(|(s, r)| (s.id, c.holds_outcome(&r.outcome, &s.cfg))));
        }
        Ok(outcomes.into_iter().map(|r| r.outcome).collect())
    }

    /// A written batch: counted in the manifest (written before anything else counts it), reported,
    /// and the abort hook asked.
    fn acknowledged(&mut self, ack: Result<Ack, DatasetError>, end: Batches) -> Result<(), RunError> {
        let ack = ack.map_err(|source| RunError::Results { path: self.out.display().to_string(), source })?;
        self.manifest.timings.write_s += ack.write_s;
        self.manifest.results_bytes = ack.bytes;
        self.manifest.batches_done = ack.batch + 1;
        self.write_manifest()?;
        self.instances_done += ack.instances;
        let now = self.at(self.done_steps, true);
        (self.progress)(now);
        self.new_batches += 1;
        if self.abort_after == Some(self.new_batches) && !(end.last && ack.batch + 1 == end.first + end.n) {
            return Err(RunError::Aborted(self.new_batches));
        }
        Ok(())
    }
}

/// The batches one [`Pipeline::run`] runs: from run-wide batch `first`, `n` of them, and whether
/// they are the run's last.
#[derive(Clone, Copy)]
struct Batches {
    first: u64,
    n: u64,
    last: bool,
}

/// The writer's acknowledgement of a batch made durable: its run-wide number, the length of the
/// results part after it, its instances and the seconds writing took.
struct Ack {
    batch: u64,
    bytes: u64,
    instances: u64,
    write_s: f64,
}

/// A batch's instances, expanded in parallel (an instance refinement adds between grid values is
/// validated here: the plan validated the grid's), and the seconds it took.
fn expand_batch(plan: &Plan, ids: Vec<u64>) -> Result<(Vec<InstanceSpec>, f64), StudyError> {
    use rayon::prelude::*;
    let t = Instant::now();
    let specs = ids
        .into_par_iter()
        .map(|id| {
            let spec = plan.instance(id)?;
            if id >= plan.n_instances {
                crate::model::check::validate_runnable(&spec.cfg).map_err(|e| StudyError::Config {
                    context: format!("refined instance {id} (variant {})", spec.variant),
                    source: e,
                })?;
            }
            Ok(spec)
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok((specs, t.elapsed().as_secs_f64()))
}

/// The writer thread: each batch's rows appended to the results and synced, then acknowledged;
/// stops at the first error (its acknowledgement carries it) and hands the writer back. Each row's
/// inputs are expanded again from its id (as deterministic as the first time). Beside a GPU
/// (`parallel`) the host's cores are free: rows are formatted in parallel, in chunks; beside the CPU
/// engine the writer is one thread sharing the cores with the simulation.
fn write_batches(
    mut results: ResultsWriter,
    plan: &Plan,
    parallel: bool,
    batches: std::sync::mpsc::Receiver<Written>,
    to_main: std::sync::mpsc::Sender<Result<Ack, DatasetError>>,
) -> ResultsWriter {
    use rayon::prelude::*;
    let types = super::row::layout(plan);
    let spec = |id: u64| plan.instance(id).expect("an instance that expanded for the engine expands again");
    let format = |(id, o): (&u64, &Outcome)| -> Result<(Vec<u8>, Vec<Cell>), DatasetError> {
        let c = cells(&spec(*id), o, &types);
        let (mut line, mut scratch) = (Vec::with_capacity(512), String::new());
        super::dataset::format_row(&c, &mut line, &mut scratch)?;
        Ok((line, c))
    };
    for (batch, ids, outcomes) in batches {
        let t = Instant::now();
        let wrote = if parallel {
            ids.chunks(4096).zip(outcomes.chunks(4096)).try_for_each(|(s, o)| {
                let rows: Vec<_> = s.par_iter().zip(o).map(format).collect::<Result<_, _>>()?;
                rows.iter().try_for_each(|(line, c)| results.push_formatted(line, c))
            })
        } else {
            ids.iter().zip(&outcomes).try_for_each(|(id, o)| results.push(&cells(&spec(*id), o, &types)))
        }
        .and_then(|_| results.sync());
        let failed = wrote.is_err();
        let instances = ids.len() as u64;
        let ack = wrote.map(|bytes| Ack { batch, bytes, instances, write_s: t.elapsed().as_secs_f64() });
        if to_main.send(ack).is_err() || failed {
            break;
        }
    }
    results
}
