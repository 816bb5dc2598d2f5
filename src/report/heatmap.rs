//! Heatmaps of a metric over two grid axes: cells coloured by value (log scale when the values span
//! more than two decades), diverged cells dark grey with a cross, and the contour at a chosen level
//! drawn along the cell edges that separate "≤ level" from "> level or diverged".

use super::lines::Image;
use super::style::{FONT_NAME, LABEL_PX, TICK_PX, TITLE_PX, ensure_font};
use plotters::prelude::*;

/// One cell: the metric (NaN when missing), and whether the instance diverged.
#[derive(Clone, Copy, Debug)]
pub struct Cell {
    pub value: f64,
    pub diverged: bool,
}

pub struct HeatmapSpec<'a> {
    pub title: &'a str,
    pub x_label: &'a str,
    pub y_label: &'a str,
    pub x_values: &'a [f64],
    pub y_values: &'a [f64],
    /// `cells[j][i]` for y index j, x index i.
    pub cells: &'a [Vec<Cell>],
    pub metric_label: &'a str,
    pub contour: Option<f64>,
}

pub const DIVERGED_RGB: RGBColor = RGBColor(60, 60, 60);
pub const CONTOUR_RGB: RGBColor = RGBColor(230, 30, 30);

fn tick(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else if v.abs() >= 100.0 || v.abs() < 0.01 {
        format!("{v:.1e}")
    } else {
        format!("{:.3}", v).trim_end_matches('0').trim_end_matches('.').to_string()
    }
}

/// The colour scale: (lo, hi, log?) over the finite, non-diverged values.
pub fn color_scale(cells: &[Vec<Cell>]) -> (f64, f64, bool) {
    let vals: Vec<f64> =
        cells.iter().flatten().filter(|c| !c.diverged && c.value.is_finite()).map(|c| c.value).collect();
    if vals.is_empty() {
        return (0.0, 1.0, false);
    }
    let lo = vals.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = vals.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let log = lo > 0.0 && hi / lo > 100.0;
    if hi <= lo { (lo, lo + lo.abs().max(1e-9), false) } else { (lo, hi, log) }
}

pub fn cell_color(v: f64, (lo, hi, log): (f64, f64, bool)) -> RGBColor {
    let t = if log { (v.ln() - lo.ln()) / (hi.ln() - lo.ln()) } else { (v - lo) / (hi - lo) };
    ViridisRGB::get_color(t.clamp(0.0, 1.0))
}

/// A chart of cells over two grid axes (cell i spans [i, i + 1]), titled, its axes labelled with
/// the grid values: what the heatmaps and the outcome maps draw on.
pub fn grid_chart<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, plotters::coord::Shift>,
    title: &str,
    x_label: &str,
    y_label: &str,
    x_values: &[f64],
    y_values: &[f64],
) -> Result<
    ChartContext<'a, DB, Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>>,
    String,
> {
    let (nx, ny) = (x_values.len(), y_values.len());
    let (xs, ys) = (x_values.to_vec(), y_values.to_vec());
    let mut chart = ChartBuilder::on(area)
        .caption(title, (FONT_NAME, TITLE_PX))
        .margin(10)
        .x_label_area_size(48)
        .y_label_area_size(64)
        .build_cartesian_2d(0f64..nx as f64, 0f64..ny as f64)
        .map_err(|e| e.to_string())?;
    let xlab = move |v: &f64| xs.get(v.floor() as usize).map(|x| tick(*x)).unwrap_or_default();
    let ylab = move |v: &f64| ys.get(v.floor() as usize).map(|y| tick(*y)).unwrap_or_default();
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc(x_label)
        .y_desc(y_label)
        .x_labels(nx.min(8))
        .y_labels(ny.min(8))
        .x_label_formatter(&xlab)
        .y_label_formatter(&ylab)
        .axis_desc_style((FONT_NAME, LABEL_PX))
        .label_style((FONT_NAME, TICK_PX))
        .draw()
        .map_err(|e| e.to_string())?;
    Ok(chart)
}

pub fn heatmap(s: &HeatmapSpec) -> Result<Image, String> {
    ensure_font();
    Image::render(|root| draw_heatmap(root, s), |root| draw_heatmap(root, s))
}

fn draw_heatmap<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    s: &HeatmapSpec,
) -> Result<(), String> {
    let (w, _) = root.dim_in_pixel();
    let (nx, ny) = (s.x_values.len(), s.y_values.len());
    let scale = color_scale(s.cells);
    {
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let (main, bar) = root.split_horizontally(w - 130);
        let mut chart = grid_chart(&main, s.title, s.x_label, s.y_label, s.x_values, s.y_values)?;
        for (j, row) in s.cells.iter().enumerate() {
            for (i, c) in row.iter().enumerate() {
                let (x0, y0, x1, y1) = (i as f64, j as f64, i as f64 + 1.0, j as f64 + 1.0);
                let color = if c.diverged {
                    DIVERGED_RGB
                } else if c.value.is_finite() {
                    cell_color(c.value, scale)
                } else {
                    RGBColor(255, 255, 255)
                };
                chart
                    .draw_series(std::iter::once(Rectangle::new([(x0, y0), (x1, y1)], color.filled())))
                    .map_err(|e| e.to_string())?;
                if c.diverged {
                    let cross = WHITE.stroke_width(1);
                    chart
                        .draw_series([
                            PathElement::new(vec![(x0 + 0.2, y0 + 0.2), (x1 - 0.2, y1 - 0.2)], cross),
                            PathElement::new(vec![(x0 + 0.2, y1 - 0.2), (x1 - 0.2, y0 + 0.2)], cross),
                        ])
                        .map_err(|e| e.to_string())?;
                }
            }
        }
        if let Some(level) = s.contour {
            let inside = |j: usize, i: usize| {
                let c = s.cells[j][i];
                !c.diverged && c.value.is_finite() && c.value <= level
            };
            let line = CONTOUR_RGB.stroke_width(3);
            let mut segs = Vec::new();
            for j in 0..ny {
                for i in 0..nx {
                    if i + 1 < nx && inside(j, i) != inside(j, i + 1) {
                        segs.push(vec![((i + 1) as f64, j as f64), ((i + 1) as f64, (j + 1) as f64)]);
                    }
                    if j + 1 < ny && inside(j, i) != inside(j + 1, i) {
                        segs.push(vec![(i as f64, (j + 1) as f64), ((i + 1) as f64, (j + 1) as f64)]);
                    }
                }
            }
            let mut first = true;
            for seg in segs {
                let drawn =
                    chart.draw_series(std::iter::once(PathElement::new(seg, line))).map_err(|e| e.to_string())?;
                if first {
                    drawn
                        .label(format!("{} = {}", s.metric_label, tick(level)))
                        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], line));
                    first = false;
                }
            }
            // no legend box when no cell crosses the level (nothing drawn to name)
            if !first {
                chart
                    .configure_series_labels()
                    .background_style(WHITE.mix(0.85))
                    .border_style(BLACK)
                    .label_font((FONT_NAME, TICK_PX))
                    .position(SeriesLabelPosition::UpperRight)
                    .draw()
                    .map_err(|e| e.to_string())?;
            }
        }
        // colour bar
        let (lo, hi, log) = scale;
        let mut cb = ChartBuilder::on(&bar)
            .margin_top(50)
            .margin_bottom(58)
            .margin_right(62)
            .y_label_area_size(0)
            .right_y_label_area_size(60)
            .build_cartesian_2d(0f64..1f64, 0f64..1f64)
            .map_err(|e| e.to_string())?;
        let val_at = move |t: f64| if log { (lo.ln() + t * (hi.ln() - lo.ln())).exp() } else { lo + t * (hi - lo) };
        let fmt = move |t: &f64| tick(val_at(*t));
        cb.configure_mesh()
            .disable_mesh()
            .disable_x_axis()
            .y_labels(6)
            .y_label_formatter(&fmt)
            .y_desc(format!("{}{}", s.metric_label, if log { " (log)" } else { "" }))
            .axis_desc_style((FONT_NAME, TICK_PX))
            .label_style((FONT_NAME, TICK_PX))
            .draw()
            .map_err(|e| e.to_string())?;
        let n = 100;
        cb.draw_series((0..n).map(|k| {
            let t = k as f64 / n as f64;
            Rectangle::new([(0.0, t), (1.0, t + 1.0 / n as f64)], ViridisRGB::get_color(t + 0.5 / n as f64).filled())
        }))
        .map_err(|e| e.to_string())?;
        root.present().map_err(|e| e.to_string())?;
    }
    Ok(())
}
