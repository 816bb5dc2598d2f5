//! Maps over two grid axes as small multiples: one figure, a panel per case (a variant, and a value of
//! each further axis) in the order given, one colour scale and one legend for all of them. A metric's
//! cells are coloured by the median of their settled instances (log scale when the values span more
//! than two decades; a diverging scale centred at 0 when they have both signs), cells where most
//! instances did not settle dark grey with a cross (with a bar instead where T̂_r sat at its bound),
//! the contour at a chosen level (on |value| for a signed metric) drawn along the cell edges that
//! separate "within the level" from "outside or not settled"; an outcome map's cells by their class,
//! one fixed colour and mark per class. A panel with nothing to compare (no cell settled, or one
//! value, or one class) is drawn small with its one word instead of taking a full panel. Lines over
//! the maps are named in a key under the legend, not on the panels (where labels of lines close
//! together overlap).

use super::axis::{Keyed, decade_ticks, nice_ticks, round_grid_ticks, tick, tick_label};
use super::class_map::{class_mark, class_rgb, mark_ink};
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
    /// Not settled because T̂_r sat at its bound (the reason `tr_at_bound`): marked as such.
    pub at_bound: bool,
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

pub use crate::study::map_line::MapLine;

/// A line's colour as plotters takes it.
fn line_rgb(l: &MapLine) -> RGBColor {
    RGBColor(l.rgb.0, l.rgb.1, l.rgb.2)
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

/// How values map to colours.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ScaleKind {
    /// Viridis from lo to hi.
    Linear,
    /// Viridis over log(value): values > 0 spanning more than two decades.
    Log,
    /// Blue through white (0) to red, symmetric: lo = −hi. Values of both signs (a signed error).
    Diverging,
}

/// The colour scale shared by every panel of a metric's map.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Scale {
    pub lo: f64,
    pub hi: f64,
    pub kind: ScaleKind,
}

impl Scale {
    /// Whether `v` lies within the contour `level`: `v ≤ level`, on a diverging scale `|v| ≤ level`
    /// (a signed error meets a bound by its size, whichever its sign).
    pub fn within(&self, v: f64, level: f64) -> bool {
        if self.kind == ScaleKind::Diverging { v.abs() <= level } else { v <= level }
    }

    /// The position 0 … 1 of `v` along the scale.
    fn position(&self, v: f64) -> f64 {
        let t = match self.kind {
            ScaleKind::Log => (v.ln() - self.lo.ln()) / (self.hi.ln() - self.lo.ln()),
            _ => (v - self.lo) / (self.hi - self.lo),
        };
        t.clamp(0.0, 1.0)
    }

    /// The colour at position `t` (0 … 1) along the scale.
    pub fn color_at(&self, t: f64) -> RGBColor {
        match self.kind {
            ScaleKind::Diverging => diverging(t),
            _ => ViridisRGB::get_color(t.clamp(0.0, 1.0)),
        }
    }
}

/// ColorBrewer's RdBu (five classes, colour-blind safe), interpolated: blue below 0, white at 0, red above.
fn diverging(t: f64) -> RGBColor {
    const STOPS: [(f64, f64, f64); 5] =
        [(5.0, 113.0, 176.0), (146.0, 197.0, 222.0), (247.0, 247.0, 247.0), (244.0, 165.0, 130.0), (202.0, 0.0, 32.0)];
    let u = t.clamp(0.0, 1.0) * 4.0;
    let k = (u.floor() as usize).min(3);
    let f = u - k as f64;
    let (a, b) = (STOPS[k], STOPS[k + 1]);
    let mix = |x: f64, y: f64| (x + (y - x) * f).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// The colour scale over the finite values of settled cells of every panel: log when they are
/// positive and span more than two decades, diverging (symmetric about 0) when they have both signs.
pub fn color_scale(panels: &[Vec<Vec<Cell>>]) -> Scale {
    let vals: Vec<f64> =
        panels.iter().flatten().flatten().filter(|c| !c.unsettled && c.value.is_finite()).map(|c| c.value).collect();
    if vals.is_empty() {
        return Scale { lo: 0.0, hi: 1.0, kind: ScaleKind::Linear };
    }
    let lo = vals.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = vals.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if lo < 0.0 && hi > 0.0 {
        let m = lo.abs().max(hi);
        return Scale { lo: -m, hi: m, kind: ScaleKind::Diverging };
    }
    let kind = if lo > 0.0 && hi / lo > 100.0 { ScaleKind::Log } else { ScaleKind::Linear };
    if hi <= lo { Scale { lo, hi: lo + lo.abs().max(1e-9), kind: ScaleKind::Linear } } else { Scale { lo, hi, kind } }
}

pub fn cell_color(v: f64, scale: Scale) -> RGBColor {
    scale.color_at(scale.position(v))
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
/// The title's band: a line of the title's size, and the lines it wraps to.
const TITLE_PX: u32 = 22;
const TITLE_LINE_H: u32 = 28;
const TITLE_PAD: u32 = 16;
const AXIS_LABEL_PX: u32 = 17;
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
    /// The title's lines (wrapped to the figure's width) and the band they take.
    pub title: Vec<String>,
    pub title_h: u32,
}

/// Lays the panels out: facets in their rows and columns, a list wrapped into a near-square grid,
/// both in the order given (every figure of a study the same); a row of only flat panels is thin, a
/// flat panel in a full row a small box. The figure is at least as tall as its legend and its y
/// label need, and its title wraps to its width.
pub fn layout(s: &MapSpec) -> Layout {
    let n = s.names.len();
    let flat: Vec<Option<String>> = (0..n).map(|k| flat_word(&s.paint, k)).collect();
    let place: Vec<(usize, usize)> = match s.facets {
        Some(f) => f.to_vec(),
        None => {
            let cols = ((n.max(1) as f64).sqrt().ceil() as usize).max(1);
            (0..n).map(|k| (k / cols, k % cols)).collect()
        }
    };
    let rows = place.iter().map(|p| p.0 + 1).max().unwrap_or(1);
    let cols = place.iter().map(|p| p.1 + 1).max().unwrap_or(1);
    let thin: Vec<bool> = (0..rows).map(|r| (0..n).filter(|&k| place[k].0 == r).all(|k| flat[k].is_some())).collect();
    let (pw, ph) =
        if cols == 1 && thin.iter().filter(|t| !**t).count() == 1 { (SOLE_W, SOLE_H) } else { (PANEL_W, PANEL_H) };
    let width = LEFT + cols as u32 * pw + RIGHT;
    let title = super::typeset::wrap(s.title, width.saturating_sub(24), |t| super::typeset::text_width(t, TITLE_PX));
    let title_h = TITLE_PAD + TITLE_LINE_H * title.len() as u32;
    let mut top = vec![title_h; rows + 1];
    for r in 0..rows {
        top[r + 1] = top[r] + if thin[r] { THIN_H } else { ph };
    }
    let need = legend_height(s).max(super::typeset::text_width(s.y_label, AXIS_LABEL_PX) + 16);
    let height = top[rows].max(title_h + need) + BOTTOM;
    let rects =
        place.iter().map(|&(r, c)| (LEFT + c as u32 * pw, top[r], pw, if thin[r] { THIN_H } else { ph })).collect();
    Layout { width, height, rects, flat, title, title_h }
}

/// The lines' key: one entry per colour and name, a line and its negative (`k` and `-k`) as `±k`.
pub fn line_key(lines: &[Vec<MapLine>]) -> Vec<(RGBColor, String)> {
    let mut key: Vec<(RGBColor, String)> = Vec::new();
    for l in lines.iter().flatten().filter(|l| !l.label.is_empty()) {
        if !key.iter().any(|(c, t)| *c == line_rgb(l) && *t == l.label) {
            key.push((line_rgb(l), l.label.clone()));
        }
    }
    let mut out: Vec<(RGBColor, String)> = Vec::new();
    for (c, t) in &key {
        let (neg, pos) = match t.strip_prefix('-') {
            Some(p) => (true, p.to_string()),
            None => (false, t.clone()),
        };
        let twin = if neg { pos.clone() } else { format!("-{pos}") };
        let paired = key.iter().any(|(c2, t2)| c2 == c && *t2 == twin);
        let text = if paired { format!("±{pos}") } else { t.clone() };
        if !out.iter().any(|(c2, t2)| c2 == c && *t2 == text) {
            out.push((*c, text));
        }
    }
    out.into_iter().map(|(c, t)| (c, super::typeset::label(&t))).collect()
}

const KEY_PX: u32 = PANEL_TICK_PX;
const KEY_LINE_H: u32 = 22;
/// The legend column's inner width (for the colour bar label's wrapping).
const LEGEND_W: u32 = RIGHT - 8;

/// The colour bar's (or class list's) label lines, as wrapped to the legend column.
fn legend_label_lines(label: &str, scale: Scale) -> Vec<String> {
    let text = match scale.kind {
        ScaleKind::Log => format!("{label}, log scale"),
        ScaleKind::Diverging => format!("{label}, 0 at the centre"),
        ScaleKind::Linear => label.to_string(),
    };
    super::typeset::wrap(&text, LEGEND_W.saturating_sub(4), |t| super::typeset::text_width(t, KEY_PX))
}

/// The height of the lines' key under the legend (0: no lines).
fn key_height(lines: &[Vec<MapLine>]) -> u32 {
    match line_key(lines).len() as u32 {
        0 => 0,
        n => 8 + n * KEY_LINE_H,
    }
}

/// The smallest bar that still reads.
const MIN_BAR_H: u32 = 120;

/// The height the legend column needs: the colour bar at its smallest and its key, or the classes.
fn legend_height(s: &MapSpec) -> u32 {
    let keys = key_height(s.lines);
    match &s.paint {
        Paint::Metric { cells, label, contour } => {
            let lines = legend_label_lines(label, color_scale(cells)).len() as u32;
            let bound = cells.iter().flatten().flatten().any(|c| c.unsettled && c.at_bound) as u32;
            MIN_BAR_H + 20 + 4 + lines * (KEY_PX + 3) + 6 + KEY_LINE_H * (1 + bound + contour.is_some() as u32) + keys
        }
        Paint::Classes { cells } => {
            let present =
                OutcomeClass::ALL.iter().filter(|&&c| cells.iter().flatten().flatten().any(|x| *x == Some(c))).count();
            10 + KEY_LINE_H * (present as u32 + 1) + keys
        }
    }
}

/// Draws the small multiples.
pub fn maps(s: &MapSpec) -> Result<Image, DrawError> {
    ensure_font();
    let l = layout(s);
    Image::render_sized((l.width, l.height), |root| draw(root, s, &l), |root| draw(root, s, &l))
}

fn draw<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, s: &MapSpec, l: &Layout) -> Result<(), DrawError> {
    root.fill(&WHITE)?;
    let title_style = TextStyle::from((FONT_NAME, TITLE_PX).into_font()).pos(Pos::new(HPos::Center, VPos::Center));
    for (k, line) in l.title.iter().enumerate() {
        let y = TITLE_PAD / 2 + TITLE_LINE_H * k as u32 + TITLE_LINE_H / 2;
        root.draw_text(line, &title_style, ((l.width / 2) as i32, y as i32))?;
    }
    let label_style = TextStyle::from((FONT_NAME, AXIS_LABEL_PX).into_font()).pos(Pos::new(HPos::Center, VPos::Center));
    let grid_right = l.rects.iter().map(|r| r.0 + r.2).max().unwrap_or(LEFT);
    root.draw_text(s.x_label, &label_style, (((LEFT + grid_right) / 2) as i32, (l.height - BOTTOM / 2) as i32))?;
    let rotated = label_style.clone().transform(FontTransform::Rotate270);
    root.draw_text(s.y_label, &rotated, ((LEFT / 2) as i32, ((l.title_h + l.height - BOTTOM) / 2) as i32))?;
    let scale = match &s.paint {
        Paint::Metric { cells, .. } => color_scale(cells),
        Paint::Classes { .. } => Scale { lo: 0.0, hi: 1.0, kind: ScaleKind::Linear },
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
        root.clone().shrink((grid_right + 8, l.title_h), (l.width - grid_right - 8, l.height - l.title_h - BOTTOM));
    let key_y = match &s.paint {
        Paint::Metric { label, contour, cells } => {
            let bound = cells.iter().flatten().flatten().any(|c| c.unsettled && c.at_bound);
            colour_bar(&legend, scale, label, *contour, bound, key_height(s.lines))?
        }
        Paint::Classes { cells } => class_legend(&legend, cells)?,
    };
    let style = TextStyle::from((FONT_NAME, KEY_PX).into_font());
    for (k, (rgb, text)) in line_key(s.lines).iter().enumerate() {
        let y = key_y + 8 + k as i32 * KEY_LINE_H as i32;
        legend.draw(&PathElement::new(vec![(0, y + 7), (14, y + 7)], rgb.stroke_width(2)))?;
        legend.draw_text(text, &style, (20, y))?;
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
    scale: Scale,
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
    // marks where a cell is large enough to carry one
    let (pw, ph) = chart.plotting_area().dim_in_pixel();
    let marked = pw as usize >= 9 * nx && ph as usize >= 9 * ny;
    // a mark at most MARK_PX across, however large the cell
    let (sx, sy) = ((MARK_PX * nx as f64 / pw as f64).min(1.0), (MARK_PX * ny as f64 / ph as f64).min(1.0));
    let mark = |i: usize, j: usize, shape: Vec<Vec<(f64, f64)>>, ink: RGBColor| {
        shape
            .into_iter()
            .map(move |l| {
                PathElement::new(
                    l.into_iter()
                        .map(|(u, v)| (i as f64 + 0.5 + (u - 0.5) * sx, j as f64 + 0.5 + (v - 0.5) * sy))
                        .collect::<Vec<_>>(),
                    ink.stroke_width(1),
                )
            })
            .collect::<Vec<_>>()
    };
    match &s.paint {
        Paint::Classes { cells } => {
            for (j, row) in cells[k].iter().enumerate() {
                for (i, c) in row.iter().enumerate() {
                    let fill = c.map_or(WHITE, class_rgb);
                    chart.draw_series(std::iter::once(rect(i, j, fill)))?;
                    if let (Some(c), true) = (c, marked) {
                        chart.draw_series(mark(i, j, class_mark(*c), mark_ink(fill)))?;
                    }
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
                    if c.unsettled && marked {
                        chart.draw_series(mark(i, j, unsettled_mark(c.at_bound), WHITE))?;
                    }
                }
            }
            if let Some(level) = contour {
                let inside = |j: usize, i: usize| {
                    let c = cells[j][i];
                    !c.unsettled && c.value.is_finite() && scale.within(c.value, *level)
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

/// The largest a cell's mark is drawn (pixels across).
const MARK_PX: f64 = 22.0;

/// The mark of a metric map's cell that did not settle: a cross, or where T̂_r sat at its bound two
/// bars (the bound, not the observer's error, decides the cell).
fn unsettled_mark(at_bound: bool) -> Vec<Vec<(f64, f64)>> {
    if at_bound {
        vec![vec![(0.2, 0.38), (0.8, 0.38)], vec![(0.2, 0.62), (0.8, 0.62)]]
    } else {
        vec![vec![(0.2, 0.2), (0.8, 0.8)], vec![(0.2, 0.8), (0.8, 0.2)]]
    }
}

/// Draws a panel's lines: each a polyline through the points inside the map, broken where it leaves
/// (their names are in the legend's key).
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
    for line in lines {
        let style = line_rgb(line).stroke_width(2);
        let mut runs: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
        for &(x, y) in &line.points {
            match (cell_position(s.x_values, x), cell_position(s.y_values, y)) {
                (Some(px), Some(py)) => runs.last_mut().expect("a run").push((px, py)),
                _ if !runs.last().expect("a run").is_empty() => runs.push(Vec::new()),
                _ => {}
            }
        }
        runs.retain(|r| r.len() > 1);
        chart.draw_series(runs.into_iter().map(|r| PathElement::new(r, style)))?;
    }
    Ok(())
}

/// The colour bar's ticks, at round values of the scale (1-2-5 per decade on a log scale), as
/// positions 0 … 1 along the bar.
pub fn bar_ticks(Scale { lo, hi, kind }: Scale) -> Vec<(f64, String)> {
    if kind == ScaleKind::Log {
        let (a, b) = (lo.log10(), hi.log10());
        decade_ticks(a, b).into_iter().map(|u| ((u - a) / (b - a), tick(10f64.powf(u)))).collect()
    } else {
        nice_ticks(lo, hi, 6).into_iter().map(|(v, s)| ((v - lo) / (hi - lo), s)).collect()
    }
}

/// The shared colour bar, and under it its label and the key of its marks and contour; returns the
/// y (in `area`) where the key ends.
fn colour_bar<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    scale: Scale,
    label: &str,
    contour: Option<f64>,
    bound: bool,
    keys: u32,
) -> Result<i32, DrawError> {
    let (_, h) = area.dim_in_pixel();
    let lines = legend_label_lines(label, scale);
    let below = 4 + lines.len() as u32 * (KEY_PX + 3) + 6 + KEY_LINE_H * (1 + bound as u32 + contour.is_some() as u32);
    let bar_h = h.saturating_sub(below + 20 + keys).clamp(MIN_BAR_H, 420);
    let (bar, key) = area.split_vertically(bar_h + 20);
    let ticks = bar_ticks(scale);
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
        Rectangle::new([(0.0, t), (1.0, t + 1.0 / n as f64)], scale.color_at(t + 0.5 / n as f64).filled())
    }))?;
    let style = TextStyle::from((FONT_NAME, KEY_PX).into_font());
    // the label wrapped to the key's width (a metric's meaning is longer than a column is wide)
    let line_h = KEY_PX as i32 + 3;
    for (k, l) in lines.iter().enumerate() {
        key.draw_text(l, &style, (0, 4 + k as i32 * line_h))?;
    }
    let mut y = 4 + lines.len() as i32 * line_h + 6;
    let swatch = |y: i32, at_bound: bool| -> Result<(), DrawError> {
        key.draw(&Rectangle::new([(0, y), (14, y + 14)], UNSETTLED_RGB.filled()))?;
        for l in unsettled_mark(at_bound) {
            let pts: Vec<(i32, i32)> =
                l.iter().map(|(u, v)| ((u * 14.0) as i32, y + ((1.0 - v) * 14.0) as i32)).collect();
            key.draw(&PathElement::new(pts, WHITE.stroke_width(1)))?;
        }
        Ok(())
    };
    swatch(y, false)?;
    key.draw_text("not settled", &style, (20, y))?;
    if bound {
        y += KEY_LINE_H as i32;
        swatch(y, true)?;
        key.draw_text(&super::typeset::label("T̂_r at its bound"), &style, (20, y))?;
    }
    if let Some(level) = contour {
        y += KEY_LINE_H as i32;
        key.draw(&PathElement::new(vec![(0, y + 8), (14, y + 8)], CONTOUR_RGB.stroke_width(3)))?;
        let text = if scale.kind == ScaleKind::Diverging {
            format!("contour |value| = {}", tick(level))
        } else {
            format!("contour {}", tick(level))
        };
        key.draw_text(&text, &style, (20, y))?;
    }
    Ok(bar_h as i32 + 20 + y + KEY_LINE_H as i32)
}

/// The classes present, each with its colour, its mark and its cell count over every panel; returns
/// the y where the list ends.
fn class_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    cells: &[Vec<Vec<Option<OutcomeClass>>>],
) -> Result<i32, DrawError> {
    let style = TextStyle::from((FONT_NAME, KEY_PX).into_font());
    let mut y = 10;
    area.draw_text("cells per class", &style, (0, y))?;
    for &c in OutcomeClass::ALL {
        let n = cells.iter().flatten().flatten().filter(|x| **x == Some(c)).count();
        if n == 0 {
            continue;
        }
        y += KEY_LINE_H as i32;
        let fill = class_rgb(c);
        area.draw(&Rectangle::new([(0, y), (16, y + 16)], fill.filled()))?;
        for l in class_mark(c) {
            let pts: Vec<(i32, i32)> =
                l.iter().map(|(u, v)| ((u * 16.0) as i32, y + ((1.0 - v) * 16.0) as i32)).collect();
            area.draw(&PathElement::new(pts, mark_ink(fill).stroke_width(1)))?;
        }
        area.draw_text(&format!("{} ({n})", c.name()), &style, (22, y))?;
    }
    Ok(y + KEY_LINE_H as i32)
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
        let row = |v: [f64; 3]| {
            vec![v.iter().map(|&value| Cell { value, unsettled: false, at_bound: false }).collect::<Vec<_>>()]
        };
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
        assert_eq!(shared, Scale { lo: 1.0, hi: 5.0, kind: ScaleKind::Linear });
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
        let lin = |lo, hi| Scale { lo, hi, kind: ScaleKind::Linear };
        let log = |lo, hi| Scale { lo, hi, kind: ScaleKind::Log };
        assert_eq!(labels(lin(0.059, 0.255)), ["0.1", "0.15", "0.2", "0.25"]);
        assert_eq!(labels(log(0.002, 18.7)), ["0.003", "0.01", "0.03", "0.1", "0.3", "1", "3", "10"]);
        // every position on the bar, and at its value
        for (p, s) in bar_ticks(log(0.002, 18.7)) {
            let v: f64 = s.parse().unwrap();
            assert!(
                (0.0..=1.0).contains(&p)
                    && ((v.log10() - 0.002f64.log10()) / (18.7f64.log10() - 0.002f64.log10()) - p).abs() < 1e-9
            );
        }
    }

    #[test]
    fn a_panel_with_nothing_to_compare_is_drawn_small_with_its_word() {
        let d = Cell { value: f64::NAN, unsettled: true, at_bound: false };
        let v = |value| Cell { value, unsettled: false, at_bound: false };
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
        // in the order given: the full panel and a flat one (a small box in a full row) side by
        // side, the last flat one alone in a thin row below
        assert_eq!((l.rects[0].3, l.rects[1].3, l.rects[2].3), (PANEL_H, PANEL_H, THIN_H));
        assert!(l.rects[1].0 > l.rects[0].0 && l.rects[2].1 > l.rects[0].1);
    }
}
