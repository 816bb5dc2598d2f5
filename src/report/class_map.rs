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
}
