//! The correlation T_r law's inductance bias in the report: `studies/tr-law-lm.toml`'s measured
//! T̂_r/T_r against what the linear model predicts (`model::tr_correlation::inductance_bias_ratio`
//! and its first-order form, docs/method.md §3.5), as a table per L_m scale, with what the R_s error
//! adds.

use super::axis::tick;
use crate::model::tr_correlation::{inductance_bias_first_order, inductance_bias_ratio};
use crate::study::file::StudyFile;
use crate::study::results::Table;

/// One measured row: its inputs, the measured and the predicted T̂_r/T_r − 1 (%).
struct Row {
    l_m_scale: f64,
    r_s_exact: bool,
    r_s_ohm: f64,
    loaded: bool,
    t_r_s: f64,
    measured_pct: f64,
    linear_pct: f64,
    first_pct: f64,
}

/// The report's section text for the study's results `t` (its `file` builds each row's configuration).
pub fn section(t: &Table, file: &StudyFile) -> Result<String, super::ReportError> {
    let plan = crate::study::expand::plan_unvalidated(file.clone())?;
    let col = |name: &str| t.need(name);
    let (id, scale, r_s, load, t_r, err) = (
        col("id")?,
        col("l_m_scale")?,
        col("machine.r_s_ohm")?,
        col("load_step_nm")?,
        col("t_r_actual_s")?,
        col("t_r_err_pct")?,
    );
    let mut rows = Vec::with_capacity(t.len());
    for n in 0..t.len() {
        let cfg = plan.instance(t.num(n, id) as u64)?.cfg;
        rows.push(Row {
            l_m_scale: t.num(n, scale),
            r_s_exact: (t.num(n, r_s) - cfg.nominal.r_s_ohm).abs() < 1e-9,
            r_s_ohm: t.num(n, r_s),
            loaded: t.num(n, load) != 0.0,
            t_r_s: t.num(n, t_r),
            measured_pct: t.num(n, err),
            linear_pct: inductance_bias_ratio(&cfg).map_or(f64::NAN, |r| 100.0 * (r - 1.0)),
            first_pct: 100.0 * (inductance_bias_first_order(&cfg) - 1.0),
        });
    }
    let mut t_rs: Vec<f64> = rows.iter().map(|r| r.t_r_s).collect();
    t_rs.sort_by(f64::total_cmp);
    t_rs.dedup();
    let mut scales: Vec<f64> = rows.iter().map(|r| r.l_m_scale).collect();
    scales.sort_by(f64::total_cmp);
    scales.dedup();
    let cases: Vec<(bool, f64)> = [false, true].iter().flat_map(|&l| t_rs.iter().map(move |&t| (l, t))).collect();
    let mut md = String::from(
        "## The correlation law's inductance bias — L_m (saturation) and R_s errors\n\n\
         *The law matches the stator flux's response to the i_sM injection, `a/(1 + jωT_r) + σL_s` with \
         `a = L_m²/L_r`, against the observer's; with the inductances wrong it stops where the error is \
         orthogonal to its sensitivity, to first order at `T̂_r/T_r − 1 ≈ (â − a)/a − 2·(σL_s − σ̂L̂_s)/a` \
         (docs/method.md §3.5), whatever ω_inj·T_r. Saturation (the plant's L_m scaled, leakages kept, the \
         observer commissioned at scale 1) gives ≈ −1.08 × the L_m error. `studies/tr-law-lm.toml`: \
         100 rad/s, the law on from 0.5 s, T̂_r after 4 s, R_s exact in the table. Each per cent of L_m error costs \
         about one per cent of T̂_r, on top of the law's own bias (the scale-1 row): its ±2 % needs L_m known.*\n\n\
         | L_m scale | predicted, first order (%) | predicted, linear model (%) |",
    );
    for (loaded, t_r) in &cases {
        md += &format!(" measured, {}, T_r = {} s (%) |", if *loaded { "rated load" } else { "no load" }, tick(*t_r));
    }
    md += "\n|---|---|---|";
    md += &"---|".repeat(cases.len());
    md += "\n";
    for &s in &scales {
        let exact: Vec<&Row> = rows.iter().filter(|r| r.l_m_scale == s && r.r_s_exact).collect();
        let Some(first) = exact.first() else { continue };
        md += &format!("| {} | {:+.1} | {:+.1} |", tick(s), first.first_pct, first.linear_pct);
        for (loaded, t_r) in &cases {
            let m = exact.iter().find(|r| r.loaded == *loaded && r.t_r_s == *t_r);
            md += &m.map_or(" — |".to_string(), |r| format!(" {:+.1} |", r.measured_pct));
        }
        md += "\n";
    }
    // what the R_s error adds: each row against the same cell with R_s exact
    let shifts: Vec<(f64, f64)> = rows
        .iter()
        .filter(|r| !r.r_s_exact)
        .filter_map(|r| {
            let base = rows
                .iter()
                .find(|b| b.r_s_exact && b.l_m_scale == r.l_m_scale && b.loaded == r.loaded && b.t_r_s == r.t_r_s)?;
            Some((r.r_s_ohm, r.measured_pct - base.measured_pct))
        })
        .collect();
    if !shifts.is_empty() {
        let lo = shifts.iter().map(|s| s.1).fold(f64::INFINITY, f64::min);
        let hi = shifts.iter().map(|s| s.1).fold(f64::NEG_INFINITY, f64::max);
        let (r_lo, r_hi) = shifts.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), s| (a.min(s.0), b.max(s.0)));
        md += &format!(
            "\nThe plant's R_s from {} to {} Ω (the observer's stays {} Ω) moves the measured T̂_r by {:+.1} … {:+.1} points \
             against the same cell with R_s exact; the linear model has no R_s term. Maps: the appendix.\n\n",
            tick(r_lo),
            tick(r_hi),
            tick(plan.variants[0].1.nominal.r_s_ohm),
            lo,
            hi
        );
    }
    Ok(md)
}
