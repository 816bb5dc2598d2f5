//! `mrasweep bench`: instance-steps per second of each engine, side by side, in one run.

use crate::engine::rate_probe::bench_config;
use crate::engine::{Backend, Engine, EngineError, Job, cpu::CpuEngine, gpu::GpuEngine};
use crate::model::Replay;
use serde::Serialize;
use std::time::Instant;

#[derive(Clone, Debug, Serialize)]
pub struct BenchRow {
    pub backend: String,
    pub device: String,
    pub instances: usize,
    pub steps_per_instance: u64,
    /// Whole `run` call: setup, upload, kernel, readback, outcomes.
    pub wall_s: f64,
    /// Kernel time from timestamp queries, where the adapter has them.
    pub kernel_s: Option<f64>,
    pub instance_steps_per_s: f64,
    pub kernel_instance_steps_per_s: Option<f64>,
    /// Throughput relative to the f64 CPU engine at the same instance count.
    pub ratio_vs_cpu: Option<f64>,
}

/// Times each backend at each instance count.
pub fn run_bench(
    backends: &[Backend],
    sizes: &[usize],
    t_end_s: f64,
    log: &mut dyn FnMut(&BenchRow),
) -> Result<Vec<BenchRow>, EngineError> {
    let cfg = bench_config(t_end_s).map_err(|e| EngineError::Unsupported(e.to_string()))?;
    let steps = crate::model::start_sequence::run_steps(&cfg);
    let empty = Replay::new();
    let mut engines: Vec<(Backend, Box<dyn Engine>)> = Vec::new();
    for &b in backends {
        let e: Box<dyn Engine> = match b {
            Backend::Cpu => Box::new(CpuEngine::<f64>::new()),
            Backend::CpuF32 => Box::new(CpuEngine::<f32>::new()),
            Backend::Gpu | Backend::Auto => Box::new(GpuEngine::new()?),
        };
        engines.push((b, e));
    }
    // one untimed instance per engine first: pipeline compilation and thread start-up are setup
    let warm = [Job { cfg: &cfg, replay: &empty, trace: false }];
    for (_, e) in engines.iter_mut() {
        e.run(&warm, 0, &mut |_, _| {})?;
    }
    let mut rows: Vec<BenchRow> = Vec::new();
    for &n in sizes {
        let jobs: Vec<Job> = (0..n).map(|_| Job { cfg: &cfg, replay: &empty, trace: false }).collect();
        let mut cpu_rate = None;
        for (b, e) in engines.iter_mut() {
            // a GPU engine compiles the pipelines a batch specialises on (by its size, Variant) at
            // its first run of that batch, and lavapipe JIT-compiles inside the timed dispatch: the
            // warm-up instance above compiled only the generic pipeline, so a size runs once untimed
            // first (measured: 1.1e7 on a cold Mesa shader cache against 3.7e7 warm)
            if matches!(b, Backend::Gpu | Backend::Auto) {
                e.run(&jobs, 0, &mut |_, _| {})?;
            }
            let t0 = Instant::now();
            e.run(&jobs, 0, &mut |_, _| {})?;
            let wall_s = t0.elapsed().as_secs_f64();
            let kernel_s = (*b == Backend::Gpu || *b == Backend::Auto).then(|| last_kernel(e.as_ref())).flatten();
            let total = (n as u64 * steps) as f64;
            let rate = total / wall_s;
            if *b == Backend::Cpu {
                cpu_rate = Some(rate);
            }
            let row = BenchRow {
                backend: format!("{b:?}").to_lowercase().replace("cpuf32", "cpu-f32"),
                device: e.describe(),
                instances: n,
                steps_per_instance: steps,
                wall_s,
                kernel_s,
                instance_steps_per_s: rate,
                kernel_instance_steps_per_s: kernel_s.map(|k| total / k),
                ratio_vs_cpu: cpu_rate.map(|c| rate / c),
            };
            log(&row);
            rows.push(row);
        }
    }
    Ok(rows)
}

fn last_kernel(e: &dyn Engine) -> Option<f64> {
    e.kernel_seconds()
}

/// The table `mrasweep bench` prints.
pub fn bench_line(r: &BenchRow) -> String {
    format!(
        "{:<8} {:>8} {:>9.3} {:>10} {:>12.3e} {:>12} {:>9}",
        r.backend,
        r.instances,
        r.wall_s,
        r.kernel_s.map_or("—".into(), |k| format!("{k:.3}")),
        r.instance_steps_per_s,
        r.kernel_instance_steps_per_s.map_or("—".into(), |k| format!("{k:.3e}")),
        r.ratio_vs_cpu.map_or("—".into(), |x| format!("{x:.2}×")),
    )
}

pub const BENCH_HEADER: &str = "backend  instances    wall s   kernel s  inst-steps/s  kernel i-s/s  vs cpu";
