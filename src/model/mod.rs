//! ONE instance: plant, sensors, controller, observer, scenario profiles and metrics (docs/method.md).
//!
//! Generic over the float type ([`Real`]): f64 is the reference, f32 the mirror of the WGSL shader.
//! Nothing here reads or writes files, talks to a GPU or draws: each component declares its GPU twin
//! beside its state (`component!`, [`twin`]), so that the shader's buffers follow from the model, and
//! the engines do the rest. [`check`] holds the configuration checks that need the model.

pub mod block;
pub mod check;
pub mod classify;
pub mod codes;
pub mod compensation;
pub mod component;
pub mod controller;
pub mod current_model;
pub mod full_order;
pub mod instance;
pub mod integrator;
pub mod inverter;
pub mod lanes;
pub mod lin_state;
pub mod machine;
pub mod metrics;
pub mod profile;
pub mod real;
pub mod reduced_order;
pub mod sensors;
pub mod speed_mras;
pub mod start_sequence;
pub mod startup;
pub mod tr_correlation;
pub mod tr_id;
pub mod twin;
pub mod voltage_model;
pub mod warnings;

pub use instance::{Instance, Replay, TraceRow, run_instance};
pub use metrics::{Flag, Outcome, OutcomeClass, Reason, Stop, WindowMetrics};
pub use real::{Mask, Real, Vec2};
