//! Sobol' index bar charts: per factor, S1 and S_T side by side with their confidence whiskers.

use super::draw_error::DrawError;
use super::lines::Image;
use super::style::{FONT_NAME, HEIGHT, LABEL_PX, PALETTE, TICK_PX, TITLE_PX, WIDTH, ensure_font};
use plotters::prelude::*;

/// One factor's bars: (estimate, confidence half width) of S1 and of S_T.
pub struct FactorBars<'a> {
    pub name: &'a str,
    pub s1: (f64, f64),
    pub st: (f64, f64),
}

/// A panel of bars: its title (the variant) and its factors.
pub struct BarPanel<'a> {
    pub title: String,
    pub factors: Vec<FactorBars<'a>>,
}

/// Horizontal bars (factors down the side, the index along x), the first factor on top; one panel
/// per variant side by side, on one x scale.
pub fn index_bars(title: &str, x_label: &str, panels: &[BarPanel]) -> Result<Image, DrawError> {
    ensure_font();
    let size = (WIDTH.max(560 * panels.len() as u32), HEIGHT);
    Image::render_sized(
        size,
        |root| draw_bars(root, title, x_label, panels),
        |root| draw_bars(root, title, x_label, panels),
    )
}

fn draw_bars<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    title: &str,
    x_label: &str,
    panels: &[BarPanel],
) -> Result<(), DrawError> {
    let ends = panels
        .iter()
        .flat_map(|p| &p.factors)
        .flat_map(|f| [f.s1.0 - f.s1.1, f.s1.0 + f.s1.1, f.st.0 - f.st.1, f.st.0 + f.st.1]);
    let (lo, hi) = ends.filter(|v| v.is_finite()).fold((0.0f64, 0.0f64), |(a, b), v| (a.min(v), b.max(v)));
    let range = (lo - 0.02, (hi + 0.05).max(0.1));
    root.fill(&WHITE)?;
    let root = if panels.len() > 1 { root.titled(title, (FONT_NAME, TITLE_PX))? } else { root.clone() };
    let areas = root.split_evenly((1, panels.len().max(1)));
    for (p, area) in panels.iter().zip(&areas) {
        let caption = if panels.len() > 1 { p.title.clone() } else { title.to_string() };
        draw_panel(area, &caption, x_label, &p.factors, range)?;
    }
    root.present()?;
    Ok(())
}

fn draw_panel<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    title: &str,
    x_label: &str,
    factors: &[FactorBars],
    (lo, hi): (f64, f64),
) -> Result<(), DrawError> {
    let k = factors.len();
    let longest = factors.iter().map(|f| f.name.chars().count()).max().unwrap_or(1) as u32;
    if factors.iter().all(|f| !f.s1.0.is_finite() && !f.st.0.is_finite()) {
        // no index to draw (the output did not vary: the summary says why)
        let (w, h) = root.dim_in_pixel();
        let centre = plotters::style::text_anchor::Pos::new(
            plotters::style::text_anchor::HPos::Center,
            plotters::style::text_anchor::VPos::Center,
        );
        let style = TextStyle::from((FONT_NAME, TITLE_PX).into_font()).pos(centre);
        root.draw_text(title, &style, ((w / 2) as i32, 24))?;
        root.draw_text("no variance: no index", &style.clone(), ((w / 2) as i32, (h / 2) as i32))?;
        return Ok(());
    }
    {
        let mut chart = ChartBuilder::on(root)
            .caption(title, (FONT_NAME, TITLE_PX))
            .margin(12)
            .x_label_area_size(48)
            .y_label_area_size((longest * TICK_PX * 6 / 10 + 16).clamp(60, 320))
            .build_cartesian_2d(lo..hi, 0f64..k as f64)?;
        // row r (from the top) spans [k − r − 1, k − r)
        let names: Vec<String> = factors.iter().map(|f| f.name.to_string()).collect();
        let ylab = move |v: &f64| {
            let r = k as f64 - v - 0.5;
            if (r - r.round()).abs() < 1e-6 && r >= 0.0 {
                names.get(r.round() as usize).cloned().unwrap_or_default()
            } else {
                String::new()
            }
        };
        chart
            .configure_mesh()
            .disable_y_mesh()
            .x_desc(x_label)
            .y_labels(2 * k + 1)
            .y_label_formatter(&ylab)
            .axis_desc_style((FONT_NAME, LABEL_PX))
            .label_style((FONT_NAME, TICK_PX))
            .bold_line_style(RGBColor(225, 225, 225))
            .light_line_style(WHITE)
            .draw()?;
        let whisker = |top: f64, (v, c): (f64, f64)| -> Vec<PathElement<(f64, f64)>> {
            // the whisker: a line across the interval with end ticks
            let y = top + 0.2;
            if !(v.is_finite() && c.is_finite()) {
                return Vec::new();
            }
            let s = BLACK.stroke_width(2);
            vec![
                PathElement::new(vec![(v - c, y), (v + c, y)], s),
                PathElement::new(vec![(v - c, y - 0.08), (v - c, y + 0.08)], s),
                PathElement::new(vec![(v + c, y - 0.08), (v + c, y + 0.08)], s),
            ]
        };
        let series = [("S1 (first order)", PALETTE[1], 0.5), ("S_T (total)", PALETTE[2], 0.1)];
        for (label, color, offset) in series {
            let rects: Vec<Rectangle<(f64, f64)>> = factors
                .iter()
                .enumerate()
                .filter_map(|(r, f)| {
                    let v = if offset > 0.3 { f.s1.0 } else { f.st.0 };
                    let y0 = (k - r - 1) as f64 + offset;
                    v.is_finite().then(|| Rectangle::new([(0.0, y0), (v, y0 + 0.4)], color.filled()))
                })
                .collect();
            chart
                .draw_series(rects)?
                .label(label)
                .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 16, y + 6)], color.filled()));
        }
        for (r, f) in factors.iter().enumerate() {
            let base = (k - r - 1) as f64;
            chart.draw_series(whisker(base + 0.5, f.s1))?;
            chart.draw_series(whisker(base + 0.1, f.st))?;
        }
        chart
            .draw_series(std::iter::once(PathElement::new(vec![(0.0, 0.0), (0.0, k as f64)], BLACK.stroke_width(1))))?;
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font((FONT_NAME, TICK_PX))
            .position(SeriesLabelPosition::LowerRight)
            .draw()?;
    }
    Ok(())
}
