//! The paper's claims against what this tool measures, and where each observer breaks on the
//! T̂_r0/T_r × offset grid: the report's opening, from the single runs' facts, Table 2 and the studies'
//! results.

use super::runs::{Facts, windows_text};
use super::studies::Robustness;
use crate::params::TrIdMethod;
use crate::report::axis::tick;
use crate::report::numbers::percentile;
use crate::report::table2::Table2Row;
use crate::study::results::Table;

/// The claims table.
pub fn claims(f: &Facts, rows: &[Table2Row], r: &Robustness) -> String {
    let (dt, mt, gt) = (&r.grid, &r.mc, &r.gains);
    let (g_ok, min_ki, mean7) = (r.gains_within, r.min_ki, f.mean_psi_alpha_wb);
    // rows of a results table whose columns hold the given values
    let select = |t: &Table, keys: &[(&str, &str)]| -> Vec<usize> {
        (0..t.len()).filter(|&n| keys.iter().all(|(c, v)| t.col(c).is_some_and(|c| t.cell(n, c) == *v))).collect()
    };
    let diverged_of =
        |t: &Table, rows: &[usize]| rows.iter().filter(|&&n| t.is_true(n, t.col("diverged").unwrap())).count();
    let within = |t: &Table, rows: &[usize], level: f64| {
        let m = t.col("ss_speed_err_max_pct").unwrap();
        rows.iter().filter(|&&n| t.num(n, m) <= level).count()
    };
    let literal = select(dt, &[("variant", "paper"), ("trid.method", "paper")]);
    let (pd, pn) = (diverged_of(dt, &literal), literal.len());
    let working_off = select(dt, &[("variant", "working"), ("trid.method", "off")]);
    let (wd, wn, ww) = (diverged_of(dt, &working_off), working_off.len(), within(dt, &working_off, 0.2));
    let mc_literal = select(mt, &[("variant", "paper")]);
    let (md_, mn) = (diverged_of(mt, &mc_literal), mc_literal.len());
    let mc_working = select(mt, &[("variant", "working+paper")]);
    let (mwd, mwn) = (diverged_of(mt, &mc_working), mc_working.len());
    let pure_paper = select(dt, &[("variant", "pure"), ("trid.method", "paper")]);
    let pw = within(dt, &pure_paper, 0.2);
    let any_within = within(dt, &(0..dt.len()).collect::<Vec<_>>(), 0.2);
    let final_of = |r: &Table2Row, m: TrIdMethod| r.law(m).map_or(f64::NAN, |l| l.t_r_hat_s);
    let t2_paper: Vec<String> = rows.iter().map(|r| format!("{:.4}", final_of(r, TrIdMethod::Paper))).collect();
    let corr_err: Vec<f64> =
        rows.iter().map(|r| 100.0 * (final_of(r, TrIdMethod::Correlation) / r.t_r_actual_s - 1.0)).collect();
    let t2_printed: Vec<String> = rows.iter().map(|r| format!("{:.3}", r.paper_printed_proposed_s)).collect();
    let med_err = percentile(
        &rows
            .iter()
            .map(|r| (100.0 * (final_of(r, TrIdMethod::Paper) - r.t_r_actual_s) / r.t_r_actual_s).abs())
            .collect::<Vec<_>>(),
        50.0,
    );
    let mut claims = String::new();
    claims += "## The paper's claims against these measurements\n\n";
    claims += "*\"With the additions\" means the working point: a sensored start handed over once the observer agrees, exact compensation of \
           both neurons at the estimated synchronous frequency, and the speed-adaptation pole from the compensation-loop rule, after a \
           drive's start sequence (premagnetisation, ramp; the scenario's times count from its end). None of these is in the paper.*\n\n| claim | measured here | verdict |\n|---|---|---|\n";
    claims += &format!(
        "| steady-state speed error < 0.2 % (Sect. 3) | literal paper: {}; with the additions, T_r known: {}; with the additions and the paper's T_r law: {} | only with the additions, and only with T_r known or identified: the literal configuration does not start |\n",
        windows_text(&f.paper),
        windows_text(&f.working_tr_known),
        windows_text(&f.working)
    );
    claims += &format!(
        "| Table 2: the proposed law finds T_r (0.083 / 0.095 / 0.119 / 0.153 s) | paper law at the default gains: {} (printed {}); median absolute error {med_err:.1} %; gain map: {g_ok} of {} cells within 5 % for T_r = 0.127 s | not at all at the default gains; {} |\n",
        t2_paper.join(" / "),
        t2_printed.join(" / "),
        gt.len(),
        if g_ok > 0 {
            format!(
                "the law's T̂_r lands within 5 % with K_i ≥ {min_ki:.3} Wb, {:.0}× the default (gain map; carried by transients)",
                min_ki / f.paper_ki
            )
        } else {
            "no gain on the map finds it".into()
        }
    );
    claims += &format!(
        "| T_r identified (Table 2) | law (21): blind in steady state (ε → 0 for any T̂_r once the speed MRAS has aligned the fluxes); \
         the correlation law (not the paper's: filter-matched MIT rule on a 0.1 A, 10 Hz injection): {} % | by law (21): no; by the \
         correlation law: {} |\n",
        corr_err.iter().map(|e| format!("{e:+.1}")).collect::<Vec<_>>().join(" / "),
        if corr_err.iter().all(|e| e.abs() <= 2.0) {
            "within ±2 % at all four T_r"
        } else {
            "not within ±2 % at every T_r"
        }
    );
    claims += &format!(
        "| the neuron integrator is immune to DC drift (Fig. 7) | flux bounded, no drift (mean ψ_sα {mean7:.4} Wb); literal: diverges in {pd} of {pn} grid cells and {md_} of {mn} Monte Carlo samples; with the additions: {wd} of {wn} grid cells and {mwd} of {mwn} Monte Carlo samples diverge | holds: the chain removes the drift with or without the additions, but only with them does the observer run |\n"
    );
    claims += &format!(
        "| the observer is not affected by T_r change (Fig. 10/11) | T_r 0.127 s vs 0.0896 s: without ID {}; with the law {} | {} |\n",
        windows_text(&f.wrong_tr),
        windows_text(&f.wrong_tr_law),
        if f.wrong_tr_law.ss_speed_err_max_pct < 0.2 { "holds" } else { "not at all: the law leaves the error" }
    );
    claims += &format!(
        "| (not claimed) where each meets 0.2 % | with the additions, T_r law off: {ww} of {wn} grid cells (near T̂_r0 = T_r, any offset); pure integrator with the paper's law: {pw} of {} cells; all variants: {any_within} of {} | with the additions the offset no longer matters; the T_r mismatch does |\n",
        pure_paper.len(),
        dt.len()
    );
    claims
}

/// The runs of consecutive grid values where `ok` holds, as "a–b" ranges ("nowhere" when none).
fn runs(xs: &[f64], ok: &[bool]) -> String {
    let mut parts = Vec::new();
    let mut start = None;
    for k in 0..=xs.len() {
        match (start, ok.get(k).copied().unwrap_or(false)) {
            (None, true) => start = Some(k),
            (Some(a), false) => {
                let b = k - 1;
                parts.push(if a == b { tick(xs[a]) } else { format!("{}–{}", tick(xs[a]), tick(xs[b])) });
                start = None;
            }
            _ => {}
        }
    }
    if parts.is_empty() { "nowhere".into() } else { parts.join(", ") }
}

/// "Where each observer breaks", from the T̂_r0/T_r × offset grid: per observer and T_r law, the
/// cells that settle and that meet the paper's 0.2 %, and along the T_r-mismatch axis at the smallest
/// and the largest offset the ranges where they do.
pub fn where_each_breaks(dt: &Table) -> String {
    let (Some(v), Some(l), Some(x), Some(y), Some(o), Some(m)) = (
        dt.col("variant"),
        dt.col("trid.method"),
        dt.col("tr_ratio"),
        dt.col("u_offset_v"),
        dt.col("outcome"),
        dt.col("ss_speed_err_max_pct"),
    ) else {
        return String::new();
    };
    let sorted = |c: usize| {
        let mut v: Vec<f64> = (0..dt.len()).map(|n| dt.num(n, c)).filter(|x| x.is_finite()).collect();
        v.sort_by(f64::total_cmp);
        v.dedup();
        v
    };
    let (xs, ys) = (sorted(x), sorted(y));
    let (Some(&y0), Some(&y1)) = (ys.first(), ys.last()) else { return String::new() };
    let mut cases: Vec<(String, String)> = Vec::new();
    for n in 0..dt.len() {
        let key = (dt.cell(n, v).into_owned(), dt.cell(n, l).into_owned());
        if !cases.contains(&key) {
            cases.push(key);
        }
    }
    let mut md = String::from("## Where each observer breaks\n\n");
    md += &format!(
        "*From the T̂_r0/T_r × DC-offset grid below ({} × {} cells): per observer and T_r law, the cells where it settles and where it \
         meets the paper's 0.2 %, and along T̂_r0/T_r the ranges where it does at {} V and at {} V offset.*\n\n",
        xs.len(),
        ys.len(),
        tick(y0),
        tick(y1)
    );
    md += &format!(
        "| observer | T_r law | settles (cells) | ≤ 0.2 % (cells) | settles at {0} V | at {1} V | ≤ 0.2 % at {0} V | at {1} V | final T̂_r error, settled at {0} V |\n|---|---|---|---|---|---|---|---|---|\n",
        tick(y0),
        tick(y1)
    );
    let te = dt.col("t_r_err_pct");
    let mut best: Option<(usize, String)> = None;
    let mut never = Vec::new();
    for (variant, law) in &cases {
        let rows: Vec<usize> = (0..dt.len()).filter(|&n| dt.cell(n, v) == *variant && dt.cell(n, l) == *law).collect();
        let settled = |n: usize| dt.cell(n, o) == "settled";
        let within = |n: usize| settled(n) && dt.num(n, m) <= 0.2;
        let along = |yv: f64, f: &dyn Fn(usize) -> bool| -> Vec<bool> {
            xs.iter().map(|&xv| rows.iter().any(|&n| dt.num(n, x) == xv && dt.num(n, y) == yv && f(n))).collect()
        };
        let (ns, nw) = (rows.iter().filter(|&&n| settled(n)).count(), rows.iter().filter(|&&n| within(n)).count());
        // where the law left T̂_r, over the settled cells at the smallest offset
        let t_r_err: Vec<f64> = te
            .map(|c| rows.iter().filter(|&&n| dt.num(n, y) == y0 && settled(n)).map(|&n| dt.num(n, c)).collect())
            .unwrap_or_default();
        let t_r_range = match (law.as_str(), t_r_err.is_empty()) {
            ("off", _) | (_, true) => "—".to_string(),
            _ => format!("{:+.1} … {:+.1} %", percentile(&t_r_err, 0.0), percentile(&t_r_err, 100.0)),
        };
        md += &format!(
            "| {variant} | {law} | {ns} of {} | {nw} | {} | {} | {} | {} | {t_r_range} |\n",
            rows.len(),
            runs(&xs, &along(y0, &settled)),
            runs(&xs, &along(y1, &settled)),
            runs(&xs, &along(y0, &within)),
            runs(&xs, &along(y1, &within)),
        );
        if ns == 0 {
            never.push(format!("{variant} ({law})"));
        }
        if best.as_ref().is_none_or(|b| nw > b.0) {
            best = Some((nw, format!("{variant} with the T_r law {law}")));
        }
    }
    md += "\n";
    if let Some((nw, who)) = best {
        md += &format!("Most cells within 0.2 %: {who}, {nw} of {}. ", xs.len() * ys.len());
    }
    if !never.is_empty() {
        md += &format!("Settles nowhere on the grid: {}. ", never.join(", "));
    }
    md += "The outcome map in the robustness section shows each failure's class. With a T_r law on, a cell's error is where the law \
           left T̂_r (the last column): law (21) and its variants are blind in steady state (docs/method.md §3.5) and end where the start \
           and the steps leave them — with T̂_r0 = T_r they move it away — so their cells within 0.2 % are where that happened to land \
           near T_r, not a range the law holds (rerun a cell with `sim --results studies/paper-tr-dc --id N` to see its T̂_r).\n\n";
    md
}

#[cfg(test)]
mod tests {
    #[test]
    fn runs_name_the_ranges_where_a_condition_holds() {
        let xs = [0.5, 1.0, 2.0];
        assert_eq!(super::runs(&xs, &[true, true, false]), "0.5–1");
        assert_eq!(super::runs(&xs, &[false, true, false]), "1");
        assert_eq!(super::runs(&xs, &[true, false, true]), "0.5, 2");
        assert_eq!(super::runs(&xs, &[false; 3]), "nowhere");
    }
}
