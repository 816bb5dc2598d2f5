use thiserror::Error;

/// A configuration that cannot be run. Every variant names the offending parameter.
#[derive(Debug, Error)]
pub enum ConfigError {
    #[error("{path} = {value} is outside the allowed range {allowed}")]
    OutOfRange { path: String, value: String, allowed: String },
    #[error("{path} = {value}: {why}")]
    Inconsistent { path: String, value: String, why: String },
    #[error("unknown parameter path `{path}`{hint} (run `mrasweep params` for the list)")]
    UnknownPath { path: String, hint: String },
    #[error("--set {arg}: expected PATH=VALUE")]
    BadSet { arg: String },
    #[error("unknown preset {name:?}{hint} (known: {known})")]
    UnknownPreset { name: String, known: String, hint: String },
    #[error("{source_name}: {message}")]
    Parse { source_name: String, message: String },
    #[error("cannot read {path}: {message}")]
    Io { path: String, message: String },
}

impl ConfigError {
    /// An unknown parameter path, with the nearest known ones.
    pub fn unknown_path(path: &str) -> Self {
        let hint = crate::suggest::did_you_mean(path, super::spec::SPECS.iter().map(|s| s.path));
        ConfigError::UnknownPath { path: path.into(), hint }
    }
}

/// TOML's error on one line: "line L, column C (`the line`): message" — the line names the key.
pub fn toml_error_line(text: &str, e: &toml::de::Error) -> String {
    let msg = e.message().split_whitespace().collect::<Vec<_>>().join(" ");
    match e.span() {
        Some(span) => {
            let start = span.start.min(text.len());
            let before = &text[..start];
            let line = before.matches('\n').count() + 1;
            let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
            let src = text.lines().nth(line - 1).unwrap_or("").trim();
            let src: String =
                if src.chars().count() > 60 { src.chars().take(60).chain("…".chars()).collect() } else { src.into() };
            format!("line {line}, column {col} (`{src}`): {msg}")
        }
        None => msg,
    }
}
