use thiserror::Error;

/// A configuration that cannot be run. Every variant names the offending parameter.
#[derive(Debug, Error)]
pub enum ConfigError {
    #[error("{path} = {value} is outside the allowed range {allowed}")]
    OutOfRange { path: String, value: String, allowed: String },
    #[error("{path} = {value}: {why}")]
    Inconsistent { path: String, value: String, why: String },
    #[error("unknown parameter path `{path}` (run `mrasweep params` for the list)")]
    UnknownPath { path: String },
    #[error("--set {arg}: expected PATH=VALUE")]
    BadSet { arg: String },
    #[error("unknown preset `{name}` (known: {known})")]
    UnknownPreset { name: String, known: String },
    #[error("{source_name}: {message}")]
    Parse { source_name: String, message: String },
    #[error("cannot read {path}: {message}")]
    Io { path: String, message: String },
}
