//! Parameters of one instance: the configuration, its catalogue, presets, loading and validation.

pub mod config;
pub mod error;
pub mod fields;
pub mod load;
pub mod presets;
pub mod spec;
pub mod validate;

pub use config::*;
pub use error::{ConfigError, toml_error_line};
pub use load::load;
pub use validate::validate;
