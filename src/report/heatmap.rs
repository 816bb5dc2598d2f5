//! Maps over two grid axes as small multiples: one figure, a panel per case (a variant, and a value of
//! each further axis), one colour scale and one legend for all of them. A metric's cells are coloured
//! by the median of their settled instances (log scale when the values span more than two decades),
//! cells where most instances did not settle dark grey with a cross, the contour at a chosen level
//! drawn along the cell edges that separate "≤ level" from "> level or not settled"; an outcome map's
//! cells by their class, one fixed colour per class. A panel with nothing to compare (no cell settled,
//! or one value, or one class) is drawn small with its one word instead of taking a full panel.

use super::axis::{Keyed, decade_ticks, nice_ticks, round_grid_ticks, tick, tick_label};
use super::class_map::class_rgb;
use super::draw_error::DrawError;
use super::lines::Image;
use super::style::{FONT_NAME, ensure_font};
use crate::model::OutcomeClass;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// One cell: the metric (NaN when missing), and whether its instances did not settle (most of
/// them: then it has no value worth a colour).
#[derive(Clone, Copy, Debug)]
pub struct Cell {
    pub value: f64,
    pub unsettled: bool,
}

/// What the panels' cells show: `[panel][j][i]` for y index j, x index i.
pub enum Paint<'a> {
    /// A metric, one colour scale over every panel, and the contour at `contour`.
    Metric { cells: &'a [Vec<Vec<Cell>>], label: &'a str, contour: Option<f64> },
    /// Outcome classes (`None` where no instance ran).
    Classes { cells: &'a [Vec<Vec<Option<OutcomeClass>>>] },
}

pub struct MapSpec<'a> {
    pub title: &'a str,
    pub x_label: &'a str,
    pub y_label: &'a str,
    pub x_values: &'a [f64],
    pub y_values: &'a [f64],
    /// Each panel's name (its case).
    pub names: &'a [String],
    /// Each panel's (row, column) when the cases form a grid (variants × the values of a further
    /// axis); `None`: a list, wrapped into a near-square grid.
    pub facets: Option<&'a [(usize, usize)]>,
    pub paint: Paint<'a>,
    /// Lines drawn over each panel's cells (`[panel]`; empty: none).
    pub lines: &'a [Vec<MapLine>],
}

/// A line over a map, in the axes' values (drawn between the cells it passes, interpolated between
/// the values of their centres), and its label.
#[derive(Clone, Debug)]
pub struct MapLine {
    pub points: Vec<(f64, f64)>,
    pub label: String,
    pub rgb: RGBColor,
}

/// Position of the value `v` on a map axis whose cells are centred on `values` (sorted): cell i spans
/// `[i, i + 1]`, its value at `i + 0.5`, linear between centres; `None` outside the centres.
pub fn cell_position(values: &[f64], v: f64) -> Option<f64> {
    let j = values.windows(2).position(|w| w[0] <= v && v <= w[1])?;
    let (a, b) = (values[j], values[j + 1]);
    Some(j as f64 + 0.5 + if b > a { (v - a) / (b - a) } else { 0.0 })
}

pub const UNSETTLED_RGB: RGBColor = RGBColor(60, 60, 60);
/// The box of a panel with one value in every cell.
const FLAT_RGB: RGBColor = RGBColor(225, 225, 225);
/// The word of a metric panel none of whose cells settled.
const NOT_SETTLED: &str = "not settled";
pub const CONTOUR_RGB: RGBColor = RGBColor(230, 30, 30);

/// The colour scale: (lo, hi, log?) over the finite values of settled cells of every panel.
pub fn color_scale(panels: &[Vec<Vec<Cell>>]) -> (f64, f64, bool) {
    let vals: Vec<f64> =
        panels.iter().flatten().flatten().filter(|c| !c.unsettled && c.value.is_finite()).map(|c| c.value).collect();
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

/// The one word a panel with nothing to compare is shown by: "not settled" (every cell), the one
/// value or class all its cells have, "empty"; `None` for a panel worth drawing.
pub fn flat_word(paint: &Paint, k: usize) -> Option<String> {
    match paint {
        Paint::Metric { cells, .. } => {
            let present: Vec<&Cell> =
                cells[k].iter().flatten().filter(|c| c.unsettled || c.value.is_finite()).collect();
            if present.is_empty() {
                Some("empty".into())
            } else if present.iter().all(|c| c.unsettled) {
                Some(NOT_SETTLED.into())
            } else if present.iter().all(|c| !c.unsettled && c.value == present[0].value) {
                Some(tick(present[0].value))
            } else {
                None
            }
        }
        Paint::Classes { cells } => {
            let present: Vec<OutcomeClass> = cells[k].iter().flatten().filter_map(|c| *c).collect();
            match present.first() {
                None => Some("empty".into()),
                Some(c) if present.iter().all(|x| x == c) => Some(c.name().into()),
                _ => None,
            }
        }
    }
}

const PANEL_W: u32 = 300;
const PANEL_H: u32 = 260;
/// A figure of one full panel draws it this large.
const SOLE_W: u32 = 560;
const SOLE_H: u32 = 420;
/// A row of panels that are all flat: their words only.
const THIN_H: u32 = 40;
const TITLE_H: u32 = 44;
const LEFT: u32 = 30;
const BOTTOM: u32 = 34;
const RIGHT: u32 = 210;
const PANEL_TITLE_PX: u32 = 15;
const PANEL_TICK_PX: u32 = 13;

/// Where each panel is drawn (pixels: x, y, width, height) and whether it is a flat one, and the
/// figure's size.
pub struct Layout {
    pub width: u32,
    pub height: u32,
    pub rects: Vec<(u32, u32, u32, u32)>,
    pub flat: Vec<Option<String>>,
}

/// Lays the panels out: facets in their rows and columns, a list wrapped (the panels to draw first,
/// the flat ones after); a row of only flat panels is thin, a flat panel in a full row a small box.
pub fn layout(s: &MapSpec) -> Layout {
    let n = s.names.len();
    let flat: Vec<Option<String>> = (0..n).map(|k| flat_word(&s.paint, k)).collect();
    let place: Vec<(usize, usize)> = match s.facets {
        Some(f) => f.to_vec(),
        None => {
            let full = flat.iter().filter(|f| f.is_none()).count();
            let cols = ((full.max(1) as f64).sqrt().ceil() as usize).max(1);
            // the flat ones after the full rows, up to three to a thin row
            let flat_cols = cols.max((n - full).min(3));
            let full_rows = full.div_ceil(cols);
            let mut p = vec![(0, 0); n];
            for (slot, k) in (0..n).filter(|&k| flat[k].is_none()).enumerate() {
                p[k] = (slot / cols, slot % cols);
            }
            for (slot, k) in (0..n).filter(|&k| flat[k].is_some()).enumerate() {
                p[k] = (full_rows + slot / flat_cols, slot % flat_cols);
            }
            p
        }
    };
    let rows = place.iter().map(|p| p.0 + 1).max().unwrap_or(1);
    let cols = place.iter().map(|p| p.1 + 1).max().unwrap_or(1);
    let thin: Vec<bool> = (0..rows).map(|r| (0..n).filter(|&k| place[k].0 == r).all(|k| flat[k].is_some())).collect();
    let (pw, ph) =
        if cols == 1 && thin.iter().filter(|t| !**t).count() == 1 { (SOLE_W, SOLE_H) } else { (PANEL_W, PANEL_H) };
    let mut top = vec![TITLE_H; rows + 1];
    for r in 0..rows {
        top[r + 1] = top[r] + if thin[r] { THIN_H } else { ph };
    }
    let width = LEFT + cols as u32 * pw + RIGHT;
    let height = top[rows] + BOTTOM;
    let rects =
        place.iter().map(|&(r, c)| (LEFT + c as u32 * pw, top[r], pw, if thin[r] { THIN_H } else { ph })).collect();
    Layout { width, height, rects, flat }
}

/// Draws the small multiples.
pub fn maps(s: &MapSpec) -> Result<Image, DrawError> {
    ensure_font();
    let l = layout(s);
    Image::render_sized((l.width, l.height), |root| draw(root, s, &l), |root| draw(root, s, &l))
}

fn draw<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, s: &MapSpec, l: &Layout) -> Result<(), DrawError> {
    root.fill(&WHITE)?;
    let title_style = TextStyle::from((FONT_NAME, 22).into_font()).pos(Pos::new(HPos::Center, VPos::Center));
    root.draw_text(s.title, &title_style, ((l.width / 2) as i32, (TITLE_H / 2) as i32))?;
    let label_style = TextStyle::from((FONT_NAME, 17).into_font()).pos(Pos::new(HPos::Center, VPos::Center));
    let grid_right = l.rects.iter().map(|r| r.0 + r.2).max().unwrap_or(LEFT);
    root.draw_text(s.x_label, &label_style, (((LEFT + grid_right) / 2) as i32, (l.height - BOTTOM / 2) as i32))?;
    let rotated = label_style.clone().transform(FontTransform::Rotate270);
    root.draw_text(s.y_label, &rotated, ((LEFT / 2) as i32, ((TITLE_H + l.height - BOTTOM) / 2) as i32))?;
    let scale = match &s.paint {
        Paint::Metric { cells, .. } => color_scale(cells),
        Paint::Classes { .. } => (0.0, 1.0, false),
    };
    for (k, name) in s.names.iter().enumerate() {
        let (x, y, w, h) = l.rects[k];
        let area = root.clone().shrink((x, y), (w, h));
        match &l.flat[k] {
            Some(word) => {
                // a one-class panel in its class's colour, one not settled in the not-settled grey
                let fill = match &s.paint {
                    Paint::Classes { .. } => OutcomeClass::from_name(word).map_or(FLAT_RGB, class_rgb),
                    Paint::Metric { .. } if word == NOT_SETTLED => UNSETTLED_RGB,
                    Paint::Metric { .. } => FLAT_RGB,
                };
                flat_panel(&area, name, word, fill, h == THIN_H)?
            }
            None => panel(&area, s, k, scale)?,
        }
    }
    let legend =
        root.clone().shrink((grid_right + 8, TITLE_H), (l.width - grid_right - 8, l.height - TITLE_H - BOTTOM));
    match &s.paint {
        Paint::Metric { label, contour, .. } => colour_bar(&legend, scale, label, *contour)?,
        Paint::Classes { cells } => class_legend(&legend, cells)?,
    }
    root.present()?;
    Ok(())
}

/// A panel with nothing to compare: its name and its word, in a grey box smaller than a panel.
fn flat_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    name: &str,
    word: &str,
    fill: RGBColor,
    thin: bool,
) -> Result<(), DrawError> {
    let (w, h) = area.dim_in_pixel();
    let (bw, bh) = if thin { (w - 12, h - 8) } else { (w * 2 / 3, 64) };
    let (x0, y0) = (((w - bw) / 2) as i32, ((h - bh) / 2) as i32);
    // dark fills carry white words
    let ink = if (fill.0 as u32 + fill.1 as u32 + fill.2 as u32) < 300 { WHITE } else { BLACK };
    area.draw(&Rectangle::new([(x0, y0), (x0 + bw as i32, y0 + bh as i32)], fill.filled()))?;
    let style =
        TextStyle::from((FONT_NAME, PANEL_TICK_PX).into_font()).color(&ink).pos(Pos::new(HPos::Center, VPos::Center));
    let text = if thin { format!("{name}: {word}") } else { name.to_string() };
    let cy = (h / 2) as i32;
    if thin {
        area.draw_text(&text, &style, ((w / 2) as i32, cy))?;
    } else {
        area.draw_text(&text, &style, ((w / 2) as i32, cy - 12))?;
        let big = TextStyle::from((FONT_NAME, 18).into_font()).color(&ink).pos(Pos::new(HPos::Center, VPos::Center));
        area.draw_text(word, &big, ((w / 2) as i32, cy + 12))?;
    }
    Ok(())
}

/// One full panel: the grid's cells, the contour, ticks at the axis values.
fn panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    s: &MapSpec,
    k: usize,
    scale: (f64, f64, bool),
) -> Result<(), DrawError> {
    let (nx, ny) = (s.x_values.len(), s.y_values.len());
    let (xt, yt) = (round_grid_ticks(s.x_values, 6), round_grid_ticks(s.y_values, 6));
    let (xr, yr) = (Keyed::new(0.0..nx as f64, &xt), Keyed::new(0.0..ny as f64, &yt));
    let mut chart = ChartBuilder::on(area)
        .caption(&s.names[k], (FONT_NAME, PANEL_TITLE_PX))
        .margin(6)
        .x_label_area_size(24)
        .y_label_area_size(44)
        .build_cartesian_2d(xr, yr)?;
    let xlab = |v: &f64| tick_label(&xt, *v);
    let ylab = |v: &f64| tick_label(&yt, *v);
    chart
        .configure_mesh()
        .disable_mesh()
        .x_label_formatter(&xlab)
        .y_label_formatter(&ylab)
        .label_style((FONT_NAME, PANEL_TICK_PX))
        .draw()?;
    let rect = |i: usize, j: usize, color: RGBColor| {
        Rectangle::new([(i as f64, j as f64), (i as f64 + 1.0, j as f64 + 1.0)], color.filled())
    };
    match &s.paint {
        Paint::Classes { cells } => {
            for (j, row) in cells[k].iter().enumerate() {
                for (i, c) in row.iter().enumerate() {
                    chart.draw_series(std::iter::once(rect(i, j, c.map_or(WHITE, class_rgb))))?;
                }
            }
        }
        Paint::Metric { cells, contour, .. } => {
            let cells = &cells[k];
            for (j, row) in cells.iter().enumerate() {
                for (i, c) in row.iter().enumerate() {
                    let color = if c.unsettled {
                        UNSETTLED_RGB
                    } else if c.value.is_finite() {
                        cell_color(c.value, scale)
                    } else {
                        WHITE
                    };
                    chart.draw_series(std::iter::once(rect(i, j, color)))?;
                    if c.unsettled && nx * ny <= 900 {
                        let (x0, y0, x1, y1) = (i as f64, j as f64, i as f64 + 1.0, j as f64 + 1.0);
                        let cross = WHITE.stroke_width(1);
                        chart.draw_series([
                            PathElement::new(vec![(x0 + 0.2, y0 + 0.2), (x1 - 0.2, y1 - 0.2)], cross),
                            PathElement::new(vec![(x0 + 0.2, y1 - 0.2), (x1 - 0.2, y0 + 0.2)], cross),
                        ])?;
                    }
                }
            }
            if let Some(level) = contour {
                let inside = |j: usize, i: usize| {
                    let c = cells[j][i];
                    !c.unsettled && c.value.is_finite() && c.value <= *level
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
                chart.draw_series(segs.into_iter().map(|seg| PathElement::new(seg, line)))?;
            }
        }
    }
    draw_lines(&mut chart, s, k)
}

/// Draws a panel's lines: each a polyline through the points inside the map, broken where it leaves,
/// its label at its last point inside.
fn draw_lines<DB: DrawingBackend, X, Y>(
    chart: &mut ChartContext<DB, Cartesian2d<X, Y>>,
    s: &MapSpec,
    k: usize,
) -> Result<(), DrawError>
where
    X: Ranged<ValueType = f64>,
    Y: Ranged<ValueType = f64>,
{
    let Some(lines) = s.lines.get(k) else { return Ok(()) };
    // labels at a line's upper end, or at its lower end where another label already sits near it
    let mut placed: Vec<(f64, f64)> = Vec::new();
    for line in lines {
        let style = line.rgb.stroke_width(2);
        let mut runs: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
        for &(x, y) in &line.points {
            match (cell_position(s.x_values, x), cell_position(s.y_values, y)) {
                (Some(px), Some(py)) => runs.last_mut().expect("a run").push((px, py)),
                _ if !runs.last().expect("a run").is_empty() => runs.push(Vec::new()),
                _ => {}
            }
        }
        runs.retain(|r| r.len() > 1);
        let ends = [runs.last().and_then(|r| r.last()).copied(), runs.first().and_then(|r| r.first()).copied()];
        let clear = |p: &(f64, f64)| placed.iter().all(|q| (p.0 - q.0).abs() > 2.5 || (p.1 - q.1).abs() > 1.0);
        let at = ends.iter().flatten().find(|p| clear(p)).or(ends[0].as_ref()).copied();
        chart.draw_series(runs.into_iter().map(|r| PathElement::new(r, style)))?;
        if let Some((px, py)) = at.filter(|_| !line.label.is_empty()) {
            placed.push((px, py));
            let text = TextStyle::from((FONT_NAME, PANEL_TICK_PX).into_font()).color(&line.rgb);
            chart.draw_series(std::iter::once(Text::new(line.label.clone(), (px, py), text)))?;
        }
    }
    Ok(())
}

/// The colour bar's ticks, at round values of the scale (1-2-5 per decade on a log scale), as
/// positions 0 … 1 along the bar.
pub fn bar_ticks((lo, hi, log): (f64, f64, bool)) -> Vec<(f64, String)> {
    if log {
        let (a, b) = (lo.log10(), hi.log10());
        decade_ticks(a, b).into_iter().map(|u| ((u - a) / (b - a), tick(10f64.powf(u)))).collect()
    } else {
        nice_ticks(lo, hi, 6).into_iter().map(|(v, s)| ((v - lo) / (hi - lo), s)).collect()
    }
}

/// The shared colour bar, and the contour's key under it.
fn colour_bar<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    (lo, hi, log): (f64, f64, bool),
    label: &str,
    contour: Option<f64>,
) -> Result<(), DrawError> {
    let (_, h) = area.dim_in_pixel();
    let bar_h = h.saturating_sub(90).clamp(120, 420);
    let (bar, key) = area.split_vertically(bar_h + 20);
    let ticks = bar_ticks((lo, hi, log));
    let mut cb = ChartBuilder::on(&bar)
        .margin_top(10)
        .margin_bottom(10)
        .margin_right(8)
        .y_label_area_size(0)
        .right_y_label_area_size(70)
        .build_cartesian_2d(0f64..1f64, Keyed::new(0.0..1.0, &ticks))?;
    let fmt_t = |t: &f64| tick_label(&ticks, *t);
    cb.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_label_formatter(&fmt_t)
        .label_style((FONT_NAME, PANEL_TICK_PX))
        .draw()?;
    let n = 100;
    cb.draw_series((0..n).map(|k| {
        let t = k as f64 / n as f64;
        Rectangle::new([(0.0, t), (1.0, t + 1.0 / n as f64)], ViridisRGB::get_color(t + 0.5 / n as f64).filled())
    }))?;
    let style = TextStyle::from((FONT_NAME, PANEL_TICK_PX).into_font());
    // the label wrapped to the key's width (a metric's meaning is longer than a column is wide)
    let text = if log { format!("{label}, log scale") } else { label.to_string() };
    let lines = super::typeset::wrap(&text, key.dim_in_pixel().0.saturating_sub(4), |t| {
        key.estimate_text_size(t, &style).map(|s| s.0).unwrap_or(0)
    });
    let line_h = PANEL_TICK_PX as i32 + 3;
    for (k, l) in lines.iter().enumerate() {
        key.draw_text(l, &style, (0, 4 + k as i32 * line_h))?;
    }
    let y = 4 + lines.len() as i32 * line_h + 6;
    key.draw(&Rectangle::new([(0, y), (14, y + 14)], UNSETTLED_RGB.filled()))?;
    key.draw_text("not settled", &style, (20, y))?;
    if let Some(level) = contour {
        key.draw(&PathElement::new(vec![(0, y + 30), (14, y + 30)], CONTOUR_RGB.stroke_width(3)))?;
        key.draw_text(&format!("contour {}", tick(level)), &style, (20, y + 22))?;
    }
    Ok(())
}

/// The classes present, each with its colour and its cell count over every panel.
fn class_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    cells: &[Vec<Vec<Option<OutcomeClass>>>],
) -> Result<(), DrawError> {
    let style = TextStyle::from((FONT_NAME, PANEL_TICK_PX).into_font());
    let mut y = 10;
    area.draw_text("cells per class", &style, (0, y))?;
    for &c in OutcomeClass::ALL {
        let n = cells.iter().flatten().flatten().filter(|x| **x == Some(c)).count();
        if n == 0 {
            continue;
        }
        y += 24;
        area.draw(&Rectangle::new([(0, y), (14, y + 14)], class_rgb(c).filled()))?;
        area.draw_text(&format!("{} ({n})", c.name()), &style, (20, y))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The pixels of `rgb` inside a panel's rectangle.
    fn count(img: &Image, (x, y, w, h): (u32, u32, u32, u32), rgb: RGBColor) -> usize {
        let mut n = 0;
        for py in y..y + h {
            for px in x..x + w {
                let o = 3 * (py * img.width + px) as usize;
                n += (img.rgb[o..o + 3] == [rgb.0, rgb.1, rgb.2]) as usize;
            }
        }
        n
    }

    #[test]
    fn one_value_has_one_colour_in_every_panel() {
        let row = |v: [f64; 3]| vec![v.iter().map(|&value| Cell { value, unsettled: false }).collect::<Vec<_>>()];
        // panel a holds 1, 2, 3 and panel b 3, 4, 5: 3 is the middle of the shared scale, the top of
        // a's own and the bottom of b's
        let cells = vec![row([1.0, 2.0, 3.0]), row([3.0, 4.0, 5.0])];
        let names = vec!["a".to_string(), "b".to_string()];
        let s = MapSpec {
            title: "t",
            x_label: "x",
            y_label: "y",
            x_values: &[0.0, 0.5, 1.0],
            y_values: &[0.0],
            names: &names,
            facets: None,
            paint: Paint::Metric { cells: &cells, label: "m", contour: None },
            lines: &[],
        };
        let img = maps(&s).unwrap();
        let l = layout(&s);
        let shared = color_scale(&cells);
        assert_eq!(shared, (1.0, 5.0, false));
        let three = cell_color(3.0, shared);
        let (a, b) = (count(&img, l.rects[0], three), count(&img, l.rects[1], three));
        assert!(a > 500 && b > 500, "3 drawn in the shared colour in both panels: {a}, {b} pixels");
        // and a value only one panel has is in that panel only
        let one = cell_color(1.0, shared);
        assert!(count(&img, l.rects[0], one) > 500 && count(&img, l.rects[1], one) == 0);
    }

    #[test]
    fn the_colour_bar_ticks_at_round_values() {
        let labels = |s| bar_ticks(s).into_iter().map(|t| t.1).collect::<Vec<_>>();
        assert_eq!(labels((0.059, 0.255, false)), ["0.1", "0.15", "0.2", "0.25"]);
        assert_eq!(labels((0.002, 18.7, true)), ["0.003", "0.01", "0.03", "0.1", "0.3", "1", "3", "10"]);
        // every position on the bar, and at its value
        for (p, s) in bar_ticks((0.002, 18.7, true)) {
            let v: f64 = s.parse().unwrap();
            assert!(
                (0.0..=1.0).contains(&p)
                    && ((v.log10() - 0.002f64.log10()) / (18.7f64.log10() - 0.002f64.log10()) - p).abs() < 1e-9
            );
        }
    }

    #[test]
    fn a_panel_with_nothing_to_compare_is_drawn_small_with_its_word() {
        let d = Cell { value: f64::NAN, unsettled: true };
        let v = |value| Cell { value, unsettled: false };
        let cells = vec![vec![vec![v(1.0), v(2.0)]], vec![vec![d, d]], vec![vec![v(0.3), v(0.3)]]];
        let paint = Paint::Metric { cells: &cells, label: "m", contour: None };
        let words: Vec<Option<String>> = (0..3).map(|k| flat_word(&paint, k)).collect();
        assert_eq!(words, [None, Some(NOT_SETTLED.into()), Some("0.3".into())]);
        let names: Vec<String> = ["a", "b", "c"].iter().map(|s| s.to_string()).collect();
        let s = MapSpec {
            title: "t",
            x_label: "x",
            y_label: "y",
            x_values: &[0.0, 1.0],
            y_values: &[0.0],
            names: &names,
            facets: None,
            paint,
            lines: &[],
        };
        let l = layout(&s);
        // the one full panel takes a full row; the two flat ones share a thin row below it
        assert_eq!((l.rects[0].3, l.rects[1].3, l.rects[2].3), (PANEL_H, THIN_H, THIN_H));
        assert!(l.rects[1].1 > l.rects[0].1);
    }
}
