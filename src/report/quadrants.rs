//! What a speed × load map (`[plot] stator_lines`) says about each variant in words, for
//! `summary.md`: where it settles motoring and regenerating, from which speed on every cell settles,
//! the steady-state stator frequencies that separate its failures from its settled cells, and the
//! regenerating cells that fail where the mirrored motoring cell (same speed, load of the other
//! sign) settles — the asymmetry a voltage model has at low stator frequency (docs/method.md §8.1).

use super::aggregate::Grid;
use super::axis::tick;
use super::study_figures::steady_stator_frequency;
use crate::model::OutcomeClass;
use crate::model::integrator::corner_rad_s as integrator_corner_rad_s;
use crate::params::Config;
use crate::study::expand::Plan;

/// One cell of a case: speed (mechanical, rad/s), load (N·m), its class (the majority of its rows)
/// and its steady-state stator frequency (rad/s, electrical).
struct Cell {
    w_m: f64,
    t_l: f64,
    class: OutcomeClass,
    w_s: f64,
}

impl Cell {
    fn settled(&self) -> bool {
        self.class == OutcomeClass::Settled
    }
    /// Motoring: speed and load of the same sign (the machine delivers the power).
    fn motoring(&self) -> bool {
        self.w_m * self.t_l > 0.0
    }
    fn regenerating(&self) -> bool {
        self.w_m * self.t_l < 0.0
    }
}

/// The observer a case runs, as the comparison table names it (the MRAS with its integrator).
fn observer_label(cfg: &Config) -> String {
    use crate::params::ObserverKind;
    match cfg.observer.kind {
        ObserverKind::Mras => {
            let i = serde_json::to_value(cfg.observer.integrator).ok().and_then(|v| v.as_str().map(String::from));
            format!("MRAS ({})", i.unwrap_or_default())
        }
        ObserverKind::ReducedOrder => "reduced-order".into(),
        ObserverKind::FullOrderKubota => "full-order, Kubota's gain".into(),
        ObserverKind::FullOrderStabilised => "full-order, stabilised gain".into(),
    }
}

/// The cells listed at most per variant; the rest are counted.
const MAX_LISTED: usize = 12;

/// The section "Four quadrants" of a speed × load study's summary; empty unless the study draws
/// stator lines (which requires x = the speed and y = the load, `study::check`).
pub fn summary(plan: &Plan, grid: &Grid) -> String {
    if plan.file.plot.stator_lines.is_empty() {
        return String::new();
    }
    let mut md = String::from(
        "## Four quadrants\n\n\
         Motoring where speed and load have the same sign, regenerating where they differ. ω_s is the \
         stator frequency of each cell's steady state at ψ_r*, `p·ω_m + R_r·(T_L + B·ω_m)/(1.5·p·ψ_r*²)` \
         (rad/s, electrical), ω_c the integrator's corner. \"Fails at\" lists the speeds |ω_m| (runs of \
         neighbouring grid speeds) where a cell of that kind did not settle; cells at zero speed or zero \
         load are neither kind. The stator-frequency limit is the one threshold on |ω_s| that best \
         separates failed cells (below) from settled ones (above) — \"—\" where settling everywhere or \
         nowhere does as well — and the cells on its side.\n\n\
         | case | observer | ω_c (rad/s el) | motoring settled | regenerating settled | motoring fails at \\|ω_m\\| | regenerating fails at \\|ω_m\\| | stator-frequency limit \\|ω_s\\| | cells it explains |\n\
         |---|---|---|---|---|---|---|---|---|\n",
    );
    let mut mirrors = String::new();
    for ((variant, other), case) in grid.ordered() {
        let cfg: &Config = plan.variants.iter().find(|(n, _)| n == variant).map_or(&plan.variants[0].1, |(_, c)| c);
        let w_c = integrator_corner_rad_s(cfg);
        let cells = cells_of(grid, case, cfg);
        let name = if other.is_empty() { variant.clone() } else { format!("{variant}, {other}") };
        let count = |f: fn(&Cell) -> bool| {
            let all: Vec<&Cell> = cells.iter().filter(|c| f(c)).collect();
            format!("{} of {}", all.iter().filter(|c| c.settled()).count(), all.len())
        };
        let in_c = |w: f64| match w_c {
            Some(c) => format!("{} ({}·ω_c)", tick(w), tick(w / c)),
            None => tick(w),
        };
        let (limit, wrong) = stator_limit(&cells);
        md += &format!(
            "| {name} | {} | {} | {} | {} | {} | {} | {} | {} of {} |\n",
            observer_label(cfg),
            w_c.map_or(
                if cfg.observer.kind == crate::params::ObserverKind::Mras {
                    "none (pure)"
                } else {
                    "none (no integrator)"
                }
                .into(),
                tick
            ),
            count(Cell::motoring),
            count(Cell::regenerating),
            fails_at(&cells, Cell::motoring),
            fails_at(&cells, Cell::regenerating),
            limit.map_or("—".into(), in_c),
            cells.len() - wrong,
            cells.len(),
        );
        // regenerating cells that fail where the same speed with the load reversed settles
        let pairs: Vec<String> = cells
            .iter()
            .filter(|c| c.regenerating() && !c.settled())
            .filter(|c| cells.iter().any(|m| m.w_m == c.w_m && mirrored(m.t_l, c.t_l) && m.settled()))
            .map(|c| format!("({}, {}) {}", tick(c.w_m), tick(c.t_l), c.class.name()))
            .collect();
        if !pairs.is_empty() {
            let shown = pairs.len().min(MAX_LISTED);
            mirrors += &format!(
                "- **{name}**: {} cell(s): {}{}\n",
                pairs.len(),
                pairs[..shown].join("; "),
                if pairs.len() > shown { format!("; and {} more", pairs.len() - shown) } else { String::new() }
            );
        }
    }
    md += "\nRegenerating cells (ω_m rad/s, T_L N·m) that failed where the same speed motoring (the load reversed) settled:\n\n";
    md += if mirrors.is_empty() { "- none\n" } else { &mirrors };
    md += "\n";
    md
}

/// Whether two loads are each other's negative (a linspace's values to rounding).
fn mirrored(a: f64, b: f64) -> bool {
    (a + b).abs() <= 1e-9 * a.abs().max(b.abs()).max(1.0)
}

/// A case's cells on the grid that hold rows, each with its majority class ([`Grid::cells`]), by
/// speed and then load.
fn cells_of(grid: &Grid, case: &super::aggregate::Case, cfg: &Config) -> Vec<Cell> {
    let nx = grid.xs.len();
    let mut cells: Vec<Cell> = grid
        .cells(case)
        .iter()
        .enumerate()
        .filter_map(|(k, c)| {
            let (w_m, t_l) = (grid.xs[k % nx], grid.ys[k / nx]);
            c.class.map(|class| Cell { w_m, t_l, class, w_s: steady_stator_frequency(cfg, w_m, t_l) })
        })
        .collect();
    cells.sort_by(|a, b| a.w_m.total_cmp(&b.w_m).then(a.t_l.total_cmp(&b.t_l)));
    cells
}

/// The threshold on |ω_s| that best splits the cells into failed below and settled above (midway
/// between two neighbouring cells; of equally good ones the lowest), and the cells on its wrong side; None (and the count of the better of "all settle" and "none settles")
/// when no threshold does better than those two.
fn stator_limit(cells: &[Cell]) -> (Option<f64>, usize) {
    let mut by: Vec<(f64, bool)> = cells.iter().map(|c| (c.w_s.abs(), c.settled())).collect();
    by.sort_by(|a, b| a.0.total_cmp(&b.0));
    let failed = by.iter().filter(|c| !c.1).count();
    // the threshold below every cell: the failed ones are wrong
    let mut best: (Option<f64>, usize) = (None, failed.min(by.len() - failed));
    let (mut settled_below, mut failed_above) = (0, failed);
    for k in 0..by.len() {
        if by[k].1 {
            settled_below += 1;
        } else {
            failed_above -= 1;
        }
        // a threshold between this cell and the next larger |ω_s|, if it does better
        let wrong = settled_below + failed_above;
        if let Some(next) = by.get(k + 1).filter(|next| next.0 > by[k].0 && wrong < best.1) {
            best = (Some(0.5 * (by[k].0 + next.0)), wrong);
        }
    }
    best
}

/// The speeds |ω_m| at which a cell of a kind did not settle, as runs of neighbouring grid speeds
/// ("0–50, 150"; "none").
fn fails_at(cells: &[Cell], kind: fn(&Cell) -> bool) -> String {
    let mut speeds: Vec<f64> = cells.iter().filter(|c| kind(c)).map(|c| c.w_m.abs()).collect();
    speeds.sort_by(f64::total_cmp);
    speeds.dedup();
    let failed = |s: f64| cells.iter().any(|c| kind(c) && c.w_m.abs() == s && !c.settled());
    let mut runs: Vec<(f64, f64)> = Vec::new();
    let mut open = false;
    for &s in &speeds {
        match (failed(s), open) {
            (true, true) => runs.last_mut().expect("an open run").1 = s,
            (true, false) => runs.push((s, s)),
            _ => {}
        }
        open = failed(s);
    }
    if runs.is_empty() {
        return "none".into();
    }
    let run = |&(a, b): &(f64, f64)| if a == b { tick(a) } else { format!("{}–{}", tick(a), tick(b)) };
    runs.iter().map(run).collect::<Vec<_>>().join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cell(w_m: f64, t_l: f64, class: OutcomeClass) -> Cell {
        Cell { w_m, t_l, class, w_s: 2.0 * w_m }
    }

    #[test]
    fn fails_at_lists_the_runs_of_grid_speeds_with_a_failed_cell() {
        use OutcomeClass::{Settled, Tripped};
        let cells = [
            cell(10.0, 1.0, Tripped),
            cell(20.0, -1.0, Tripped),
            cell(20.0, 1.0, Tripped),
            cell(30.0, 1.0, Settled),
            cell(-40.0, -1.0, Tripped),
            cell(50.0, 1.0, Settled),
            cell(-60.0, -1.0, Tripped),
            cell(60.0, -1.0, Settled),
        ];
        // motoring: 10 T, 20 T, 30 ., 40 T (the other direction), 50 ., 60 T
        assert_eq!(fails_at(&cells, Cell::motoring), "10–20, 40, 60");
        // regenerating: 20 T, 60 .
        assert_eq!(fails_at(&cells, Cell::regenerating), "20");
        let none = [cell(10.0, 1.0, Settled)];
        // |ω_s| = 2·|ω_m|: 20 F, 40 F, 40 F, 60 S, 80 F, 100 S, 120 F, 120 S — splits at 50 (80 and
        // 120 failed above) and at 90 (60 settled below, 120 failed above) leave 2 cells on the wrong
        // side each; the lower is taken
        assert_eq!(stator_limit(&cells), (Some(50.0), 2));
        let clean = [cell(10.0, 1.0, Tripped), cell(20.0, 1.0, Tripped), cell(30.0, -1.0, Settled)];
        assert_eq!(stator_limit(&clean), (Some(50.0), 0));
        assert_eq!(stator_limit(&none), (None, 0));
        assert_eq!(fails_at(&none, Cell::motoring), "none");
    }
}
