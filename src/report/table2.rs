//! Table 2 of the paper beside what this tool measures: every law of [`TABLE2_LAWS`] per actual T_r.

use crate::model::Outcome;
use crate::params::TrIdMethod;
use crate::params::presets::{TABLE2_LAWS, TABLE2_PAPER, law_name};

/// One law's measured final T̂_r.
#[derive(Clone, Copy, Debug)]
pub struct LawResult {
    pub t_r_hat_s: f64,
    pub diverged: bool,
}

/// One row: actual T_r, each law's measured final T̂_r (in [`TABLE2_LAWS`] order, `None` where that
/// law was not run), and the paper's printed values.
pub struct Table2Row {
    pub t_r_actual_s: f64,
    pub laws: [Option<LawResult>; TABLE2_LAWS.len()],
    pub paper_printed_traditional_s: f64,
    pub paper_printed_proposed_s: f64,
}

impl Table2Row {
    /// The measured result of law `m`, if it was run.
    pub fn law(&self, m: TrIdMethod) -> Option<LawResult> {
        TABLE2_LAWS.iter().position(|&l| l == m).and_then(|i| self.laws[i])
    }
}

/// The rows from each run's law and outcome (runs of other actual T_r are left out).
pub fn table2_rows(runs: &[(TrIdMethod, &Outcome)]) -> Vec<Table2Row> {
    TABLE2_PAPER
        .iter()
        .filter_map(|&(t_r, trad, prop)| {
            let laws = TABLE2_LAWS.map(|m| {
                runs.iter()
                    .find(|(law, o)| (o.t_r_actual_s - t_r).abs() < 1e-9 && *law == m)
                    .map(|(_, o)| LawResult { t_r_hat_s: o.t_r_hat_final_s, diverged: o.diverged })
            });
            laws.iter().any(Option::is_some).then_some(Table2Row {
                t_r_actual_s: t_r,
                laws,
                paper_printed_traditional_s: trad,
                paper_printed_proposed_s: prop,
            })
        })
        .collect()
}

pub fn table2_csv(rows: &[Table2Row]) -> String {
    let mut s = String::from("t_r_actual_s");
    for m in TABLE2_LAWS {
        let n = law_name(m);
        s += &format!(",{n}_t_r_hat_s,{n}_err_pct,{n}_diverged");
    }
    s += ",paper_printed_traditional_s,paper_printed_proposed_s\n";
    for r in rows {
        s += &format!("{}", r.t_r_actual_s);
        for l in &r.laws {
            s += &match l {
                Some(l) => format!(
                    ",{:.5},{:.2},{}",
                    l.t_r_hat_s,
                    100.0 * (l.t_r_hat_s / r.t_r_actual_s - 1.0),
                    l.diverged as u8
                ),
                None => ",,,".into(),
            };
        }
        s += &format!(",{},{}\n", r.paper_printed_traditional_s, r.paper_printed_proposed_s);
    }
    s
}

pub fn table2_markdown(rows: &[Table2Row]) -> String {
    let cell = |l: &Option<LawResult>, t_r: f64| match l {
        None => "—".to_string(),
        Some(l) if l.diverged => format!("diverged (T̂_r {:.4})", l.t_r_hat_s),
        Some(l) => format!("{:.4} ({:+.1} %)", l.t_r_hat_s, 100.0 * (l.t_r_hat_s / t_r - 1.0)),
    };
    let mut s = String::from("| actual T_r (s) |");
    for m in TABLE2_LAWS {
        let name = if m == TrIdMethod::Paper { "law (21)".to_string() } else { law_name(m) };
        s += &format!(" {name} (measured) |");
    }
    s += " paper: traditional (printed) | paper: proposed (printed) |\n|---|";
    s += &"---|".repeat(TABLE2_LAWS.len() + 2);
    s += "\n";
    for r in rows {
        s += &format!("| {:.3} |", r.t_r_actual_s);
        for l in &r.laws {
            s += &format!(" {} |", cell(l, r.t_r_actual_s));
        }
        s += &format!(" {:.3} | {:.3} |\n", r.paper_printed_traditional_s, r.paper_printed_proposed_s);
    }
    s
}
