//! Helpers shared by the test modules.

use mrasweep::params::{self, Config};

/// The configuration of a preset with `--set` style overrides, validated.
pub fn cfg(preset: &str, sets: &[&str]) -> Config {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    let mut v = params::load(Some(preset), None, &sets).unwrap_or_else(|e| panic!("{preset} {sets:?}: {e}"));
    assert_eq!(v.len(), 1, "single-instance preset expected");
    v.remove(0).1
}

/// Relative difference |a − b| / |b|.
pub fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}
