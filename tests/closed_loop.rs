//! The whole instance in closed loop: the paper's accuracy claim where its assumptions hold, step-size
//! convergence, drift with a pure integrator, and the f32 twin against f64.

use crate::support::{cfg, rel};
use mrasweep::model::{Outcome, OutcomeClass, Stop, run_instance};
use mrasweep::params::Config;

fn run(c: &Config) -> Outcome {
    run_instance::<f64>(c, vec![], 0).0
}

/// The paper scenario, sensorless, exact parameters, no offset, pure integrator, T_r fixed at the truth.
const CLEAN: &[&str] =
    &["observer.integrator=pure", "sensors.u_offset_alpha_v=0", "sensors.u_offset_beta_v=0", "trid.method=off"];

#[test]
fn sensorless_pure_integrator_meets_the_paper_accuracy_claim() {
    let o = run(&cfg("paper", CLEAN));
    assert!(!o.diverged, "{o:?}");
    assert_eq!(o.windows.len(), 3, "windows before 1 s, 2 s and 3 s");
    for w in &o.windows {
        assert!(
            w.speed_err_pct <= 0.2,
            "window {}–{} s: speed error {:.4} % > 0.2 %",
            w.t_start_s,
            w.t_end_s,
            w.speed_err_pct
        );
        assert!(
            w.est_err_pct <= 0.2,
            "window {}–{} s: estimation error {:.4} % > 0.2 %",
            w.t_start_s,
            w.t_end_s,
            w.est_err_pct
        );
    }
    // the load window is under rated torque: the drive actually carries it
    assert!(o.windows[2].speed_err_pct.is_finite());
}

fn assert_ts_converged(sets: &[&str]) {
    let a = run(&cfg("paper", sets));
    let mut half: Vec<&str> = sets.to_vec();
    half.push("sim.t_s_s=50e-6");
    let b = run(&cfg("paper", &half));
    assert!(!a.diverged && !b.diverged, "{sets:?}");
    for (wa, wb) in a.windows.iter().zip(&b.windows) {
        for (x, y, what) in
            [(wa.speed_err_pct, wb.speed_err_pct, "speed"), (wa.est_err_pct, wb.est_err_pct, "estimation")]
        {
            assert!(
                (x - y).abs() < 0.05,
                "{sets:?} window ending {} s: {what} error {x:.4} % at 100 µs vs {y:.4} % at 50 µs",
                wa.t_end_s
            );
        }
    }
}

#[test]
fn halving_the_sample_time_moves_steady_state_errors_by_less_than_0_05_points() {
    assert_ts_converged(CLEAN);
    // neuron integrator (given by its corner, so it means the same at both T_s), 0.5 V offset,
    // loop closed on the true speed
    assert_ts_converged(&["observer.neuron_corner_hz=0.5", "controller.mode=observer_only", "trid.method=off"]);
}

#[test]
fn pure_integrator_with_offset_drifts_and_is_flagged_without_crashing() {
    let c = cfg("paper", &["observer.integrator=pure", "trid.method=off", "controller.mode=observer_only"]);
    let (o, trace) = run_instance::<f64>(&c, vec![], 100);
    // observer-only: the plant stays healthy while the voltage model drifts by U_0·t (L_r/L_m scaled)
    assert!(o.diverged, "drift of 0.5 V·t must cross 3·ψ_r* within 3 s: {o:?}");
    assert_eq!((o.stop, o.outcome), (Stop::Flux, OutcomeClass::Runaway));
    // the drift rate of ψ_v's DC part: (L_r/L_m)·U_0 per second on each axis
    let late: Vec<_> = trace.iter().filter(|r| r.time_s > 0.5).collect();
    let (r0, r1) = (late.first().unwrap(), late.last().unwrap());
    let rate =
        (r1.psi_s_vm_beta_wb - r0.psi_s_vm_beta_wb - (r1.psi_s_beta_wb - r0.psi_s_beta_wb)) / (r1.time_s - r0.time_s);
    assert!(rel(rate, 0.5) < 0.02, "stator-flux error grows at {rate:.4} Wb/s, expected U_0 = 0.5 V");
    // sensorless: the run completes too (flagged or not), no panic
    let _ = run(&cfg("paper", &["observer.integrator=pure", "trid.method=off"]));
}

#[test]
fn neuron_integrator_with_offset_keeps_the_flux_bounded() {
    let c = cfg("paper", &["trid.method=off", "controller.mode=observer_only"]);
    let (o, trace) = run_instance::<f64>(&c, vec![], 10);
    assert!(!o.diverged, "{o:?}");
    let late: Vec<_> = trace.iter().filter(|r| r.time_s > 2.0).collect();
    let n = late.len() as f64;
    let mean_a = late.iter().map(|r| r.psi_v_alpha_wb).sum::<f64>() / n;
    let mean_b = late.iter().map(|r| r.psi_v_beta_wb).sum::<f64>() / n;
    let max = late.iter().map(|r| r.psi_v_mag_wb).fold(0.0, f64::max);
    assert!(max < 0.6, "bounded: max |ψ_v| = {max}");
    assert!(mean_a.abs() < 0.02 && mean_b.abs() < 0.02, "no DC drift: mean ψ_v = ({mean_a}, {mean_b})");
}

/// Tolerances of the f32 twin against f64: steady-state errors (percentage points), T̂_r (relative),
/// RMS errors (relative or absolute, whichever is larger).
const SS_PP: f64 = 0.02;
const TR_REL: f64 = 0.005;
const RMS_REL: f64 = 0.02;
const RMS_ABS_RAD_S: f64 = 0.02;

#[test]
fn f32_model_agrees_with_f64() {
    for sets in [
        CLEAN,
        &["observer.integrator=lpf", "trid.method=coupled"],
        &["observer.neuron_corner_hz=0.5", "controller.mode=observer_only"],
    ] {
        let c = cfg("paper", sets);
        let a = run_instance::<f64>(&c, vec![], 0).0;
        let b = run_instance::<f32>(&c, vec![], 0).0;
        assert_eq!(a.diverged, b.diverged, "{sets:?}");
        for (wa, wb) in a.windows.iter().zip(&b.windows) {
            assert!(
                (wa.speed_err_pct - wb.speed_err_pct).abs() < SS_PP,
                "{sets:?}: speed {} vs {}",
                wa.speed_err_pct,
                wb.speed_err_pct
            );
            assert!(
                (wa.est_err_pct - wb.est_err_pct).abs() < SS_PP,
                "{sets:?}: est {} vs {}",
                wa.est_err_pct,
                wb.est_err_pct
            );
        }
        assert!(
            rel(b.t_r_hat_final_s, a.t_r_hat_final_s) < TR_REL,
            "{sets:?}: T̂_r {} vs {}",
            a.t_r_hat_final_s,
            b.t_r_hat_final_s
        );
        for (x, y) in [(a.speed_err_rms_rad_s, b.speed_err_rms_rad_s), (a.est_err_rms_rad_s, b.est_err_rms_rad_s)] {
            assert!((x - y).abs() < (RMS_REL * x).max(RMS_ABS_RAD_S), "{sets:?}: RMS {x} vs {y}");
        }
    }
}

#[test]
fn every_preset_runs_to_a_consistent_outcome() {
    // the paper's own configuration included: at T_s = 100 µs its neurons (corner 12.7 Hz) remove the
    // DC flux of the standstill start; whatever happens, the run must end in a coherent report
    for p in ["paper-working", "paper", "experiment", "default"] {
        let c = cfg(p, &[]);
        let o = run(&c);
        let n = mrasweep::model::start_sequence::run_steps(&c);
        assert_eq!(o.diverged, o.diverged_at_s.is_finite(), "{p}: {o:?}");
        assert_eq!(o.diverged, matches!(o.outcome, OutcomeClass::Runaway | OutcomeClass::Tripped), "{p}: {o:?}");
        if o.stop != Stop::None {
            assert!(o.steps_run < n && (o.outcome_at_s - o.steps_run as f64 * c.sim.t_s_s).abs() < 1e-9, "{p}: {o:?}");
        } else {
            assert_eq!(o.steps_run, n, "{p}");
            assert!(o.windows.iter().all(|w| w.speed_err_pct.is_finite()), "{p}: {o:?}");
        }
    }
}
