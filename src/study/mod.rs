//! Studies: a study file → instances (grid × Monte Carlo, ids, seeds, shards) → results on disk.

pub mod axes;
pub mod boundary;
pub mod check;
pub mod dataset;
pub mod derived;
pub mod draws;
pub mod error;
pub mod estimate;
pub mod expand;
pub mod file;
pub mod manifest;
pub mod map_line;
pub mod merge;
pub mod notes;
pub mod pipeline;
pub mod refine;
pub mod refine_plan;
pub mod refine_run;
pub mod replays;
pub mod results;
pub mod row;
pub mod run;
pub mod shipped;
pub mod variants;

pub use error::StudyError;
pub use expand::{InstanceSpec, Plan};

/// Reads and validates a study file's text (`name` is used in messages: a path or "built-in
/// default"). Without `force`, a study whose run would take more than an hour on the f64 CPU engine
/// here is refused ([`estimate::cost_check`]).
pub fn plan_from_str(text: &str, name: &str, force: bool) -> Result<Plan, StudyError> {
    expand::plan_from_str_gated(text, name, &mut estimate::force_gate(force))
}

/// [`plan_from_str`] of a file.
pub fn plan_from_path(path: &std::path::Path, force: bool) -> Result<Plan, StudyError> {
    expand::plan_from_path_gated(path, &mut estimate::force_gate(force))
}

/// [`plan_from_str`] of a parsed study file.
pub fn plan(file: file::StudyFile, force: bool) -> Result<Plan, StudyError> {
    expand::plan_gated(file, &mut estimate::force_gate(force))
}

/// The built-in default study (`studies/default.toml`, embedded in the binary).
pub const DEFAULT_STUDY: &str = include_str!("../../studies/default.toml");
