//! A line over a study's map, as data: its points in the axes' values, its label and its colour —
//! what a refinement's edge, the linearisation pass and the stator-frequency lines hand the maps,
//! without knowing how a map is drawn.

use super::axes::AxisValue;
use super::results::{ColType, column};

/// A line over a map, in the axes' values (drawn between the cells it passes, interpolated between
/// the values of their centres), its label and its colour (8-bit RGB).
#[derive(Clone, Debug, PartialEq)]
pub struct MapLine {
    pub points: Vec<(f64, f64)>,
    pub label: String,
    pub rgb: (u8, u8, u8),
}

/// A further axis's value as a map case's key spells it (the results cell read back: booleans 0/1).
pub fn key_text(param: &str, v: &AxisValue) -> String {
    match v {
        AxisValue::Text(t) if column(param).ty == ColType::Bool => if t == "true" { "1" } else { "0" }.into(),
        other => other.to_string(),
    }
}
