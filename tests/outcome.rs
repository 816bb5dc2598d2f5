//! Outcome classes and the start sequence (docs/method.md §4.1, §4.2, §6.1), each against what the
//! trace shows — computed here from the plant's own samples, not by the classifier's code path.

use crate::support::{bin, cfg, fresh_dir};
use mrasweep::model::{Outcome, OutcomeClass, Reason, TraceRow, run_instance};

/// Rated speed (mechanical rad/s) and the ripple level, 1 % of it.
const RATED: f64 = 1400.0 * std::f64::consts::PI / 30.0;
const LEVEL: f64 = 0.01 * RATED;

/// The working point as the historical instances below ran: the corner fade and the 1 % gate of the
/// correlation law, before the fade rule and the gate rule became `paper-working`'s.
const BEFORE_RULES: [&str; 2] = ["observer.comp_fade_w_rad_s=0", "trid.corr_gate_pct=1"];

fn traced(preset: &str, sets: &[&str]) -> (Outcome, Vec<TraceRow>) {
    run_instance::<f64>(&cfg(preset, sets), vec![], 1)
}

/// The rows of the last 0.3 s window before the end (samples k with t ∈ [t_end − 0.3, t_end)).
fn last_window(tr: &[TraceRow], t_end: f64) -> Vec<&TraceRow> {
    tr.iter().filter(|r| r.time_s >= t_end - 0.3 - 1e-9 && r.time_s < t_end - 1e-9).collect()
}

/// Peak-to-peak of ω_m − ω* over rows.
fn ripple_pp(rows: &[&TraceRow]) -> f64 {
    let e: Vec<f64> = rows.iter().map(|r| r.w_m_rad_s - r.w_ref_rad_s).collect();
    e.iter().copied().fold(f64::MIN, f64::max) - e.iter().copied().fold(f64::MAX, f64::min)
}

/// The power of a Hann-windowed DFT of ω_m − ω* (mean removed) at `f_hz`, and its largest value over
/// 1 … 50 Hz (scanned in 0.05 Hz steps).
fn spectrum_at_and_max(rows: &[&TraceRow], t_s: f64, f_hz: f64) -> (f64, f64) {
    let e: Vec<f64> = rows.iter().map(|r| r.w_m_rad_s - r.w_ref_rad_s).collect();
    let mean = e.iter().sum::<f64>() / e.len() as f64;
    let n = e.len() as f64;
    let power = |f: f64| {
        let (mut re, mut im) = (0.0, 0.0);
        for (k, x) in e.iter().enumerate() {
            let w = 0.5 - 0.5 * (2.0 * std::f64::consts::PI * k as f64 / n).cos();
            let ph = 2.0 * std::f64::consts::PI * f * k as f64 * t_s;
            re += w * (x - mean) * ph.cos();
            im -= w * (x - mean) * ph.sin();
        }
        re * re + im * im
    };
    (power(f_hz), (20..=1000).map(|i| power(i as f64 * 0.05)).fold(0.0, f64::max))
}

#[test]
fn a_limit_cycle_is_classified_with_its_own_frequency_and_ripple() {
    // T̂_r0/T_r = 0.5 with T_r known to no law: the working point sits in a limit cycle that the tool
    // used to report as a "9.5 % steady-state error"
    for sets in [
        &["trid.method=off", "nominal.t_r_hat0_s=0.0448"][..],
        &[
            "trid.method=off",
            "nominal.t_r_hat0_s=0.0448",
            "controller.start=immediate",
            "controller.handover_agree_s=0",
        ],
    ] {
        let (o, tr) = traced("paper-working", sets);
        assert_eq!(o.outcome, OutcomeClass::LimitCycle, "{sets:?}: {o:?}");
        // the deciding window (the worst after the hand-over), the trace's samples of it
        let wi = o.outcome_window.expect("a judged window decides") as usize - 1;
        let t_end = o.outcome_at_s;
        assert_eq!(t_end, o.windows[wi].t_end_s, "{sets:?}");
        let w = last_window(&tr, t_end);
        assert_eq!(w.len(), 3000, "{sets:?}");
        let pp = ripple_pp(&w);
        assert!(pp > LEVEL, "{sets:?}: a limit cycle swings more than the level: {pp}");
        let column = o.windows[wi].speed_ripple_pp_pct * RATED / 100.0;
        assert!((column - pp).abs() < 1e-9 * pp, "{sets:?}: ripple column {column} against the trace's {pp}");
        // the reported frequency carries (nearly) the largest spectral power of the trace's window: a
        // cycle like this is not one sinusoid (with the premagnetised start its spectrum has peaks
        // of nearly equal power at 5.5, 7.1 and 10.7 Hz), so "dominant" means one of its top peaks
        let (at, max) = spectrum_at_and_max(&w, 1e-4, o.ripple_freq_hz);
        assert!(
            at >= 0.8 * max,
            "{sets:?}: {:.2} Hz carries {:.0} % of the largest spectral power",
            o.ripple_freq_hz,
            100.0 * at / max
        );
    }
}

#[test]
fn a_rotor_turning_backwards_is_a_runaway_not_a_percentage() {
    // an instance of the sensitivity study as it ran before the start sequence (immediate start, the
    // hand-over unchecked, no protection; correlation law, load from t = 0): the rotor reverses while
    // ω̂ reads forward, and no divergence bound is crossed within the run
    let sets = [
        "machine.r_s_ohm=3.6195170134132724",
        "machine.r_r_ohm=2.737982650176015",
        "machine.l_s_h=0.3078542875889194",
        "machine.l_r_h=0.3078542875889194",
        "machine.l_m_h=0.2858542875889194",
        "machine.j_kgm2=0.005419238063225727",
        "nominal.t_r_hat0_s=0.09405146215612599",
        "sim.seed=5",
        "sim.instance_id=1",
        "sensors.u_offset_alpha_v=0.0",
        "sensors.u_offset_beta_v=0.0",
        "sensors.u_offset_a_v=-0.27048486371094166",
        "sensors.u_offset_b_v=-0.22694221371438592",
        "sensors.u_offset_c_v=-0.1258320499337583",
        "sensors.u_noise_std_v=0.7382856509478389",
        "sensors.i_noise_std_a=0.007211313318390389",
        "controller.start=immediate",
        "controller.handover_agree_s=0.0",
        "protection.i_trip_a=0.0",
        "protection.psi_max_wb=0.0",
        "trid.method=correlation",
        "trid.inj_amp_a=0.1",
        "trid.inj_freq_hz=10.0",
        "scenario.load_initial_nm=0.6697743127005791",
    ];
    let (o, tr) = traced("paper-working", &[&sets[..], &BEFORE_RULES].concat());
    assert!(o.peak_bound_ratio < 1.0, "no bound crossed: {o:?}");
    let w = last_window(&tr, 3.0);
    let mean_w = w.iter().map(|r| r.w_m_rad_s).sum::<f64>() / w.len() as f64;
    assert!(mean_w < -LEVEL, "the trace's last window: mean ω_m {mean_w} against ω* = +100");
    // the run is a runaway from its first judged window on (its estimate error growing at 1.0 s); its
    // last window is the reversal
    assert_eq!(o.outcome, OutcomeClass::Runaway, "{o:?}");
    let last = o.windows.iter().rev().find(|w| w.judged).expect("a judged window");
    assert_eq!((last.verdict, last.reason), (Some(OutcomeClass::Runaway), Reason::Reversed), "{o:?}");
    assert!(o.diverged && (o.diverged_at_s - 1.0).abs() < 1e-9, "diverged at its first judged window's end: {o:?}");
}

/// An instance of studies/start-under-load.toml (variant `immediate`): rated-ish load from t = 0 on an
/// unfluxed machine.
const UNDER_LOAD: [&str; 16] = [
    "machine.r_s_ohm=5.206584428630832",
    "machine.r_r_ohm=2.427597280282624",
    "machine.l_s_h=0.33996585565272874",
    "machine.l_r_h=0.33996585565272874",
    "machine.l_m_h=0.3179658556527287",
    "machine.j_kgm2=0.005063351106791838",
    "nominal.t_r_hat0_s=0.08356956777784988",
    "sim.seed=11",
    "sim.instance_id=408",
    "sensors.u_offset_alpha_v=0.0",
    "sensors.u_offset_beta_v=0.0",
    "sensors.u_offset_a_v=-0.3818204370779806",
    "sensors.u_offset_b_v=0.2027432555615967",
    "sensors.u_offset_c_v=-0.27931334391588075",
    "trid.inj_amp_a=0.1",
    "scenario.load_initial_nm=2.3348332138817858",
];

#[test]
fn a_wrong_sign_estimate_at_the_hand_over_time_ends_in_no_handover() {
    let immediate: Vec<&str> =
        UNDER_LOAD.iter().chain(&BEFORE_RULES).copied().chain(["controller.start=immediate"]).collect();
    let (o, tr) = traced("paper-working", &immediate);
    // at the earliest hand-over (0.3 s) the estimate has the wrong sign: ω forward, ω̂ backward
    let at = tr.iter().find(|r| r.time_s >= 0.3 - 1e-9).unwrap();
    assert!(at.w_m_rad_s > 0.0 && at.w_m_hat_rad_s < 0.0, "ω {} ω̂ {} at 0.3 s", at.w_m_rad_s, at.w_m_hat_rad_s);
    assert_eq!((o.outcome, o.outcome_reason), (OutcomeClass::NoHandover, Reason::ObserverDisagreed), "{o:?}");
    assert!((o.outcome_at_s - 1.3).abs() < 1e-9 && o.handover_at_s.is_nan(), "the timeout 1 s after 0.3 s: {o:?}");
    // the hand-over of before, unchecked, closes the loop on that estimate and breaks
    let unchecked: Vec<&str> = immediate.iter().copied().chain(["controller.handover_agree_s=0"]).collect();
    let o = run_instance::<f64>(&cfg("paper-working", &unchecked), vec![], 0).0;
    assert!((o.handover_at_s - 0.3).abs() < 1e-9 && o.diverged, "{o:?}");
}

#[test]
fn premagnetise_with_the_brake_then_ramp_settles_under_rated_load_from_t_0() {
    // nominal machine, rated load pulling from the first instant
    let (o, tr) = traced("paper-working", &["trid.method=off", "scenario.load_initial_nm=2.52"]);
    assert_eq!(o.outcome, OutcomeClass::Settled, "{o:?}");
    assert!(!o.diverged && o.ss_speed_err_max_pct < 0.05, "{o:?}");
    // the brake held the rotor at standstill through premagnetisation (4·T̂_r0 = 0.358 s), whatever
    // the load; the flux was built meanwhile (98 % of ψ_r* = 0.45 Wb by its end)
    let premag = 4.0 * 0.319 / 3.56;
    let held = tr.iter().filter(|r| r.time_s < premag - 1e-4);
    assert!(held.clone().all(|r| r.w_m_rad_s == 0.0 && r.t_load_nm == 2.52), "the rotor moved under the brake");
    let end = tr.iter().rev().find(|r| r.time_s < premag - 1e-4).unwrap();
    assert!(end.psi_r_mag_wb > 0.96 * 0.45 && end.psi_r_mag_wb < 1.02 * 0.45, "|ψ_r| = {}", end.psi_r_mag_wb);
    // the scenario's speed step at 1 s and load step at 2 s come at t0 + 1, t0 + 2 (t0 = 0.7 s)
    let step = tr.iter().find(|r| r.w_ref_rad_s == 100.0).unwrap();
    assert!((step.time_s - 1.7).abs() < 1e-9 && (step.t_scenario_s - 1.0).abs() < 1e-9, "{}", step.time_s);
    // the start of before (immediate, the hand-over unchecked) on the same machine and load: pulled
    // backwards and handed over a wrong estimate, it drives the machine into saturation (the flux trip);
    // without the protection it recovers only after a window of 45 % error
    let before = [
        "trid.method=off",
        "scenario.load_initial_nm=2.52",
        "controller.start=immediate",
        "controller.handover_agree_s=0",
    ];
    let o = run_instance::<f64>(&cfg("paper-working", &before), vec![], 0).0;
    assert_eq!((o.outcome, o.outcome_reason), (OutcomeClass::Tripped, Reason::OverFlux), "{o:?}");
    let unprotected: Vec<&str> =
        before.iter().copied().chain(["protection.i_trip_a=0", "protection.psi_max_wb=0"]).collect();
    let o = run_instance::<f64>(&cfg("paper-working", &unprotected), vec![], 0).0;
    assert!(o.windows[0].speed_err_pct > 10.0, "{o:?}");
}

#[test]
fn the_paper_literal_configuration_is_the_runaway_it_always_was() {
    // no start sequence, no check: diverged at 0.0665 s on the speed bound (measured before the
    // additions existed), now classified as what it is
    let (o, tr) = traced("paper", &[]);
    assert_eq!((o.outcome, o.outcome_reason), (OutcomeClass::Runaway, Reason::SpeedBound), "{o:?}");
    assert!((o.outcome_at_s - 0.0665).abs() < 1e-9 && o.scenario_t0_s == 0.0, "{o:?}");
    assert!(tr.iter().all(|r| r.t_scenario_s == r.time_s), "no start sequence: scenario time is time");
}

/// A Monte Carlo study of the working point, small: the paper scenario with the load after the
/// start, the shipped study's distributions, two T_r laws.
const SMALL_MC: &str = r#"
name = "mc-small"
seed = 3
[base]
preset = "paper-working"
set = { "sensors.u_offset_alpha_v" = 0.0, "sensors.u_offset_beta_v" = 0.0, "sensors.u_noise_std_v" = 0.5, "sensors.i_noise_std_a" = 0.005, "trid.inj_amp_a" = 0.1, "scenario.load_changes" = [{ t_s = 0.5, to = 0.0, ramp_s = 0.2 }, { t_s = 2.0, to = 2.52 }] }
[[variant]]
name = "working+off"
set = { "trid.method" = "off" }
[[variant]]
name = "working+correlation"
set = { "trid.method" = "correlation", "trid.inj_freq_hz" = 10.0 }
[[variant]]
name = "working+paper"
set = { "trid.method" = "paper" }
[monte_carlo]
n = 24
[[monte_carlo.param]]
param = "t_r_actual_s"
dist = "uniform"
min = 0.8
max = 1.8
relative = true
[[monte_carlo.param]]
param = "load_step_nm"
dist = "uniform"
min = 0.0
max = 2.52
[[monte_carlo.param]]
param = "machine.r_s_ohm"
dist = "uniform"
min = 0.8
max = 1.2
relative = true
"#;

#[test]
fn every_instance_of_a_study_is_classified_as_its_trace_shows() {
    let dir = fresh_dir("outcome", "mc");
    let study = dir.join("mc.toml");
    std::fs::write(&study, SMALL_MC).unwrap();
    let out = dir.join("run");
    crate::support::run_cpu(&study, &out, &["--progress", "none"]);
    let text = std::fs::read_to_string(out.join("results.csv")).unwrap();
    let table = mrasweep::study::results::Table::parse(&text).unwrap();
    let rows = table.to_rows();
    let (vc, oc, dc) = (table.col("variant").unwrap(), table.col("outcome").unwrap(), table.col("diverged").unwrap());
    let mut classes = std::collections::BTreeMap::<(String, String), usize>::new();
    for r in &rows {
        let class = OutcomeClass::from_name(&r[oc]).unwrap_or_else(|| panic!("unclassified: {r:?}"));
        assert_eq!(r[dc] == "1", class.diverged(), "diverged = runaway or tripped: {r:?}");
        *classes.entry((r[vc].clone(), r[oc].clone())).or_default() += 1;
    }
    // with T_r known or identified, the observer at its working point does not break
    for v in ["working+off", "working+correlation"] {
        let broke: usize =
            classes.iter().filter(|((w, c), _)| w == v && (c == "runaway" || c == "tripped")).map(|x| x.1).sum();
        assert_eq!(broke, 0, "{v}: {classes:?}");
    }
    // the class of bounded instances follows from their own trace: the ripple of ω_m − ω* against
    // the level, in the last window of a settled run and in the deciding window of a speed-ripple
    // cycle (the run replayed alone, traced at every sample; the first ten of each variant)
    let (rc, ac) = (table.col("outcome_reason").unwrap(), table.col("outcome_at_s").unwrap());
    let mut checked = std::collections::BTreeMap::<String, usize>::new();
    for (n, r) in rows.iter().enumerate() {
        let class = OutcomeClass::from_name(&r[oc]).unwrap();
        let seen = checked.entry(r[vc].clone()).or_default();
        let ripple = class == OutcomeClass::LimitCycle && r[rc] == "ripple";
        if !(class == OutcomeClass::Settled || ripple) || *seen >= 10 {
            continue;
        }
        *seen += 1;
        let sim = dir.join(format!("sim{n}"));
        let st = bin()
            .args(["sim", "--results"])
            .arg(&out)
            .args(["--id", &n.to_string(), "--trace-every", "1", "--out"])
            .arg(&sim)
            .output()
            .unwrap();
        assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
        let mut rd = csv::Reader::from_path(sim.join("trace.csv")).unwrap();
        let rows: Vec<TraceRow> = rd
            .records()
            .map(|rec| {
                let rec = rec.unwrap();
                let f = |i: usize| rec[i].parse::<f64>().unwrap();
                TraceRow { time_s: f(0), w_ref_rad_s: f(1), w_m_rad_s: f(2), w_m_hat_rad_s: f(3), ..Default::default() }
            })
            .collect();
        let t_end = if ripple { r[ac].parse::<f64>().unwrap() } else { rows.last().unwrap().time_s + 1e-4 };
        let pp = ripple_pp(&last_window(&rows, t_end));
        match class {
            OutcomeClass::Settled => assert!(pp <= LEVEL * (1.0 + 1e-6), "id {n} settled with a ripple of {pp} rad/s"),
            _ => assert!(pp > LEVEL, "id {n} a limit cycle with a ripple of {pp} rad/s"),
        }
    }
    let summary = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(summary.contains("| settled | unsettled | wrong_speed | limit_cycle |"), "{summary}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_t_r_law_that_never_ran_is_counted_and_the_gate_rule_lets_it_end_the_cycle() {
    // with the 1 % gate of before, the correlation law at T̂_r0/T_r = 0.5 sits in a limit cycle whose
    // tracking error holds its gate shut: it never adapts; at T̂_r0/T_r = 1 it does. The gate rule
    // (10 %, above half the cycle's swing) lets it run through the cycle and end it
    let dir = fresh_dir("outcome", "never");
    let study = dir.join("s.toml");
    std::fs::write(
        &study,
        r#"
name = "never-adapted"
[base]
preset = "paper-working-corr"
[[variant]]
name = "gate-1"
set = { "trid.corr_gate_pct" = 1.0 }
[[variant]]
name = "rule"
[[axis]]
param = "tr_ratio"
values = [0.5, 1.0]
"#,
    )
    .unwrap();
    let out = dir.join("run");
    crate::support::run_cpu(&study, &out, &["--progress", "none"]);
    let table =
        mrasweep::study::results::Table::parse(&std::fs::read_to_string(out.join("results.csv")).unwrap()).unwrap();
    let active = table.numbers("t_r_law_active_s").unwrap();
    let outcome = table.col("outcome").unwrap();
    assert_eq!(active[0], 0.0, "gate 1 %, T̂_r0/T_r = 0.5: the gate stayed shut");
    assert_eq!(table.cell(0, outcome), "limit_cycle");
    assert!(active[1] > 1.0, "gate 1 %, T̂_r0/T_r = 1: the law adapted for {} s", active[1]);
    assert!(active[2] > 1.0, "the gate rule, T̂_r0/T_r = 0.5: the law adapted for {} s", active[2]);
    // the cycle decays while the law adapts (window 1: the second half swings less than half the
    // window, flag `decaying`) and is gone by the last window (w3, filled only where it settled)
    assert_eq!(table.cell(2, outcome), "settled", "the law ended the cycle");
    assert!(table.cell(2, table.col("outcome_flags").unwrap()).contains("decaying"));
    let last = table.numbers("w3_speed_err_pct").unwrap();
    assert!(last[0].is_nan(), "gate 1 %: still cycling at the end");
    assert!(last[2] < 0.5, "the gate rule: the law ended the cycle ({} % in the last window)", last[2]);
    let t_r_err = table.numbers("t_r_err_pct").unwrap();
    assert!(t_r_err[2].abs() < 3.0, "T̂_r found: {} %", t_r_err[2]);
    let summary = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(summary.contains("**The T_r law never adapted**") && summary.contains("gate-1: 1 of 2"), "{summary}");
    assert!(!summary.contains("rule: "), "{summary}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The four-quadrant drive at one operating point (premagnetised, sensored start at 100 rad/s, the
/// load ramped in at 0.5–0.7 s, the speed ramped to `w` at 1.5–2.0 s, 3.5 s; T_r known, no offset).
fn four_quadrant_cell(w: f64, load: f64, extra: &[&str]) -> mrasweep::params::Config {
    let (w, load) = (
        format!("scenario.speed_changes=[{{t_s=1.5,to={w},ramp_s=0.5}}]"),
        format!("scenario.load_changes=[{{t_s=0.5,to={load},ramp_s=0.2}}]"),
    );
    let mut sets = vec![
        "trid.method=off",
        "sensors.u_offset_alpha_v=0",
        "sensors.u_offset_beta_v=0",
        "sim.t_end_s=3.5",
        "metrics.startup_s=0.3",
        "metrics.ss_window_s=0.4",
        "scenario.speed_initial_rad_s=100",
        &w,
        &load,
    ];
    sets.extend_from_slice(extra);
    cfg("paper-working", &sets)
}

#[test]
fn a_sample_to_sample_oscillation_is_a_limit_cycle_that_the_decimated_trace_shows_as_a_band() {
    // inside the corner fade's band (ω_s ≈ 105 rad/s el, between ω_c and 1.5·ω_c) the estimate and
    // i_sT* alternate from one sample to the next while the shaft, smoothed by inertia, runs steady
    let c = four_quadrant_cell(51.0, 1.0, &["observer.comp_fade_w_rad_s=0"]);
    let (o, full) = run_instance::<f64>(&c, vec![], 1);
    assert_eq!((o.outcome, o.outcome_reason), (OutcomeClass::LimitCycle, Reason::Period2), "{o:?}");
    assert_eq!(o.ripple_freq_hz, 5000.0, "the mode's frequency is f_s/2");
    // from the full-rate trace: in the last window successive differences of ω̂_m alternate in sign
    // and swing by more than the ripple level, while the shaft's own peak-to-peak stays below it
    let w = last_window(&full, 3.5);
    let d: Vec<f64> = w.windows(2).map(|p| p[1].w_m_hat_rad_s - p[0].w_m_hat_rad_s).collect();
    let alternating = d.windows(2).filter(|p| p[0] * p[1] < 0.0).count() as f64 / (d.len() - 1) as f64;
    assert!(alternating > 0.95, "{:.1} % of successive steps alternate", 100.0 * alternating);
    let swing = d.iter().map(|x| x.abs()).sum::<f64>() / d.len() as f64;
    assert!(swing > LEVEL, "ω̂_m steps by {swing} rad/s a sample");
    assert!(ripple_pp(&w) < LEVEL, "the shaft is steady: {}", ripple_pp(&w));
    // the default stride keeps one phase of each row's samples, and the band its extremes
    let (_, dec) = run_instance::<f64>(&c, vec![], 10);
    let wd = last_window(&dec, 3.5);
    let one_phase = wd.iter().map(|r| r.w_m_hat_rad_s).fold(f64::MIN, f64::max)
        - wd.iter().map(|r| r.w_m_hat_rad_s).fold(f64::MAX, f64::min);
    let band = wd.iter().map(|r| r.w_m_hat_max_rad_s - r.w_m_hat_min_rad_s).sum::<f64>() / wd.len() as f64;
    assert!(
        band > 0.9 * swing,
        "the rows' band {band} against the sample-to-sample swing {swing} (one phase swings {one_phase})"
    );
    for r in &wd {
        assert!(r.w_m_hat_min_rad_s <= r.w_m_hat_rad_s && r.w_m_hat_rad_s <= r.w_m_hat_max_rad_s, "{r:?}");
        assert!(r.i_t_ref_min_a <= r.i_t_ref_max_a, "{r:?}");
    }
    // its row: no steady-state error, the failure in its own columns
    assert!(o.ss_speed_err_max_pct.is_nan() && o.ss_est_err_max_pct.is_nan(), "{o:?}");
    assert!(o.cycle_pp_pct_rated > 100.0 * LEVEL / RATED, "{o:?}");
    // the working point's fade rule: the same cell settles, without a sample-rate flag
    let (o, _) = run_instance::<f64>(&four_quadrant_cell(51.0, 1.0, &[]), vec![], 0);
    assert_eq!(o.outcome, OutcomeClass::Settled, "{o:?}");
    assert!(o.outcome_flags.iter().all(|f| f.name() != "period2"), "{o:?}");
    assert!(o.ss_speed_err_max_pct < 1.0, "{o:?}");
}

#[test]
fn run_counts_a_misconfigured_correlation_window_and_the_table_says_it() {
    // 3 Hz lies below the injection window (1.25·a ≲ 2π f_inj) of paper-working-corr
    let dir = fresh_dir("outcome", "warn");
    let study = dir.join("s.toml");
    std::fs::write(
        &study,
        concat!(
            "name = \"warn\"\n",
            crate::short_base!("paper-working-corr", "1.0", "0.3"),
            "\n[[variant]]\nname = \"in\"\n[[variant]]\nname = \"below\"\nset = { \"trid.inj_freq_hz\" = 3.0 }\n",
            "[[axis]]\nparam = \"tr_ratio\"\nvalues = [0.9, 1.1]\n"
        ),
    )
    .unwrap();
    let out = dir.join("run");
    let st = crate::support::run_cpu(&study, &out, &["--progress", "none"]);
    let stderr = String::from_utf8_lossy(&st.stderr);
    let line = stderr.lines().find(|l| l.starts_with("warning:")).unwrap_or_else(|| panic!("{stderr}"));
    assert!(line.contains("(corr_outside_window): 2 of 4 instances, e.g. id "), "{line}");
    let table =
        mrasweep::study::results::Table::parse(&std::fs::read_to_string(out.join("results.csv")).unwrap()).unwrap();
    let (variant, warnings) = (table.col("variant").unwrap(), table.col("warnings").unwrap());
    assert_eq!(table.len(), 4);
    for n in 0..table.len() {
        let v = table.cell(n, variant);
        assert_eq!(table.cell(n, warnings), if v == "below" { "corr_outside_window" } else { "" }, "{v}");
    }
    let summary = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(summary.contains("**Warnings**") && summary.contains("corr_outside_window"), "{summary}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_speed_step_at_the_current_limit_outruns_the_filtered_observer_and_a_ramp_does_not() {
    // 80 → 120 rad/s, no load, T_r known: the step accelerates at the current limit faster than the
    // neuron chain's estimate follows; the field angle error grows until the plant flux trips
    let step = ["trid.method=off", "scenario.speed_changes=[{t_s=1.0,to=120.0}]", "scenario.load_changes=[]"];
    let (o, tr) = traced("paper-working", &step);
    assert_eq!((o.outcome, o.outcome_reason), (OutcomeClass::Tripped, Reason::OverFlux), "{o:?}");
    let last = tr.last().unwrap();
    assert!(last.psi_r_mag_wb > 0.6, "the plant flux at the trip: {}", last.psi_r_mag_wb);
    // from the trace's own fluxes: the current model's flux (the controller's frame) leaves the
    // plant's by tens of degrees before the trip, and ω̂ lags the rotor
    let angle = |r: &TraceRow| {
        let d = r.psi_r_beta_wb.atan2(r.psi_r_alpha_wb) - r.psi_i_beta_wb.atan2(r.psi_i_alpha_wb);
        (d + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI) - std::f64::consts::PI
    };
    let worst = tr.iter().map(|r| angle(r).abs()).fold(0.0, f64::max).to_degrees();
    assert!(worst > 30.0, "field angle error {worst:.1}°");
    let lag = tr.iter().map(|r| r.w_m_rad_s - r.w_m_hat_rad_s).fold(0.0, f64::max);
    assert!(lag > 10.0, "ω̂ lags the rotor by {lag} rad/s at most");
    // the same target over a 0.3 s ramp settles at the reference
    let (o, _) = traced("paper-working", &[step[0], "scenario.speed_changes=[{t_s=1.0,to=120.0,ramp_s=0.3}]", step[2]]);
    assert_eq!(o.outcome, OutcomeClass::Settled, "{o:?}");
    assert!(o.ss_speed_err_max_pct < 0.1, "{o:?}");
    // and the unfiltered integrator (exact R_s, no offset) takes the step itself
    let (o, _) = traced(
        "paper-working",
        &[&step[..], &["observer.integrator=pure", "sensors.u_offset_alpha_v=0", "sensors.u_offset_beta_v=0"]].concat(),
    );
    assert_eq!(o.outcome, OutcomeClass::Settled, "{o:?}");
}

/// The fade rule answers an instability of the closed loop; while the sensored start closes it the
/// compensation fades in at the corner. studies/working-neuron-limits.toml's instance 494 (paper-t1,
/// 150 rad/s, T̂_r0/T_r = 2, the immediate start at the current limit, handed over at 0.6 s): with the
/// rule's fade from standstill its observer flux ran away at 0.163 s, before the hand-over; with the
/// corner fade it settles. Both fades now settle it, handed over at 0.6 s.
#[test]
fn the_fade_rule_waits_for_the_hand_over() {
    let sets = [
        "trid.method=off",
        "scenario.speed_changes=[]",
        "scenario.load_changes=[]",
        "sim.t_end_s=2.0",
        "controller.start=immediate",
        "controller.handover_t_s=0.6",
        "controller.handover_min_w_e_rad_s=0.0",
        "controller.handover_agree_s=0.0",
        "scenario.speed_initial_rad_s=150.0",
        "nominal.t_r_hat0_s=0.1792",
    ];
    for fade in ["observer.comp_fade_w_rad_s=-1", "observer.comp_fade_w_rad_s=0"] {
        let (o, _) = traced("paper-working", &[&sets[..], &[fade]].concat());
        assert_eq!(o.outcome, OutcomeClass::Settled, "{fade}: {o:?}");
        assert!((o.handover_at_s - 0.6).abs() < 1e-3, "{fade}: handed over at {}", o.handover_at_s);
    }
}
