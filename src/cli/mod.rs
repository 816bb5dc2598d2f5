//! The command line: its grammar ([`args`]), one function per command, and [`CliError`], which
//! decides every exit code. `src/main.rs` parses and calls one of these.

pub mod args;
pub mod engines;
mod error;
pub mod info;
pub mod linearise;
pub mod shard;
pub mod sim;
pub mod study;

pub use args::{Cli, Command};
pub use error::CliError;
