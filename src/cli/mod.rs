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

/// `--out` must name a folder (existing or not), never an existing file.
pub fn check_out_folder(out: &std::path::Path) -> Result<(), CliError> {
    if out.exists() && !out.is_dir() {
        return Err(CliError::bad(format!("--out {} exists and is not a folder: give a folder", out.display())));
    }
    Ok(())
}
