//! Variance-based global sensitivity analysis (Sobol' indices) of a study's metrics: Saltelli's
//! sampling design ([`design`]) and the first-order and total-effect estimators with bootstrap
//! confidence intervals ([`estimate`]). docs/method.md §9 states the method and its choices.

pub mod design;
pub mod estimate;

pub use design::{Matrix, Saltelli};
pub use estimate::{Indices, Options, sobol_indices};
