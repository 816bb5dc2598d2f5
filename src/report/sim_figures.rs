//! The figures of one simulated instance, drawn from its trace.

use super::lines::{Image, Series, line_chart};
use crate::model::TraceRow;

/// (file name, image) for each figure of a `mrasweep sim` run.
pub fn sim_figures(label: &str, trace: &[TraceRow]) -> Result<Vec<(&'static str, Image)>, String> {
    let col = |f: fn(&TraceRow) -> f64| trace.iter().map(f).collect::<Vec<f64>>();
    let t = col(|r| r.time_s);
    let s = |name, y: &Vec<f64>, dashed| (name, y.clone(), dashed);
    let draw = |title: String, y_label: &str, curves: Vec<(&str, Vec<f64>, bool)>| {
        let series: Vec<Series> = curves.iter().map(|(n, y, d)| Series { name: n, x: &t, y, dashed: *d }).collect();
        line_chart(&title, "time (s)", y_label, &series)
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
                let mut v = vec![
                    s("reference ω*", &w_ref, true),
                    s("true ω_m", &w_m, false),
                    s("estimated ω_m,est", &w_hat, false),
                ];
                if banded {
                    v.push(s("ω_m,est least between rows", &w_hat_lo, true));
                    v.push(s("ω_m,est largest between rows", &w_hat_hi, true));
                }
                v
            })?,
        ),
        (
            "speed_error.png",
            draw(
                format!("Speed errors — {label}"),
                "error (rad/s, mech.)",
                vec![s("estimation ω_m,est − ω_m", &est_err, false), s("tracking ω_m − ω*", &speed_err, false)],
            )?,
        ),
        (
            "t_r.png",
            draw(
                format!("Rotor time constant — {label}"),
                "T_r (s)",
                vec![s("actual T_r", &tr, true), s("estimate T_r,est", &tr_hat, false)],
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
        (
            "flux_alphabeta.png",
            draw(
                format!("Voltage-model rotor flux, αβ — {label}"),
                "flux (Wb)",
                vec![s("ψ_vα", &psi_va, false), s("ψ_vβ", &psi_vb, false)],
            )?,
        ),
    ])
}
