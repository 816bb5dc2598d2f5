//! The one place where a failure becomes an exit code: 2 bad input (nothing was written), 3 no GPU
//! where one was demanded, 1 any other failure (while running or writing, a failed verification, an
//! interrupted run).

use crate::engine::EngineError;
use crate::sim::SimError;
use crate::study::StudyError;
use crate::study::run::RunError;

#[derive(Debug, thiserror::Error)]
pub enum CliError {
    /// Refused before anything was created.
    #[error("{0}")]
    BadInput(String),
    /// No usable GPU adapter or device.
    #[error("{0}")]
    NoAdapter(String),
    #[error("{0:#}")]
    Failure(anyhow::Error),
}

impl CliError {
    pub fn bad(msg: impl std::fmt::Display) -> Self {
        CliError::BadInput(msg.to_string())
    }

    pub fn failure(msg: impl std::fmt::Display) -> Self {
        CliError::Failure(anyhow::anyhow!("{msg}"))
    }

    pub fn exit_code(&self) -> u8 {
        match self {
            CliError::BadInput(_) => 2,
            CliError::NoAdapter(_) => 3,
            CliError::Failure(_) => 1,
        }
    }
}

impl From<EngineError> for CliError {
    fn from(e: EngineError) -> Self {
        match e {
            EngineError::NoAdapter | EngineError::Device { .. } => CliError::NoAdapter(e.to_string()),
            e => CliError::Failure(e.into()),
        }
    }
}

impl From<StudyError> for CliError {
    fn from(e: StudyError) -> Self {
        CliError::bad(e)
    }
}

impl From<RunError> for CliError {
    fn from(e: RunError) -> Self {
        match e {
            RunError::Study(e) => e.into(),
            RunError::Refused(m) => CliError::BadInput(m),
            RunError::Engine(e) => e.into(),
            e => CliError::Failure(e.into()),
        }
    }
}

impl From<SimError> for CliError {
    fn from(e: SimError) -> Self {
        match e {
            SimError::Input(m) => CliError::BadInput(m),
            SimError::Engine(e) => e.into(),
            e => CliError::Failure(e.into()),
        }
    }
}

impl From<anyhow::Error> for CliError {
    fn from(e: anyhow::Error) -> Self {
        CliError::Failure(e)
    }
}

impl From<std::io::Error> for CliError {
    fn from(e: std::io::Error) -> Self {
        CliError::Failure(e.into())
    }
}

impl From<serde_json::Error> for CliError {
    fn from(e: serde_json::Error) -> Self {
        CliError::Failure(e.into())
    }
}
