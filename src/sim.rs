//! `mrasweep sim`: run labelled single instances and write trace, metrics and figures for each.

use crate::io::{read_replay_csv, trace_csv, write_atomic};
use crate::model::{Outcome, Replay, run_instance};
use crate::params::{Config, ControlMode};
use crate::report::sim_figures::sim_figures;
use serde::Serialize;
use std::path::{Path, PathBuf};
use thiserror::Error;

#[derive(Debug, Error)]
pub enum SimError {
    /// Bad input: reported before anything is written.
    #[error("{0}")]
    Input(String),
    #[error("writing {path}: {message}")]
    Output { path: String, message: String },
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Precision {
    F64,
    F32,
}

/// A configuration ready to run: validated, its replay sequence (if any) read.
pub struct Prepared {
    pub label: String,
    pub cfg: Config,
    pub replay: Replay,
}

/// Reads every input file the configurations name, so that bad input fails before output exists.
pub fn prepare(cfgs: Vec<(String, Config)>) -> Result<Vec<Prepared>, SimError> {
    cfgs.into_iter()
        .map(|(label, cfg)| {
            let replay = if cfg.controller.mode == ControlMode::Replay {
                read_replay_csv(Path::new(&cfg.controller.replay_csv), cfg.sim.t_s_s).map_err(SimError::Input)?
            } else {
                Vec::new()
            };
            Ok(Prepared { label, cfg, replay })
        })
        .collect()
}

/// What `metrics.json` holds.
#[derive(Serialize)]
struct MetricsFile<'a> {
    label: &'a str,
    tool_version: &'static str,
    precision: Precision,
    wall_s: f64,
    outcome: &'a Outcome,
    config: &'a Config,
}

pub struct SimResult {
    pub label: String,
    pub cfg: Config,
    pub outcome: Outcome,
    pub wall_s: f64,
    pub dir: PathBuf,
}

fn out_err(path: &Path, e: impl ToString) -> SimError {
    SimError::Output { path: path.display().to_string(), message: e.to_string() }
}

/// Runs each prepared instance; one instance writes into `out`, several into `out/<label>/`.
pub fn run_sim(
    prepared: Vec<Prepared>,
    out: &Path,
    trace_every: u32,
    precision: Precision,
) -> Result<Vec<SimResult>, SimError> {
    let several = prepared.len() > 1;
    let mut results = Vec::new();
    for (n, p) in prepared.into_iter().enumerate() {
        let dir = if several { out.join(&p.label) } else { out.to_path_buf() };
        std::fs::create_dir_all(&dir).map_err(|e| out_err(&dir, e))?;
        let t0 = std::time::Instant::now();
        let (outcome, trace) = match precision {
            Precision::F64 => run_instance::<f64>(&p.cfg, p.replay, trace_every),
            Precision::F32 => run_instance::<f32>(&p.cfg, p.replay, trace_every),
        };
        let wall_s = t0.elapsed().as_secs_f64();
        let write = |name: &str, bytes: &[u8]| {
            let path = dir.join(name);
            write_atomic(&path, bytes).map_err(|e| out_err(&path, e))
        };
        write("trace.csv", trace_csv(&trace).as_bytes())?;
        let mf = MetricsFile {
            label: &p.label,
            tool_version: env!("CARGO_PKG_VERSION"),
            precision,
            wall_s,
            outcome: &outcome,
            config: &p.cfg,
        };
        write("metrics.json", serde_json::to_string_pretty(&mf).expect("serialisable").as_bytes())?;
        for (name, img) in sim_figures(&p.label, &trace).map_err(|e| out_err(&dir, e))? {
            write(name, &img.to_png().map_err(|e| out_err(&dir.join(name), e))?)?;
        }
        eprintln!(
            "[{}] {}: {}",
            n + 1,
            p.label,
            if outcome.diverged {
                format!("DIVERGED ({:?}) at {:.4} s", outcome.diverged_reason, outcome.diverged_at_s)
            } else {
                format!(
                    "ss speed error ≤ {:.3} %, estimation error ≤ {:.3} %, T̂_r = {:.4} s",
                    outcome.ss_speed_err_max_pct, outcome.ss_est_err_max_pct, outcome.t_r_hat_final_s
                )
            }
        );
        results.push(SimResult { label: p.label, cfg: p.cfg, outcome, wall_s, dir });
    }
    Ok(results)
}
