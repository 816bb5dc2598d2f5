//! `mrasweep run --dry-run`: what a study (or one shard of it) would run — instance count,
//! instance-steps, GPU memory per batch, a time estimate from timing the f64 CPU engine on a
//! sample of the shard's instances here, and the outputs.

use super::Plan;
use super::run::{RunError, Shard};
use crate::engine::gpu::layout::{GpuParams, GpuState};
use crate::engine::{Engine, Job, cpu::CpuEngine, total_steps};
use serde::Serialize;
use std::path::Path;

/// The files a run writes into its folder.
pub const OUTPUTS: &[&str] =
    &["results.csv", "results.parquet", "results.schema.json", "manifest.json", "figures/", "summary.md"];

#[derive(Clone, Debug, Serialize)]
pub struct ShardInfo {
    pub index: u32,
    pub count: u32,
    /// [first, end) instance ids.
    pub ids: [u64; 2],
}

/// The dry run's plan, as `--json` prints it.
#[derive(Clone, Debug, Serialize)]
pub struct DryRun {
    pub study: String,
    /// The study file (None: the built-in default).
    pub file: Option<String>,
    pub fingerprint: String,
    pub instances_total: u64,
    pub shard: ShardInfo,
    pub instance_steps: u64,
    pub steps_per_instance_max: u64,
    pub gpu_bytes_per_batch: u64,
    pub batch_size: u64,
    pub cpu_estimate_s: f64,
    pub cpu_rate_steps_per_s: f64,
    pub cpu_engine: String,
    pub out: String,
    pub outputs: Vec<String>,
}

/// The most samples any instance of ids [lo, hi) runs, from at most 64 instances spread over them.
pub fn max_steps_sampled(plan: &Plan, lo: u64, hi: u64) -> u64 {
    (lo..hi)
        .step_by(((hi - lo) / 64).max(1) as usize)
        .map(|id| plan.instance(id).map(|s| crate::model::start_sequence::run_steps(&s.cfg)).unwrap_or(0))
        .max()
        .unwrap_or(0)
}

/// Plans a dry run: times the f64 CPU engine on 256 of the shard's instances, each shortened to
/// 1000 samples, on this machine.
pub fn dry_run(
    plan: &Plan,
    file: Option<&Path>,
    shard: Shard,
    batch_size: u64,
    out: &Path,
) -> Result<DryRun, RunError> {
    let (lo, hi) = shard.range(plan.n_instances);
    let steps = max_steps_sampled(plan, lo, hi);
    let batch = batch_size.min(hi - lo);
    let gpu_bytes = batch * (std::mem::size_of::<GpuParams>() + 2 * std::mem::size_of::<GpuState>()) as u64;
    let probes: Vec<crate::params::Config> = (0..if hi > lo { 256u64 } else { 0 })
        .map(|j| {
            let mut c = plan.instance(lo + j * (hi - lo) / 256)?.cfg;
            c.sim.t_end_s = (1000.0 * c.sim.t_s_s).max(10.0 * c.sim.t_s_s);
            c.metrics.startup_s = 0.0;
            c.metrics.ss_window_s = c.sim.t_end_s / 2.0;
            c.scenario.speed_changes.clear();
            c.scenario.load_changes.clear();
            Ok(c)
        })
        .collect::<Result<_, super::StudyError>>()?;
    let jobs: Vec<Job> = probes.iter().map(|cfg| Job { cfg, replay: plan.replay_for(cfg), trace: false }).collect();
    let mut cpu = CpuEngine::<f64>::new();
    let t0 = std::time::Instant::now();
    cpu.run(&jobs, 0, &mut |_, _| {})?;
    let rate = total_steps(&jobs) as f64 / t0.elapsed().as_secs_f64();
    let total = (hi - lo) * steps;
    Ok(DryRun {
        study: plan.file.name.clone(),
        file: file.map(|p| p.display().to_string()),
        fingerprint: plan.fingerprint.clone(),
        instances_total: plan.n_instances,
        shard: ShardInfo { index: shard.index, count: shard.count, ids: [lo, hi] },
        instance_steps: total,
        steps_per_instance_max: steps,
        gpu_bytes_per_batch: gpu_bytes,
        batch_size: batch,
        cpu_estimate_s: if total == 0 { 0.0 } else { total as f64 / rate },
        cpu_rate_steps_per_s: rate,
        cpu_engine: cpu.describe(),
        out: out.display().to_string(),
        outputs: OUTPUTS.iter().map(|s| s.to_string()).collect(),
    })
}

impl DryRun {
    /// The plan in words, one line per item.
    pub fn text(&self) -> String {
        let [lo, hi] = self.shard.ids;
        let out = &self.out;
        format!(
            "study {} ({}), fingerprint {}\n\
             instances: {} in the study, {} in shard {}/{} (ids {lo}..{hi})\n\
             instance-steps: {} ({} samples per instance at most)\n\
             memory: ≈ {:.1} MiB per batch of {} on the GPU, results stream to disk\n\
             time on the f64 CPU engine: ≈ {:.1} s at most, less where instances diverge and stop ({:.2e} instance-steps/s measured here on a sample, {}); `mrasweep bench` gives GPU throughput\n\
             outputs: {}\n",
            self.study,
            self.file.as_deref().unwrap_or("built-in"),
            self.fingerprint,
            self.instances_total,
            hi - lo,
            self.shard.index,
            self.shard.count,
            self.instance_steps,
            self.steps_per_instance_max,
            self.gpu_bytes_per_batch as f64 / 1048576.0,
            self.batch_size,
            self.cpu_estimate_s,
            self.cpu_rate_steps_per_s,
            self.cpu_engine,
            self.outputs.iter().map(|o| format!("{out}/{o}")).collect::<Vec<_>>().join(", ")
                + &format!(" (batches in {out}/batches/)"),
        )
    }
}
