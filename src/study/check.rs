//! The checks a study's own fields get before anything is planned, run or created: names, numbers,
//! override values and `[plot]`. Each refusal names the field the user wrote, its value and what is
//! allowed ([`StudyError::Field`]).

use super::error::{StudyError, field};
use super::file::Plot;
use crate::params::spec::{Kind, find};
use crate::params::validate::MAX_WINDOWS;

/// Longest study or variant name: it becomes part of folder and figure file names.
pub const MAX_NAME_LEN: usize = 64;

/// Parameters the study mechanism sets itself, with why a study may not set them.
pub const STUDY_MANAGED: &[(&str, &str)] = &[
    (
        "sim.seed",
        "a study sets it: every instance gets the study's top-level `seed` (vary that, one study per seed, or draw the noise through it)",
    ),
    (
        "sim.instance_id",
        "a study sets it: each instance's id keys its noise stream and Monte Carlo draws (ids run 0..instances)",
    ),
];

/// Refuses a parameter the study mechanism sets.
pub fn not_managed(field_name: &str, path: &str) -> Result<(), StudyError> {
    match STUDY_MANAGED.iter().find(|m| m.0 == path) {
        Some((_, why)) => Err(field(field_name, path, *why)),
        None => Ok(()),
    }
}

/// A name that becomes a folder, a file-name part, a CSV cell and a Markdown table cell: non-empty,
/// printable, at most [`MAX_NAME_LEN`] characters, without `, " / \ |`.
pub fn check_name(field_name: &str, name: &str) -> Result<(), StudyError> {
    let show = format!("{name:?}");
    if name.trim().is_empty() {
        return Err(field(field_name, show, "a name must be non-empty"));
    }
    if name.chars().any(char::is_control) {
        return Err(field(field_name, show, "a name must be printable (no newlines, tabs or control characters)"));
    }
    if name.chars().count() > MAX_NAME_LEN {
        return Err(field(
            field_name,
            format!("\"{}…\" ({} characters)", name.chars().take(20).collect::<String>(), name.chars().count()),
            format!("a name has at most {MAX_NAME_LEN} characters"),
        ));
    }
    if name.contains([',', '"', '/', '\\', '|']) {
        return Err(field(field_name, show, "a name may not contain , \" / \\ or |"));
    }
    Ok(())
}

/// The file-name form of a name: ASCII letters, digits, `-` and `.` kept, everything else `_`.
pub fn file_stem(s: &str) -> String {
    s.chars().map(|c| if c.is_ascii_alphanumeric() || c == '-' || c == '.' { c } else { '_' }).collect()
}

/// The folder name a study's default output folder starts with: its [`file_stem`], never starting
/// with a dot, so that `runs/<folder_name>-<time>` stays inside `runs/` whatever the name holds.
pub fn folder_name(name: &str) -> String {
    let stem = file_stem(name);
    match stem.strip_prefix('.') {
        Some(rest) => format!("_{rest}"),
        None => stem,
    }
}

/// A number read from the study file: refused unless finite.
pub fn finite(field_name: &str, x: f64) -> Result<f64, StudyError> {
    if x.is_finite() { Ok(x) } else { Err(field(field_name, x, "must be a finite number")) }
}

/// A string value from the study file (a file path on an axis or in a `set`): printable.
fn printable(field_name: &str, s: &str) -> Result<(), StudyError> {
    if s.chars().any(char::is_control) {
        return Err(field(field_name, format!("{s:?}"), "must be printable (no newlines, tabs or control characters)"));
    }
    Ok(())
}

/// Every float anywhere in `v` is finite and every string printable (lists of changes included).
fn check_tree(field_name: &str, v: &toml::Value) -> Result<(), StudyError> {
    match v {
        toml::Value::Float(x) => finite(field_name, *x).map(|_| ()),
        toml::Value::String(s) => printable(field_name, s),
        toml::Value::Array(a) => {
            a.iter().enumerate().try_for_each(|(i, x)| check_tree(&format!("{field_name}[{i}]"), x))
        }
        toml::Value::Table(t) => t.iter().try_for_each(|(k, x)| check_tree(&format!("{field_name}.{k}"), x)),
        _ => Ok(()),
    }
}

/// One override value against its parameter's kind: numbers finite, in range and whole where the
/// parameter is an integer; booleans `true`/`false`; names from the list; lists of changes as lists.
pub fn check_set_value(field_name: &str, path: &str, v: &toml::Value) -> Result<(), StudyError> {
    let spec = find(path).expect("path checked against the catalogue");
    check_tree(field_name, v)?;
    match spec.kind {
        Kind::Num { min, max, min_open, integer } => {
            let x = match v {
                toml::Value::Float(x) => *x,
                toml::Value::Integer(i) => *i as f64,
                other => {
                    return Err(field(field_name, other, format!("expected a number in {}", spec.allowed())));
                }
            };
            let below = if min_open { x <= min } else { x < min };
            if below || x > max {
                return Err(field(field_name, x, format!("{path} allows {}", spec.allowed())));
            }
            if integer && x.fract() != 0.0 {
                return Err(field(field_name, x, format!("must be a whole number ({path} allows {})", spec.allowed())));
            }
        }
        Kind::Bool => {
            if !v.is_bool() {
                return Err(field(field_name, v, "expected true or false"));
            }
        }
        Kind::Enum(names) => match v {
            toml::Value::String(s) if names.contains(&s.as_str()) => {}
            other => return Err(field(field_name, other, format!("expected one of {}", names.join(", ")))),
        },
        Kind::Path => {
            if !v.is_str() {
                return Err(field(field_name, v, "expected a file path (a string)"));
            }
        }
        Kind::Changes { .. } => {
            if !v.is_array() {
                return Err(field(field_name, v, format!("expected a {}", spec.kind.describe())));
            }
        }
    }
    Ok(())
}

/// The overrides of a `set` table as (path, value): quoted dotted keys as written, and unquoted
/// ones (`set = { sim.t_end_s = 0.2 }`, which TOML reads as nested tables) joined back into paths.
pub fn flatten_sets(
    sets: &std::collections::BTreeMap<String, toml::Value>,
    ctx: &str,
) -> Result<Vec<(String, toml::Value)>, StudyError> {
    fn walk(prefix: &str, v: &toml::Value, ctx: &str, out: &mut Vec<(String, toml::Value)>) -> Result<(), StudyError> {
        if find(prefix).is_some() {
            out.push((prefix.to_string(), v.clone()));
            return Ok(());
        }
        match v {
            toml::Value::Table(t) if SECTIONS.contains(&prefix) => {
                for (k, x) in t {
                    walk(&format!("{prefix}.{k}"), x, ctx, out)?;
                }
                Ok(())
            }
            _ => Err(field(
                format!("{ctx}.set"),
                prefix,
                format!(
                    "unknown parameter path{} (see `mrasweep params`; write paths as quoted keys: {{ \"sim.t_end_s\" = 0.2 }})",
                    crate::suggest::did_you_mean(prefix, crate::params::spec::SPECS.iter().map(|s| s.path))
                ),
            )),
        }
    }
    let mut out = Vec::new();
    for (k, v) in sets {
        walk(k, v, ctx, &mut out)?;
    }
    let mut seen = std::collections::BTreeSet::new();
    for (p, _) in &out {
        if !seen.insert(p.clone()) {
            return Err(field(format!("{ctx}.set"), p, "sets a parameter twice"));
        }
    }
    Ok(out)
}

/// The sections parameter paths start with (`machine`, `sim`, …), for joining nested keys.
const SECTIONS: &[&str] =
    &["machine", "nominal", "inverter", "sim", "sensors", "controller", "observer", "trid", "scenario", "metrics"];

/// The metric columns a plot may name.
pub fn metric_names() -> Vec<String> {
    let mut v: Vec<String> = super::results::METRIC_COLUMNS.iter().map(|m| m.name.to_string()).collect();
    for w in 1..=MAX_WINDOWS {
        v.push(format!("w{w}_speed_err_pct"));
        v.push(format!("w{w}_est_err_pct"));
    }
    v
}

/// Every name in `names` (the field `key`) is a metric column.
pub fn check_metrics(key: &str, names: &[String]) -> Result<(), StudyError> {
    let metrics = metric_names();
    for (i, m) in names.iter().enumerate() {
        if !metrics.contains(m) {
            return Err(field(
                format!("{key}[{i}]"),
                m,
                format!(
                    "not a metric{} (`mrasweep metrics` lists them with unit and meaning)",
                    crate::suggest::did_you_mean(m, metrics.iter().map(String::as_str))
                ),
            ));
        }
    }
    Ok(())
}

/// The axes of a map on which `plot.stator_lines` can be drawn: the speed reference (x) and the load
/// torque (y).
pub const STATOR_LINES_X: &[&str] = &["speed_step_rad_s", "scenario.speed_initial_rad_s"];
pub const STATOR_LINES_Y: &[&str] = &["load_step_nm", "scenario.load_initial_nm"];

/// `[plot]` against the study: metrics that exist, and a heatmap's x and y two different numeric
/// grid axes (heatmap cells are grid cells; Monte Carlo samples are their medians).
pub fn check_plot(
    plot: &Plot,
    numeric_axes: &[String],
    categorical_axes: &[String],
    mc: &[String],
) -> Result<(), StudyError> {
    let metrics = metric_names();
    check_metrics("plot.metrics", &plot.metrics)?;
    if let Some(c) = plot.contour {
        finite("plot.contour", c)?;
    }
    for (i, k) in plot.stator_lines.iter().enumerate() {
        finite(&format!("plot.stator_lines[{i}]"), *k)?;
    }
    if !plot.stator_lines.is_empty() {
        let speed = plot.x.as_deref().is_some_and(|x| STATOR_LINES_X.contains(&x));
        let load = plot.y.as_deref().is_some_and(|y| STATOR_LINES_Y.contains(&y));
        if !(speed && load) {
            return Err(field(
                "plot.stator_lines",
                format!("{:?}", plot.stator_lines),
                format!(
                    "lines of stator frequency need plot.x one of {} and plot.y one of {}",
                    STATOR_LINES_X.join(", "),
                    STATOR_LINES_Y.join(", ")
                ),
            ));
        }
    }
    match (&plot.x, &plot.y) {
        (None, None) => Ok(()),
        (Some(x), None) => Err(field("plot.x", x, "a heatmap needs plot.y too (or neither, for no heatmaps)")),
        (None, Some(y)) => Err(field("plot.y", y, "a heatmap needs plot.x too (or neither, for no heatmaps)")),
        (Some(x), Some(y)) => {
            if x == y {
                return Err(field("plot.y", y, "is plot.x too: a heatmap needs two different axes"));
            }
            for (key, p) in [("plot.x", x), ("plot.y", y)] {
                if numeric_axes.contains(p) {
                    continue;
                }
                let why = if categorical_axes.contains(p) {
                    "is a categorical axis: heatmaps need numeric axes (categorical values get one heatmap each)".into()
                } else if mc.contains(p) {
                    "is a Monte Carlo parameter: heatmap cells are grid cells; plot it as a grid axis".into()
                } else if metrics.contains(p) {
                    "is a metric: plot.x and plot.y name grid axes, plot.metrics the metrics".into()
                } else {
                    format!(
                        "is not a grid axis of this study (numeric axes: {})",
                        if numeric_axes.is_empty() { "none".into() } else { numeric_axes.join(", ") }
                    )
                };
                return Err(field(key, p, why));
            }
            Ok(())
        }
    }
}

/// Why a derived parameter may not be drawn with `relative = true` (`t_r_actual_s` may: the draw
/// multiplies the base's actual T_r).
pub fn relative_refused(param: &str) -> Option<&'static str> {
    super::derived::derived(param).and_then(|d| d.not_relative)
}
