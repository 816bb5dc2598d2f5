//! Which cases change along each drawn axis of a map study, for `summary.md`: a case changes along
//! x when, on some row of its map (one y value), the cells' classes differ or the settled cells'
//! first plotted metric spans more than [`FLAT_POINTS`]; else it is flat along x, with its largest
//! spread given. The same along y. A grid whose axis no case changes along says nothing on that axis.

use super::aggregate::{CellSummary, Grid};
use super::axis::tick;
use super::numbers::percentile;

/// The spread (in the metric's unit: percentage points for the `_pct` errors) below which a line of
/// settled cells counts as flat.
pub const FLAT_POINTS: f64 = 0.01;

/// The section "Along each axis" of a map study's summary (x, y the drawn axes, `metric` the first
/// plotted metric); empty without a metric.
pub fn summary(grid: &Grid, x: &str, y: &str, metric: Option<&str>) -> String {
    let Some(metric) = metric else { return String::new() };
    let cases = grid.ordered();
    let (nx, ny) = (grid.xs.len(), grid.ys.len());
    let mut rows: Vec<String> = Vec::new();
    for (axis, along_x) in [(x, true), (y, false)] {
        let (mut changes, mut flat) = (Vec::new(), Vec::new());
        for ((variant, other), case) in &cases {
            let name = if other.is_empty() { variant.to_string() } else { format!("{variant}, {other}") };
            let cells = grid.cells(case);
            let line = |k: usize| -> Vec<CellSummary> {
                if along_x {
                    (0..nx).map(|i| cells[k * nx + i]).collect()
                } else {
                    (0..ny).map(|j| cells[j * nx + k]).collect()
                }
            };
            let (mut class_changes, mut spread) = (false, f64::NAN);
            for k in 0..if along_x { ny } else { nx } {
                let l = line(k);
                let first = l.iter().find_map(|c| c.class);
                class_changes |= l.iter().any(|c| c.class.is_some() && c.class != first);
                let v: Vec<f64> = l.iter().map(|c| c.value).filter(|v| v.is_finite()).collect();
                if v.len() > 1 {
                    spread = spread.max(percentile(&v, 100.0) - percentile(&v, 0.0)); // NaN.max(x) = x
                }
            }
            if class_changes || spread > FLAT_POINTS {
                changes.push(name);
            } else {
                flat.push(format!(
                    "{name} ({})",
                    if spread.is_nan() { "one class, no two settled cells".into() } else { tick(spread) }
                ));
            }
        }
        rows.push(format!(
            "| {axis} | {} | {} |\n",
            if changes.is_empty() { "—".to_string() } else { changes.join(", ") },
            if flat.is_empty() { "—".to_string() } else { flat.join(", ") }
        ));
    }
    format!(
        "## Along each axis\n\n\
         A case changes along an axis when, on some line of its map along it, the cells' outcome classes \
         differ or the settled cells' median {metric} spans more than {} (else flat: its largest \
         spread in brackets).\n\n| axis | changes | flat |\n|---|---|---|\n{}\n",
        tick(FLAT_POINTS),
        rows.concat()
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::OutcomeClass;
    use crate::report::aggregate::Case;
    use std::collections::BTreeMap;

    fn case(cells: &[(f64, f64, OutcomeClass, f64)]) -> Case {
        Case {
            x: cells.iter().map(|c| c.0).collect(),
            y: cells.iter().map(|c| c.1).collect(),
            class: cells.iter().map(|c| c.2).collect(),
            diverged: vec![false; cells.len()],
            at_bound: vec![false; cells.len()],
            metric: vec![cells.iter().map(|c| c.3).collect()],
        }
    }

    #[test]
    fn a_case_changes_along_an_axis_by_its_class_or_by_more_than_the_flat_spread() {
        use OutcomeClass::{Settled, Tripped};
        let mut cases = BTreeMap::new();
        // a: settled at x = 0, tripped at x = 1, on both rows — changes along x only
        cases.insert(
            ("a".to_string(), String::new()),
            case(&[
                (0.0, 0.0, Settled, 1.0),
                (1.0, 0.0, Tripped, 9.0),
                (0.0, 1.0, Settled, 1.0),
                (1.0, 1.0, Tripped, 9.0),
            ]),
        );
        // b: settled everywhere; 0.5 points along y, 0.004 along x — changes along y only
        cases.insert(
            ("b".to_string(), String::new()),
            case(&[
                (0.0, 0.0, Settled, 1.0),
                (1.0, 0.0, Settled, 1.004),
                (0.0, 1.0, Settled, 1.5),
                (1.0, 1.0, Settled, 1.504),
            ]),
        );
        let grid = Grid {
            xs: vec![0.0, 1.0],
            ys: vec![0.0, 1.0],
            cases,
            variants: vec!["a".into(), "b".into()],
            others: vec![String::new()],
        };
        let md = summary(&grid, "x", "y", Some("m"));
        assert!(md.contains("| x | a | b (0.004) |"), "{md}");
        assert!(md.contains("| y | b | a (0) |"), "{md}");
        assert!(summary(&grid, "x", "y", None).is_empty());
    }
}
