//! The CPU engines: rayon over instances, each instance the model of `src/model/` in f64 or f32.
//!
//! Instances that share their discrete choices ([`block_key`]) run in blocks of [`LANES`], one per
//! SIMD lane ([`crate::model::block`]); a lane computes bit for bit what the instance computes alone.
//! Traced instances, replay-mode instances and the few left over from a group run one by one.

use super::{Engine, EngineError, Job, JobResult, Progress};
use crate::model::block::{BlockKey, block_key, gather};
use crate::model::{Instance, Real, run_instance};
use rayon::prelude::*;
use std::collections::HashMap;
use std::marker::PhantomData;
use std::sync::atomic::{AtomicU64, Ordering};

/// Instances per block.
pub const LANES: usize = 8;

/// A group's remainder smaller than this runs instance by instance (a block costs about as much as
/// a few single instances, whatever its number of used lanes).
pub const MIN_BLOCK: usize = 3;

pub struct CpuEngine<T> {
    /// Run groups of equal-keyed instances in blocks (true by default; false runs every instance alone,
    /// the reference the block path is tested against).
    pub blocks: bool,
    _t: PhantomData<T>,
}

impl<T: Real> CpuEngine<T> {
    pub fn new() -> Self {
        Self { blocks: true, _t: PhantomData }
    }
}

impl<T: Real> Default for CpuEngine<T> {
    fn default() -> Self {
        Self::new()
    }
}

/// One unit of work: a single instance or a block, by job index.
enum Task {
    Single(usize),
    Block(Vec<usize>),
}

/// Groups the jobs into blocks and singles; returns the tasks and the scalar instances the blocks
/// are gathered from.
fn plan<T: Real<Mask = bool, Word = u32>>(jobs: &[Job], blocks: bool) -> (Vec<Task>, Vec<Option<Instance<T>>>) {
    let built: Vec<Option<Instance<T>>> = jobs
        .par_iter()
        .map(|j| (blocks && !j.trace).then(|| Instance::<T>::new(j.cfg, j.replay.clone())))
        .collect();
    let mut tasks = Vec::new();
    let mut groups: Vec<Vec<usize>> = Vec::new();
    let mut index: HashMap<BlockKey, usize> = HashMap::new();
    for (i, inst) in built.iter().enumerate() {
        match inst.as_ref().and_then(block_key) {
            Some(key) => {
                let g = *index.entry(key).or_insert_with(|| {
                    groups.push(Vec::new());
                    groups.len() - 1
                });
                groups[g].push(i);
            }
            None => tasks.push(Task::Single(i)),
        }
    }
    for g in groups {
        for chunk in g.chunks(LANES) {
            if chunk.len() >= MIN_BLOCK {
                tasks.push(Task::Block(chunk.to_vec()));
            } else {
                tasks.extend(chunk.iter().map(|&i| Task::Single(i)));
            }
        }
    }
    (tasks, built)
}

/// Runs one block to its end; the outcomes of its jobs in lane order.
fn run_block<T: Real<Mask = bool, Word = u32>>(xs: &[&Instance<T>], jobs: &[&Job]) -> Vec<JobResult> {
    let mut b = gather::<T, LANES>(xs);
    while b.step() {}
    jobs.iter()
        .enumerate()
        .map(|(lane, j)| JobResult { outcome: b.lane_outcome(lane, j.cfg.machine.t_r_s()), trace: Vec::new() })
        .collect()
}

impl<T: Real<Mask = bool, Word = u32>> Engine for CpuEngine<T> {
    fn describe(&self) -> String {
        let bits = std::mem::size_of::<T>() * 8;
        let lanes = if self.blocks { format!(", blocks of {LANES}") } else { String::new() };
        format!("cpu (f{bits}, rayon, {} threads{lanes})", rayon::current_num_threads())
    }

    fn run(&mut self, jobs: &[Job], trace_every: u32, progress: Progress) -> Result<Vec<JobResult>, EngineError> {
        let total = super::total_steps(jobs);
        let (tasks, built) = plan::<T>(jobs, self.blocks);
        let done = AtomicU64::new(0);
        let (tx, rx) = std::sync::mpsc::channel::<u64>();
        let finished = std::thread::scope(|scope| {
            let worker = scope.spawn(|| {
                tasks
                    .par_iter()
                    .map_with(tx, |tx, task| {
                        let out = match task {
                            Task::Single(i) => {
                                let j = &jobs[*i];
                                let (outcome, trace) =
                                    run_instance::<T>(j.cfg, j.replay.clone(), if j.trace { trace_every } else { 0 });
                                vec![(*i, JobResult { outcome, trace })]
                            }
                            Task::Block(idx) => {
                                let xs: Vec<&Instance<T>> =
                                    idx.iter().map(|&i| built[i].as_ref().expect("planned instance")).collect();
                                let js: Vec<&Job> = idx.iter().map(|&i| &jobs[i]).collect();
                                idx.iter().copied().zip(run_block(&xs, &js)).collect()
                            }
                        };
                        let _ = tx.send(out.iter().map(|(i, _)| jobs[*i].cfg.sim.n_steps()).sum());
                        out
                    })
                    .collect::<Vec<_>>()
            });
            // progress on this thread, as instances finish
            for n in rx {
                let d = done.fetch_add(n, Ordering::Relaxed) + n;
                progress(d, total);
            }
            worker.join().expect("a CPU worker panicked")
        });
        let mut results: Vec<Option<JobResult>> = (0..jobs.len()).map(|_| None).collect();
        for (i, r) in finished.into_iter().flatten() {
            results[i] = Some(r);
        }
        Ok(results.into_iter().map(|r| r.expect("every job ran")).collect())
    }
}
