//! Why a study is refused: the one error type of planning (a field named with its value and why,
//! a parse error, a configuration an instance would not validate, …).

use crate::params::ConfigError;
use thiserror::Error;

#[derive(Debug, Error)]
pub enum StudyError {
    #[error("{file}: {message}")]
    Parse { file: String, message: String },
    #[error("{field} = {value}: {why}")]
    Field { field: String, value: String, why: String },
    #[error("{context}: {source}")]
    Config { context: String, source: ConfigError },
    #[error(
        "this run would take ≈ {estimate} on {engine} ({steps:.2e} instance-steps at {rate:.2e}/s, measured on {probes} of \
         its instances here), more than {limit}; pass --force to run it anyway (--dry-run prints the plan)"
    )]
    TooCostly { estimate: String, engine: String, steps: f64, rate: f64, probes: u64, limit: String },
    #[error("--backend: {0}")]
    Engine(String),
    #[error("cannot read {path}: {message}")]
    Io { path: String, message: String },
}

/// A refusal naming the field; the value is shown on one line (control characters escaped) and at
/// most 80 characters long.
pub(crate) fn field(field: impl Into<String>, value: impl ToString, why: impl Into<String>) -> StudyError {
    let value: String = value
        .to_string()
        .chars()
        .flat_map(|c| if c.is_control() { c.escape_default().collect() } else { vec![c] })
        .collect();
    let value = if value.chars().count() > 80 { value.chars().take(77).chain("…".chars()).collect() } else { value };
    StudyError::Field { field: field.into(), value, why: why.into() }
}
