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
    let path_like = s.split_whitespace().any(|w| w.contains('.') && w.contains('_') && !w.contains('/'));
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

fn font() -> &'static FontRef<'static> {
    static F: OnceLock<FontRef<'static>> = OnceLock::new();
    F.get_or_init(|| FontRef::try_from_slice(FONT).expect("the embedded font parses"))
}

/// A drawing backend that draws text with [`font`]'s bearings (everything else passes through).
pub struct Typeset<B>(pub B);

impl<B: DrawingBackend> DrawingBackend for Typeset<B> {
    type ErrorType = B::ErrorType;

    fn get_size(&self) -> (u32, u32) {
        self.0.get_size()
    }
    fn ensure_prepared(&mut self) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.ensure_prepared()
    }
    fn present(&mut self) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.present()
    }
    fn draw_pixel(&mut self, p: BackendCoord, c: BackendColor) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.draw_pixel(p, c)
    }
    fn draw_line<S: BackendStyle>(
        &mut self,
        a: BackendCoord,
        b: BackendCoord,
        s: &S,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.draw_line(a, b, s)
    }
    fn draw_rect<S: BackendStyle>(
        &mut self,
        a: BackendCoord,
        b: BackendCoord,
        s: &S,
        fill: bool,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.draw_rect(a, b, s, fill)
    }
    fn draw_path<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        path: I,
        s: &S,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.draw_path(path, s)
    }
    fn draw_circle<S: BackendStyle>(
        &mut self,
        c: BackendCoord,
        r: u32,
        s: &S,
        fill: bool,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.draw_circle(c, r, s, fill)
    }
    fn fill_polygon<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        v: I,
        s: &S,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.fill_polygon(v, s)
    }
    fn blit_bitmap(
        &mut self,
        pos: BackendCoord,
        size: (u32, u32),
        src: &[u8],
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.blit_bitmap(pos, size, src)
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
                let (gx, gy) = (b.min.x as i32, (size / 2.0 + b.min.y - raise) as i32);
                let mut px = Vec::new();
                q.draw(|x, y, cov| px.push((x as i32 + gx, y as i32 + gy, cov)));
                for (x, y, cov) in px {
                    let (x, y) = trans.transform(x + dx - min_x, y + dy - min_y);
                    let (x, y) = (pos.0 + x, pos.1 + y);
                    if x >= 0 && x < w as i32 && y >= 0 && y < h as i32 && cov > 0.0 {
                        self.0.draw_pixel((x, y), BackendColor { alpha: color.alpha * cov as f64, rgb: color.rgb })?;
                    }
                }
            }
            if advance > 0.0 {
                prev_upper = c.is_uppercase();
            }
            pen += advance;
            prev = Some(id);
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
                Typeset(bitmap).into_drawing_area().draw_text("T\u{302}", &style, (10, 25)).unwrap();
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
}
