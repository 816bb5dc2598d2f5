//! Line charts (time series) into an in-memory RGB image.

use super::draw_error::DrawError;
use super::style::{FONT_NAME, HEIGHT, LABEL_PX, PALETTE, TICK_PX, TITLE_PX, WIDTH, ensure_font};
use plotters::prelude::*;

/// One curve of a line chart.
pub struct Series<'a> {
    pub name: &'a str,
    pub x: &'a [f64],
    pub y: &'a [f64],
    /// Dashed curves are drawn thinner, for references.
    pub dashed: bool,
}

/// A finished figure: RGB pixels, row-major, and the same drawing as SVG when the figure format
/// asks for it ([`super::style::figure_format`]).
pub struct Image {
    pub width: u32,
    pub height: u32,
    pub rgb: Vec<u8>,
    pub svg: Option<String>,
    /// Where each text's ink went on the bitmap (for [`Image::text_faults`]).
    pub texts: Vec<super::typeset::TextBox>,
}

type BitmapArea<'a> = DrawingArea<super::typeset::Typeset<BitMapBackend<'a>>, plotters::coord::Shift>;
type SvgArea<'a> = DrawingArea<SVGBackend<'a>, plotters::coord::Shift>;

impl Image {
    /// Draws a figure on the bitmap, and with the same drawing code on SVG when SVG is wanted.
    pub fn render(
        bitmap: impl FnOnce(&BitmapArea) -> Result<(), DrawError>,
        svg: impl FnOnce(&SvgArea) -> Result<(), DrawError>,
    ) -> Result<Image, DrawError> {
        Self::render_sized((WIDTH, HEIGHT), bitmap, svg)
    }

    /// [`Image::render`] at a size of its own (small multiples grow with their panels).
    pub fn render_sized(
        (w, h): (u32, u32),
        bitmap: impl FnOnce(&BitmapArea) -> Result<(), DrawError>,
        svg: impl FnOnce(&SvgArea) -> Result<(), DrawError>,
    ) -> Result<Image, DrawError> {
        let mut rgb = vec![255u8; (w * h * 3) as usize];
        let boxes = std::rc::Rc::new(std::cell::RefCell::new(Vec::new()));
        bitmap(
            &super::typeset::Typeset::new(BitMapBackend::with_buffer(&mut rgb, (w, h)), boxes.clone())
                .into_drawing_area(),
        )?;
        let texts = boxes.take();
        let svg = if super::style::figure_format() == super::style::FigureFormat::Png {
            None
        } else {
            let mut text = String::new();
            svg(&SVGBackend::with_string(&mut text, (w, h)).into_drawing_area())?;
            Some(text)
        };
        Ok(Image { width: w, height: h, rgb, svg, texts })
    }

    /// Texts cut at the canvas's edge or overlapping each other ([`super::typeset::text_faults`]).
    pub fn text_faults(&self) -> Vec<String> {
        super::typeset::text_faults(&self.texts, (self.width, self.height))
    }

    /// Writes the figure named `name` (`….png`) into `dir` in the chosen format: the PNG, the SVG
    /// (`….svg`) or both. A figure whose text is cut or overlaps is written and warned of on stderr
    /// (`warning: figure NAME: …`), one line per fault.
    pub fn write(&self, dir: &std::path::Path, name: &str) -> Result<(), DrawError> {
        for fault in self.text_faults() {
            eprintln!("warning: figure {name}: {fault}");
        }
        use super::style::FigureFormat;
        let format = super::style::figure_format();
        let path = dir.join(name);
        let put = |p: &std::path::Path, bytes: &[u8]| {
            crate::io::write_atomic(p, bytes).map_err(|source| DrawError::File { path: p.to_path_buf(), source })
        };
        if format != FigureFormat::Svg {
            put(&path, &self.to_png()?)?;
        }
        if let Some(svg) = &self.svg {
            put(&path.with_extension("svg"), svg.as_bytes())?;
        }
        Ok(())
    }
}

/// Padded [min, max] of the finite values (a unit span around a constant).
fn range_of<'a>(vals: impl Iterator<Item = &'a f64>) -> (f64, f64) {
    let (lo, hi) =
        vals.filter(|v| v.is_finite()).fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let span = hi - lo;
    let pad = if span > 0.0 { 0.05 * span } else { 0.5 * lo.abs().max(1e-3) };
    (lo - pad, hi + pad)
}

/// Where the legend goes: of the corners and edge middles, the place where the fewest points fall
/// (the box covers about 40 % of the width and a third of the height); corners win ties.
fn emptiest_corner(series: &[Series], (x0, x1): (f64, f64), (y0, y1): (f64, f64)) -> SeriesLabelPosition {
    use SeriesLabelPosition::*;
    let places = [
        (UpperRight, 0.6, 1.0, 0.66, 1.0),
        (LowerRight, 0.6, 1.0, 0.0, 0.34),
        (UpperLeft, 0.0, 0.4, 0.66, 1.0),
        (LowerLeft, 0.0, 0.4, 0.0, 0.34),
        (MiddleRight, 0.6, 1.0, 0.33, 0.67),
        (MiddleLeft, 0.0, 0.4, 0.33, 0.67),
        (UpperMiddle, 0.3, 0.7, 0.66, 1.0),
        (LowerMiddle, 0.3, 0.7, 0.0, 0.34),
    ];
    let mut counts = [0usize; 8];
    for s in series {
        for (&x, &y) in s.x.iter().zip(s.y) {
            if !(x.is_finite() && y.is_finite()) {
                continue;
            }
            let (u, v) = ((x - x0) / (x1 - x0), (y - y0) / (y1 - y0));
            for (k, p) in places.iter().enumerate() {
                counts[k] += (u >= p.1 && u <= p.2 && v >= p.3 && v <= p.4) as usize;
            }
        }
    }
    let best = (0..places.len()).min_by_key(|&k| counts[k]).unwrap_or(1);
    places.into_iter().nth(best).map(|p| p.0).unwrap_or(LowerRight)
}

/// Draws `series` against a shared x axis. Non-finite points break the curve.
pub fn line_chart(title: &str, x_label: &str, y_label: &str, series: &[Series]) -> Result<Image, DrawError> {
    line_chart_marked(title, x_label, y_label, series, &[])
}

/// [`line_chart`] with events marked: a vertical dotted line at each x, its name at the top.
/// Title, axis labels and series names are typeset ([`super::typeset::label`]).
pub fn line_chart_marked(
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
    marks: &[(f64, String)],
) -> Result<Image, DrawError> {
    ensure_font();
    let (title, x_label, y_label) =
        (super::typeset::label(title), super::typeset::label(x_label), super::typeset::label(y_label));
    let names: Vec<String> = series.iter().map(|s| super::typeset::label(s.name)).collect();
    let series: Vec<Series> =
        series.iter().zip(&names).map(|(s, n)| Series { name: n, x: s.x, y: s.y, dashed: s.dashed }).collect();
    Image::render(
        |root| draw_lines(root, &title, &x_label, &y_label, &series, marks),
        |root| draw_lines(root, &title, &x_label, &y_label, &series, marks),
    )
}

fn draw_lines<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
    marks: &[(f64, String)],
) -> Result<(), DrawError> {
    {
        root.fill(&WHITE)?;
        let (x0, x1) = range_of(series.iter().flat_map(|s| s.x.iter()));
        let (y0, y1) = range_of(series.iter().flat_map(|s| s.y.iter()));
        let body = title_band(root, title, TITLE_PX)?;
        // ticks at round values, written by axis::tick (plotters' own labels print "-0.0" where a
        // tick lands a rounding error below 0)
        use super::axis::{Keyed, nice_ticks, tick_label};
        let (xt, yt) = (nice_ticks(x0, x1, 8), nice_ticks(y0, y1, 7));
        let mut chart = ChartBuilder::on(&body)
            .margin(12)
            .x_label_area_size(48)
            .y_label_area_size(72)
            .build_cartesian_2d(Keyed::new(x0..x1, &xt), Keyed::new(y0..y1, &yt))?;
        let (xlab, ylab) = (|v: &f64| tick_label(&xt, *v), |v: &f64| tick_label(&yt, *v));
        chart
            .configure_mesh()
            .x_label_formatter(&xlab)
            .y_label_formatter(&ylab)
            .x_desc(x_label)
            .y_desc(y_label)
            .axis_desc_style((FONT_NAME, LABEL_PX))
            .label_style((FONT_NAME, TICK_PX))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()?;
        for (n, s) in series.iter().enumerate() {
            let color = PALETTE[n % PALETTE.len()];
            let style =
                ShapeStyle { color: color.to_rgba(), filled: false, stroke_width: if s.dashed { 1 } else { 2 } };
            // split at non-finite points
            let mut segments: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
            for (&x, &y) in s.x.iter().zip(s.y) {
                if x.is_finite() && y.is_finite() {
                    segments.last_mut().unwrap().push((x, y));
                } else if !segments.last().unwrap().is_empty() {
                    segments.push(Vec::new());
                }
            }
            let mut first = true;
            for seg in segments.into_iter().filter(|s| !s.is_empty()) {
                let drawn = if s.dashed {
                    chart.draw_series(DashedLineSeries::new(seg, 6, 4, style))
                } else {
                    chart.draw_series(LineSeries::new(seg, style))
                }?;
                if first {
                    drawn.label(s.name).legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
                    first = false;
                }
            }
        }
        let grey = RGBColor(110, 110, 110);
        for (k, (x, name)) in marks.iter().enumerate().filter(|(_, m)| m.0.is_finite() && m.0 >= x0 && m.0 <= x1) {
            let line = ShapeStyle { color: grey.to_rgba(), filled: false, stroke_width: 1 };
            chart.draw_series(DashedLineSeries::new(vec![(*x, y0), (*x, y1)], 2, 3, line))?;
            // names stagger down so that marks close together stay legible
            let at = chart.backend_coord(&(*x, y1));
            let style = (FONT_NAME, TICK_PX).into_font().color(&grey);
            // right of the line, or left of it where the name would run past the plot
            let w = root.estimate_text_size(name, &style).map_or(0, |s| s.0 as i32);
            let right = chart.backend_coord(&(x1, y1)).0;
            let left = if at.0 + 3 + w > right { at.0 - 3 - w } else { at.0 + 3 };
            root.draw_text(name, &style, (left, at.1 + 2 + (k as i32 % 3) * (TICK_PX as i32 + 2)))?;
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font((FONT_NAME, TICK_PX))
            .position(emptiest_corner(series, (x0, x1), (y0, y1)))
            .draw()?;
        root.present()?;
    }
    Ok(())
}

/// Draws `title` centred at the top of `root`, wrapped to its width (a long title takes two lines
/// instead of running off the canvas), and returns the area below it.
pub fn title_band<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    title: &str,
    px: u32,
) -> Result<DrawingArea<DB, plotters::coord::Shift>, DrawError> {
    use plotters::style::text_anchor::{HPos, Pos, VPos};
    let (w, _) = root.dim_in_pixel();
    let lines = super::typeset::wrap(title, w.saturating_sub(24), |t| super::typeset::text_width(t, px));
    let line_h = px + 6;
    let style = TextStyle::from((FONT_NAME, px).into_font()).pos(Pos::new(HPos::Center, VPos::Top));
    for (k, line) in lines.iter().enumerate() {
        root.draw_text(line, &style, ((w / 2) as i32, 8 + (k as u32 * line_h) as i32))?;
    }
    Ok(root.split_vertically(8 + lines.len() as u32 * line_h).1)
}

impl Image {
    /// PNG bytes of the image.
    pub fn to_png(&self) -> Result<Vec<u8>, DrawError> {
        let mut out = Vec::new();
        {
            let mut enc = png::Encoder::new(&mut out, self.width, self.height);
            enc.set_color(png::ColorType::Rgb);
            enc.set_depth(png::BitDepth::Eight);
            let mut wr = enc.write_header()?;
            wr.write_image_data(&self.rgb)?;
        }
        Ok(out)
    }
}
