//! The paper's observer at its working point (start-up hand-over, compensated neuron chain, pole
//! rule), each claim against something not computed by the code under test: the literal paper's
//! documented divergence, the pole rule's formula, the slip error under T_r mismatch from the plant's
//! own state, the pure integrator's accuracy.

use crate::support::cfg;
use mrasweep::model::speed_mras::{AdaptationDesign, speed_pole};
use mrasweep::model::{Outcome, TraceRow, run_instance};
use mrasweep::params::Config;

fn run(c: &Config) -> Outcome {
    run_instance::<f64>(c, vec![], 0).0
}

fn worst(o: &Outcome) -> f64 {
    o.windows.iter().flat_map(|w| [w.speed_err_pct, w.est_err_pct]).fold(0.0, f64::max)
}

/// The working configuration with T_r known (identification off).
const WORKING: &[&str] = &["trid.method=off"];

#[test]
fn the_working_configuration_meets_0_05_percent_at_0_0_5_and_5_volts_of_offset() {
    for u in ["0", "0.5", "5"] {
        let (a, b) = (format!("sensors.u_offset_alpha_v={u}"), format!("sensors.u_offset_beta_v={u}"));
        let o = run(&cfg("paper-working", &[WORKING[0], &a, &b]));
        assert!(!o.diverged, "{u} V: {o:?}");
        assert_eq!(o.windows.len(), 3);
        for w in &o.windows {
            assert!(
                w.speed_err_pct <= 0.05 && w.est_err_pct <= 0.05,
                "{u} V, window to {} s: {:.4} / {:.4} %",
                w.t_end_s,
                w.speed_err_pct,
                w.est_err_pct
            );
        }
        // premagnetised for 4·T̂_r0 = 0.358 s, ramped to 80 rad/s at T_N/(2J) = 252 rad/s² (0.317 s),
        // the scenario from t0 = 0.7 s: the observer, held until |ω̂_f| ≥ 1.5·ω_c, hands over once it
        // agrees, during the ramp or just after it
        assert!(o.handover_at_s > 0.3584 && o.handover_at_s < 0.8, "{u} V: handed over at {} s", o.handover_at_s);
        assert!((o.scenario_t0_s - 0.7).abs() < 1e-12, "{u} V: t0 = {}", o.scenario_t0_s);
    }
}

#[test]
fn the_literal_paper_still_diverges_where_it_did_and_each_addition_alone_is_not_enough() {
    // measured before the additions existed (README, 2026-12): diverged at 0.0665 s
    let o = run(&cfg("paper", &[]));
    assert!(o.diverged && (o.diverged_at_s - 0.0665).abs() < 1e-9, "{o:?}");
    assert_eq!(o.handover_at_s, 0.0, "closed on ω̂ from the start");
    assert_eq!(o.outcome, mrasweep::model::OutcomeClass::Runaway, "{o:?}");
    // without compensation the chain's estimate is 12 % off: the checked hand-over never trusts it
    // (no_handover); without a start-up aid the observer is closed on from the brake's release and
    // runs away
    for (only, class) in [
        (&["trid.method=off", "observer.neuron_comp=off"][..], mrasweep::model::OutcomeClass::NoHandover),
        (&["trid.method=off", "controller.startup=none"], mrasweep::model::OutcomeClass::Tripped),
    ] {
        let o = run(&cfg("paper-working", only));
        assert_eq!(o.outcome, class, "{only:?} alone should not hold: {o:?}");
    }
    // …and with the hand-over of before (unchecked), the uncompensated chain is handed over and breaks
    let o = run(&cfg(
        "paper-working",
        &["trid.method=off", "observer.neuron_comp=off", "controller.start=immediate", "controller.handover_agree_s=0"],
    ));
    assert!(o.diverged, "{o:?}");
}

#[test]
fn the_compensated_chain_is_as_accurate_as_the_pure_integrator_without_offset() {
    // exact compensation makes the chain the pure integrator in steady state: the sensorless errors
    // then sit at the pure integrator's discretisation level (both fall ≈ 4× as T_s halves)
    let pure = run(&cfg(
        "paper",
        &["observer.integrator=pure", "trid.method=off", "sensors.u_offset_alpha_v=0", "sensors.u_offset_beta_v=0"],
    ));
    let working =
        run(&cfg("paper-working", &["trid.method=off", "sensors.u_offset_alpha_v=0", "sensors.u_offset_beta_v=0"]));
    for (p, w) in pure.windows.iter().zip(&working.windows) {
        assert!(
            w.speed_err_pct <= 2.0 * p.speed_err_pct + 0.001 && w.est_err_pct <= 2.0 * p.est_err_pct + 0.001,
            "window to {} s: compensated neuron {:.5}/{:.5} % vs pure {:.5}/{:.5} %",
            w.t_end_s,
            w.speed_err_pct,
            w.est_err_pct,
            p.speed_err_pct,
            p.est_err_pct
        );
    }
}

#[test]
fn the_pole_rule_gives_its_formula_and_a_200_fails_where_a_50_runs_clean() {
    // a ≤ (ω_min² + ω_c²)/(4n·ω_c) + 1/(2T̂_r0), ω_min = 1.5·ω_c, n = 2, rounded down
    let t_r0 = 0.319 / 3.56;
    let rule = |w_c: f64| ((1.5f64.powi(2) + 1.0) * w_c / 8.0 + 0.5 / t_r0).floor();
    let w_c = -(1.0f64 - 0.008).ln() / 100e-6;
    let c = cfg("paper-working", &[]);
    assert_eq!(speed_pole(&c), rule(w_c));
    assert_eq!(speed_pole(&c), 38.0);
    // a lower corner: the rule's value (18 rad/s at 5 Hz) would sit below the 5 Hz speed loop's
    // ω_n = 31.4 rad/s; the speed loop's bound wins — unless the speed loop is slower still
    let low = cfg("paper-working", &["observer.neuron_corner_hz=5"]);
    assert_eq!(rule(2.0 * std::f64::consts::PI * 5.0), 18.0);
    assert_eq!(speed_pole(&low), 31.0);
    let slow = cfg("paper-working", &["observer.neuron_corner_hz=5", "controller.speed_bw_hz=1"]);
    assert_eq!(speed_pole(&slow), 18.0);
    // without compensation, or with the rule off, the fixed pole
    assert_eq!(speed_pole(&cfg("paper-working", &["observer.neuron_comp=off"])), 200.0);
    assert_eq!(speed_pole(&cfg("paper-working", &["observer.speed_pole_auto=false"])), 200.0);
    // K_p·g at the lowest post-hand-over speed (80 rad/s mech = 2ω_c el): K_p = 2a − 1/T̂_r0
    let d = AdaptationDesign::of(&c);
    let g = 2.0 * w_c / (160f64.powi(2) + w_c * w_c);
    assert!(((2.0 * 38.0 - 1.0 / t_r0) * g - d.comp_loop_gain).abs() < 1e-12, "{d:?}");
    assert!(d.comp_loop_gain < 0.5);

    let fixed = |a: &str| cfg("paper-working", &["trid.method=off", "observer.speed_pole_auto=false", a]);
    let o = run(&fixed("observer.speed_pole_rad_s=200"));
    assert!(o.diverged || worst(&o) > 1.0, "a = 200: K_p·g ≈ 1.9 at 80 rad/s must fail: {o:?}");
    let o = run(&fixed("observer.speed_pole_rad_s=50"));
    assert!(!o.diverged && worst(&o) <= 0.05, "a = 50 runs clean: {o:?}");
}

fn traced(sets: &[&str]) -> (Outcome, Vec<TraceRow>) {
    run_instance::<f64>(&cfg("paper-working", sets), vec![], 1)
}

/// The hand-over as it was before it checked the observer: an immediate start, at the earliest time
/// and threshold.
const UNCHECKED: [&str; 3] = ["trid.method=off", "controller.start=immediate", "controller.handover_agree_s=0"];

#[test]
fn the_sensored_hand_over_is_bumpless_and_waits_for_the_speed_threshold() {
    let (o, tr) = traced(&UNCHECKED);
    let k = tr.iter().position(|r| r.time_s >= o.handover_at_s - 1e-9).expect("hand-over in the trace");
    // Bumpless: the PI integrals are kept, so i_T* moves only by the speed PI's proportional answer
    // to the feedback switching from ω to ω̂, −K_p·(ω̂ − ω) with K_p = 2ω_n·J/k_t, within 0.01 A
    // (the sample-to-sample change around it is ≈ 1e-4 A), and by less than 0.2 A (3 % of the limit).
    let k_t = 1.5 * 2.0 * (0.297 / 0.319) * 0.45;
    let kp = 2.0 * 2.0 * std::f64::consts::PI * 5.0 * 0.005 / k_t;
    let step = tr[k].i_t_ref_a - tr[k - 1].i_t_ref_a;
    let expected = -kp * (tr[k].w_m_hat_rad_s - tr[k].w_m_rad_s);
    assert!((step - expected).abs() < 0.01, "i_T* moves by {step:.4} A at the hand-over, expected {expected:.4} A");
    assert!(step.abs() < 0.2, "i_T* jumps by {step:.4} A at the hand-over");
    // a threshold above 2·80 rad/s (electrical) holds the hand-over until the speed step at 1 s
    let (o, tr) = traced(&[&UNCHECKED[..], &["controller.handover_min_w_e_rad_s=190"]].concat());
    assert!(o.handover_at_s > 1.0 && o.handover_at_s < 1.2, "handed over at {} s", o.handover_at_s);
    let at = tr.iter().find(|r| (r.time_s - o.handover_at_s).abs() < 1e-9).unwrap();
    assert!(2.0 * at.w_m_hat_rad_s.abs() >= 190.0, "|ω̂_e| = {} at the hand-over", 2.0 * at.w_m_hat_rad_s);
    let before = tr.iter().rev().find(|r| r.time_s < o.handover_at_s - 1e-9).unwrap();
    assert!(2.0 * before.w_m_hat_rad_s.abs() < 190.0, "the sample before had already reached it");
    // a threshold never reached: "never" is the result
    let o = run(&cfg("paper-working", &[&UNCHECKED[..], &["controller.handover_min_w_e_rad_s=1000"]].concat()));
    assert!(o.handover_at_s.is_nan(), "{o:?}");
    // …and the start ends there: the window never opened by the timeout, 1 s after the earliest hand-over
    assert_eq!(o.outcome, mrasweep::model::OutcomeClass::StartFailed, "{o:?}");
    assert!((o.outcome_at_s - 1.3).abs() < 1e-9, "{o:?}");
}

#[test]
fn the_checked_hand_over_waits_until_the_estimate_agrees_for_50_ms() {
    // premagnetised, ramped, the observer held until its valid frequency: the hand-over comes once
    // |ω̂_e − ω_e| ≤ 5 % of p·|ω*| with the same sign has held for 50 ms (500 samples)
    let (o, tr) = traced(&["trid.method=off"]);
    let k = tr.iter().position(|r| (r.time_s - o.handover_at_s).abs() < 1e-9).expect("hand-over in the trace");
    let agrees = |r: &TraceRow| {
        let (est, truth) = (2.0 * r.w_m_hat_rad_s, 2.0 * r.w_m_rad_s);
        (est - truth).abs() <= 0.05 * 2.0 * r.w_ref_rad_s.abs().max(0.01 * 146.608) && est * truth > 0.0
    };
    assert!(k > 500 && tr[k - 499..=k].iter().all(agrees), "the 500 samples before the hand-over agree");
    // the estimate lags the accelerating rotor during the ramp: the check is what delayed the hand-over
    let ramping: Vec<&TraceRow> = tr.iter().filter(|r| r.time_s > 0.45 && r.time_s < 0.6).collect();
    assert!(ramping.iter().any(|r| !agrees(r)), "during the ramp the estimate disagrees somewhere");
    // an agreement longer than the time left before the timeout (1 s after the end of the start
    // sequence, t0 = 0.7 s): the window opens, the check never passes, the run ends as no_handover
    let o = run(&cfg("paper-working", &["trid.method=off", "controller.handover_agree_s=2"]));
    assert_eq!(o.outcome, mrasweep::model::OutcomeClass::NoHandover, "{o:?}");
    assert!((o.outcome_at_s - 1.7).abs() < 1e-9 && o.handover_at_s.is_nan(), "{o:?}");
}

#[test]
fn under_t_r_mismatch_the_loaded_estimation_error_is_the_slip_error() {
    // (ω̂ − ω)·p = ω_slip·(1 − T_r/T̂_r), ω_slip from the plant's own flux and current
    let (o, tr) = traced(&["trid.method=off", "nominal.t_r_hat0_s=0.1792"]);
    assert!(!o.diverged);
    let (l_m, t_r, p) = (0.297, 0.319 / 3.56, 2.0);
    let late: Vec<&TraceRow> = tr.iter().filter(|r| r.t_scenario_s > 2.7).collect();
    let n = late.len() as f64;
    let slip = late
        .iter()
        .map(|r| {
            let psi2 = r.psi_r_alpha_wb.powi(2) + r.psi_r_beta_wb.powi(2);
            l_m / t_r * (r.psi_r_alpha_wb * r.i_beta_a - r.psi_r_beta_wb * r.i_alpha_a) / psi2
        })
        .sum::<f64>()
        / n;
    let err = late.iter().map(|r| r.w_m_hat_rad_s - r.w_m_rad_s).sum::<f64>() / n;
    let predicted = slip * (1.0 - t_r / 0.1792) / p;
    assert!((err - predicted).abs() < 0.03 * predicted.abs(), "ω̂ − ω = {err:.4} rad/s, slip error {predicted:.4}");
}

#[test]
fn an_i_f_start_hands_over_and_runs_at_the_nominal_t_r() {
    // the immediate start (the I-f vector of 2.5 A left on an unloaded machine fluxes it to
    // L_m·|i_s| = 0.74 Wb, beyond the saturation trip, within a few T_r; the unchecked hand-over
    // comes before)
    let o = run(&cfg("paper-working", &[&UNCHECKED[..], &["controller.startup=if"]].concat()));
    assert!(!o.diverged, "{o:?}");
    // released when ω_if reaches 120 rad/s at 800 rad/s² (0.15 s), handed over 0.1 s later
    assert!((o.handover_at_s - 0.25).abs() < 0.002, "handed over at {} s", o.handover_at_s);
    assert!(worst(&o) <= 0.05, "{o:?}");
}
