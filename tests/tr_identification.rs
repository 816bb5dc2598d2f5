//! T_r identification (docs/method.md §3.5): the correlation law against the actual rotor time
//! constant of the plant, a number the law never sees, on the paper scenario at the working point
//! (`paper-working-corr`: 0.5 V offset, law on from 0.5 s, speed step at 1 s, rated load at 2 s).
//! The negative controls show that its parts matter: without filter matching, or outside its
//! injection window, or without injection, it does not identify.

use crate::support::cfg;
use mrasweep::model::tr_correlation::{BandPass, band_pass_coefficients};
use mrasweep::model::{Outcome, TraceRow, run_instance};

/// The Table 2 rotor time constants (s); the seed machine's L_r = 0.319 H sets R_r.
const TABLE2_T_R: [f64; 4] = [0.089, 0.094, 0.127, 0.156];

fn r_r(t_r: f64) -> String {
    format!("machine.r_r_ohm={}", 0.319 / t_r)
}

fn run(t_r: f64, sets: &[&str]) -> (Outcome, Vec<TraceRow>) {
    let rr = r_r(t_r);
    let mut all = vec![rr.as_str()];
    all.extend_from_slice(sets);
    run_instance::<f64>(&cfg("paper-working-corr", &all), vec![], 10)
}

/// Relative T̂_r error (%) at time t.
/// The T̂_r error (%) at scenario time `t` (from the end of the start sequence).
fn err_at(trace: &[TraceRow], t: f64) -> f64 {
    let r = trace.iter().min_by(|a, b| (a.t_scenario_s - t).abs().total_cmp(&(b.t_scenario_s - t).abs())).unwrap();
    100.0 * (r.t_r_hat_s / r.t_r_s - 1.0)
}

/// The largest |T̂_r error| (%) over [t0, t1] of scenario time.
fn worst_err(trace: &[TraceRow], t0: f64, t1: f64) -> f64 {
    trace
        .iter()
        .filter(|r| r.t_scenario_s >= t0 && r.t_scenario_s <= t1)
        .map(|r| (100.0 * (r.t_r_hat_s / r.t_r_s - 1.0)).abs())
        .fold(0.0, f64::max)
}

#[test]
fn the_band_pass_is_0_db_at_its_centre_and_follows_the_analog_prototype_off_it() {
    // H(s) = (s/(Qω0)) / (s²/ω0² + s/(Qω0) + 1): |H| = 1 at ω0, 1/√(1 + Q²(r − 1/r)²) at r·ω0
    let (f0, t_s) = (10.0, 1e-4);
    let c = band_pass_coefficients(f0, 1.0, t_s);
    for r in [1.0, 0.5, 2.0] {
        let w = 2.0 * std::f64::consts::PI * f0 * r;
        let mut bp = BandPass::<f64>::default();
        let n = (20.0 / (f0 * r) / t_s) as usize; // 20 periods
        let (mut peak, mut dot) = (0.0f64, 0.0);
        for k in 0..n {
            let x = (w * k as f64 * t_s).sin();
            let y = bp.band_pass_step(&c, x);
            if k > n / 2 {
                peak = peak.max(y.abs());
                dot += x * y;
            }
        }
        let expect = 1.0 / (1.0 + (r - 1.0 / r).powi(2)).sqrt();
        assert!((peak - expect).abs() < 2e-3, "r = {r}: gain {peak} vs {expect}");
        if r == 1.0 {
            assert!(dot > 0.0, "in phase at the centre");
        }
    }
}

#[test]
fn every_table2_t_r_is_found_within_2_percent_within_1_5_s_and_held_through_the_load_step() {
    for t_r in TABLE2_T_R {
        let (o, tr) = run(t_r, &[]);
        assert!(!o.diverged, "T_r = {t_r}: {o:?}");
        // enabled at 0.5 s: within ±2 % by 2.0 s (just before the load step)
        let e2 = err_at(&tr, 1.99);
        assert!(e2.abs() <= 2.0, "T_r = {t_r}: T̂_r error {e2:.2} % at 1.99 s");
        // settled at no load and at rated load, and back within ±2 % ≤ 1 s after the load step
        let w = worst_err(&tr, 2.8, 3.0);
        assert!(w <= 2.0, "T_r = {t_r}: |T̂_r error| up to {w:.2} % over 2.8–3.0 s");
        // steady-state speed error after convergence (the windows ending at 2 s and 3 s)
        for win in &o.windows[1..] {
            assert!(win.speed_err_pct <= 0.15, "T_r = {t_r}: window to {} s: {:.3} %", win.t_end_s, win.speed_err_pct);
        }
    }
}

#[test]
fn initial_estimates_from_0_8_to_2_times_t_r_converge() {
    // actual T_r = T̂_r0 of the seed machine (0.0896 s); T̂_r0 moved instead
    for (ratio, by_s) in [(0.8, 1.99), (1.25, 1.99), (2.0, 2.7)] {
        let h = format!("nominal.t_r_hat0_s={}", 0.0896 * ratio);
        let (o, tr) = run(0.0896, &[&h]);
        assert!(!o.diverged, "ratio {ratio}: {o:?}");
        let e = err_at(&tr, by_s);
        assert!(e.abs() <= 2.0, "T̂_r0/T_r = {ratio}: {e:.2} % at {by_s} s");
    }
}

#[test]
fn no_offset_runs_as_well_as_half_a_volt() {
    let (o, tr) = run(0.127, &["sensors.u_offset_alpha_v=0", "sensors.u_offset_beta_v=0"]);
    assert!(!o.diverged, "{o:?}");
    assert!(worst_err(&tr, 2.8, 3.0) <= 2.0);
}

#[test]
fn without_injection_the_law_holds_its_estimate() {
    let (_, tr) = run(0.156, &["trid.inj_amp_a=0"]);
    let (a, b) = (err_at(&tr, 1.5), err_at(&tr, 2.5));
    let moved = 100.0 * ((1.0 + b / 100.0) / (1.0 + a / 100.0) - 1.0);
    assert!(moved.abs() <= 1.0, "T̂_r moved {moved:.2} % in 1 s without injection");
}

#[test]
fn negative_controls_without_filter_matching_or_at_20_hz_leave_a_visible_bias() {
    for sets in [&["trid.corr_match=false"][..], &["trid.inj_freq_hz=20"][..]] {
        let (o, tr) = run(0.156, sets);
        let e = err_at(&tr, 2.99);
        assert!(o.diverged || e.abs() >= 3.0, "{sets:?}: final T̂_r error only {e:.2} %");
    }
}

/// Runs the shipped study `name` shrunk by `replacements` (text substitutions of its axes, each of
/// which must still be in the file) on the CPU engine; returns the shrunk study's text and its
/// results table.
fn run_shrunk_study(name: &str, replacements: &[(&str, &str)]) -> (String, mrasweep::study::results::Table) {
    use crate::support::{fresh_dir, run_cpu};
    let path = format!("{}/studies/{name}.toml", env!("CARGO_MANIFEST_DIR"));
    let mut text = std::fs::read_to_string(&path).unwrap();
    for (from, to) in replacements {
        assert!(text.contains(from), "{name}.toml no longer holds {from:?}: the test's cells need updating");
        text = text.replace(from, to);
    }
    let dir = fresh_dir("trid", name);
    let study = dir.join(format!("{name}.toml"));
    std::fs::write(&study, &text).unwrap();
    run_cpu(&study, &dir.join("out"), &[]);
    let t = mrasweep::study::results::Table::read(&dir.join("out/results.csv"), &|_| true).unwrap();
    (text, t)
}

/// `studies/tr-law-lm.toml` at two of its cells (the plant's L_m 10 % low and high, leakages kept, no
/// load, T_r = 0.156 s, R_s exact): the correlation law ends where the linear model's fixed point
/// (`inductance_bias_ratio`, docs/method.md §3.5) says, within 2.5 points — the law's own bias at
/// exact L_m is ≈ −1 % here.
#[test]
fn the_correlation_law_is_biased_by_an_l_m_error_as_its_fixed_point_predicts() {
    use mrasweep::model::tr_correlation::inductance_bias_ratio;
    let (small, t) = run_shrunk_study(
        "tr-law-lm",
        &[
            ("linspace = [0.85, 1.15, 7]", "values = [0.9, 1.1]"),
            ("values = [3.496, 3.933, 4.37, 4.807, 5.244]", "values = [4.37]"),
            ("values = [0.0, 2.5238]", "values = [0.0]"),
            ("values = [0.075, 0.156]", "values = [0.156]"),
        ],
    );
    assert_eq!(t.len(), 2);
    let plan = mrasweep::study::plan_from_str(&small, "tr-law-lm", false).unwrap();
    let (id, err) = (t.col("id").unwrap(), t.col("t_r_err_pct").unwrap());
    for n in 0..t.len() {
        let cfg = plan.instance(t.num(n, id) as u64).unwrap().cfg;
        let predicted = 100.0 * (inductance_bias_ratio(&cfg).unwrap() - 1.0);
        let measured = t.num(n, err);
        // the bias is large (≈ ±10 %): the test tells the prediction from no bias at all
        assert!(predicted.abs() > 8.0, "{predicted}");
        assert!(
            (measured - predicted).abs() < 2.5,
            "L_m scale {}: measured {measured:+.2} %, predicted {predicted:+.2} %",
            cfg.machine.l_m_h / 0.297
        );
    }
}

/// `studies/tr-law-saturation.toml` at its most saturated cells (the shipped curve, β = 1.81 /Wb,
/// T_r = 0.075 s, unloaded and at rated load): with the table alone the law's injection sees the
/// machine's incremental inductance, a third of the secant one, and T̂_r ends far above the plant's
/// T_r; with the drive's own curve (`nominal.saturation`) it ends within the law's own bias on the
/// linear machine (−0.1 … −2.1 % on these cells at β = 0). The plant's T_r is a number the law never sees.
#[test]
fn with_its_own_saturation_model_the_correlation_law_finds_t_r_on_a_saturating_machine() {
    let (_, t) = run_shrunk_study(
        "tr-law-saturation",
        &[("values = [0.0, 1.2, 1.5, 1.65, 1.81]", "values = [1.81]"), ("values = [0.075, 0.156]", "values = [0.075]")],
    );
    assert_eq!(t.len(), 8);
    let (variant, err) = (t.col("variant").unwrap(), t.col("t_r_err_pct").unwrap());
    for n in 0..t.len() {
        let (v, e) = (t.cell(n, variant), t.num(n, err));
        match v.as_ref() {
            "table" => assert!(e > 50.0, "{v}: {e:+.1} %"),
            "drive-curve" => assert!(e.abs() < 3.0, "{v}: {e:+.1} %"),
            _ => {}
        }
    }
    assert_eq!((0..t.len()).filter(|&n| ["table", "drive-curve"].contains(&t.cell(n, variant).as_ref())).count(), 4);
}
