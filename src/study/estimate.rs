//! `mrasweep run --dry-run`: what a study (or one shard of it) would run — instance count,
//! instance-steps, GPU memory per batch, a time estimate from timing the f64 CPU engine on a
//! sample of the shard's instances here, and the outputs.

use super::Plan;
use super::run::{RunError, Shard};
use crate::engine::gpu::layout::{GpuParams, GpuState};
use crate::engine::{Engine, Job, cpu::CpuEngine, total_steps};
use serde::Serialize;
use std::path::Path;

/// A linearised study's summary section, written by the run's `[linearise]` stage beside linear.csv
/// and taken into summary.md as it is.
pub const LINEAR_SECTION: &str = "linear.md";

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
    /// A study with `[refine]`: the most instances its rounds may add after the grid (its budget,
    /// or every node of the finest lattice), this shard's share; their time is in `cpu_estimate_s`.
    pub refine_max_instances: Option<u64>,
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

/// Above this estimated time a run needs `--force`.
pub const MAX_SECONDS_WITHOUT_FORCE: f64 = 3600.0;

/// Below this many instance-steps a run is not timed: an hour even for an engine of 2.8e5
/// instance-steps/s, a hundredth of this machine's f64 CPU engine.
pub const TIMED_ABOVE_STEPS: u64 = 1_000_000_000;

/// Times `engine` on a spread sample of ids [lo, hi), each shortened to `samples` samples (probes
/// that are not valid configurations are left out: the plan's validation names them). Returns the
/// rate in instance-steps/s and the number of probes.
pub fn probe_rate(
    plan: &Plan,
    lo: u64,
    hi: u64,
    probes: u64,
    samples: f64,
    engine: &mut dyn Engine,
) -> Result<(f64, u64), crate::engine::EngineError> {
    let n = probes.min(hi - lo);
    let cfgs: Vec<crate::params::Config> = (0..n)
        .filter_map(|j| {
            let mut c = plan.instance(lo + j * (hi - lo) / n).ok()?.cfg;
            c.sim.t_end_s = (samples * c.sim.t_s_s).max(10.0 * c.sim.t_s_s);
            c.metrics.startup_s = 0.0;
            c.metrics.ss_window_s = c.sim.t_end_s / 2.0;
            c.scenario.speed_changes.clear();
            c.scenario.load_changes.clear();
            crate::params::validate(&c).is_ok().then_some(c)
        })
        .collect();
    let jobs: Vec<Job> = cfgs.iter().map(|cfg| Job { cfg, replay: plan.replay_for(cfg), trace: false }).collect();
    let t0 = std::time::Instant::now();
    engine.run(&jobs, 0, &mut |_, _| {})?;
    Ok((total_steps(&jobs) as f64 / t0.elapsed().as_secs_f64(), jobs.len() as u64))
}

/// Refuses a run of ids [lo, hi) on `engine` estimated to take more than
/// [`MAX_SECONDS_WITHOUT_FORCE`]: the instance-steps over the rate `engine` reaches on a sample of
/// the instances here (256 of 1000 samples on a CPU engine, 16384 of 250 on a GPU, which needs a
/// large dispatch to show its rate).
pub fn cost_check(plan: &Plan, lo: u64, hi: u64, engine: &mut dyn Engine) -> Result<(), super::StudyError> {
    let steps = (hi - lo).saturating_mul(max_steps_sampled(plan, lo, hi));
    if steps < TIMED_ABOVE_STEPS {
        return Ok(());
    }
    let cpu = engine.describe().starts_with("cpu");
    let (probes, samples) = if cpu { (256, 1000.0) } else { (16384, 250.0) };
    let (rate, probes) =
        probe_rate(plan, lo, hi, probes, samples, engine).map_err(|e| super::StudyError::Engine(e.to_string()))?;
    let estimate_s = steps as f64 / rate;
    if estimate_s <= MAX_SECONDS_WITHOUT_FORCE {
        return Ok(());
    }
    Err(super::StudyError::TooCostly {
        estimate: duration_words(estimate_s),
        engine: engine.describe(),
        steps: steps as f64,
        rate,
        probes,
        limit: duration_words(MAX_SECONDS_WITHOUT_FORCE),
    })
}

/// The gate of a plan outside `mrasweep run`: nothing with `force`, else the cost check on the f64
/// CPU engine here.
pub fn force_gate(force: bool) -> impl FnMut(&Plan) -> Result<(), super::StudyError> {
    move |p: &Plan| {
        if force {
            return Ok(());
        }
        cost_check(p, 0, p.n_instances, &mut CpuEngine::<f64>::new())
    }
}

/// A duration as people say it: `42 s`, `12.5 min`, `3.2 h`, `2.1 days`.
pub fn duration_words(s: f64) -> String {
    if s < 120.0 {
        format!("{s:.0} s")
    } else if s < 3600.0 {
        format!("{:.1} min", s / 60.0)
    } else if s < 172_800.0 {
        format!("{:.1} h", s / 3600.0)
    } else {
        format!("{:.1} days", s / 86400.0)
    }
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
    let mut cpu = CpuEngine::<f64>::new();
    let rate = if hi > lo { probe_rate(plan, lo, hi, 256, 1000.0, &mut cpu)?.0 } else { f64::NAN };
    let grid_steps = (hi - lo) * steps;
    let refine_max = plan.refine.as_ref().map(|rp| {
        let (w, h) = rp.lattice();
        let all = rp.budget.min(rp.n_planes.saturating_mul(w).saturating_mul(h));
        let extra = all.saturating_sub(rp.n_grid);
        ((extra as u128 * (hi - lo) as u128) / plan.n_instances.max(1) as u128) as u64
    });
    let total = grid_steps + refine_max.unwrap_or(0) * steps;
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
        refine_max_instances: refine_max,
        cpu_rate_steps_per_s: rate,
        cpu_engine: cpu.describe(),
        out: out.display().to_string(),
        outputs: OUTPUTS
            .iter()
            .map(|s| s.to_string())
            .chain(plan.refine.is_some().then(|| "boundary.csv".to_string()))
            .chain(plan.file.linearise.is_some().then(|| "linear.csv".to_string()))
            .chain(plan.file.linearise.is_some().then(|| LINEAR_SECTION.to_string()))
            .collect(),
    })
}

impl DryRun {
    /// The plan in words, one line per item.
    pub fn text(&self) -> String {
        let [lo, hi] = self.shard.ids;
        let out = &self.out;
        format!(
            "study {} ({}), fingerprint {}\n\
             instances: {} in the study, {} in shard {}/{} (ids {lo} to {})\n{}\
             instance-steps: {} ({} samples per instance at most{})\n\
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
            hi.saturating_sub(1),
            match self.refine_max_instances {
                Some(n) => format!(
                    "refinement ([refine]): up to {n} more instances after the grid (its budget, or the finest lattice's every node)\n"
                ),
                None => String::new(),
            },
            self.instance_steps + self.refine_max_instances.unwrap_or(0) * self.steps_per_instance_max,
            self.steps_per_instance_max,
            if self.refine_max_instances.is_some() { ", the refinement's at most included" } else { "" },
            self.gpu_bytes_per_batch as f64 / 1048576.0,
            self.batch_size,
            self.cpu_estimate_s,
            self.cpu_rate_steps_per_s,
            self.cpu_engine,
            self.outputs.iter().map(|o| format!("{out}/{o}")).collect::<Vec<_>>().join(", ")
                + &format!(" (results.csv.part and results.parquet.part in {out}/ until complete)"),
        )
    }
}
