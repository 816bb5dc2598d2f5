//! The CPU engines: rayon over instances, each instance the model of `src/model/` in f64 or f32.
//!
//! Instances that share their discrete choices ([`block_key`]) run in blocks of [`CpuFloat::lanes`], one
//! per SIMD lane ([`crate::model::block`]); a lane computes bit for bit what the instance computes alone.
//! Traced instances, replay-mode instances and the few left over from a group run one by one.

use super::{Engine, EngineError, Job, JobResult, Progress};
use crate::model::block::{BlockKey, block_key, gather};
use crate::model::lanes::{Avx2, Avx512, Isa, Portable};
use crate::model::{Instance, Outcome, Real, Replay, run_instance};
use rayon::prelude::*;
use std::collections::HashMap;
use std::marker::PhantomData;
use std::sync::atomic::{AtomicU64, Ordering};

/// Instances per block with AVX-512. Measured on a 2-core AVX-512 machine (`mrasweep bench --sizes
/// 16384`, f64): 8 lanes 3.4e7, 16 lanes 4.1–5.0e7, 32 lanes 5.0–6.2e7 instance-steps/s, against 1.2e7
/// one by one; with the step in parts (`--sizes 65536`, alternating, 2026-12-24) 64 lanes ran
/// 3.1–3.2e7 against 5.2–5.3e7 for 32.
pub const LANES_AVX512: usize = 32;

/// Instances per block with AVX2 (and on other targets). With the step in parts (`Real::part`), 16
/// lanes ran 3.4–3.5e7 instance-steps/s against 2.6–2.7e7 for 8 (`MRASWEEP_SIMD=avx2 mrasweep bench
/// --sizes 65536` on the 2-core AVX-512 machine, alternately, 2026-12-24); as one function 32 lanes
/// had run no faster than 8 and cost minutes of build.
pub const LANES_AVX2: usize = 16;

/// f32 instances per block with AVX-512: two registers per value, as the f64 blocks of
/// [`LANES_AVX512`] have four.
pub const LANES_F32_AVX512: usize = 32;

/// f32 instances per block with AVX2: two registers per value (7.6e7 instance-steps/s measured as
/// for [`LANES_AVX2`]; a width of its own not yet compared).
pub const LANES_F32_AVX2: usize = 16;

pub struct CpuEngine<T> {
    /// The vector instructions blocks of equal-keyed instances run with: [`simd()`] by default. `None`
    /// runs every instance alone, the reference the block path is tested against. `run` refuses a
    /// level the processor lacks.
    pub simd: Option<Simd>,
    /// Blocks and single instances the last `run` was planned into.
    pub last_plan: (usize, usize),
    _t: PhantomData<T>,
}

impl<T: CpuFloat> CpuEngine<T> {
    pub fn new() -> Self {
        Self { simd: simd(), last_plan: (0, 0), _t: PhantomData }
    }
}

impl<T: CpuFloat> Default for CpuEngine<T> {
    fn default() -> Self {
        Self::new()
    }
}

/// One unit of work: a single instance or a block, by job index.
enum Task {
    Single(usize),
    Block(Vec<usize>),
}

/// Groups the jobs into blocks of `lanes` (none where `lanes` is 0: then no instance is built, so no
/// group forms) and singles; returns the tasks and the scalar instances the blocks are gathered from.
/// A group's remainder smaller than a quarter block runs instance by instance (measured at 32 lanes:
/// a block costs about as much as six instances alone, however many of its lanes are used).
fn plan<T: CpuFloat>(jobs: &[Job], lanes: usize) -> (Vec<Task>, Vec<Option<Instance<T>>>) {
    let blocks = lanes > 0;
    let built: Vec<Option<Instance<T>>> = jobs
        .par_iter()
        .map(|j| (blocks && !j.trace && j.replay.is_empty()).then(|| Instance::<T>::new(j.cfg, Replay::new())))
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
        for chunk in g.chunks(lanes) {
            if chunk.len() >= lanes / 4 {
                tasks.push(Task::Block(chunk.to_vec()));
            } else {
                tasks.extend(chunk.iter().map(|&i| Task::Single(i)));
            }
        }
    }
    (tasks, built)
}

/// The scalar floats of the CPU engines; both run blocks. f32 is the shader's twin: its blocks hold
/// twice the lanes per vector register, bit for bit its instances alone.
pub trait CpuFloat: Real<Mask = bool, Word = u32> {
    /// Instances per block at `level`.
    fn lanes(level: Simd) -> usize;
    /// Gathers `xs` into a block, steps it to its end with `level`'s instructions and returns each
    /// lane's outcome.
    fn run_block(xs: &[&Instance<Self>], level: Simd) -> Vec<Outcome>;
}

/// Gathers `xs` into a block of `N` (the lanes of `level` for `S`), steps it with `level`'s
/// instructions (`I`, whose parts the step is compiled in: `model::lanes::Isa`) and returns each
/// lane's outcome.
fn run_block_at<S: CpuFloat, const N: usize, I: Isa>(xs: &[&Instance<S>]) -> Vec<Outcome> {
    let mut b = gather::<S, N, I>(xs);
    // the glue between the step's parts, compiled in this part's function
    I::part(
        #[inline(always)]
        || while b.step() {},
    );
    xs.iter().enumerate().map(|(lane, x)| b.lane_outcome(lane, &x.judging)).collect()
}

/// A float's `CpuFloat`: its lanes per block at each level, and the block it runs in.
macro_rules! cpu_float {
    ($t:ty, $avx512:ident, $avx2:ident) => {
        impl CpuFloat for $t {
            fn lanes(level: Simd) -> usize {
                match level {
                    Simd::Avx512 => $avx512,
                    Simd::Avx2 | Simd::Native => $avx2,
                }
            }
            fn run_block(xs: &[&Instance<$t>], level: Simd) -> Vec<Outcome> {
                match level {
                    Simd::Avx512 => run_block_at::<$t, $avx512, Avx512>(xs),
                    Simd::Avx2 => run_block_at::<$t, $avx2, Avx2>(xs),
                    Simd::Native => run_block_at::<$t, $avx2, Portable>(xs),
                }
            }
        }
    };
}
cpu_float!(f64, LANES_AVX512, LANES_AVX2);
cpu_float!(f32, LANES_F32_AVX512, LANES_F32_AVX2);

/// The vector instructions blocks are compiled for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Simd {
    Avx512,
    Avx2,
    /// The target's own vector unit (targets other than x86-64).
    Native,
}

impl Simd {
    /// Whether this processor runs this level.
    pub fn available(self) -> bool {
        #[cfg(target_arch = "x86_64")]
        {
            match self {
                Simd::Avx512 => is_x86_feature_detected!("avx512f"),
                Simd::Avx2 => is_x86_feature_detected!("avx2"),
                Simd::Native => false,
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            self == Simd::Native
        }
    }
}

/// The instructions blocks run with here: on x86-64 the widest of AVX-512 and AVX2 the processor has,
/// `None` without AVX2 (instances then run one by one: the baseline SSE2 build of a block is not
/// compiled). For comparisons, `MRASWEEP_SIMD=avx2` picks AVX2 and `MRASWEEP_SIMD=off` no blocks.
pub fn simd() -> Option<Simd> {
    if std::env::var("MRASWEEP_SIMD").is_ok_and(|v| v == "off") {
        return None;
    }
    let asked_avx2 = std::env::var("MRASWEEP_SIMD").is_ok_and(|v| v == "avx2");
    [Simd::Avx512, Simd::Avx2, Simd::Native]
        .into_iter()
        .filter(|s| !(asked_avx2 && *s == Simd::Avx512))
        .find(|s| s.available())
}

impl<T: CpuFloat> Engine for CpuEngine<T> {
    fn describe(&self) -> String {
        let bits = std::mem::size_of::<T>() * 8;
        let lanes = match self.simd {
            Some(level) => format!(", blocks of {} in {level:?} lanes", T::lanes(level)),
            _ => String::new(),
        };
        format!("cpu (f{bits}, rayon, {} threads{lanes})", rayon::current_num_threads())
    }

    /// 256 blocks of lanes per worker thread (at least 4096, at most 65,536 instances): each thread
    /// has many blocks, so the batch's tail — the last blocks still running — is a small part of it,
    /// and the batch's fixed cost (a manifest write and two syncs) is small beside its simulation.
    fn batch_hint(&self) -> (u64, String) {
        let lanes = self.simd.map_or(1, T::lanes);
        let threads = rayon::current_num_threads();
        let n = (threads * lanes * 256).clamp(4096, 65_536) as u64;
        (n, format!("cpu: 256 blocks of {lanes} lanes per thread × {threads} threads (within 4096–65536)"))
    }

    /// Its own batch hint: at the default batch size one chunk is the batch (the blocks form as
    /// before); a larger `--batch-size` runs in chunks of it, so a batch of 2^18 holds 2^18 outcomes
    /// and one chunk's configurations and instances. `MRASWEEP_CHUNK=N` sets it (the tests' way to
    /// run many chunks per batch; no bit of any outcome changes).
    fn chunk_hint(&self) -> Option<usize> {
        let asked = std::env::var("MRASWEEP_CHUNK").ok().and_then(|v| v.parse::<usize>().ok()).filter(|n| *n > 0);
        Some(asked.unwrap_or(self.batch_hint().0 as usize))
    }

    fn uses_host_threads(&self) -> bool {
        true
    }

    /// The float alone: thread count and blocks do not change a bit (tests/blocks.rs).
    fn numerics(&self) -> String {
        format!("cpu f{}", std::mem::size_of::<T>() * 8)
    }

    fn run(&mut self, jobs: &[Job], trace_every: u32, progress: Progress) -> Result<Vec<JobResult>, EngineError> {
        let total = super::total_steps(jobs);
        let level = self.simd;
        if let Some(l) = level.filter(|l| !l.available()) {
            return Err(EngineError::Unsupported(format!("this processor has no {l:?} instructions")));
        }
        let (tasks, built) = plan::<T>(jobs, level.map_or(0, T::lanes));
        let blocks = tasks.iter().filter(|t| matches!(t, Task::Block(_))).count();
        self.last_plan = (blocks, tasks.len() - blocks);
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
                                let level = level.expect("blocks are planned only where a SIMD level exists");
                                let outcomes = T::run_block(&xs, level);
                                let traceless =
                                    outcomes.into_iter().map(|outcome| JobResult { outcome, trace: Vec::new() });
                                idx.iter().copied().zip(traceless).collect()
                            }
                        };
                        let _ = tx
                            .send(out.iter().map(|(i, _)| crate::model::start_sequence::run_steps(jobs[*i].cfg)).sum());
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
