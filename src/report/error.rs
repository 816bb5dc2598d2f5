//! Why a report could not be made: the one error type of `report/`. Each layer's own error is kept
//! whole (its message names the file, the row or the field), wrapped by what the report was doing.

use super::draw_error::DrawError;
use crate::study::StudyError;
use crate::study::boundary::BoundaryError;
use crate::study::results::ResultsError;
use crate::study::run::ManifestError;
use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    #[error(transparent)]
    Draw(#[from] DrawError),
    #[error(transparent)]
    Results(#[from] ResultsError),
    #[error(transparent)]
    Study(#[from] StudyError),
    #[error(transparent)]
    Manifest(#[from] ManifestError),
    #[error(transparent)]
    Boundary(#[from] BoundaryError),
    #[error("a table: {0}")]
    Csv(#[from] csv::Error),
    #[error("{}: {source}", path.display())]
    File { path: PathBuf, source: std::io::Error },
    /// The study names a plot column its results do not hold.
    #[error("{}: plot.{key} = {value} is not a results column", path.display())]
    PlotColumn { path: PathBuf, key: &'static str, value: String },
    /// The results cover part of what an analysis needs (a shard's).
    #[error("{0}")]
    Partial(String),
}

/// An I/O error on `path`.
pub fn file_err(path: &std::path::Path) -> impl FnOnce(std::io::Error) -> ReportError + '_ {
    move |source| ReportError::File { path: path.to_path_buf(), source }
}
