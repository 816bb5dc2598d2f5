//! The benchmark's instance (`mrasweep bench` runs it at scale).

use crate::params::{self, Config, ConfigError};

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
