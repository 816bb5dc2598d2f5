//! Table 2 of the paper beside what this tool measures.

use crate::params::TrIdMethod;
use crate::params::presets::TABLE2_PAPER;
use crate::sim::SimResult;

/// One row: actual T_r, measured final T̂_r (coupled, paper law), and the paper's printed values.
pub struct Table2Row {
    pub t_r_actual_s: f64,
    pub coupled_s: f64,
    pub paper_law_s: f64,
    pub paper_printed_traditional_s: f64,
    pub paper_printed_proposed_s: f64,
    pub coupled_diverged: bool,
    pub paper_law_diverged: bool,
}

pub fn table2_rows(results: &[SimResult]) -> Vec<Table2Row> {
    let find = |t_r: f64, m: TrIdMethod| {
        results.iter().find(|r| (r.outcome.t_r_actual_s - t_r).abs() < 1e-9 && r.cfg.trid.method == m)
    };
    TABLE2_PAPER
        .iter()
        .filter_map(|&(t_r, trad, prop)| {
            let c = find(t_r, TrIdMethod::Coupled)?;
            let p = find(t_r, TrIdMethod::Paper)?;
            Some(Table2Row {
                t_r_actual_s: t_r,
                coupled_s: c.outcome.t_r_hat_final_s,
                paper_law_s: p.outcome.t_r_hat_final_s,
                paper_printed_traditional_s: trad,
                paper_printed_proposed_s: prop,
                coupled_diverged: c.outcome.diverged,
                paper_law_diverged: p.outcome.diverged,
            })
        })
        .collect()
}

pub fn table2_csv(rows: &[Table2Row]) -> String {
    let mut s = String::from(
        "t_r_actual_s,coupled_t_r_hat_s,coupled_diverged,paper_law_t_r_hat_s,paper_law_diverged,paper_printed_traditional_s,paper_printed_proposed_s\n",
    );
    for r in rows {
        s += &format!(
            "{},{:.5},{},{:.5},{},{},{}\n",
            r.t_r_actual_s,
            r.coupled_s,
            r.coupled_diverged,
            r.paper_law_s,
            r.paper_law_diverged,
            r.paper_printed_traditional_s,
            r.paper_printed_proposed_s
        );
    }
    s
}

pub fn table2_markdown(rows: &[Table2Row]) -> String {
    let cell = |v: f64, div: bool| if div { format!("diverged (T̂_r {v:.4})") } else { format!("{v:.4}") };
    let mut s = String::from(
        "| actual T_r (s) | coupled (measured) | paper law (measured) | paper: traditional | paper: proposed |\n|---|---|---|---|---|\n",
    );
    for r in rows {
        s += &format!(
            "| {:.3} | {} | {} | {:.3} | {:.3} |\n",
            r.t_r_actual_s,
            cell(r.coupled_s, r.coupled_diverged),
            cell(r.paper_law_s, r.paper_law_diverged),
            r.paper_printed_traditional_s,
            r.paper_printed_proposed_s
        );
    }
    s
}
