//! mrasweep: where does a sensorless induction-motor MRAS speed observer hold, and where does it break?
//!
//! The house, from the ground up; each floor imports only floors below it:
//!
//! - `params`: a configuration, its presets, ranges and relations (`validate`).
//! - `model`: ONE instance — plant, sensors, controller, observer, scenario, metrics, outcome classes —
//!   and the configuration checks that need it (`model::check`).
//! - `engine`: many instances at once (CPU blocks, WGSL on wgpu).
//! - `study`: a study file → a plan → instances → results on disk (run, shards, resume, refinement,
//!   merge), and the neutral data the report draws (`study::map_line`).
//! - `linear`: a study's instances linearised at their end states (the `[linearise]` stage);
//!   `report`: figures, tables and summary.md from what a folder holds — it reads and draws, it
//!   simulates nothing.
//! - the drivers on top: `sim`, `verify`, `bench`, `paper` (`mrasweep report`) and `cli`, which run
//!   the floors below in order — a study's instances, then its `[linearise]` stage, then its report.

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
