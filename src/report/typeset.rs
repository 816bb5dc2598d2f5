//! Text as typeset: labels with real subscripts ([`label`]: `T_r0` → Tᵣ₀) and a bitmap backend that
//! lays glyphs out by their bearings ([`Typeset`]), so a combining mark (the hat of T̂) sits over its
//! letter. plotters' own glyph layout places each glyph's ink box at the pen, which puts a zero-width
//! mark beside the letter before it; SVG output is laid out by its viewer and needs neither.

use super::style::FONT;
use ab_glyph::{Font, FontRef, ScaleFont};
use plotters::prelude::DrawingBackend;
use plotters_backend::DrawingErrorKind;
use plotters_backend::text_anchor::{HPos, VPos};
use plotters_backend::{BackendColor, BackendCoord, BackendStyle, BackendTextStyle};
use std::sync::OnceLock;

/// The Unicode subscript of a character, where the embedded font has one.
fn subscript(c: char) -> Option<char> {
    Some(match c {
        '0'..='9' => char::from_u32(0x2080 + (c as u32 - '0' as u32))?,
        'a' => 'ₐ',
        'e' => 'ₑ',
        'h' => 'ₕ',
        'i' => 'ᵢ',
        'j' => 'ⱼ',
        'k' => 'ₖ',
        'l' => 'ₗ',
        'm' => 'ₘ',
        'n' => 'ₙ',
        'o' => 'ₒ',
        'p' => 'ₚ',
        'r' => 'ᵣ',
        's' => 'ₛ',
        't' => 'ₜ',
        'u' => 'ᵤ',
        'v' => 'ᵥ',
        'x' => 'ₓ',
        '+' => '₊',
        '-' => '₋',
        _ => return None,
    })
}

/// A label as typeset: `X_abc` (the subscript running to the next character that is not a letter
/// or digit) with Unicode subscripts where every character has one, else the subscript run inline
/// (`u_α` → uα: the font has no subscript Greek); a ratio's unit `(1)` dropped. Parameter paths (`observer.speed_pole_rad_s`) are
/// left as they are: they are names to type, not symbols.
pub fn label(s: &str) -> String {
    let s = s.replace(" (1)", "");
    // a path: a word with a '.' between letters (not a number's decimal point) and a '_'
    let dotted = |w: &str| {
        let b = w.as_bytes();
        (1..b.len().saturating_sub(1))
            .any(|i| b[i] == b'.' && b[i - 1].is_ascii_alphabetic() && b[i + 1].is_ascii_alphabetic())
    };
    let path_like = s.split_whitespace().any(|w| dotted(w) && w.contains('_') && !w.contains('/'));
    if path_like || !s.contains('_') {
        return s;
    }
    let mut out = String::new();
    let mut chars = s.chars().peekable();
    let mut prev_alpha = false;
    while let Some(c) = chars.next() {
        if c == '_' && prev_alpha {
            let mut run = String::new();
            while let Some(&d) = chars.peek() {
                if d.is_alphanumeric() {
                    run.push(d);
                    chars.next();
                } else {
                    break;
                }
            }
            match run.chars().map(subscript).collect::<Option<String>>() {
                Some(sub) if !run.is_empty() => out.push_str(&sub),
                _ => out.push_str(&run),
            }
            prev_alpha = false;
            continue;
        }
        prev_alpha = c.is_alphanumeric() || ('\u{300}'..='\u{36f}').contains(&c);
        out.push(c);
    }
    out
}

/// A metric column as a figure names it: what it measures and its unit, typeset (titles and
/// colour bars; the column name stays in captions and summary tables, where it is looked up).
pub fn metric_label(name: &str) -> String {
    let known = match name {
        "ss_speed_err_max_pct" => "speed error, worst steady-state window (% of ω*)",
        "ss_est_err_max_pct" => "estimate error ω̂ − ω, worst steady-state window (% of ω*)",
        "ss_speed_err_mean_pct" => "speed error, mean of the steady-state windows (% of ω*)",
        "ss_speed_ripple_pp_pct" => "speed ripple peak to peak, steady state (% of ω*)",
        "ss_speed_err_max_pct_rated" => "speed error, worst steady-state window (% of rated speed)",
        "ss_est_err_max_pct_rated" => "estimate error, worst steady-state window (% of rated speed)",
        "speed_err_rms_rad_s" => "speed error, RMS after the start (rad/s)",
        "speed_err_max_rad_s" => "speed error, largest after the start (rad/s)",
        "est_err_rms_rad_s" => "estimate error ω̂ − ω, RMS after the start (rad/s)",
        "est_err_max_rad_s" => "estimate error ω̂ − ω, largest after the start (rad/s)",
        "flux_err_rms_wb" => "rotor-flux estimate error, RMS (Wb)",
        "t_r_hat_final_s" => "T̂_r at the end (s)",
        "t_r_err_pct" => "T_r estimate error (T̂_r − T_r)/T_r at the end (%)",
        "t_r_abs_err_pct" => "T_r estimate error |T̂_r − T_r|/T_r at the end (%)",
        "handover_at_s" => "hand-over to the observer (s)",
        _ => "",
    };
    if !known.is_empty() {
        return label(known);
    }
    let unit = crate::study::results::unit_of(name);
    if unit.is_empty() || unit == "1" { name.to_string() } else { format!("{name} ({unit})") }
}

/// `text` broken at spaces into lines no wider than `width` by `measure` (a word wider than that
/// stands on a line of its own).
pub fn wrap(text: &str, width: u32, measure: impl Fn(&str) -> u32) -> Vec<String> {
    let mut lines: Vec<String> = Vec::new();
    for word in text.split(' ') {
        match lines.last_mut() {
            Some(l) if measure(&format!("{l} {word}")) <= width => {
                l.push(' ');
                l.push_str(word);
            }
            _ => lines.push(word.to_string()),
        }
    }
    lines
}

/// The width in pixels of `text` set at `px` in the embedded font (advances and kerning), for
/// layouts that must know a text's extent before drawing it.
pub fn text_width(text: &str, px: u32) -> u32 {
    let font = font().as_scaled(px as f32);
    let mut prev = None;
    let mut w = 0f32;
    for c in text.chars() {
        let id = font.glyph_id(c);
        if let Some(p) = prev {
            w += font.kern(p, id);
        }
        w += font.h_advance(id);
        prev = Some(id);
    }
    w.ceil() as u32
}

fn font() -> &'static FontRef<'static> {
    static F: OnceLock<FontRef<'static>> = OnceLock::new();
    F.get_or_init(|| FontRef::try_from_slice(FONT).expect("the embedded font parses"))
}

/// Where one drawn text's ink lies on the canvas (pixels, inclusive min, exclusive max; not clipped).
#[derive(Clone, Debug, PartialEq)]
pub struct TextBox {
    pub text: String,
    pub x0: i32,
    pub y0: i32,
    pub x1: i32,
    pub y1: i32,
}

impl TextBox {
    /// The pixels this box shares with `o` along x and along y (≤ 0: apart).
    fn overlap(&self, o: &TextBox) -> (i32, i32) {
        (self.x1.min(o.x1) - self.x0.max(o.x0), self.y1.min(o.y1) - self.y0.max(o.y0))
    }
}

/// What is wrong with a figure's text (empty: nothing): a text whose ink runs past the canvas
/// (`width` × `height`), and two texts whose inks overlap by more than a pixel each way.
pub fn text_faults(boxes: &[TextBox], (width, height): (u32, u32)) -> Vec<String> {
    let mut out = Vec::new();
    for b in boxes {
        let mut edges = Vec::new();
        if b.x0 < 0 {
            edges.push("left");
        }
        if b.y0 < 0 {
            edges.push("top");
        }
        if b.x1 > width as i32 {
            edges.push("right");
        }
        if b.y1 > height as i32 {
            edges.push("bottom");
        }
        if !edges.is_empty() {
            out.push(format!("'{}' is cut at the {} edge", b.text, edges.join(" and ")));
        }
    }
    for (i, a) in boxes.iter().enumerate() {
        for b in &boxes[i + 1..] {
            let (dx, dy) = a.overlap(b);
            if dx > 1 && dy > 1 {
                out.push(format!("'{}' overlaps '{}'", a.text, b.text));
            }
        }
    }
    out
}

/// A drawing backend that draws text with [`font`]'s bearings (everything else passes through),
/// and notes where each text's ink went ([`Typeset::boxes`]).
pub struct Typeset<B> {
    inner: B,
    boxes: std::rc::Rc<std::cell::RefCell<Vec<TextBox>>>,
}

impl<B> Typeset<B> {
    /// `inner` with text typeset; the boxes of the texts drawn are pushed onto `boxes`.
    pub fn new(inner: B, boxes: std::rc::Rc<std::cell::RefCell<Vec<TextBox>>>) -> Typeset<B> {
        Typeset { inner, boxes }
    }
}

impl<B: DrawingBackend> DrawingBackend for Typeset<B> {
    type ErrorType = B::ErrorType;

    fn get_size(&self) -> (u32, u32) {
        self.inner.get_size()
    }
    fn ensure_prepared(&mut self) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.ensure_prepared()
    }
    fn present(&mut self) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.present()
    }
    fn draw_pixel(&mut self, p: BackendCoord, c: BackendColor) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_pixel(p, c)
    }
    fn draw_line<S: BackendStyle>(
        &mut self,
        a: BackendCoord,
        b: BackendCoord,
        s: &S,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_line(a, b, s)
    }
    fn draw_rect<S: BackendStyle>(
        &mut self,
        a: BackendCoord,
        b: BackendCoord,
        s: &S,
        fill: bool,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_rect(a, b, s, fill)
    }
    fn draw_path<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        path: I,
        s: &S,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_path(path, s)
    }
    fn draw_circle<S: BackendStyle>(
        &mut self,
        c: BackendCoord,
        r: u32,
        s: &S,
        fill: bool,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_circle(c, r, s, fill)
    }
    fn fill_polygon<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        v: I,
        s: &S,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.fill_polygon(v, s)
    }
    fn blit_bitmap(
        &mut self,
        pos: BackendCoord,
        size: (u32, u32),
        src: &[u8],
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.blit_bitmap(pos, size, src)
    }

    /// plotters' text box and anchoring (so layouts are unchanged), each glyph drawn at its pen
    /// position plus its own bearing; a mark after a capital is raised by the cap height's excess.
    fn draw_text<S: BackendTextStyle>(
        &mut self,
        text: &str,
        style: &S,
        pos: BackendCoord,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        let color = style.color();
        if color.alpha == 0.0 {
            return Ok(());
        }
        let ((min_x, min_y), (max_x, max_y)) =
            style.layout_box(text).map_err(|e| DrawingErrorKind::FontError(Box::new(e)))?;
        let (width, height) = (max_x - min_x, max_y - min_y);
        let dx = match style.anchor().h_pos {
            HPos::Left => 0,
            HPos::Right => -width,
            HPos::Center => -width / 2,
        };
        let dy = match style.anchor().v_pos {
            VPos::Top => 0,
            VPos::Center => -height / 2,
            VPos::Bottom => -height,
        };
        let size = style.size() as f32;
        let font = font().as_scaled(size);
        let trans = style.transform();
        let (w, h) = self.get_size();
        let (mut pen, mut prev, mut prev_upper) = (0f32, None, false);
        let mut ink = (i32::MAX, i32::MAX, i32::MIN, i32::MIN);
        for c in text.chars() {
            let id = font.glyph_id(c);
            if let Some(p) = prev {
                pen += font.kern(p, id);
            }
            let advance = font.h_advance(id);
            let raise = if advance == 0.0 && prev_upper { 0.17 * size } else { 0.0 };
            let glyph = id.with_scale_and_position(size, ab_glyph::point(pen, 0.0));
            if let Some(q) = font.outline_glyph(glyph) {
                let b = q.px_bounds();
                // px_bounds are whole pixels: one rounding of the baseline for every glyph keeps a
                // text's glyphs on one baseline (truncating each glyph's own offset toward zero
                // raised the decimal point a pixel or two above the digits)
                let (gx, gy) = (b.min.x as i32, (size / 2.0 - raise).round() as i32 + b.min.y as i32);
                let mut px = Vec::new();
                q.draw(|x, y, cov| px.push((x as i32 + gx, y as i32 + gy, cov)));
                for (x, y, cov) in px {
                    let (x, y) = trans.transform(x + dx - min_x, y + dy - min_y);
                    let (x, y) = (pos.0 + x, pos.1 + y);
                    if cov > 0.25 {
                        ink = (ink.0.min(x), ink.1.min(y), ink.2.max(x + 1), ink.3.max(y + 1));
                    }
                    if x >= 0 && x < w as i32 && y >= 0 && y < h as i32 && cov > 0.0 {
                        self.inner
                            .draw_pixel((x, y), BackendColor { alpha: color.alpha * cov as f64, rgb: color.rgb })?;
                    }
                }
            }
            if advance > 0.0 {
                prev_upper = c.is_uppercase();
            }
            pen += advance;
            prev = Some(id);
        }
        if ink.0 < ink.2 {
            let (x0, y0, x1, y1) = ink;
            self.boxes.borrow_mut().push(TextBox { text: text.to_string(), x0, y0, x1, y1 });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrapped_lines_fit_the_width() {
        let w = wrap("speed error, worst steady-state window (% of ω*)", 20, |t| t.chars().count() as u32);
        assert_eq!(w, ["speed error, worst", "steady-state window", "(% of ω*)"]);
    }

    #[test]
    fn labels_get_real_subscripts_and_no_unit_one() {
        assert_eq!(label("T_r mismatch T̂_r0/T_r (1)"), "Tᵣ mismatch T̂ᵣ₀/Tᵣ");
        // Greek subscripts inline (the font has no subscript α)
        assert_eq!(label("DC offset on u_α and u_β (V)"), "DC offset on uα and uβ (V)");
        assert_eq!(label("L_m scale (1)"), "Lₘ scale");
        // a parameter path stays a path
        assert_eq!(label("observer.speed_pole_rad_s (rad/s)"), "observer.speed_pole_rad_s (rad/s)");
        // a number's decimal point is not a path's
        assert_eq!(label("±1.2ω_s"), "±1.2ωₛ");
    }

    /// T̂ drawn alone at 40 px: (the hat's centre column, the T bar's centre column, hat above the bar).
    fn hat_and_bar(typeset: bool) -> (f64, f64, bool) {
        let (w, h) = (60u32, 70u32);
        let mut rgb = vec![255u8; (w * h * 3) as usize];
        {
            use plotters::prelude::IntoDrawingArea;
            super::super::style::ensure_font();
            let style = plotters::style::TextStyle::from((super::super::style::FONT_NAME, 40.0));
            let bitmap = plotters::prelude::BitMapBackend::with_buffer(&mut rgb, (w, h));
            if typeset {
                Typeset::new(bitmap, Default::default())
                    .into_drawing_area()
                    .draw_text("T\u{302}", &style, (10, 25))
                    .unwrap();
            } else {
                bitmap.into_drawing_area().draw_text("T\u{302}", &style, (10, 25)).unwrap();
            }
        }
        let ink = |x: u32, y: u32| rgb[((y * w + x) * 3) as usize] < 128;
        let cols =
            |rows: std::ops::Range<u32>| -> Vec<u32> { (0..w).filter(|&x| rows.clone().any(|y| ink(x, y))).collect() };
        let rows_with_ink: Vec<u32> = (0..h).filter(|&y| (0..w).any(|x| ink(x, y))).collect();
        let top = rows_with_ink[0];
        // the T's bar: the widest inked row
        let bar = (0..h).max_by_key(|&y| (0..w).filter(|&x| ink(x, y)).count()).unwrap();
        let hat = cols(top..top + 2);
        let t = cols(bar..bar + 1);
        (hat.iter().sum::<u32>() as f64 / hat.len() as f64, (t[0] + t[t.len() - 1]) as f64 / 2.0, top + 2 < bar)
    }

    #[test]
    fn a_hat_is_drawn_over_its_letter() {
        let (hat, bar, above) = hat_and_bar(true);
        assert!(above && (hat - bar).abs() < 4.0, "the hat centred over the T: {hat} vs {bar}");
        // plotters' own layout puts it beside the T (what this backend is for)
        let (hat, bar, _) = hat_and_bar(false);
        assert!((hat - bar).abs() > 8.0, "plotters' layout: {hat} vs {bar}");
    }

    /// The lowest row with strong ink of `text` drawn alone at 13 px (a tick label's size).
    fn ink_bottom(text: &str) -> u32 {
        use plotters::prelude::IntoDrawingArea;
        super::super::style::ensure_font();
        let (w, h) = (40u32, 30u32);
        let mut rgb = vec![255u8; (w * h * 3) as usize];
        {
            let style = plotters::style::TextStyle::from((super::super::style::FONT_NAME, 13.0));
            let bitmap = plotters::prelude::BitMapBackend::with_buffer(&mut rgb, (w, h));
            Typeset::new(bitmap, Default::default()).into_drawing_area().draw_text(text, &style, (5, 5)).unwrap();
        }
        (0..h).filter(|&y| (0..w).any(|x| rgb[((y * w + x) * 3) as usize] < 128)).max().unwrap()
    }

    #[test]
    fn a_decimal_point_sits_on_the_digits_baseline() {
        // "0.5" as a tick reads it: the point's ink ends no higher than the digits' (it ended a
        // pixel above them when each glyph's offset was truncated on its own)
        let (dot, digit, five) = (ink_bottom("."), ink_bottom("0"), ink_bottom("5"));
        assert!(dot >= digit.min(five) && dot <= digit.max(five) + 1, "point {dot}, 0 {digit}, 5 {five}");
    }

    #[test]
    fn cut_and_overlapping_texts_are_found() {
        let b = |text: &str, x0, y0, x1, y1| TextBox { text: text.into(), x0, y0, x1, y1 };
        let boxes = [
            b("inside", 10, 10, 50, 20),
            b("apart", 60, 10, 90, 20),
            b("touching", 49, 19, 55, 30),
            b("over", 40, 15, 58, 25),
        ];
        let faults = text_faults(&boxes, (100, 40));
        // "touching" shares one pixel with "inside" (not a fault); "over" overlaps "inside" and
        // "touching", and ends two pixels short of "apart"
        assert_eq!(faults, ["'inside' overlaps 'over'", "'touching' overlaps 'over'"]);
        let cut = text_faults(&[b("wide", -3, 5, 120, 15), b("low", 5, 30, 20, 41)], (100, 40));
        assert_eq!(cut, ["'wide' is cut at the left and right edge", "'low' is cut at the bottom edge"]);
    }

    /// The boxes a real drawing records: one per text, where its ink is.
    #[test]
    fn a_drawn_text_records_its_ink_box() {
        use plotters::prelude::IntoDrawingArea;
        super::super::style::ensure_font();
        let (w, h) = (120u32, 40u32);
        let mut rgb = vec![255u8; (w * h * 3) as usize];
        let boxes = std::rc::Rc::new(std::cell::RefCell::new(Vec::new()));
        {
            let style = plotters::style::TextStyle::from((super::super::style::FONT_NAME, 20.0));
            let bitmap = plotters::prelude::BitMapBackend::with_buffer(&mut rgb, (w, h));
            let area = Typeset::new(bitmap, boxes.clone()).into_drawing_area();
            area.draw_text("T\u{302}ᵣ 1.5", &style, (100, 10)).unwrap();
        }
        let boxes = boxes.take();
        assert_eq!(boxes.len(), 1);
        let b = &boxes[0];
        // every inked pixel inside the box, and the box runs past the canvas's right edge
        for y in 0..h as i32 {
            for x in 0..w as i32 {
                if rgb[((y as u32 * w + x as u32) * 3) as usize] < 128 {
                    assert!(x >= b.x0 && x < b.x1 && y >= b.y0 && y < b.y1, "ink at {x},{y} outside {b:?}");
                }
            }
        }
        assert!(b.x1 > w as i32 && b.x0 >= 100 && b.y0 >= 0, "{b:?}");
        assert_eq!(text_faults(&boxes, (w, h)).len(), 1);
    }
}
