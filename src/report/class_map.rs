//! The categorical outcome map: the cells of two grid axes coloured by their outcome class (the class
//! most of a cell's instances have), one fixed colour per class (Okabe–Ito, readable with the common
//! colour-vision deficiencies), a legend of the classes present with their cell counts.

use super::heatmap::grid_chart;
use super::lines::Image;
use super::style::{FONT_NAME, TICK_PX, ensure_font};
use crate::model::OutcomeClass;
use plotters::prelude::*;

/// The colour of a class, the same in every figure.
pub fn class_rgb(c: OutcomeClass) -> RGBColor {
    match c {
        OutcomeClass::Settled => RGBColor(0, 158, 115),
        OutcomeClass::LimitCycle => RGBColor(230, 159, 0),
        OutcomeClass::Runaway => RGBColor(213, 94, 0),
        OutcomeClass::Tripped => RGBColor(204, 121, 167),
        OutcomeClass::NoHandover => RGBColor(86, 180, 233),
        OutcomeClass::StartFailed => RGBColor(90, 90, 90),
    }
}

pub struct ClassMapSpec<'a> {
    pub title: &'a str,
    pub x_label: &'a str,
    pub y_label: &'a str,
    pub x_values: &'a [f64],
    pub y_values: &'a [f64],
    /// `cells[j][i]` for y index j, x index i; `None` where no instance ran.
    pub cells: &'a [Vec<Option<OutcomeClass>>],
}

/// The class of a cell: the one most of its instances have (ties: the worse, later in
/// [`OutcomeClass::ALL`]).
pub fn majority(classes: &[OutcomeClass]) -> Option<OutcomeClass> {
    OutcomeClass::ALL
        .into_iter()
        .map(|c| (classes.iter().filter(|x| **x == c).count(), c))
        .filter(|(n, _)| *n > 0)
        .max_by_key(|&(n, c)| (n, c))
        .map(|(_, c)| c)
}

pub fn class_map(s: &ClassMapSpec) -> Result<Image, String> {
    ensure_font();
    Image::render(|root| draw(root, s), |root| draw(root, s))
}

fn draw<DB: DrawingBackend>(root: &DrawingArea<DB, plotters::coord::Shift>, s: &ClassMapSpec) -> Result<(), String> {
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let mut chart = grid_chart(root, s.title, s.x_label, s.y_label, s.x_values, s.y_values)?;
    for (j, row) in s.cells.iter().enumerate() {
        for (i, c) in row.iter().enumerate() {
            let color = c.map_or(WHITE, class_rgb);
            let rect = Rectangle::new([(i as f64, j as f64), (i as f64 + 1.0, j as f64 + 1.0)], color.filled());
            chart.draw_series(std::iter::once(rect)).map_err(|e| e.to_string())?;
        }
    }
    // the legend: one entry per class present, with its cell count
    for c in OutcomeClass::ALL {
        let n = s.cells.iter().flatten().filter(|x| **x == Some(c)).count();
        if n == 0 {
            continue;
        }
        let color = class_rgb(c);
        chart
            .draw_series(std::iter::empty::<Rectangle<(f64, f64)>>())
            .map_err(|e| e.to_string())?
            .label(format!("{} ({n})", c.name()))
            .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 14, y + 6)], color.filled()));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font((FONT_NAME, TICK_PX))
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(|e| e.to_string())?;
    root.present().map_err(|e| e.to_string())?;
    Ok(())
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
