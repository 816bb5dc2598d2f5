//! The categorical outcome map's colours and cells: one fixed colour per class (Okabe–Ito, readable
//! with the common colour-vision deficiencies), and the class a cell of several instances gets (the
//! maps themselves are drawn by [`super::heatmap`]).

use crate::model::OutcomeClass;
use plotters::style::RGBColor;

/// The colour of a class, the same in every figure.
pub fn class_rgb(c: OutcomeClass) -> RGBColor {
    match c {
        OutcomeClass::Settled => RGBColor(0, 158, 115),
        OutcomeClass::Unsettled => RGBColor(240, 228, 66),
        OutcomeClass::WrongSpeed => RGBColor(0, 114, 178),
        OutcomeClass::LimitCycle => RGBColor(230, 159, 0),
        OutcomeClass::Runaway => RGBColor(213, 94, 0),
        OutcomeClass::Tripped => RGBColor(204, 121, 167),
        OutcomeClass::NoHandover => RGBColor(86, 180, 233),
        OutcomeClass::StartFailed => RGBColor(90, 90, 90),
    }
}

/// A class's mark, drawn over its colour so that classes are told apart without hue (grey print,
/// colour-vision deficiencies, the neighbouring oranges of limit cycle and runaway): polylines in a
/// unit cell (x right, y up). Settled has none; the others a bar, a zigzag, a slash, a cross, a
/// dot, an upright bar or a plus, each unlike the rest.
pub fn class_mark(c: OutcomeClass) -> Vec<Vec<(f64, f64)>> {
    let dot = (0..=8)
        .map(|k| {
            let a = k as f64 * std::f64::consts::TAU / 8.0;
            (0.5 + 0.14 * a.cos(), 0.5 + 0.14 * a.sin())
        })
        .collect();
    match c {
        OutcomeClass::Settled => Vec::new(),
        OutcomeClass::Unsettled => vec![dot],
        OutcomeClass::WrongSpeed => vec![vec![(0.2, 0.5), (0.8, 0.5)]],
        OutcomeClass::LimitCycle => vec![vec![(0.15, 0.5), (0.32, 0.7), (0.5, 0.3), (0.68, 0.7), (0.85, 0.5)]],
        OutcomeClass::Runaway => vec![vec![(0.22, 0.22), (0.78, 0.78)]],
        OutcomeClass::Tripped => vec![vec![(0.25, 0.25), (0.75, 0.75)], vec![(0.25, 0.75), (0.75, 0.25)]],
        OutcomeClass::NoHandover => vec![vec![(0.5, 0.2), (0.5, 0.8)]],
        OutcomeClass::StartFailed => vec![vec![(0.2, 0.5), (0.8, 0.5)], vec![(0.5, 0.2), (0.5, 0.8)]],
    }
}

/// The ink of a mark over `fill`: white over dark fills, black over light ones.
pub fn mark_ink(fill: RGBColor) -> RGBColor {
    let luma = 0.299 * fill.0 as f64 + 0.587 * fill.1 as f64 + 0.114 * fill.2 as f64;
    if luma < 110.0 { RGBColor(255, 255, 255) } else { RGBColor(0, 0, 0) }
}

/// The class of a cell: the one most of its instances have (ties: the worse, later in
/// [`OutcomeClass::ALL`]).
pub fn majority(classes: &[OutcomeClass]) -> Option<OutcomeClass> {
    OutcomeClass::ALL
        .iter()
        .copied()
        .map(|c| (classes.iter().filter(|x| **x == c).count(), c))
        .filter(|(n, _)| *n > 0)
        .max_by_key(|&(n, c)| (n, c))
        .map(|(_, c)| c)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_majority_class_wins_and_a_tie_goes_to_the_worse() {
        use OutcomeClass::*;
        assert_eq!(majority(&[Settled, Settled, Runaway]), Some(Settled));
        assert_eq!(majority(&[Settled, Runaway]), Some(Runaway));
        assert_eq!(majority(&[]), None);
    }

    /// Each class's mark rasterised on a 9 × 9 grid (which of its points a mark's segments pass
    /// within 0.07 of a cell of): no two classes share a pattern, so hue is not the only cue.
    #[test]
    fn every_class_has_a_mark_of_its_own() {
        let near = |p: (f64, f64), a: (f64, f64), b: (f64, f64)| {
            let (dx, dy) = (b.0 - a.0, b.1 - a.1);
            let t = (((p.0 - a.0) * dx + (p.1 - a.1) * dy) / (dx * dx + dy * dy)).clamp(0.0, 1.0);
            ((p.0 - a.0 - t * dx).powi(2) + (p.1 - a.1 - t * dy).powi(2)).sqrt() < 0.07
        };
        let raster = |c: OutcomeClass| -> Vec<bool> {
            let m = class_mark(c);
            (0..81)
                .map(|k| {
                    let p = ((k % 9) as f64 / 8.0, (k / 9) as f64 / 8.0);
                    m.iter().any(|l| l.windows(2).any(|w| near(p, w[0], w[1])))
                })
                .collect()
        };
        let all: Vec<(OutcomeClass, Vec<bool>)> = OutcomeClass::ALL.iter().map(|&c| (c, raster(c))).collect();
        for (i, (a, ra)) in all.iter().enumerate() {
            for (b, rb) in &all[i + 1..] {
                assert_ne!(ra, rb, "{} and {} have the same mark", a.name(), b.name());
            }
        }
        // and settled, the only good outcome, is the one without a mark
        assert!(all.iter().all(|(c, r)| r.iter().any(|x| *x) != (*c == OutcomeClass::Settled)));
    }
}
