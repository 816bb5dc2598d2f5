//! `mrasweep sim`: run labelled single instances and write trace, metrics and figures for each.

use crate::engine::{Engine, EngineError, Job};
use crate::io::{read_replay_csv, replay_clamp_note, trace_csv, write_atomic};
use crate::model::speed_mras::AdaptationDesign;
use crate::model::{Outcome, Replay};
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
    #[error(transparent)]
    Engine(#[from] EngineError),
}

/// A configuration ready to run: validated, its replay sequence (if any) read.
pub struct Prepared {
    pub label: String,
    pub cfg: Config,
    pub replay: Replay,
}

/// Checks what only the model can check ([`crate::model::check`]: `params::load` validated the
/// rest) and reads every input file the configurations name, so that bad input fails before output
/// exists; returns them with the notes the user should see (replay rows the inverter clamps).
pub fn prepare(cfgs: Vec<(String, Config)>) -> Result<(Vec<Prepared>, Vec<String>), SimError> {
    let mut notes = Vec::new();
    let prepared = cfgs
        .into_iter()
        .map(|(label, cfg)| {
            crate::model::check::check(&cfg).map_err(|e| SimError::Input(e.to_string()))?;
            let replay = if cfg.controller.mode == ControlMode::Replay {
                let path = &cfg.controller.replay_csv;
                let rows = read_replay_csv(Path::new(path), cfg.sim.t_s_s)
                    .map_err(|m| SimError::Input(format!("controller.replay_csv = {path}: {m}")))?;
                if let Some(n) = replay_clamp_note(path, &rows, cfg.inverter.u_dc_v)
                    && !notes.contains(&n)
                {
                    notes.push(n);
                }
                rows
            } else {
                Vec::new()
            };
            Ok(Prepared { label, cfg, replay })
        })
        .collect::<Result<_, SimError>>()?;
    Ok((prepared, notes))
}

/// What `metrics.json` holds.
#[derive(Serialize)]
struct MetricsFile<'a> {
    label: &'a str,
    tool_version: &'static str,
    engine: &'a str,
    /// Wall time of the whole batch on the engine (all instances of this `sim` call).
    batch_wall_s: f64,
    outcome: &'a Outcome,
    /// The MRAS's speed-adaptation gains and the compensation-loop margin K_p·g; null for another
    /// observer (its gains are in `config.observer`).
    speed_adaptation: Option<&'a AdaptationDesign>,
    config: &'a Config,
}

pub struct SimResult {
    pub label: String,
    pub cfg: Config,
    pub outcome: Outcome,
    pub dir: PathBuf,
}

fn out_err(path: &Path, e: impl ToString) -> SimError {
    SimError::Output { path: path.display().to_string(), message: e.to_string() }
}

/// Runs the prepared instances on `engine` (traced), then writes each one's files; one instance
/// writes into `out`, several into `out/<label>/`. Returns the results and the batch's wall time.
pub fn run_sim(
    prepared: Vec<Prepared>,
    out: &Path,
    trace_every: u32,
    engine: &mut dyn Engine,
) -> Result<(Vec<SimResult>, f64), SimError> {
    let several = prepared.len() > 1;
    let jobs: Vec<Job> = prepared.iter().map(|p| Job { cfg: &p.cfg, replay: &p.replay, trace: true }).collect();
    let total = crate::engine::total_steps(&jobs);
    let bar = crate::progress::steps_bar("sim", total);
    let t0 = std::time::Instant::now();
    let ran = engine.run(&jobs, trace_every, &mut |d, _| bar.set_position(d))?;
    let wall_s = t0.elapsed().as_secs_f64();
    bar.finish_and_clear();
    let described = engine.describe();
    let mut results = Vec::new();
    for (n, (p, r)) in prepared.into_iter().zip(ran).enumerate() {
        let dir = if several { out.join(&p.label) } else { out.to_path_buf() };
        std::fs::create_dir_all(&dir).map_err(|e| out_err(&dir, e))?;
        let write = |name: &str, bytes: &[u8]| {
            let path = dir.join(name);
            write_atomic(&path, bytes).map_err(|e| out_err(&path, e))
        };
        let outcome = r.outcome;
        let design = AdaptationDesign::of(&p.cfg);
        write("trace.csv", trace_csv(&r.trace).as_bytes())?;
        let mf = MetricsFile {
            label: &p.label,
            tool_version: env!("CARGO_PKG_VERSION"),
            engine: &described,
            batch_wall_s: wall_s,
            outcome: &outcome,
            speed_adaptation: (p.cfg.observer.kind == crate::params::ObserverKind::Mras).then_some(&design),
            config: &p.cfg,
        };
        write("metrics.json", serde_json::to_string_pretty(&mf).expect("serialisable").as_bytes())?;
        for (name, img) in sim_figures(&p.label, &r.trace, &outcome).map_err(|e| out_err(&dir, e))? {
            img.write(&dir, name).map_err(|e| out_err(&dir.join(name), e))?;
        }
        let aided = crate::model::startup::startup_kind(&p.cfg) != crate::params::Startup::None;
        let handover = if outcome.handover_at_s.is_nan() {
            if aided { ", never handed over to the observer".into() } else { String::new() }
        } else if outcome.handover_at_s > 0.0 {
            format!(", handed over to the observer at {:.4} s", outcome.handover_at_s)
        } else {
            String::new()
        };
        if matches!(
            p.cfg.observer.kind,
            crate::params::ObserverKind::FullOrderKubota | crate::params::ObserverKind::FullOrderStabilised
        ) {
            let (g0, w_a, kp, ki) = crate::model::full_order::adaptation_gains(&p.cfg);
            let o = &p.cfg.observer;
            let gain = if o.kind == crate::params::ObserverKind::FullOrderKubota {
                format!("Kubota's gain, poles {}× the machine's", o.fo_pole_ratio)
            } else {
                format!(
                    "stabilised gain k_s = j·sat(ω̂)·R_s/α, ω_λ = {:.1} rad/s",
                    crate::model::full_order::gain_speed_rad_s(&p.cfg)
                )
            };
            eprintln!(
                "[{}] full-order observer: {gain}; speed adaptation K_p = {kp:.1}, K_i = {ki:.0} (double pole at {:.2} Hz on g₀ = {g0:.4}{}); the drive reads ω̂ filtered at {} Hz",
                n + 1,
                w_a / (2.0 * std::f64::consts::PI),
                if w_a < 2.0 * std::f64::consts::PI * o.fo_speed_bw_hz - 1e-9 {
                    format!(", lowered from {} Hz so that K_p·T_s/L_σ = 1", o.fo_speed_bw_hz)
                } else {
                    String::new()
                },
                o.fo_speed_filter_hz
            );
        } else if p.cfg.observer.kind == crate::params::ObserverKind::ReducedOrder {
            let o = &p.cfg.observer;
            eprintln!(
                "[{}] reduced-order observer: gain k = ({}·α + {}·|ω̂_m|)/(α − jω̂_m), α = 1/T̂_r0 = {:.2} /s; speed estimate at {} Hz",
                n + 1,
                o.ro_gain_alpha,
                o.ro_gain_speed,
                1.0 / p.cfg.nominal.t_r_hat0_s,
                o.ro_speed_bw_hz
            );
        } else {
            eprintln!("[{}] {}", n + 1, design.describe());
        }
        if let Some(w) = crate::model::tr_correlation::injection_window_note(&p.cfg) {
            eprintln!("[{}] {w}", n + 1);
        }
        let stopped = outcome.diverged
            || outcome.outcome == crate::model::OutcomeClass::NoHandover
            || outcome.outcome == crate::model::OutcomeClass::StartFailed;
        eprintln!(
            "[{}] {}: {}{handover}",
            n + 1,
            p.label,
            if stopped {
                outcome.headline().replacen(outcome.outcome.name(), &outcome.outcome.name().to_uppercase(), 1)
            } else if outcome.outcome == crate::model::OutcomeClass::Settled {
                format!(
                    "{}; ss speed error ≤ {:.3} % (mean {:.3} %), estimation error ≤ {:.3} %, T̂_r = {:.4} s",
                    outcome.headline(),
                    outcome.ss_speed_err_max_pct,
                    outcome.ss_speed_err_mean_pct,
                    outcome.ss_est_err_max_pct,
                    outcome.t_r_hat_final_s
                )
            } else {
                format!("{}; T̂_r = {:.4} s", outcome.headline(), outcome.t_r_hat_final_s)
            }
        );
        if let Some(note) = period2_note(&outcome, trace_every) {
            eprintln!("[{}] {note}", n + 1);
        }
        results.push(SimResult { label: p.label, cfg: p.cfg, outcome, dir });
    }
    Ok((results, wall_s))
}

/// What `sim` says when the estimate alternates from one sample to the next (a mode at f_s/2 that a
/// decimated trace aliases): the window it was found in, its size, and where the trace shows it.
fn period2_note(o: &Outcome, trace_every: u32) -> Option<String> {
    use crate::model::{Flag, Reason};
    let w = o
        .windows
        .iter()
        .enumerate()
        .filter(|(_, w)| w.complete)
        .max_by(|a, b| a.1.period2_w_hat_rad_s.total_cmp(&b.1.period2_w_hat_rad_s))?;
    let oscillates = o.outcome_reason == Reason::Period2 || o.outcome_flags.contains(&Flag::Period2);
    if !oscillates {
        return None;
    }
    let shown = if trace_every > 1 {
        format!(
            "; trace.csv keeps every {trace_every}th sample, which aliases it: its w_m_hat_min/max columns (the band in speed.png) show it, `--trace-every 1` shows every sample"
        )
    } else {
        String::new()
    };
    Some(format!(
        "WARNING: the estimate oscillates at f_s/2 (ω̂_m alternates sample to sample by ±{:.3} rad/s, i_sT* by ±{:.3} A, in window {}){shown}",
        w.1.period2_w_hat_rad_s,
        w.1.period2_i_t_ref_a,
        w.0 + 1
    ))
}
