//! The benchmark's instance, and the short measurement on it that `--backend auto` decides by when
//! the only adapter is a CPU adapter (`mrasweep bench` runs the same instance at scale).

use super::{Engine, EngineError, Job, cpu::CpuEngine, gpu::GpuEngine};
use crate::model::Replay;
use crate::params::{self, Config, ConfigError};
use std::time::Instant;

/// The benchmark's instance: the paper scenario with the whole model busy — LPF integrator and 0.5 V
/// offsets (runs to the end without diverging), the paper's T_r law with its injection, sensor noise.
pub fn bench_config(t_end_s: f64) -> Result<Config, ConfigError> {
    let sets = [
        "observer.integrator=lpf".to_string(),
        "trid.inj_amp_a=0.1".into(),
        "sensors.u_noise_std_v=0.5".into(),
        "sensors.i_noise_std_a=0.005".into(),
        format!("sim.t_end_s={t_end_s}"),
        format!("metrics.startup_s={}", t_end_s / 3.0),
        format!("metrics.ss_window_s={}", t_end_s / 4.0),
        "scenario.speed_changes=[]".into(),
        "scenario.load_changes=[]".into(),
    ];
    Ok(params::load(Some("paper"), None, &sets)?.remove(0).1)
}

/// Instance-steps per second of the native f64 CPU engine and of `gpu` on a short bench batch
/// (1024 instances × 200 samples, after one warm-up instance each): `--backend auto`'s probe of a
/// CPU adapter, which may be faster or slower than the native engine depending on the build.
pub fn probe_rates(gpu: &mut GpuEngine) -> Result<(f64, f64), EngineError> {
    let cfg = bench_config(0.02).map_err(|e| EngineError::Unsupported(e.to_string()))?;
    let empty = Replay::new();
    let warm = [Job { cfg: &cfg, replay: &empty, trace: false }];
    let jobs: Vec<Job> = (0..1024).map(|_| Job { cfg: &cfg, replay: &empty, trace: false }).collect();
    let total = (jobs.len() as u64 * crate::model::start_sequence::run_steps(&cfg)) as f64;
    let mut cpu = CpuEngine::<f64>::new();
    let rate = |e: &mut dyn Engine| -> Result<f64, EngineError> {
        e.run(&warm, 0, &mut |_, _| {})?;
        let t0 = Instant::now();
        e.run(&jobs, 0, &mut |_, _| {})?;
        Ok(total / t0.elapsed().as_secs_f64())
    };
    Ok((rate(&mut cpu)?, rate(gpu)?))
}
