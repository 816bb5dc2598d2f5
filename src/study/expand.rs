//! A study file → a validated plan → per-instance configurations.
//!
//! Instance ids enumerate variant × grid axes (in file order, the last fastest) × Monte Carlo sample.
//! Overrides apply in order: preset, `base.set`, the variant's `set`, grid axes and Monte Carlo draws
//! on plain parameter paths, then the derived parameters (`u_offset_v`, `t_r_actual_s`, then
//! `tr_ratio`, which needs the actual T_r).

// `!(a < b)` on floats is meant: it also refuses NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use super::check::{
    check_metrics, check_name, check_plot, check_set_value, file_stem, finite, flatten_sets, folder_name, is_derived,
    not_managed, relative_refused,
};
use super::file::{Dist, McParam, NoiseFactor, Sampling, StudyFile};
use super::sample::{fnv1a_hex, lhs_permutation, mc_uniform, normal_cdf, normal_quantile};
use crate::io::{read_replay_csv, replay_clamp_note};
use crate::model::Replay;
use crate::params::fields::{NumField, num_field};
use crate::params::spec::{Kind, find};
use crate::params::{Config, ConfigError, ControlMode, load, toml_error_line, validate};
use crate::sensitivity::Saltelli;
use crate::sensitivity::design::{MAX_FACTORS, MAX_N};
use thiserror::Error;

/// A parameter a study may vary that is not a configuration field, declared once: its meaning,
/// unit, axis label, allowed range and whether a draw may be relative.
pub struct Derived {
    pub name: &'static str,
    pub meaning: &'static str,
    pub unit: &'static str,
    /// The axis label of figures, with the unit.
    pub label: &'static str,
    pub min: f64,
    pub max: f64,
    /// Why `relative = true` is refused on it (None: a factor on the variant's value is meaningful).
    pub not_relative: Option<&'static str>,
}

/// The derived parameters, in the order an instance applies them (`Plan::instance`): the offsets,
/// L_m, the actual T_r, then T̂_r0/T_r (which needs the actual T_r), then the load after the start.
pub const DERIVED: &[Derived] = &[
    Derived {
        name: "u_offset_v",
        meaning: "DC offset on both measured u_α and u_β (V)",
        unit: "V",
        label: "DC offset on u_α and u_β (V)",
        min: -100.0,
        max: 100.0,
        not_relative: Some(
            "u_offset_v sets both offsets to the drawn value and has no single base value; draw sensors.u_offset_alpha_v with relative = true instead",
        ),
    },
    Derived {
        name: "l_m_scale",
        meaning: "plant L_m × this, leakages kept (L_s, L_r move with L_m), as saturation does",
        unit: "1",
        label: "L_m scale (1)",
        min: 0.2,
        max: 5.0,
        not_relative: Some("l_m_scale is already a factor on the base L_m; draw it absolutely (relative = false)"),
    },
    Derived {
        name: "t_r_actual_s",
        meaning: "actual rotor time constant (s); sets machine.r_r_ohm = L_r/T_r",
        unit: "s",
        label: "actual T_r (s)",
        min: 1e-3,
        max: 100.0,
        not_relative: None,
    },
    Derived {
        name: "tr_ratio",
        meaning: "T̂_r0/T_r: the observer's initial rotor time constant over the actual one",
        unit: "1",
        label: "T_r mismatch T̂_r0/T_r (1)",
        min: 0.05,
        max: 20.0,
        not_relative: Some("tr_ratio is already a ratio to the actual T_r; draw it absolutely (relative = false)"),
    },
    Derived {
        name: "load_step_nm",
        meaning: "the torque of the first load change, scenario.load_changes[0].to (N·m): a load applied after the start, at the time the variant's first change gives",
        unit: "N·m",
        label: "load after the start (N·m)",
        min: -1e5,
        max: 1e5,
        not_relative: None,
    },
];

/// The derived parameter called `name`.
pub fn derived(name: &str) -> Option<&'static Derived> {
    DERIVED.iter().find(|d| d.name == name)
}

/// What a plan asks once it knows the study's size and before it validates every instance: whether
/// the study may run (`mrasweep run` checks its estimated time on the chosen engine, see
/// [`super::estimate::cost_check`]).
pub type Gate<'a> = &'a mut dyn FnMut(&Plan) -> Result<(), StudyError>;

#[derive(Debug, Error)]
pub enum StudyError {
    #[error("{file}: {message}")]
    Parse { file: String, message: String },
    #[error("{field} = {value}: {why}")]
    Field { field: String, value: String, why: String },
    #[error("{context}: {source}")]
    Config { context: String, source: ConfigError },
    #[error(
        "this run would take ≈ {estimate} on {engine} ({steps:.2e} instance-steps at {rate:.2e}/s, measured on {probes} of \
         its instances here), more than {limit}; pass --force to run it anyway (--dry-run prints the plan)"
    )]
    TooCostly { estimate: String, engine: String, steps: f64, rate: f64, probes: u64, limit: String },
    #[error("--backend: {0}")]
    Engine(String),
    #[error("cannot read {path}: {message}")]
    Io { path: String, message: String },
}

/// A refusal naming the field; the value is shown on one line (control characters escaped) and at
/// most 80 characters long.
pub(super) fn field(field: impl Into<String>, value: impl ToString, why: impl Into<String>) -> StudyError {
    let value: String = value
        .to_string()
        .chars()
        .flat_map(|c| if c.is_control() { c.escape_default().collect() } else { vec![c] })
        .collect();
    let value = if value.chars().count() > 80 { value.chars().take(77).chain("…".chars()).collect() } else { value };
    StudyError::Field { field: field.into(), value, why: why.into() }
}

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
    fn to_toml(&self) -> toml::Value {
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
}

/// A validated study, ready to expand.
#[derive(Clone, Debug)]
pub struct Plan {
    pub file: StudyFile,
    /// Each variant's configuration before axes and draws (one unnamed variant when none is given).
    pub variants: Vec<(String, Config)>,
    pub axes: Vec<ResolvedAxis>,
    /// Samples per grid cell: Monte Carlo samples, or a sensitivity design's points.
    pub mc_n: u32,
    /// The drawn parameters: `[monte_carlo]`'s or `[sensitivity]`'s.
    pub mc: Vec<McParam>,
    pub lhs: Vec<Vec<u32>>,
    /// The sensitivity design, when the study has `[sensitivity]`.
    pub sensitivity: Option<SensitivityPlan>,
    pub n_instances: u64,
    /// Identifies the resolved study (with the tool version): shards and resumes must match it.
    pub fingerprint: String,
    /// The replayed voltage sequences the instances name, each file read once: (file, T_s, rows).
    pub replays: Vec<(ReplayKey, Replay)>,
    /// Things the user should know before the run (printed by `mrasweep run`).
    pub notes: Vec<String>,
    /// The axes of categorical values (names, booleans, paths), in axis order.
    cat_axes: Vec<usize>,
    /// How many combinations of their values there are.
    cat_combos: usize,
    /// Per variant, per combination of categorical values: the configuration an instance starts from.
    templates: Vec<Config>,
    /// Per input (axes, then draws): the typed field a numeric, non-derived input sets.
    input_fields: Vec<Option<NumField>>,
}

/// At most this many combinations of categorical axis values (each is a configuration the plan builds).
const MAX_CATEGORICAL_COMBOS: usize = 1 << 16;

/// The configuration each variant × combination of categorical axis values starts from, built the way
/// the study file reads (a TOML tree, each value set as a leaf).
fn build_templates(
    variants: &[(String, Config)],
    axes: &[ResolvedAxis],
    cat_axes: &[usize],
    combos: usize,
) -> Result<Vec<Config>, StudyError> {
    let mut out = Vec::with_capacity(variants.len() * combos);
    for (vname, vcfg) in variants {
        for combo in 0..combos {
            let mut tree = toml::Value::try_from(vcfg).expect("serialisable");
            let mut rest = combo;
            let mut what = Vec::new();
            for &k in cat_axes.iter().rev() {
                let a = &axes[k];
                let v = &a.values[rest % a.values.len()];
                rest /= a.values.len();
                let leaf = match v {
                    AxisValue::Text(t) if matches!(find(&a.param).map(|s| s.kind), Some(Kind::Bool)) => {
                        toml::Value::Boolean(t == "true")
                    }
                    _ => v.to_toml(),
                };
                set_leaf(&mut tree, &a.param, leaf);
                what.push(format!("{} = {v}", a.param));
            }
            let cfg: Config = tree.try_into().map_err(|e: toml::de::Error| {
                field(
                    format!("variant {vname} with {}", what.join(", ")),
                    "…",
                    e.message().split_whitespace().collect::<Vec<_>>().join(" "),
                )
            })?;
            out.push(cfg);
        }
    }
    Ok(out)
}

/// A sensitivity study's design: Saltelli's over its parameters and, when the noise is a factor,
/// the noise realisation as the last factor.
#[derive(Clone, Debug)]
pub struct SensitivityPlan {
    pub design: Saltelli,
    /// The factors' names, in design order: the parameters' paths, then `noise_realisation`.
    pub factors: Vec<String>,
    pub noise_factor: bool,
}

/// The name of the noise-realisation factor in sensitivity results.
pub const NOISE_FACTOR: &str = "noise_realisation";

/// A replay sequence is read per file and sample time (rows are mapped to sample indices).
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub struct ReplayKey {
    pub path: String,
    pub t_s_bits: u64,
}

impl ReplayKey {
    pub fn of(cfg: &Config) -> Option<Self> {
        (cfg.controller.mode == ControlMode::Replay)
            .then(|| Self { path: cfg.controller.replay_csv.clone(), t_s_bits: cfg.sim.t_s_s.to_bits() })
    }
}

/// One expanded instance.
#[derive(Clone, Debug)]
pub struct InstanceSpec {
    pub id: u64,
    pub variant: String,
    /// (column name, value) of every varied input: axes, then Monte Carlo parameters.
    pub inputs: Vec<(String, AxisValue)>,
    pub cfg: Config,
}

fn check_param(path: &str, field_name: &str) -> Result<Option<Kind>, StudyError> {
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
                "unknown parameter path (see `mrasweep params`; derived: {})",
                DERIVED.iter().map(|d| d.name).collect::<Vec<_>>().join(", ")
            ),
        )),
    }
}

/// The allowed range of a numeric parameter (derived ones included) and whether it is an integer.
fn num_range(path: &str) -> Option<(f64, f64, bool, bool)> {
    if let Some(d) = derived(path) {
        return Some((d.min, d.max, false, false));
    }
    match find(path)?.kind {
        Kind::Num { min, max, min_open, integer } => Some((min, max, min_open, integer)),
        _ => None,
    }
}

fn in_range(x: f64, (lo, hi, lo_open, integer): (f64, f64, bool, bool)) -> bool {
    let below = if lo_open { x <= lo } else { x < lo };
    x.is_finite() && !below && x <= hi && !(integer && x.fract() != 0.0)
}

fn describe_range((lo, hi, lo_open, integer): (f64, f64, bool, bool)) -> String {
    format!("{}{lo}, {hi}]{}", if lo_open { "(" } else { "[" }, if integer { " integer" } else { "" })
}

/// Reads and validates a study file's text. `name` is used in messages (a path or "built-in default").
pub fn plan_from_str_gated(text: &str, name: &str, gate: Gate) -> Result<Plan, StudyError> {
    let file: StudyFile = toml::from_str(text)
        .map_err(|e| StudyError::Parse { file: name.into(), message: toml_error_line(text, &e) })?;
    plan_gated(file, gate)
}

pub fn plan_from_path_gated(path: &std::path::Path, gate: Gate) -> Result<Plan, StudyError> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| StudyError::Io { path: path.display().to_string(), message: e.to_string() })?;
    plan_from_str_gated(&text, &path.display().to_string(), gate)
}

/// A `set` table checked value by value: known paths, not set by the study itself, values of the
/// parameter's kind. Field names as the user wrote them: `variant[0].set."sim.t_end_s"`.
fn set_tree(
    sets: &std::collections::BTreeMap<String, toml::Value>,
    ctx: &str,
) -> Result<Vec<(String, toml::Value)>, StudyError> {
    let mut flat = flatten_sets(sets, ctx)?;
    for (k, v) in &mut flat {
        let key = format!("{ctx}.set.\"{k}\"");
        not_managed(&key, k)?;
        check_set_value(&key, k, v)?;
        // a whole float for an integer parameter (2.0 for 2) is that integer
        if let (Some((.., true)), toml::Value::Float(x)) = (num_range(k), &*v) {
            *v = toml::Value::Integer(*x as i64);
        }
    }
    Ok(flat)
}

fn apply_sets(cfg: &Config, sets: &[(String, toml::Value)], ctx: &str) -> Result<Config, StudyError> {
    let mut tree = toml::Value::try_from(cfg).expect("a Config always serialises");
    for (path, v) in sets {
        set_leaf(&mut tree, path, v.clone());
    }
    tree.try_into::<Config>().map_err(|e| field(ctx, "…", e.message().split_whitespace().collect::<Vec<_>>().join(" ")))
}

fn set_leaf(tree: &mut toml::Value, path: &str, v: toml::Value) {
    let mut node = tree;
    let parts: Vec<&str> = path.split('.').collect();
    for p in &parts[..parts.len() - 1] {
        node = node.get_mut(*p).expect("path checked against the catalogue");
    }
    if let Some(t) = node.as_table_mut() {
        t.insert(parts[parts.len() - 1].to_string(), v);
    }
}

/// One axis's values, each checked where it is read: finite, whole for integer parameters, in the
/// parameter's range; booleans for booleans, listed names for names, printable paths.
fn resolve_axis(i: usize, a: &super::file::Axis) -> Result<ResolvedAxis, StudyError> {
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
                return Err(field(key, x, format!("{} allows {}", a.param, describe_range(r))));
            }
        }
    }
    Ok(ResolvedAxis { param: a.param.clone(), values, categorical })
}

/// The probability interval a (truncated) normal draw inverts, on the side of the mean where it is
/// accurate: `(p_lo, p_hi, mirrored)`; mirrored draws negate z. `None` when the truncation holds no
/// probability mass in f64.
fn truncation(z_lo: f64, z_hi: f64) -> Option<(f64, f64, bool)> {
    // both bounds above the mean: invert the upper tail through Φ(−z), which keeps its digits
    let (p_lo, p_hi, mirrored) = if z_lo > 0.0 {
        (normal_cdf(-z_hi), normal_cdf(-z_lo), true)
    } else {
        (normal_cdf(z_lo), normal_cdf(z_hi), false)
    };
    (p_hi > p_lo && p_hi - p_lo > 1e-300).then_some((p_lo, p_hi, mirrored))
}

/// One Monte Carlo parameter's fields, each checked where it is read.
fn check_mc_param(
    section: &str,
    j: usize,
    p: &McParam,
    axes: &[ResolvedAxis],
    earlier: &[McParam],
) -> Result<(), StudyError> {
    let f = format!("{section}.param[{j}]");
    let kind = check_param(&p.param, &format!("{f}.param"))?;
    match kind {
        Some(Kind::Changes { .. }) => {
            return Err(field(
                format!("{f}.param"),
                &p.param,
                "is a list of changes and cannot be drawn: give each whole list in a [[variant]]'s set",
            ));
        }
        Some(Kind::Enum(_)) | Some(Kind::Bool) | Some(Kind::Path) => {
            return Err(field(
                format!("{f}.dist"),
                format!("{:?}", p.dist).to_lowercase(),
                format!(
                    "{} is not a number: a distribution needs a numeric parameter (use an axis with values)",
                    p.param
                ),
            ));
        }
        Some(Kind::Num { integer: true, .. }) => {
            return Err(field(
                format!("{f}.param"),
                &p.param,
                "is an integer and a distribution draws real numbers: give it an axis with values",
            ));
        }
        _ => {}
    }
    if axes.iter().any(|a| a.param == p.param) || earlier.iter().any(|q| q.param == p.param) {
        return Err(field(format!("{f}.param"), &p.param, "varied twice"));
    }
    if p.relative
        && let Some(why) = relative_refused(&p.param)
    {
        return Err(field(format!("{f}.relative"), "true", why));
    }
    for (k, x) in [("min", p.min), ("max", p.max), ("mean", p.mean), ("std", p.std)] {
        if let Some(x) = x {
            finite(&format!("{f}.{k}"), x)?;
        }
    }
    match p.dist {
        Dist::Uniform => {
            let (Some(lo), Some(hi)) = (p.min, p.max) else {
                return Err(field(&f, &p.param, "uniform needs min and max"));
            };
            if !(lo < hi) {
                return Err(field(format!("{f}.min"), lo, format!("empty or reversed range (max = {hi})")));
            }
        }
        Dist::Normal | Dist::Lognormal => {
            let (Some(m), Some(sd)) = (p.mean, p.std) else {
                return Err(field(&f, &p.param, "normal and lognormal need mean and std"));
            };
            if !(sd > 0.0) {
                return Err(field(format!("{f}.std"), sd, "the standard deviation must be > 0"));
            }
            if let (Some(lo), Some(hi)) = (p.min, p.max)
                && !(lo < hi)
            {
                return Err(field(format!("{f}.min"), lo, format!("empty or reversed truncation (max = {hi})")));
            }
            let log = p.dist == Dist::Lognormal;
            for (k, b) in [("min", p.min), ("max", p.max)] {
                if let Some(b) = b
                    && log
                    && b <= 0.0
                {
                    return Err(field(
                        format!("{f}.{k}"),
                        b,
                        "a lognormal draw is > 0: its truncation bounds must be > 0 (or left out)",
                    ));
                }
            }
            let z = |b: f64| ((if log { b.ln() } else { b }) - m) / sd;
            let (z_lo, z_hi) = (p.min.map_or(f64::NEG_INFINITY, z), p.max.map_or(f64::INFINITY, z));
            if truncation(z_lo, z_hi).is_none() {
                return Err(field(
                    format!("{f}.{}", if p.min.is_some() { "min" } else { "max" }),
                    p.min.or(p.max).unwrap_or(f64::NAN),
                    format!(
                        "the truncation lies {:.0} standard deviations from the mean and holds no probability mass in f64: move it or the mean",
                        z_lo.abs().min(z_hi.abs())
                    ),
                ));
            }
        }
    }
    Ok(())
}

/// The value of a checked distribution at probability `u` in (0, 1): its (truncated) quantile.
/// Monte Carlo draws and sensitivity designs both map their unit numbers through it.
pub fn quantile(p: &McParam, u: f64) -> f64 {
    let x = match p.dist {
        Dist::Uniform => p.min.unwrap() + u * (p.max.unwrap() - p.min.unwrap()),
        Dist::Normal | Dist::Lognormal => {
            let log = p.dist == Dist::Lognormal;
            let (m, sd) = (p.mean.unwrap(), p.std.unwrap());
            let z = |b: f64| ((if log { b.ln() } else { b }) - m) / sd;
            let (z_lo, z_hi) = (p.min.map_or(f64::NEG_INFINITY, z), p.max.map_or(f64::INFINITY, z));
            // truncation by inverting the CDF on [Φ(a), Φ(b)] (checked to hold mass at planning)
            let (p_lo, p_hi, mirrored) = truncation(z_lo, z_hi).expect("truncation checked in plan");
            let z = normal_quantile(p_lo + u * (p_hi - p_lo));
            let z = if mirrored { -z } else { z }.clamp(z_lo, z_hi);
            if log { (m + sd * z).exp() } else { m + sd * z }
        }
    };
    // the quantile's last digits must not carry a draw past its bounds
    x.clamp(p.min.unwrap_or(f64::NEG_INFINITY), p.max.unwrap_or(f64::INFINITY))
}

/// `[sensitivity]`'s fields, each checked where it is read; its design.
fn check_sensitivity(file: &StudyFile, axes: &[ResolvedAxis]) -> Result<Option<SensitivityPlan>, StudyError> {
    let Some(sa) = &file.sensitivity else { return Ok(None) };
    if file.monte_carlo.is_some() {
        return Err(field(
            "sensitivity",
            "[sensitivity] and [monte_carlo]",
            "a study has one sampling design: keep one of them",
        ));
    }
    if let Some(a) = axes.first() {
        return Err(field(
            "axis[0].param",
            &a.param,
            "a sensitivity study has no grid axes (indices are estimated per variant): give the cases as [[variant]]s",
        ));
    }
    if !(4..=MAX_N).contains(&sa.n) || !sa.n.is_power_of_two() {
        return Err(field("sensitivity.n", sa.n, format!("base samples are a power of two from 4 to {MAX_N}")));
    }
    let most = MAX_FACTORS as usize - (sa.noise == NoiseFactor::Factor) as usize;
    if sa.param.is_empty() || sa.param.len() > most {
        return Err(field(
            "sensitivity.param",
            format!("{} parameters", sa.param.len()),
            format!("a design needs 1 to {most} parameters"),
        ));
    }
    for (j, p) in sa.param.iter().enumerate() {
        check_mc_param("sensitivity", j, p, axes, &sa.param[..j])?;
    }
    let metrics = sa.metrics(&file.plot);
    check_metrics(if sa.metrics.is_some() { "sensitivity.metrics" } else { "plot.metrics" }, metrics)?;
    for (m, &c) in &sa.cap {
        let key = format!("sensitivity.cap.{m}");
        if !metrics.contains(m) {
            return Err(field(key, m, format!("is not an analysed metric ({})", metrics.join(", "))));
        }
        finite(&key, c)?;
    }
    if !(10..=100_000).contains(&sa.resamples) {
        return Err(field("sensitivity.resamples", sa.resamples, "needs 10 to 100000 bootstrap resamples"));
    }
    if !(sa.confidence > 0.0 && sa.confidence < 1.0) {
        return Err(field("sensitivity.confidence", sa.confidence, "a confidence level lies in (0, 1), e.g. 0.95"));
    }
    Ok(SensitivityPlan::of(file))
}

impl SensitivityPlan {
    /// The design a study's `[sensitivity]` describes (None without one); the fields are checked
    /// by [`plan`].
    pub fn of(file: &StudyFile) -> Option<Self> {
        let sa = file.sensitivity.as_ref()?;
        let noise_factor = sa.noise == NoiseFactor::Factor;
        let mut factors: Vec<String> = sa.param.iter().map(|p| p.param.clone()).collect();
        if noise_factor {
            factors.push(NOISE_FACTOR.into());
        }
        let design = Saltelli { n: sa.n, k: factors.len() as u32, seed: file.seed };
        Some(SensitivityPlan { design, factors, noise_factor })
    }
}

/// Validates the study and resolves its axes; asks `gate` (the cost check of
/// [`super::estimate::cost_check`], or nothing) once the study's size is known; validates every
/// instance it expands to. Nothing is created: every check a run could fail on later runs here.
pub fn plan_gated(file: StudyFile, gate: Gate) -> Result<Plan, StudyError> {
    plan_checked(file, gate, true)
}

/// A finished study's plan for its report: its variants, axes and draws, without validating every
/// instance again (the run did) nor reading replay files.
pub fn plan_unvalidated(file: StudyFile) -> Result<Plan, StudyError> {
    plan_checked(file, &mut |_| Ok(()), false)
}

fn plan_checked(file: StudyFile, gate: Gate, validate_instances: bool) -> Result<Plan, StudyError> {
    check_name("name", &file.name)?;
    let preset = file.base.preset.clone().unwrap_or_else(|| "paper".into());
    let base_list =
        load(Some(&preset), None, &[]).map_err(|e| StudyError::Config { context: "base.preset".into(), source: e })?;
    if base_list.len() != 1 {
        return Err(field(
            "base.preset",
            &preset,
            "a study's base must be a single-instance preset (paper, experiment, default)",
        ));
    }
    let base = apply_sets(&base_list[0].1, &set_tree(&file.base.set, "base")?, "base.set")?;
    let mut variants = Vec::new();
    let mut stems: Vec<(String, String)> = Vec::new();
    for (i, v) in file.variant.iter().enumerate() {
        let key = format!("variant[{i}].name");
        check_name(&key, &v.name)?;
        if variants.iter().any(|(n, _): &(String, Config)| n == &v.name) {
            return Err(field(key, &v.name, "names a variant twice"));
        }
        let stem = file_stem(&v.name);
        if let Some((other, _)) = stems.iter().find(|(_, s)| *s == stem) {
            return Err(field(
                key,
                &v.name,
                format!("and variant `{other}` have the same file name `{stem}` (only A-Z a-z 0-9 - . are kept)"),
            ));
        }
        stems.push((v.name.clone(), stem));
        let ctx = format!("variant[{i}]");
        let c = apply_sets(&base, &set_tree(&v.set, &ctx)?, &format!("{ctx}.set"))?;
        variants.push((v.name.clone(), c));
    }
    if variants.is_empty() {
        variants.push(("base".into(), base));
    }
    // a variant nothing varies is checked as such; otherwise its instances are (an axis may supply
    // what the variant lacks, e.g. the replay file)
    if file.axis.is_empty() && file.monte_carlo.is_none() {
        for (name, c) in &variants {
            let context = if file.variant.is_empty() { "base".into() } else { format!("variant {name}") };
            validate(c).map_err(|e| StudyError::Config { context, source: e })?;
        }
    }
    let mut axes: Vec<ResolvedAxis> = Vec::new();
    for (i, a) in file.axis.iter().enumerate() {
        if axes.iter().any(|x| x.param == a.param) {
            return Err(field(format!("axis[{i}].param"), &a.param, "varies a parameter twice"));
        }
        axes.push(resolve_axis(i, a)?);
    }
    let (mc_n, mc) = match &file.monte_carlo {
        None => (1, Vec::new()),
        Some(m) => {
            if m.n == 0 || m.n > 10_000_000 {
                return Err(field("monte_carlo.n", m.n, "needs 1 to 10000000 samples"));
            }
            for (j, p) in m.param.iter().enumerate() {
                check_mc_param("monte_carlo", j, p, &axes, &m.param[..j])?;
            }
            (m.n, m.param.clone())
        }
    };
    let sensitivity = check_sensitivity(&file, &axes)?;
    let (mc_n, mc) = match (&sensitivity, &file.sensitivity) {
        (Some(sp), Some(sa)) => (sp.design.points() as u32, sa.param.clone()),
        _ => (mc_n, mc),
    };
    let names = |cat: bool| axes.iter().filter(|a| a.categorical == cat).map(|a| a.param.clone()).collect::<Vec<_>>();
    check_plot(&file.plot, &names(false), &names(true), &mc.iter().map(|p| p.param.clone()).collect::<Vec<_>>())?;
    // the instance count, without overflow: variants × grid × samples
    let n_instances = axes
        .iter()
        .try_fold(variants.len() as u64, |n, a| n.checked_mul(a.values.len() as u64))
        .and_then(|n| n.checked_mul(mc_n as u64));
    let Some(n_instances) = n_instances else {
        return Err(field(
            "study",
            "variants × axis lengths × monte_carlo.n",
            "more than 2^64 instances: shrink the axes or the samples",
        ));
    };
    if n_instances > u32::MAX as u64 {
        return Err(field(
            "study",
            n_instances,
            "more than 2^32 instances (instance ids key the noise as 32-bit words): shrink the axes or the samples",
        ));
    }
    let lhs = match &file.monte_carlo {
        Some(m) if m.sampling == Sampling::Lhs => {
            (0..mc.len() as u32).map(|j| lhs_permutation(file.seed, j, mc_n)).collect()
        }
        _ => Vec::new(),
    };
    let cat_axes: Vec<usize> =
        (0..axes.len()).filter(|&k| axes[k].values.iter().any(|v| matches!(v, AxisValue::Text(_)))).collect();
    let cat_combos = cat_axes
        .iter()
        .try_fold(1usize, |n, &k| n.checked_mul(axes[k].values.len()))
        .filter(|&n| n.saturating_mul(variants.len()) <= MAX_CATEGORICAL_COMBOS);
    let Some(cat_combos) = cat_combos else {
        return Err(field(
            "study",
            "variants × categorical axis lengths",
            format!("more than {MAX_CATEGORICAL_COMBOS} combinations of variants and categorical values"),
        ));
    };
    let templates = build_templates(&variants, &axes, &cat_axes, cat_combos)?;
    let input_fields = axes
        .iter()
        .map(|a| &a.param)
        .chain(mc.iter().map(|p| &p.param))
        .map(|p| if is_derived(p) { None } else { num_field(p) })
        .collect();
    let canonical = serde_json::to_string(&file).expect("serialisable");
    let fingerprint = fnv1a_hex(format!("{}\n{canonical}", env!("CARGO_PKG_VERSION")).as_bytes());
    let mut plan = Plan {
        file,
        variants,
        axes,
        mc_n,
        mc,
        lhs,
        sensitivity,
        n_instances,
        fingerprint,
        replays: Vec::new(),
        notes: Vec::new(),
        cat_axes,
        cat_combos,
        templates,
        input_fields,
    };
    gate(&plan)?;
    if !validate_instances {
        return Ok(plan);
    }
    let replay_keys = plan.validate_all()?;
    plan.read_replays(replay_keys)?;
    plan.notes.extend(plan.load_at_start_notes());
    if folder_name(&plan.file.name) != plan.file.name {
        plan.notes.push(format!(
            "the study's name `{}` is written `{}` in folder names",
            plan.file.name,
            folder_name(&plan.file.name)
        ));
    }
    Ok(plan)
}

impl Plan {
    /// One note per variant that applies an active load from t = 0 (`scenario.load_initial_nm`, set or
    /// varied): its start is a start under load, which a drive meets only with a holding brake and
    /// premagnetisation.
    fn load_at_start_notes(&self) -> Vec<String> {
        let varied = self.axes.iter().any(|a| a.param == "scenario.load_initial_nm")
            || self.mc.iter().any(|p| p.param == "scenario.load_initial_nm");
        self.variants
            .iter()
            .filter(|(_, c)| varied || c.scenario.load_initial_nm != 0.0)
            .map(|(name, c)| {
                let how = if crate::model::start_sequence::start_plan(c).is_some() {
                    if c.controller.brake {
                        "premagnetised with the holding brake on, the load pulls from its release"
                    } else {
                        "premagnetised without a brake: the load turns the rotor while it premagnetises"
                    }
                } else {
                    "an immediate start: the load pulls at standstill before any flux exists"
                };
                format!("variant `{name}` starts under load (scenario.load_initial_nm from t = 0; {how})")
            })
            .collect()
    }

    /// Column names of the varied inputs, in results order. A relative draw is a factor on the
    /// variant's value, and its column says so: `machine.r_s_ohm_factor`.
    pub fn input_columns(&self) -> Vec<String> {
        self.axes
            .iter()
            .map(|a| a.param.clone())
            .chain(self.mc.iter().map(|p| if p.relative { format!("{}_factor", p.param) } else { p.param.clone() }))
            .collect()
    }

    /// The Monte Carlo draw of parameter `j` for sample `s` of instance `id` (before `relative`);
    /// always within the parameter's `[min, max]` when given.
    fn draw(&self, id: u64, s: u32, j: usize) -> f64 {
        let u = match &self.sensitivity {
            Some(sp) => sp.design.unit(s as u64, j as u32),
            None => {
                let u = mc_uniform(self.file.seed, id, j as u32);
                if self.lhs.is_empty() { u } else { (self.lhs[j][s as usize] as f64 + u) / self.mc_n as f64 }
            }
        };
        quantile(&self.mc[j], u)
    }

    /// The name of the section the drawn parameters come from.
    fn draw_section(&self) -> &'static str {
        if self.sensitivity.is_some() { "sensitivity" } else { "monte_carlo" }
    }

    /// The field a varied input came from, as the user wrote it.
    fn input_field(&self, n: usize) -> String {
        if n < self.axes.len() {
            format!("axis[{n}] ({})", self.axes[n].param)
        } else {
            format!("{}.param[{}] ({})", self.draw_section(), n - self.axes.len(), self.mc[n - self.axes.len()].param)
        }
    }

    /// Which variant, which value of each axis and which sample instance `id` is.
    fn decompose(&self, id: u64) -> (usize, Vec<usize>, u32) {
        let mut rest = id;
        let s = (rest % self.mc_n as u64) as u32;
        rest /= self.mc_n as u64;
        let mut picks = vec![0usize; self.axes.len()];
        for (k, a) in self.axes.iter().enumerate().rev() {
            picks[k] = (rest % a.values.len() as u64) as usize;
            rest /= a.values.len() as u64;
        }
        (rest as usize, picks, s)
    }

    /// (column, value) of every varied input: the axes' picked values, then the draws.
    fn inputs_of(&self, id: u64, picks: &[usize], s: u32) -> Vec<(String, AxisValue)> {
        let mut inputs: Vec<(String, AxisValue)> =
            self.axes.iter().zip(picks).map(|(a, &p)| (a.param.clone(), a.values[p].clone())).collect();
        for j in 0..self.mc.len() {
            inputs.push((self.mc[j].param.clone(), AxisValue::Num(self.draw(id, s, j))));
        }
        inputs
    }

    /// The template an instance starts from: its variant with its categorical axes' values set.
    fn template_index(&self, variant: usize, picks: &[usize]) -> usize {
        let combo = self.cat_axes.iter().fold(0, |c, &k| c * self.axes[k].values.len() + picks[k]);
        variant * self.cat_combos + combo
    }

    /// The instance with this id (0 ≤ id < n_instances): a copy of its template (variant and
    /// categorical values, built once by the plan), each numeric input set through its typed field,
    /// then the derived parameters. The same configuration as [`Plan::instance_via_toml`], without a
    /// TOML tree per instance.
    pub fn instance(&self, id: u64) -> Result<InstanceSpec, StudyError> {
        let (v, picks, s) = self.decompose(id);
        let (vname, vcfg) = &self.variants[v];
        let inputs = self.inputs_of(id, &picks, s);
        let mut cfg = self.templates[self.template_index(v, &picks)].clone();
        let mut derived: Vec<(String, f64)> = Vec::new();
        for (n, (name, v)) in inputs.iter().enumerate() {
            let relative = n >= self.axes.len() && self.mc[n - self.axes.len()].relative;
            if is_derived(name) {
                derived.push((name.clone(), v.as_f64().unwrap()));
                continue;
            }
            let AxisValue::Num(x) = *v else { continue }; // a categorical value: in the template
            let f = self.input_fields[n].expect("a numeric input names a numeric field (checked by the plan)");
            let r = num_range(name);
            let applied = if relative { x * (f.get)(vcfg) } else { x };
            if let Some(r) = r
                && !in_range(applied, r)
            {
                let value = if relative { format!("{x} × base {} = {applied}", (f.get)(vcfg)) } else { x.to_string() };
                return Err(field(
                    self.input_field(n),
                    value,
                    format!(
                        "instance {id}'s draw lies outside {name}'s allowed {}: bound the distribution (min/max)",
                        describe_range(r)
                    ),
                ));
            }
            (f.set)(&mut cfg, applied);
        }
        self.check_derived(id, &inputs, &derived)?;
        self.apply_derived(&mut cfg, vcfg, &inputs, &derived)?;
        self.finish(id, s, vname, inputs, cfg)
    }

    /// The instance with this id built as a TOML tree (the variant's, every input set as a leaf, read
    /// back), as the study file reads: the reference [`Plan::instance`] is tested against.
    #[doc(hidden)]
    pub fn instance_via_toml(&self, id: u64) -> Result<InstanceSpec, StudyError> {
        let (v, picks, s) = self.decompose(id);
        let (vname, vcfg) = &self.variants[v];
        let inputs = self.inputs_of(id, &picks, s);
        // plain paths first, derived ones after (in a fixed order)
        let mut tree = toml::Value::try_from(vcfg).expect("serialisable");
        let base_value = |path: &str| -> f64 {
            path.split('.')
                .try_fold(&tree, |v, k| v.get(k))
                .and_then(|v| v.as_float().or(v.as_integer().map(|i| i as f64)))
                .unwrap_or(f64::NAN)
        };
        let mut plain: Vec<(String, toml::Value)> = Vec::new();
        let mut derived: Vec<(String, f64)> = Vec::new();
        for (n, (name, v)) in inputs.iter().enumerate() {
            let relative = n >= self.axes.len() && self.mc[n - self.axes.len()].relative;
            if is_derived(name) {
                derived.push((name.clone(), v.as_f64().unwrap()));
                continue;
            }
            let v = match (v, relative) {
                (AxisValue::Num(x), true) => {
                    let applied = x * base_value(name);
                    if let Some(r) = num_range(name)
                        && !in_range(applied, r)
                    {
                        return Err(field(
                            self.input_field(n),
                            format!("{x} × base {} = {applied}", base_value(name)),
                            format!(
                                "instance {id}'s draw lies outside {name}'s allowed {}: bound the distribution (min/max)",
                                describe_range(r)
                            ),
                        ));
                    }
                    toml::Value::Float(applied)
                }
                (AxisValue::Num(x), false) => {
                    if let Some(r) = num_range(name)
                        && !in_range(*x, r)
                    {
                        return Err(field(
                            self.input_field(n),
                            x,
                            format!(
                                "instance {id}'s draw lies outside {name}'s allowed {}: bound the distribution (min/max)",
                                describe_range(r)
                            ),
                        ));
                    }
                    if num_range(name).is_some_and(|r| r.3) {
                        toml::Value::Integer(*x as i64) // whole (checked above)
                    } else {
                        toml::Value::Float(*x)
                    }
                }
                (AxisValue::Text(t), _) if matches!(find(name).map(|s| s.kind), Some(Kind::Bool)) => {
                    toml::Value::Boolean(t == "true")
                }
                _ => v.to_toml(),
            };
            plain.push((name.clone(), v));
        }
        self.check_derived(id, &inputs, &derived)?;
        for (path, v) in plain {
            set_leaf(&mut tree, &path, v);
        }
        let mut cfg: Config = tree.try_into().map_err(|e: toml::de::Error| {
            field(format!("instance {id}"), "…", e.message().split_whitespace().collect::<Vec<_>>().join(" "))
        })?;
        self.apply_derived(&mut cfg, vcfg, &inputs, &derived)?;
        self.finish(id, s, vname, inputs, cfg)
    }

    /// Each derived input within its range (a relative draw is checked where it applies).
    fn check_derived(
        &self,
        id: u64,
        inputs: &[(String, AxisValue)],
        derived: &[(String, f64)],
    ) -> Result<(), StudyError> {
        for (n, (name, x)) in derived.iter().enumerate() {
            let r = num_range(name).expect("derived parameters are ranged");
            let rel = self.mc.iter().find(|p| &p.param == name).is_some_and(|p| p.relative);
            if !rel && !in_range(*x, r) {
                let at = inputs.iter().position(|i| &i.0 == name).unwrap_or(n);
                return Err(field(
                    self.input_field(at),
                    x,
                    format!(
                        "instance {id}'s draw lies outside {name}'s allowed {}: bound the distribution (min/max)",
                        describe_range(r)
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Sets the derived parameters, in [`DERIVED`]'s order.
    fn apply_derived(
        &self,
        cfg: &mut Config,
        vcfg: &Config,
        inputs: &[(String, AxisValue)],
        derived: &[(String, f64)],
    ) -> Result<(), StudyError> {
        let rel_of = |name: &str| self.mc.iter().find(|p| p.param == name).is_some_and(|p| p.relative);
        for name in DERIVED.iter().map(|d| d.name) {
            if let Some((_, x)) = derived.iter().find(|d| d.0 == name) {
                let x = *x;
                match name {
                    "u_offset_v" => {
                        cfg.sensors.u_offset_alpha_v = x;
                        cfg.sensors.u_offset_beta_v = x;
                    }
                    "l_m_scale" => {
                        let m = &mut cfg.machine;
                        let (l_ls, l_lr) = (m.l_s_h - m.l_m_h, m.l_r_h - m.l_m_h);
                        m.l_m_h *= x;
                        m.l_s_h = l_ls + m.l_m_h;
                        m.l_r_h = l_lr + m.l_m_h;
                        // R_r is kept: the actual T_r = L_r/R_r moves with L_r
                    }
                    "t_r_actual_s" => {
                        // relative: a factor on the variant's actual T_r, whatever else this instance varies
                        let t_r = if rel_of(name) { x * vcfg.machine.t_r_s() } else { x };
                        cfg.machine.r_r_ohm = cfg.machine.l_r_h / t_r;
                    }
                    "tr_ratio" => cfg.nominal.t_r_hat0_s = x * cfg.machine.t_r_s(),
                    "load_step_nm" => {
                        let base = vcfg.scenario.load_changes.first().map(|c| c.to);
                        match (cfg.scenario.load_changes.first_mut(), base) {
                            (Some(c), Some(b)) => c.to = if rel_of(name) { x * b } else { x },
                            _ => {
                                let at = inputs.iter().position(|i| i.0 == name).unwrap_or(0);
                                return Err(field(
                                    self.input_field(at),
                                    x,
                                    "load_step_nm sets the first load change's torque, and this variant has no \
                                     scenario.load_changes: give one (its t_s and ramp_s) in the base or the variant",
                                ));
                            }
                        }
                    }
                    other => unreachable!("the derived parameter {other} has no definition here"),
                }
            }
        }
        Ok(())
    }

    /// The noise keys, and the spec.
    fn finish(
        &self,
        id: u64,
        s: u32,
        vname: &str,
        inputs: Vec<(String, AxisValue)>,
        mut cfg: Config,
    ) -> Result<InstanceSpec, StudyError> {
        cfg.sim.seed = self.file.seed;
        // the noise stream's key: the instance, or in a sensitivity design the realisation its row
        // of A or B names (one shared realisation when the noise is common)
        cfg.sim.instance_id = match &self.sensitivity {
            None => id as u32,
            Some(sp) if sp.noise_factor => sp.design.realisation(s as u64, sp.design.k - 1),
            Some(_) => 0,
        };
        Ok(InstanceSpec { id, variant: vname.to_string(), inputs, cfg })
    }

    /// Expands and validates every instance (in parallel); the first bad one is reported. Returns
    /// the replay sequences the instances name.
    fn validate_all(&self) -> Result<Vec<ReplayKey>, StudyError> {
        use rayon::prelude::*;
        let check = |id: u64| -> Result<Option<ReplayKey>, StudyError> {
            let inst = self.instance(id)?;
            validate(&inst.cfg).map_err(|e| {
                let inputs: Vec<String> =
                    self.input_columns().iter().zip(&inst.inputs).map(|(n, (_, v))| format!("{n} = {v}")).collect();
                let inputs = if inputs.is_empty() { String::new() } else { format!(", {}", inputs.join(", ")) };
                StudyError::Config { context: format!("instance {id} (variant {}{inputs})", inst.variant), source: e }
            })?;
            Ok(ReplayKey::of(&inst.cfg))
        };
        let keys = (0..self.n_instances)
            .into_par_iter()
            .map(|id| check(id).map(|k| k.into_iter().collect::<std::collections::BTreeSet<_>>()))
            .try_reduce(std::collections::BTreeSet::new, |mut a, b| {
                a.extend(b);
                Ok(a)
            });
        match keys {
            Ok(k) => Ok(k.into_iter().collect()),
            // the same message on every run: the lowest bad id's
            Err(_) => Err((0..self.n_instances)
                .into_par_iter()
                .find_first(|&id| check(id).is_err())
                .and_then(|id| check(id).err())
                .expect("an instance failed")),
        }
    }

    /// Reads each replay file the study names once, before anything runs.
    fn read_replays(&mut self, keys: Vec<ReplayKey>) -> Result<(), StudyError> {
        for key in keys {
            let t_s = f64::from_bits(key.t_s_bits);
            let rows = read_replay_csv(std::path::Path::new(&key.path), t_s)
                .map_err(|m| field("controller.replay_csv", &key.path, m))?;
            let u_dc = self
                .variants
                .iter()
                .map(|v| &v.1)
                .find(|c| ReplayKey::of(c).as_ref() == Some(&key))
                .map_or(self.variants[0].1.inverter.u_dc_v, |c| c.inverter.u_dc_v);
            if let Some(note) = replay_clamp_note(&key.path, &rows, u_dc) {
                self.notes.push(note);
            }
            self.replays.push((key, rows));
        }
        Ok(())
    }

    /// The replay sequence an instance's configuration names (empty when it does not replay).
    pub fn replay_for(&self, cfg: &Config) -> &Replay {
        static EMPTY: Replay = Vec::new();
        match ReplayKey::of(cfg) {
            Some(k) => self.replays.iter().find(|(key, _)| *key == k).map_or(&EMPTY, |(_, r)| r),
            None => &EMPTY,
        }
    }
}
