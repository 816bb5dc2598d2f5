//! Why a figure could not be drawn or written: the drawing backend's error (kept as its text: its
//! type depends on the backend, bitmap or SVG), the PNG encoder's, or the file's.

use std::path::PathBuf;

#[derive(Debug)]
pub enum DrawError {
    Draw(String),
    Png(String),
    File { path: PathBuf, source: std::io::Error },
}

impl std::fmt::Display for DrawError {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        match self {
            DrawError::Draw(why) => write!(f, "drawing a figure: {why}"),
            DrawError::Png(why) => write!(f, "encoding a PNG: {why}"),
            DrawError::File { path, source } => write!(f, "{}: {source}", path.display()),
        }
    }
}

impl std::error::Error for DrawError {}

impl<E: std::error::Error + Send + Sync> From<plotters::drawing::DrawingAreaErrorKind<E>> for DrawError {
    fn from(e: plotters::drawing::DrawingAreaErrorKind<E>) -> Self {
        DrawError::Draw(e.to_string())
    }
}

impl From<png::EncodingError> for DrawError {
    fn from(e: png::EncodingError) -> Self {
        DrawError::Png(e.to_string())
    }
}
