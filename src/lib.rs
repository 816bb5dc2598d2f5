//! mrasweep: where does a sensorless induction-motor MRAS speed observer hold, and where does it break?
//!
//! Data flows one way: parameters → instance model → outcome → results and figures.

pub mod bench;
pub mod cli;
pub mod engine;
pub mod interrupt;
pub mod io;
pub mod linear;
pub mod model;
pub mod paper;
pub mod params;
pub mod progress;
pub mod report;
pub mod sample;
pub mod sensitivity;
pub mod sim;
pub mod study;
pub mod suggest;
pub mod threads;
pub mod verify;

/// The git revision this binary was built from (`MRASWEEP_GIT_REVISION` at build time), recorded in
/// manifests and keying `--backend auto`'s cache.
pub const GIT_REVISION: &str = match option_env!("MRASWEEP_GIT_REVISION") {
    Some(r) => r,
    None => "unknown",
};
