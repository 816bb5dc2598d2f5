//! A study's axes: the values each takes, checked where they are read, and the ranges of the
//! parameters an axis or a draw may vary.

// `!(a < b)` on floats is meant: it also refuses NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use super::check::{check_set_value, finite, not_managed};
use super::derived::{DERIVED, derived, is_derived};
use super::error::{StudyError, field};
use crate::params::spec::{Kind, SPECS, find};

/// A value an axis takes.
#[derive(Clone, Debug, PartialEq)]
pub enum AxisValue {
    Num(f64),
    Text(String),
}

impl AxisValue {
    pub fn as_f64(&self) -> Option<f64> {
        match self {
            AxisValue::Num(x) => Some(*x),
            AxisValue::Text(_) => None,
        }
    }
    pub(super) fn to_toml(&self) -> toml::Value {
        match self {
            AxisValue::Num(x) => toml::Value::Float(*x),
            AxisValue::Text(s) => toml::Value::String(s.clone()),
        }
    }
}

impl std::fmt::Display for AxisValue {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            AxisValue::Num(x) => write!(f, "{x}"),
            AxisValue::Text(s) => write!(f, "{s}"),
        }
    }
}

#[derive(Clone, Debug)]
pub struct ResolvedAxis {
    pub param: String,
    pub values: Vec<AxisValue>,
    pub categorical: bool,
    /// A logspace axis: refinement between its values is geometric.
    pub log: bool,
}

/// One axis's values, each checked where it is read: finite, whole for integer parameters, in the
/// parameter's range; booleans for booleans, listed names for names, printable paths.
pub(super) fn resolve_axis(i: usize, a: &super::file::Axis) -> Result<ResolvedAxis, StudyError> {
    let f = format!("axis[{i}]");
    let kind = check_param(&a.param, &format!("{f}.param"))?;
    if let Some(Kind::Changes { .. }) = kind {
        return Err(field(
            format!("{f}.param"),
            &a.param,
            "is a list of changes and cannot be an axis: give each whole list in a [[variant]]'s set",
        ));
    }
    let given = [a.values.is_some(), a.linspace.is_some(), a.logspace.is_some()].iter().filter(|x| **x).count();
    if given != 1 {
        return Err(field(&f, &a.param, "give exactly one of values, linspace, logspace"));
    }
    let categorical = matches!(kind, Some(Kind::Enum(_)) | Some(Kind::Bool) | Some(Kind::Path));
    let range = num_range(&a.param);
    let values: Vec<AxisValue> = if let Some(vs) = &a.values {
        if vs.is_empty() {
            return Err(field(format!("{f}.values"), "[]", "empty list"));
        }
        let mut out = Vec::with_capacity(vs.len());
        for (j, v) in vs.iter().enumerate() {
            let key = format!("{f}.values[{j}]");
            out.push(match (kind, v) {
                (Some(Kind::Bool), toml::Value::Boolean(b)) => AxisValue::Text(b.to_string()),
                (Some(Kind::Bool), other) => return Err(field(key, other, "expected true or false")),
                (Some(Kind::Enum(names)), toml::Value::String(s)) if names.contains(&s.as_str()) => {
                    AxisValue::Text(s.clone())
                }
                (Some(Kind::Enum(names)), other) => {
                    return Err(field(key, other, format!("not one of {}", names.join(", "))));
                }
                (Some(Kind::Path), toml::Value::String(s)) => {
                    check_set_value(&key, &a.param, v)?;
                    AxisValue::Text(s.clone())
                }
                (Some(Kind::Path), other) => return Err(field(key, other, "expected a file path (a string)")),
                (_, toml::Value::Float(x)) => AxisValue::Num(finite(&key, *x)?),
                (_, toml::Value::Integer(x)) => AxisValue::Num(*x as f64),
                (_, other) => return Err(field(key, other, "expected a number")),
            });
        }
        let mut seen: Vec<&AxisValue> = Vec::new();
        for (j, v) in out.iter().enumerate() {
            if seen.contains(&v) {
                return Err(field(format!("{f}.values[{j}]"), v, "repeats a value of this axis"));
            }
            seen.push(v);
        }
        out
    } else {
        if categorical {
            return Err(field(&f, &a.param, "linspace/logspace on a categorical parameter; list its values"));
        }
        let (from, to, n, log) =
            a.linspace.map(|(a, b, n)| (a, b, n, false)).or(a.logspace.map(|(a, b, n)| (a, b, n, true))).unwrap();
        let which = if log { "logspace" } else { "linspace" };
        let key = format!("{f}.{which}");
        finite(&format!("{key}[0]"), from)?;
        finite(&format!("{key}[1]"), to)?;
        if !(2..=100_000).contains(&n) {
            return Err(field(format!("{key}[2]"), n, "needs 2 to 100000 points"));
        }
        if !(from < to) {
            return Err(field(key, format!("[{from}, {to}, {n}]"), "empty or reversed range (from must be below to)"));
        }
        if log && from <= 0.0 {
            return Err(field(format!("{key}[0]"), from, "logspace needs from > 0"));
        }
        (0..n)
            .map(|j| {
                let f = j as f64 / (n - 1) as f64;
                AxisValue::Num(if log { (from.ln() + f * (to.ln() - from.ln())).exp() } else { from + f * (to - from) })
            })
            .collect()
    };
    if let Some(r) = range {
        for (j, v) in values.iter().enumerate() {
            if let Some(x) = v.as_f64()
                && !in_range(x, r)
            {
                let key = if a.values.is_some() { format!("{f}.values[{j}]") } else { format!("{f} point {j}") };
                return Err(field(key, x, format!("{} allows {}", a.param, describe_range(&a.param, r))));
            }
        }
    }
    Ok(ResolvedAxis { param: a.param.clone(), values, categorical, log: a.logspace.is_some() })
}

/// The kind of the parameter an axis or draw names (None for a derived one), or why it cannot be varied.
pub(super) fn check_param(path: &str, field_name: &str) -> Result<Option<Kind>, StudyError> {
    if is_derived(path) {
        return Ok(None);
    }
    not_managed(field_name, path)?;
    match find(path) {
        Some(s) => Ok(Some(s.kind)),
        None => Err(field(
            field_name,
            path,
            format!(
                "unknown parameter path{} (see `mrasweep params`; derived: {})",
                crate::suggest::did_you_mean(path, SPECS.iter().map(|s| s.path).chain(DERIVED.iter().map(|d| d.name))),
                DERIVED.iter().map(|d| d.name).collect::<Vec<_>>().join(", ")
            ),
        )),
    }
}

/// The allowed range of a numeric parameter (derived ones included) and whether it is an integer.
pub(super) fn num_range(path: &str) -> Option<(f64, f64, bool, bool)> {
    if let Some(d) = derived(path) {
        return Some((d.min, d.max, false, false));
    }
    match find(path)?.kind {
        Kind::Num { min, max, min_open, integer } => Some((min, max, min_open, integer)),
        _ => None,
    }
}

pub(super) fn in_range(x: f64, (lo, hi, lo_open, integer): (f64, f64, bool, bool)) -> bool {
    let below = if lo_open { x <= lo } else { x < lo };
    x.is_finite() && !below && x <= hi && !(integer && x.fract() != 0.0)
}

/// A parameter's allowed range in words, with its unit: "(0, 100000] rad/s", "whole numbers in [1, 32]".
pub(super) fn describe_range(path: &str, (lo, hi, lo_open, integer): (f64, f64, bool, bool)) -> String {
    let unit = derived(path).map(|d| d.unit).or_else(|| find(path).map(|s| s.unit)).unwrap_or("");
    crate::params::spec::range_words(lo, hi, lo_open, integer, unit)
}
