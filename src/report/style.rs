//! One style for every figure: embedded font, sizes that read at column width, a palette.

use plotters::style::{FontStyle, RGBColor};
use std::sync::{Once, OnceLock};

/// How figures are written: PNG (default), SVG (the same drawing, vector), or both side by side.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum FigureFormat {
    Png,
    Svg,
    Both,
}

static FORMAT: OnceLock<FigureFormat> = OnceLock::new();

/// Chooses the figure format for this process (once, before drawing; later calls are ignored).
pub fn set_figure_format(f: FigureFormat) {
    let _ = FORMAT.set(f);
}

pub fn figure_format() -> FigureFormat {
    *FORMAT.get().unwrap_or(&FigureFormat::Png)
}

/// A figure's file name in Markdown links: `name.png`, or `name.svg` when only SVG is written.
pub fn figure_link(name: &str) -> String {
    match (figure_format(), name.strip_suffix(".png")) {
        (FigureFormat::Svg, Some(stem)) => format!("{stem}.svg"),
        _ => name.to_string(),
    }
}

/// DejaVu Sans (Bitstream Vera licence, see assets/fonts/LICENSE): embedded so that figures render on a
/// bare machine without fontconfig.
pub(crate) static FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");
pub const FONT_NAME: &str = "sans-serif";

/// Registers the embedded font once (before any drawing).
pub fn ensure_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        if plotters::style::register_font(FONT_NAME, FontStyle::Normal, FONT).is_err() {
            panic!("the embedded font assets/fonts/DejaVuSans.ttf is not a valid TrueType font");
        }
    });
}

/// Figure size in pixels: 3.5 in at 230 dpi — one paper column.
pub const WIDTH: u32 = 800;
pub const HEIGHT: u32 = 520;
pub const TITLE_PX: u32 = 24;
pub const LABEL_PX: u32 = 20;
pub const TICK_PX: u32 = 16;

/// A colour-blind-safe palette (Okabe–Ito), in drawing order.
pub const PALETTE: [RGBColor; 7] = [
    RGBColor(0, 0, 0),
    RGBColor(0, 114, 178),
    RGBColor(213, 94, 0),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(230, 159, 0),
    RGBColor(86, 180, 233),
];
