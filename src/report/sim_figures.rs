//! The figures of one simulated instance, drawn from its trace.

use super::draw_error::DrawError;
use super::lines::{Image, Series, line_chart, line_chart_marked};
use crate::model::{Outcome, TraceRow};

/// The events a run's figures mark, in the trace's absolute time.
fn marks(o: &Outcome) -> Vec<(f64, String)> {
    let mut m = vec![(o.scenario_t0_s, "t0 (scenario start)".to_string())];
    if o.handover_at_s.is_finite() && o.handover_at_s > 0.0 {
        m.push((o.handover_at_s, "hand-over".into()));
    }
    if o.outcome_at_s.is_finite() {
        m.push((o.outcome_at_s, o.outcome.name().replace('_', " ")));
    }
    m
}

/// The last few electrical periods of an αβ pair (from its zero crossings in the trace's second
/// half; the last 0.2 s where it has none): a 32 Hz sinusoid over seconds is a solid band.
fn last_periods(t: &[f64], a: &[f64], periods: usize) -> usize {
    let half = t.len() / 2;
    let ups: Vec<usize> = (half.max(1)..t.len()).filter(|&i| a[i - 1] < 0.0 && a[i] >= 0.0).collect();
    let t_end = t.last().copied().unwrap_or(0.0);
    let from_t = if ups.len() > periods { t[ups[ups.len() - 1 - periods]] } else { t_end - 0.2 };
    t.iter().position(|&x| x >= from_t).unwrap_or(0)
}

/// (file name, image) for each figure of a `mrasweep sim` run, on the scenario's time (0 at t0,
/// the start-up before it negative) with t0, the hand-over and the outcome's time marked.
pub fn sim_figures(
    label: &str,
    trace: &[TraceRow],
    outcome: &Outcome,
) -> Result<Vec<(&'static str, Image)>, DrawError> {
    let col = |f: fn(&TraceRow) -> f64| trace.iter().map(f).collect::<Vec<f64>>();
    let t0 = if outcome.scenario_t0_s.is_finite() { outcome.scenario_t0_s } else { 0.0 };
    let t: Vec<f64> = trace.iter().map(|r| r.time_s - t0).collect();
    let marks: Vec<(f64, String)> = marks(outcome).into_iter().map(|(x, n)| (x - t0, n)).collect();
    let x_label = if t0 > 0.0 { format!("time after t0 = {t0:.3} s (s)") } else { "time (s)".to_string() };
    let s = |name, y: &Vec<f64>, dashed| (name, y.clone(), dashed);
    let draw = |title: String, y_label: &str, curves: Vec<(&str, Vec<f64>, bool)>| {
        let series: Vec<Series> = curves.iter().map(|(n, y, d)| Series { name: n, x: &t, y, dashed: *d }).collect();
        line_chart_marked(&title, &x_label, y_label, &series, &marks)
    };
    let w_ref = col(|r| r.w_ref_rad_s);
    let w_m = col(|r| r.w_m_rad_s);
    let w_hat = col(|r| r.w_m_hat_rad_s);
    let (w_hat_lo, w_hat_hi) = (col(|r| r.w_m_hat_min_rad_s), col(|r| r.w_m_hat_max_rad_s));
    // the estimate's extremes between rows, where they reach beyond 1 % of the largest reference: a
    // mode the decimated trace would alias (one at f_s/2) then shows as a band
    let scale = w_ref.iter().fold(1.0f64, |a, v| a.max(v.abs()));
    let banded = w_hat_lo.iter().zip(&w_hat_hi).any(|(lo, hi)| hi - lo > 0.01 * scale);
    let est_err = col(|r| r.w_m_hat_rad_s - r.w_m_rad_s);
    let speed_err = col(|r| r.w_m_rad_s - r.w_ref_rad_s);
    let tr = col(|r| r.t_r_s);
    let tr_hat = col(|r| r.t_r_hat_s);
    let psi = col(|r| r.psi_r_mag_wb);
    let psi_v = col(|r| r.psi_v_mag_wb);
    let psi_i = col(|r| r.psi_i_mag_wb);
    let psi_va = col(|r| r.psi_v_alpha_wb);
    let psi_vb = col(|r| r.psi_v_beta_wb);
    Ok(vec![
        (
            "speed.png",
            draw(format!("Speed — {label}"), "speed (rad/s, mech.)", {
                let mut v =
                    vec![s("reference ω*", &w_ref, true), s("true ω_m", &w_m, false), s("estimate ω̂_m", &w_hat, false)];
                if banded {
                    v.push(s("ω̂_m least between rows", &w_hat_lo, true));
                    v.push(s("ω̂_m largest between rows", &w_hat_hi, true));
                }
                v
            })?,
        ),
        (
            "speed_error.png",
            draw(
                format!("Speed errors — {label}"),
                "error (rad/s, mech.)",
                vec![s("estimation ω̂_m − ω_m", &est_err, false), s("tracking ω_m − ω*", &speed_err, false)],
            )?,
        ),
        (
            "t_r.png",
            draw(
                format!("Rotor time constant — {label}"),
                "T_r (s)",
                vec![s("actual T_r", &tr, true), s("estimate T̂_r", &tr_hat, false)],
            )?,
        ),
        (
            "flux.png",
            draw(
                format!("Rotor-flux magnitude — {label}"),
                "|ψ_r| (Wb)",
                vec![
                    s("plant |ψ_r|", &psi, true),
                    s("voltage model |ψ_v|", &psi_v, false),
                    s("current model |ψ_i|", &psi_i, false),
                ],
            )?,
        ),
        ("flux_alphabeta.png", {
            // the last four periods, readable as sinusoids
            let k = last_periods(&t, &psi_va, 4);
            let series = [
                Series { name: "ψ_vα", x: &t[k..], y: &psi_va[k..], dashed: false },
                Series { name: "ψ_vβ", x: &t[k..], y: &psi_vb[k..], dashed: false },
            ];
            line_chart(
                &format!("Voltage-model rotor flux αβ, the last periods — {label}"),
                &x_label,
                "flux (Wb)",
                &series,
            )?
        }),
    ])
}
