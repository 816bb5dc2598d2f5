//! Studies: a study file → instances (grid × Monte Carlo, ids, seeds, shards) → results on disk.

pub mod check;
pub mod dataset;
pub mod estimate;
pub mod expand;
pub mod file;
pub mod merge;
pub mod results;
pub mod run;
pub mod sample;

pub use expand::{InstanceSpec, Plan, StudyError, plan_from_path, plan_from_str};

/// The built-in default study (`studies/default.toml`, embedded in the binary).
pub const DEFAULT_STUDY: &str = include_str!("../../studies/default.toml");
