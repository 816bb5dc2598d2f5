//! The CPU engines: rayon over instances, each instance the model of `src/model/` in f64 or f32.

use super::{Engine, EngineError, Job, JobResult, Progress};
use crate::model::{Real, run_instance};
use rayon::prelude::*;
use std::marker::PhantomData;
use std::sync::atomic::{AtomicU64, Ordering};

pub struct CpuEngine<T> {
    _t: PhantomData<T>,
}

impl<T: Real> CpuEngine<T> {
    pub fn new() -> Self {
        Self { _t: PhantomData }
    }
}

impl<T: Real> Default for CpuEngine<T> {
    fn default() -> Self {
        Self::new()
    }
}

impl<T: Real> Engine for CpuEngine<T> {
    fn describe(&self) -> String {
        let bits = std::mem::size_of::<T>() * 8;
        format!("cpu (f{bits}, rayon, {} threads)", rayon::current_num_threads())
    }

    fn run(&mut self, jobs: &[Job], trace_every: u32, progress: Progress) -> Result<Vec<JobResult>, EngineError> {
        let total = super::total_steps(jobs);
        let done = AtomicU64::new(0);
        let (tx, rx) = std::sync::mpsc::channel::<u64>();
        let results = std::thread::scope(|scope| {
            let worker = scope.spawn(|| {
                jobs.par_iter()
                    .map_with(tx, |tx, j| {
                        let (outcome, trace) =
                            run_instance::<T>(j.cfg, j.replay.clone(), if j.trace { trace_every } else { 0 });
                        let _ = tx.send(j.cfg.sim.n_steps());
                        JobResult { outcome, trace }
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
        Ok(results)
    }
}
