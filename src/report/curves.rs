//! Curves over a numeric axis in one or more panels side by side, each curve with an optional band,
//! on linear or logarithmic axes: what a metric's profile along one grid axis and the Monte Carlo
//! ECDFs are drawn with. A log axis is drawn as log10 of the values on a linear axis, its ticks at
//! 1-2-5 steps of each decade, or at the given axis values.

use super::axis::{Keyed, decade_ticks, nice_ticks, tick, tick_label};
use super::draw_error::DrawError;
use super::lines::Image;
use super::style::{FONT_NAME, HEIGHT, LABEL_PX, PALETTE, TICK_PX, WIDTH, ensure_font};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// One curve: points (non-finite ones break it), and a band (lower, upper) at the same x.
pub struct Curve {
    pub name: String,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub band: Option<(Vec<f64>, Vec<f64>)>,
    /// Circles at the points (a curve over grid values).
    pub markers: bool,
    /// Its colour where it has one of its own (an outcome class's); `None`: the palette's, by
    /// its place among the panel's curves.
    pub color: Option<RGBColor>,
}

impl Curve {
    fn rgb(&self, n: usize) -> RGBColor {
        self.color.unwrap_or(PALETTE[n % PALETTE.len()])
    }
}

/// One panel: its axes and curves.
pub struct Panel {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub log_x: bool,
    pub log_y: bool,
    /// Ticks at these x values (a grid axis's values) instead of the default ones.
    pub x_ticks: Option<Vec<f64>>,
    /// The y range, when fixed (a fraction's 0 … 1); else the data's, padded.
    pub y_range: Option<(f64, f64)>,
    pub curves: Vec<Curve>,
}

const PANEL_W: u32 = 460;
const PANEL_H: u32 = 420;
const TITLE_H: u32 = 40;

/// Whether values (the positive, finite ones) call for a log axis: all positive, over more than two
/// decades.
pub fn wants_log(values: impl Iterator<Item = f64>) -> bool {
    let (mut lo, mut hi, mut any_nonpositive) = (f64::INFINITY, 0.0f64, false);
    for v in values.filter(|v| v.is_finite()) {
        if v <= 0.0 {
            any_nonpositive = true;
        }
        lo = lo.min(v);
        hi = hi.max(v);
    }
    !any_nonpositive && lo.is_finite() && hi / lo > 100.0
}

/// Padded [min, max] of the finite values (a unit span around a constant).
fn span(vals: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) =
        vals.filter(|v| v.is_finite()).fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = if hi > lo { 0.04 * (hi - lo) } else { 0.5 * lo.abs().max(1e-3) };
    (lo - pad, hi + pad)
}

/// One row of a legend below the panels.
const LEGEND_ROW_H: u32 = 22;

/// Draws the panels side by side under one title; the first panel's curves are named once, in rows
/// under the panels (where no curve can hide behind the legend; every panel draws the same cases).
pub fn curve_panels(title: &str, panels: &[Panel]) -> Result<Image, DrawError> {
    ensure_font();
    let entries: Vec<(&str, RGBColor)> = panels
        .first()
        .map(|p| p.curves.iter().enumerate().map(|(n, c)| (c.name.as_str(), c.rgb(n))).collect())
        .unwrap_or_default();
    let (w, h) = if panels.len() <= 1 { (WIDTH, HEIGHT) } else { (PANEL_W * panels.len() as u32, PANEL_H + TITLE_H) };
    // two entries to a row when the figure is wide enough
    let per_row = if w >= 1000 { 2 } else { 1 };
    let legend_h = if entries.is_empty() { 0 } else { LEGEND_ROW_H * entries.len().div_ceil(per_row) as u32 + 10 };
    Image::render_sized(
        (w, h + legend_h),
        |root| draw(root, title, panels, h, &entries, per_row),
        |root| draw(root, title, panels, h, &entries, per_row),
    )
}

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    panels: &[Panel],
    h: u32,
    entries: &[(&str, RGBColor)],
    per_row: usize,
) -> Result<(), DrawError> {
    root.fill(&WHITE)?;
    let (w, _) = root.dim_in_pixel();
    let style = TextStyle::from((FONT_NAME, 22).into_font()).pos(Pos::new(HPos::Center, VPos::Center));
    root.draw_text(title, &style, ((w / 2) as i32, (TITLE_H / 2) as i32))?;
    let (upper, below) = root.split_vertically(h);
    let (_, body) = upper.split_vertically(TITLE_H);
    let areas = body.split_evenly((1, panels.len().max(1)));
    for (p, area) in panels.iter().zip(&areas) {
        panel(area, p)?;
    }
    let text = TextStyle::from((FONT_NAME, TICK_PX - 2).into_font());
    for (k, (name, color)) in entries.iter().enumerate() {
        let (col, row) = ((k % per_row) as i32, (k / per_row) as i32);
        let (x, y) = (40 + col * (w as i32 / per_row as i32), 4 + row * LEGEND_ROW_H as i32);
        below.draw(&PathElement::new(vec![(x, y + 8), (x + 24, y + 8)], color.stroke_width(3)))?;
        below.draw_text(name, &text, (x + 32, y))?;
    }
    root.present()?;
    Ok(())
}

fn panel<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, p: &Panel) -> Result<(), DrawError> {
    let tx = |v: f64| if p.log_x { if v > 0.0 { v.log10() } else { f64::NAN } } else { v };
    let ty = |v: f64| if p.log_y { if v > 0.0 { v.log10() } else { f64::NAN } } else { v };
    let (x0, x1) = span(p.curves.iter().flat_map(|c| c.x.iter().map(|v| tx(*v))));
    let ys = p.curves.iter().flat_map(|c| {
        let band = c.band.iter().flat_map(|(lo, hi)| lo.iter().chain(hi));
        c.y.iter().chain(band).map(|v| ty(*v))
    });
    let (y0, y1) = p.y_range.unwrap_or_else(|| span(ys));
    // ticks: the grid values, or 1-2-5 per decade on a log axis, else the chart's own
    let xt: Option<Vec<(f64, String)>> = match (&p.x_ticks, p.log_x) {
        (Some(v), _) => {
            // the grid values, each at least a twelfth of the axis from the one before (two close
            // values would print over each other)
            let gap = (x1 - x0) / 12.0;
            let mut kept: Vec<(f64, String)> = Vec::new();
            for x in v {
                if kept.last().is_none_or(|k| tx(*x) - k.0 >= gap) {
                    kept.push((tx(*x), tick(*x)));
                }
            }
            Some(kept)
        }
        (None, true) => Some(decade_ticks(x0, x1).into_iter().map(|u| (u, tick(10f64.powf(u)))).collect()),
        (None, false) => Some(nice_ticks(x0, x1, 7)),
    };
    let yt: Option<Vec<(f64, String)>> = Some(if p.log_y {
        decade_ticks(y0, y1).into_iter().map(|u| (u, tick(10f64.powf(u)))).collect()
    } else {
        nice_ticks(y0, y1, 6)
    });
    let key = |t: &Option<Vec<(f64, String)>>, lo: f64, hi: f64| match t {
        Some(t) => Keyed::new(lo..hi, t),
        None => Keyed { range: lo..hi, keys: (0..=6).map(|k| lo + (hi - lo) * k as f64 / 6.0).collect() },
    };
    let mut chart = ChartBuilder::on(area)
        .caption(&p.title, (FONT_NAME, LABEL_PX))
        .margin(10)
        .x_label_area_size(48)
        .y_label_area_size(64)
        .build_cartesian_2d(key(&xt, x0, x1), key(&yt, y0, y1))?;
    let label_of = |t: &Option<Vec<(f64, String)>>, v: f64| match t {
        Some(t) => tick_label(t, v),
        None => tick(v),
    };
    let xlab = |v: &f64| label_of(&xt, *v);
    let ylab = |v: &f64| label_of(&yt, *v);
    chart
        .configure_mesh()
        .x_desc(&p.x_label)
        .y_desc(&p.y_label)
        .x_label_formatter(&xlab)
        .y_label_formatter(&ylab)
        .axis_desc_style((FONT_NAME, TICK_PX + 1))
        .label_style((FONT_NAME, TICK_PX - 2))
        .bold_line_style(RGBColor(230, 230, 230))
        .light_line_style(WHITE)
        .draw()?;
    for (n, c) in p.curves.iter().enumerate() {
        let color = c.rgb(n);
        // the band: one polygon per run of points where both ends are finite
        if let Some((lo, hi)) = &c.band {
            let mut run: Vec<(f64, f64, f64)> = Vec::new();
            let mut runs = Vec::new();
            for k in 0..c.x.len() {
                let (x, a, b) = (tx(c.x[k]), ty(lo[k]), ty(hi[k]));
                if x.is_finite() && a.is_finite() && b.is_finite() {
                    run.push((x, a, b));
                } else if !run.is_empty() {
                    runs.push(std::mem::take(&mut run));
                }
            }
            runs.push(run);
            for r in runs.into_iter().filter(|r| r.len() > 1) {
                let poly: Vec<(f64, f64)> =
                    r.iter().map(|p| (p.0, p.1)).chain(r.iter().rev().map(|p| (p.0, p.2))).collect();
                chart.draw_series(std::iter::once(Polygon::new(poly, color.mix(0.18).filled())))?;
            }
        }
        let style = color.stroke_width(2);
        let mut segments: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
        for (&x, &y) in c.x.iter().zip(&c.y) {
            let (x, y) = (tx(x), ty(y));
            if x.is_finite() && y.is_finite() {
                segments.last_mut().unwrap().push((x, y));
            } else if !segments.last().unwrap().is_empty() {
                segments.push(Vec::new());
            }
        }
        for seg in segments.into_iter().filter(|s| !s.is_empty()) {
            if c.markers {
                chart.draw_series(seg.iter().map(|&pt| Circle::new(pt, 3, color.filled())))?;
            }
            chart.draw_series(LineSeries::new(seg, style))?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_axes_tick_at_one_two_five_and_only_over_two_decades() {
        let t: Vec<String> = decade_ticks(-1.0, 1.0).into_iter().map(|u| tick(10f64.powf(u))).collect();
        assert_eq!(t, ["0.1", "0.2", "0.5", "1", "2", "5", "10"]);
        assert!(wants_log([0.01, 5.0].into_iter()) && !wants_log([0.1, 5.0].into_iter()));
        assert!(!wants_log([0.0, 0.01, 5.0].into_iter()), "a zero: no log axis");
    }
}
