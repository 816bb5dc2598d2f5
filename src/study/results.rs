//! The results data set: one row per instance (id, variant, every varied input, every metric,
//! divergence), described by **one table of columns** — name, type, unit, meaning and how each value
//! comes from an outcome. It drives results.csv's header and rows, results.parquet, results.schema.json,
//! and the reports' units. Rows are written and read through the `csv` crate: a cell holding a comma or a
//! quote is quoted and read back as written. Booleans are written 0/1 and missing values (a window not
//! reached, a metric that does not apply) as empty cells, so MATLAB, R and pandas read numbers.

use crate::model::Outcome;
use crate::model::speed_mras::AdaptationDesign;
use crate::params::Config;
use crate::params::spec::{Kind, find};
use crate::params::validate::MAX_WINDOWS;
use serde::Serialize;
use std::path::PathBuf;
use thiserror::Error;

/// The version of this table's layout, recorded in manifest.json (2: booleans 0/1, `_factor` columns;
/// 3: outcome classes, `diverged` = runaway or tripped, mean error and ripple apart, the T_r law's
/// active time, the scenario's t0; 4: every window judged after the hand-over, `wrong_speed` and
/// `unsettled`, steady-state errors only where the run settled, failure descriptions, flags and
/// warnings, errors also in % of rated speed).
pub const SCHEMA_VERSION: u32 = 4;

/// The type of a results column.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ColType {
    Int,
    Float,
    /// 0/1 in CSV, BOOLEAN in Parquet.
    Bool,
    Text,
}

/// One value of a row.
#[derive(Clone, Debug, PartialEq)]
pub enum Cell {
    Int(i64),
    /// NaN is a missing value.
    Float(f64),
    Bool(bool),
    Text(String),
}

impl Cell {
    /// The CSV text: floats in the shortest form that reads back exactly, NaN empty, booleans 0/1.
    pub fn csv(&self) -> String {
        match self {
            Cell::Int(i) => i.to_string(),
            Cell::Float(x) if x.is_nan() => String::new(),
            Cell::Float(x) => format!("{x}"),
            Cell::Bool(b) => if *b { "1" } else { "0" }.into(),
            Cell::Text(s) => s.clone(),
        }
    }
}

/// A column of the results table.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Column {
    pub name: String,
    #[serde(rename = "type")]
    pub ty: ColType,
    pub unit: String,
    pub meaning: String,
}

/// Where a metric column's value comes from.
pub enum Value {
    /// The instance's outcome.
    Outcome(fn(&Outcome) -> Cell),
    /// The configuration that ran (a design quantity, not a measurement).
    Config(fn(&Config) -> Cell),
}

/// How closely an f32 engine must reproduce a metric of the f64 reference (`mrasweep verify`):
/// `|a − b| ≤ abs + rel·|b|`; `judged_when_diverged`: also for instances that diverge.
#[derive(Clone, Copy, Debug)]
pub struct Tol {
    pub abs: f64,
    pub rel: f64,
    pub judged_when_diverged: bool,
}

/// A column computed from an instance's outcome or configuration, with its verify tolerance when
/// `mrasweep verify` judges it.
pub struct MetricColumn {
    pub name: &'static str,
    pub ty: ColType,
    pub unit: &'static str,
    pub meaning: &'static str,
    pub value: Value,
    pub tol: Option<Tol>,
}

const fn m(
    name: &'static str,
    ty: ColType,
    unit: &'static str,
    meaning: &'static str,
    value: Value,
    tol: Option<Tol>,
) -> MetricColumn {
    MetricColumn { name, ty, unit, meaning, value, tol }
}

const fn tol(abs: f64, rel: f64) -> Option<Tol> {
    Some(Tol { abs, rel, judged_when_diverged: false })
}

use ColType::{Bool as B, Float as F, Int as I, Text as T};
use Value::{Config as Cfg, Outcome as Out};

// The tolerances (verify.rs explains them): RMS and maxima within 2 % plus a floor of 0.02 rad/s
// (0.05 for maxima); flux within 2 % plus 1 mWb; T̂_r within 0.5 %; divergence time within 50 ms plus
// 5 %; the hand-over within 2 ms.

/// The metric columns, in order; the window columns w1…w8 follow them, then [`END_COLUMNS`].
pub const METRIC_COLUMNS: &[MetricColumn] = &[
    m(
        "ss_speed_err_max_pct",
        F,
        "%",
        "worst judged steady-state window's mean |ω_m − ω*| in % of its mean |ω*| (floored at 1 % of rated speed); empty unless the run settled",
        Out(|o| Cell::Float(o.ss_speed_err_max_pct)),
        None,
    ),
    m(
        "ss_est_err_max_pct",
        F,
        "%",
        "worst judged steady-state window's mean |ω̂_m − ω_m| in % of its mean |ω*|; empty unless the run settled",
        Out(|o| Cell::Float(o.ss_est_err_max_pct)),
        None,
    ),
    m(
        "ss_speed_err_mean_pct",
        F,
        "%",
        "worst judged steady-state window's |mean(ω_m − ω*)| (the offset without the ripple) in % of its mean |ω*|; empty unless the run settled",
        Out(|o| Cell::Float(o.ss_speed_err_mean_pct)),
        None,
    ),
    m(
        "ss_speed_ripple_pp_pct",
        F,
        "% of rated speed",
        "worst judged steady-state window's peak-to-peak of ω_m − ω*; empty unless the run settled",
        Out(|o| Cell::Float(o.ss_speed_ripple_pp_pct)),
        None,
    ),
    m(
        "ss_speed_err_max_pct_rated",
        F,
        "% of rated speed",
        "worst judged steady-state window's mean |ω_m − ω*| in % of the rated speed; empty unless the run settled",
        Out(|o| Cell::Float(o.ss_speed_err_max_pct_rated)),
        None,
    ),
    m(
        "ss_est_err_max_pct_rated",
        F,
        "% of rated speed",
        "worst judged steady-state window's mean |ω̂_m − ω_m| in % of the rated speed; empty unless the run settled",
        Out(|o| Cell::Float(o.ss_est_err_max_pct_rated)),
        None,
    ),
    m(
        "speed_err_rms_rad_s",
        F,
        "rad/s",
        "RMS of ω_m − ω* after metrics.startup_s (mechanical; the whole run, whatever its class)",
        Out(|o| Cell::Float(o.speed_err_rms_rad_s)),
        tol(0.02, 0.02),
    ),
    m(
        "speed_err_max_rad_s",
        F,
        "rad/s",
        "largest |ω_m − ω*| after metrics.startup_s",
        Out(|o| Cell::Float(o.speed_err_max_rad_s)),
        tol(0.05, 0.02),
    ),
    m(
        "est_err_rms_rad_s",
        F,
        "rad/s",
        "RMS of ω̂_m − ω_m after metrics.startup_s",
        Out(|o| Cell::Float(o.est_err_rms_rad_s)),
        tol(0.02, 0.02),
    ),
    m(
        "est_err_max_rad_s",
        F,
        "rad/s",
        "largest |ω̂_m − ω_m| after metrics.startup_s",
        Out(|o| Cell::Float(o.est_err_max_rad_s)),
        tol(0.05, 0.02),
    ),
    m(
        "flux_err_rms_wb",
        F,
        "Wb",
        "RMS of |ψ̂_v| − |ψ_r| after metrics.startup_s",
        Out(|o| Cell::Float(o.flux_err_rms_wb)),
        tol(1e-3, 0.02),
    ),
    m("t_r_actual_s", F, "s", "the plant's rotor time constant L_r/R_r", Out(|o| Cell::Float(o.t_r_actual_s)), None),
    m(
        "t_r_hat_final_s",
        F,
        "s",
        "T̂_r at the end (or where the instance stopped)",
        Out(|o| Cell::Float(o.t_r_hat_final_s)),
        tol(0.0, 0.005),
    ),
    m("t_r_err_pct", F, "%", "(T̂_r − T_r)/T_r at the end", Out(|o| Cell::Float(o.t_r_err_pct)), None),
    m("t_r_abs_err_pct", F, "%", "|T̂_r − T_r|/T_r at the end", Out(|o| Cell::Float(o.t_r_err_pct.abs())), None),
    m(
        "t_r_law_active_s",
        F,
        "s",
        "how long the T_r law adapted (0: it never did, or it is off)",
        Out(|o| Cell::Float(o.t_r_law_active_s)),
        None,
    ),
    m(
        "peak_bound_ratio",
        F,
        "1",
        "largest ratio of |ω|, |ψ| or |i_s| to its divergence bound (> 1: diverged)",
        Out(|o| Cell::Float(o.peak_bound_ratio)),
        None,
    ),
    m(
        "handover_at_s",
        F,
        "s",
        "when the loop closed on ω̂ (0 without a start-up aid; empty: never)",
        Out(|o| Cell::Float(o.handover_at_s)),
        tol(0.002, 0.0),
    ),
    m(
        "comp_loop_gain",
        F,
        "1",
        "compensation-loop gain K_p·g at the lowest speed after the hand-over (< 1: stable)",
        Cfg(|c| Cell::Float(AdaptationDesign::of(c).comp_loop_gain)),
        None,
    ),
    m(
        "scenario_t0_s",
        F,
        "s",
        "when the scenario began: the end of the start sequence (0: an immediate start); scenario times count from it",
        Out(|o| Cell::Float(o.scenario_t0_s)),
        None,
    ),
];

/// The columns after the windows.
pub const END_COLUMNS: &[MetricColumn] = &[
    m(
        "outcome",
        T,
        "",
        "{classes} (docs/method.md §6.1): the worst judged window's verdict, or the stop's",
        Out(|o| Cell::Text(o.outcome.name().into())),
        None,
    ),
    m(
        "outcome_reason",
        T,
        "",
        "why (docs/method.md §6.1): {reasons}",
        Out(|o| Cell::Text(o.outcome_reason.name().into())),
        None,
    ),
    m(
        "outcome_at_s",
        F,
        "s",
        "when the outcome was decided: the stop, the end of the window that decided it, or (settled) the end of the run",
        Out(|o| Cell::Float(o.outcome_at_s)),
        None,
    ),
    m(
        "outcome_window",
        F,
        "1",
        "the steady-state window that decided the outcome (1 … 8; settled: the worst judged, the earliest of equals; empty for a stop)",
        Out(|o| Cell::Float(o.outcome_window.map_or(f64::NAN, f64::from))),
        None,
    ),
    m(
        "outcome_flags",
        T,
        "",
        "a settled run's deviations below a class's level, `;`-joined ({flags}); empty when none",
        Out(|o| Cell::Text(o.flag_names())),
        None,
    ),
    m(
        "ripple_freq_hz",
        F,
        "Hz",
        "a limit cycle's dominant frequency in its window (f_s/2 for period2; empty: not a limit cycle, or slower than the window)",
        Out(|o| Cell::Float(o.ripple_freq_hz)),
        None,
    ),
    m(
        "cycle_pp_pct_rated",
        F,
        "% of rated speed",
        "a limit cycle's peak-to-peak in the quantity that cycles: the speed error (ripple), the estimate (estimate_ripple) or twice ω̂'s sample-rate component (period2); empty otherwise",
        Out(|o| Cell::Float(o.cycle_pp_pct_rated)),
        None,
    ),
    m(
        "fail_speed_err_pct_rated",
        F,
        "% of rated speed",
        "the deciding window's mean ω_m − ω* (signed) of a run that did not settle and was not stopped",
        Out(|o| Cell::Float(o.fail_speed_err_pct_rated)),
        None,
    ),
    m(
        "fail_speed_err_peak_pct_rated",
        F,
        "% of rated speed",
        "the deciding window's largest |ω_m − ω*| of a run that did not settle and was not stopped",
        Out(|o| Cell::Float(o.fail_speed_err_peak_pct_rated)),
        None,
    ),
    m(
        "psi_r_ratio",
        F,
        "1",
        "the machine's mean |ψ_r|/ψ_r* in the deciding window (settled: the last judged window)",
        Out(|o| Cell::Float(o.psi_r_ratio)),
        None,
    ),
    m(
        "i_limit_share",
        F,
        "1",
        "share of that window's samples with the speed PI at its current limit",
        Out(|o| Cell::Float(o.i_limit_share)),
        None,
    ),
    m(
        "u_limit_share",
        F,
        "1",
        "share of that window's samples with the voltage limited",
        Out(|o| Cell::Float(o.u_limit_share)),
        None,
    ),
    m(
        "t_r_move_pct",
        F,
        "%",
        "T̂_r's motion over that window: its second half's mean less its first half's, × 2, in % of the second half's",
        Out(|o| Cell::Float(o.t_r_move_pct)),
        None,
    ),
    m("diverged", B, "", "the run broke: outcome runaway or tripped", Out(|o| Cell::Bool(o.diverged)), None),
    m(
        "diverged_reason",
        T,
        "",
        "none, or the outcome_reason of a runaway or trip (nonfinite, speed, flux, current, reversed, growing, over_current, over_flux)",
        Out(|o| Cell::Text(if o.diverged { o.outcome_reason.name() } else { "none" }.into())),
        None,
    ),
    m(
        "diverged_at_s",
        F,
        "s",
        "when it broke: the stop, or the end of the window a runaway judged by its trend was found in (empty: not diverged)",
        Out(|o| Cell::Float(o.diverged_at_s)),
        tol(0.05, 0.05),
    ),
    m("steps_run", I, "1", "samples simulated", Out(|o| Cell::Int(o.steps_run as i64)), None),
    m(
        "warnings",
        T,
        "",
        "what the configuration warns of, `;`-joined ({warnings}); empty when nothing",
        Cfg(|c| Cell::Text(crate::model::warnings::kinds(c))),
        None,
    ),
];

/// A column's meaning with its closed sets spelled out (`{classes}`, `{reasons}`, `{flags}` in the
/// table above stand for the names their enums declare).
pub fn meaning_text(m: &str) -> String {
    use crate::model::classify::{Flag, OutcomeClass, Reason};
    let reasons: Vec<&str> = Reason::ALL.iter().map(|r| r.name()).filter(|n| !n.is_empty()).collect();
    m.replace("{classes}", &OutcomeClass::names(", "))
        .replace("{reasons}", &reasons.join(", "))
        .replace("{flags}", &Flag::names(", "))
        .replace("{warnings}", &crate::model::warnings::Kind::names(", "))
}

/// A per-window metric: its columns `w1_…` to `w8_…`, and its verify tolerance over every window.
pub struct WindowMetric {
    /// The family's name in verify reports.
    pub name: &'static str,
    /// The column suffix after `wK_`.
    pub suffix: &'static str,
    pub what: &'static str,
    /// What the value is a percentage of.
    pub of: &'static str,
    pub value: fn(&crate::model::WindowMetrics) -> f64,
    pub tol: Tol,
}

impl WindowMetric {
    /// Its results cell for window `w`: the value where the window was judged and settled (the
    /// observer held the loop and the run was steady), else missing.
    pub fn cell(&self, w: Option<&crate::model::WindowMetrics>) -> f64 {
        w.filter(|w| w.counts()).map_or(f64::NAN, self.value)
    }
}

/// Steady-state errors: 0.02 percentage points plus 5 % of the value, judged also before a divergence
/// (verify.rs explains the 5 %).
pub const WINDOW_METRICS: &[WindowMetric] = &[
    WindowMetric {
        name: "ss_speed_err_pct",
        suffix: "speed_err_pct",
        what: "mean |ω_m − ω*|",
        of: "mean |ω*|",
        value: |w| w.speed_err_pct,
        tol: Tol { abs: 0.02, rel: 0.05, judged_when_diverged: true },
    },
    WindowMetric {
        name: "ss_est_err_pct",
        suffix: "est_err_pct",
        what: "mean |ω̂_m − ω_m|",
        of: "mean |ω*|",
        value: |w| w.est_err_pct,
        tol: Tol { abs: 0.02, rel: 0.05, judged_when_diverged: true },
    },
    WindowMetric {
        name: "ss_speed_err_mean_pct",
        suffix: "speed_err_mean_pct",
        what: "|mean(ω_m − ω*)|",
        of: "mean |ω*|",
        value: |w| w.speed_err_mean_pct,
        tol: Tol { abs: 0.02, rel: 0.05, judged_when_diverged: true },
    },
    WindowMetric {
        name: "ss_speed_ripple_pp_pct",
        suffix: "speed_ripple_pp_pct",
        what: "peak-to-peak of ω_m − ω*",
        of: "the rated speed",
        value: |w| w.speed_ripple_pp_pct,
        tol: Tol { abs: 0.05, rel: 0.1, judged_when_diverged: true },
    },
];

impl MetricColumn {
    pub fn cell(&self, o: &Outcome, cfg: &Config) -> Cell {
        match self.value {
            Value::Outcome(f) => f(o),
            Value::Config(f) => f(cfg),
        }
    }
}

/// The window columns: (name, window index, the per-window metric).
pub fn window_columns() -> impl Iterator<Item = (String, usize, &'static WindowMetric)> {
    (0..MAX_WINDOWS).flat_map(|w| WINDOW_METRICS.iter().map(move |m| (format!("w{}_{}", w + 1, m.suffix), w, m)))
}

/// The column a results header name stands for: the fixed and metric columns by name; inputs by
/// their parameter (a `_factor` suffix: a relative draw, a factor on the variant's value).
pub fn column(name: &str) -> Column {
    let c = |ty, unit: &str, meaning: String| Column { name: name.into(), ty, unit: unit.into(), meaning };
    match name {
        "id" => return c(I, "1", "instance id: variant × axes (the last fastest) × Monte Carlo sample".into()),
        "variant" => return c(T, "", "the [[variant]]'s name (base when the study has none)".into()),
        "refine_level" => {
            return c(
                I,
                "1",
                "[refine]: the level the instance was added at (0: the grid; k: 1/2^k of a grid cell)".into(),
            );
        }
        _ => {}
    }
    if let Some(mc) = METRIC_COLUMNS.iter().chain(END_COLUMNS).find(|m| m.name == name) {
        return c(mc.ty, mc.unit, meaning_text(mc.meaning));
    }
    if let Some((_, w, m)) = window_columns().find(|w| w.0 == name) {
        let unit = if m.of == "mean |ω*|" { "%" } else { "% of rated speed" };
        return c(
            F,
            unit,
            format!(
                "steady-state window {}: {} in % of {} (empty: not reached, before the hand-over, or not settled)",
                w + 1,
                m.what,
                m.of
            ),
        );
    }
    if let Some(p) = name.strip_suffix("_factor")
        && (find(p).is_some() || super::derived::is_derived(p))
    {
        return c(F, "1", format!("relative draw: {p} = this × the variant's value"));
    }
    if let Some(d) = super::derived::derived(name) {
        return c(F, d.unit, format!("input: {}", d.meaning));
    }
    match find(name) {
        Some(s) => {
            let ty = match s.kind {
                Kind::Num { integer: true, .. } => I,
                Kind::Num { .. } => F,
                Kind::Bool => B,
                _ => T,
            };
            c(ty, s.unit, format!("input: {}", s.help))
        }
        None => c(T, "", "unknown column".into()),
    }
}

pub fn unit_of(name: &str) -> String {
    column(name).unit
}

/// One CSV record (quoted where a cell needs it), without the line end.
pub fn csv_line(cells: &[String]) -> String {
    let mut w = csv::WriterBuilder::new().terminator(csv::Terminator::Any(b'\n')).from_writer(Vec::new());
    w.write_record(cells).expect("writing to memory");
    let bytes = w.into_inner().expect("writing to memory");
    let mut line = String::from_utf8(bytes).expect("cells are UTF-8");
    line.pop();
    line
}

/// `results.schema.json`: a JSON Schema of one row, with each column's unit and meaning, in order.
pub fn schema_json(columns: &[Column]) -> serde_json::Value {
    let props: serde_json::Map<String, serde_json::Value> = columns
        .iter()
        .map(|c| {
            let (ty, note) = match c.ty {
                I => ("integer", ""),
                F => ("number", " (empty in CSV, null in Parquet: missing)"),
                B => ("boolean", " (0/1 in CSV)"),
                T => ("string", ""),
            };
            let mut v = serde_json::json!({
                "type": if c.ty == F { serde_json::json!([ty, "null"]) } else { serde_json::json!(ty) },
                "description": format!("{}{note}", c.meaning),
            });
            if !c.unit.is_empty() {
                v["x-unit"] = c.unit.clone().into();
            }
            (c.name.clone(), v)
        })
        .collect();
    serde_json::json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "mrasweep results row",
        "description": format!("one row of results.csv / results.parquet (schema version {SCHEMA_VERSION})"),
        "type": "object",
        "properties": props,
        "required": columns.iter().map(|c| c.name.clone()).collect::<Vec<_>>(),
        "x-column-order": columns.iter().map(|c| c.name.clone()).collect::<Vec<_>>(),
    })
}

/// A results table read back (for reports): the columns it was asked for, each stored compactly —
/// numbers (integers, floats, 0/1 booleans) as `f64`, NaN for an empty cell; text as codes into the
/// column's distinct values. A cell reads back as the CSV wrote it ([`Table::cell`]: a float's
/// shortest form is its CSV text), so a report of 2^20 rows holds megabytes, not the gigabytes of a
/// string per cell.
pub struct Table {
    /// The names of the columns held, in the file's order.
    pub header: Vec<String>,
    cols: Vec<TableColumn>,
    len: usize,
}

enum TableColumn {
    Num(Vec<f64>),
    Text { values: Vec<String>, codes: Vec<u32>, index: std::collections::HashMap<String, u32> },
}

impl TableColumn {
    fn of(name: &str) -> Self {
        match column(name).ty {
            T => TableColumn::Text { values: Vec::new(), codes: Vec::new(), index: Default::default() },
            _ => TableColumn::Num(Vec::new()),
        }
    }

    fn push(&mut self, name: &str, row: usize, cell: &str) -> Result<(), ResultsError> {
        match self {
            TableColumn::Num(v) if cell.is_empty() => v.push(f64::NAN),
            TableColumn::Num(v) => v.push(cell.parse().map_err(|_| ResultsError::NotANumber {
                line: row + 2,
                name: name.to_string(),
                cell: cell.to_string(),
            })?),
            TableColumn::Text { values, codes, index } => {
                let code = match index.get(cell) {
                    Some(&c) => c,
                    None => {
                        values.push(cell.to_string());
                        index.insert(cell.to_string(), values.len() as u32 - 1);
                        values.len() as u32 - 1
                    }
                };
                codes.push(code);
            }
        }
        Ok(())
    }
}

/// Why a results file could not be read (the messages name the file, the row and the column).
#[derive(Debug, Error)]
pub enum ResultsError {
    #[error("{}: {source}", path.display())]
    Open { path: PathBuf, source: std::io::Error },
    #[error("{}: empty results file", .0.display())]
    EmptyFile(PathBuf),
    #[error("empty results file")]
    Empty,
    #[error("{0}")]
    Header(csv::Error),
    #[error("row {line}: {source}")]
    Csv { line: usize, source: csv::Error },
    #[error("row {line} has {got} fields, the header {want}")]
    Width { line: usize, got: usize, want: usize },
    #[error("row {line}: column {name}: `{cell}` is not a number")]
    NotANumber { line: usize, name: String, cell: String },
    #[error("no column {0}")]
    NoColumn(String),
    #[error("line {0}: no id")]
    NoId(usize),
    /// Another error, in the file at `path`.
    #[error("{}: {source}", path.display())]
    In { path: PathBuf, source: Box<ResultsError> },
}

impl ResultsError {
    /// This error, in the file at `path`.
    pub fn in_file(self, path: &std::path::Path) -> Self {
        ResultsError::In { path: path.to_path_buf(), source: Box::new(self) }
    }
}

/// A results file's rows one at a time, each projected to the columns `keep` names: what reads a
/// study's results without holding them (the report's single pass, and [`Table`]).
pub struct Rows<R: std::io::Read> {
    /// The names of the columns kept, in the file's order.
    pub header: Vec<String>,
    kept: Vec<usize>,
    width: usize,
    reader: csv::Reader<R>,
    record: csv::StringRecord,
    n: usize,
}

impl Rows<std::io::BufReader<std::fs::File>> {
    /// The rows of the file at `path`.
    pub fn open(path: &std::path::Path, keep: &dyn Fn(&str) -> bool) -> Result<Self, ResultsError> {
        let f = std::fs::File::open(path).map_err(|source| ResultsError::Open { path: path.to_path_buf(), source })?;
        if f.metadata().map(|m| m.len() == 0).unwrap_or(false) {
            return Err(ResultsError::EmptyFile(path.to_path_buf()));
        }
        Rows::new(std::io::BufReader::with_capacity(1 << 20, f), keep).map_err(|e| e.in_file(path))
    }
}

impl<R: std::io::Read> Rows<R> {
    pub fn new(from: R, keep: &dyn Fn(&str) -> bool) -> Result<Self, ResultsError> {
        let mut reader = csv::ReaderBuilder::new().has_headers(true).flexible(true).from_reader(from);
        let all: Vec<String> = reader.headers().map_err(ResultsError::Header)?.iter().map(String::from).collect();
        let kept: Vec<usize> = (0..all.len()).filter(|&k| keep(&all[k])).collect();
        let header = kept.iter().map(|&k| all[k].clone()).collect();
        Ok(Self { header, kept, width: all.len(), reader, record: csv::StringRecord::new(), n: 0 })
    }

    /// The kept column called `name`, if the file has it.
    pub fn col(&self, name: &str) -> Option<usize> {
        self.header.iter().position(|h| h == name)
    }

    /// The column called `name`, or the error that names it missing.
    pub fn need(&self, name: &str) -> Result<usize, ResultsError> {
        self.col(name).ok_or_else(|| ResultsError::NoColumn(name.into()))
    }

    /// The next row (None at the end), its cells in the order of `header`.
    pub fn next_row(&mut self) -> Result<Option<Row<'_>>, ResultsError> {
        let line = self.n + 2;
        if !self.reader.read_record(&mut self.record).map_err(|source| ResultsError::Csv { line, source })? {
            return Ok(None);
        }
        if self.record.len() != self.width {
            return Err(ResultsError::Width { line, got: self.record.len(), want: self.width });
        }
        self.n += 1;
        Ok(Some(Row { record: &self.record, kept: &self.kept, line }))
    }
}

/// One row of [`Rows`].
pub struct Row<'a> {
    record: &'a csv::StringRecord,
    kept: &'a [usize],
    /// Its line in the file (the header is line 1).
    pub line: usize,
}

impl Row<'_> {
    /// Kept column `c`'s cell as the file holds it.
    pub fn cell(&self, c: usize) -> &str {
        &self.record[self.kept[c]]
    }

    /// Kept column `c`'s cell as a number (NaN when empty or not a number).
    pub fn num(&self, c: usize) -> f64 {
        self.cell(c).parse().unwrap_or(f64::NAN)
    }

    /// Kept column `c`'s cell as [`Table::cell`] gives it: text as it is, a number column's value
    /// printed again (so that `1e-7` and `0.0000001` name the same group). `text`: the column's type
    /// is text (`column(name).ty`, looked up once per file, not per row).
    pub fn key(&self, c: usize, text: bool) -> String {
        if text { self.cell(c).to_string() } else { number_text(self.num(c)) }
    }
}

/// A number as [`Table::cell`] and [`Row::key`] print it: empty when missing.
fn number_text(x: f64) -> String {
    if x.is_nan() { String::new() } else { format!("{x}") }
}

impl Table {
    /// Every column of a results file's text.
    pub fn parse(text: &str) -> Result<Self, ResultsError> {
        if text.trim().is_empty() {
            return Err(ResultsError::Empty);
        }
        Self::read_from(text.as_bytes(), &|_| true)
    }

    /// The columns of `path` that `keep` names, read row by row (the file is never held whole).
    pub fn read(path: &std::path::Path, keep: &dyn Fn(&str) -> bool) -> Result<Self, ResultsError> {
        Self::gather(Rows::open(path, keep)?).map_err(|e| e.in_file(path))
    }

    fn read_from(from: impl std::io::Read, keep: &dyn Fn(&str) -> bool) -> Result<Self, ResultsError> {
        Self::gather(Rows::new(from, keep)?)
    }

    fn gather(mut rows: Rows<impl std::io::Read>) -> Result<Self, ResultsError> {
        let header = rows.header.clone();
        let mut cols: Vec<TableColumn> = header.iter().map(|h| TableColumn::of(h)).collect();
        let mut len = 0;
        while let Some(row) = rows.next_row()? {
            for (c, col) in cols.iter_mut().enumerate() {
                col.push(&header[c], len, row.cell(c))?;
            }
            len += 1;
        }
        Ok(Self { header, cols, len })
    }

    /// The number of rows.
    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    pub fn col(&self, name: &str) -> Option<usize> {
        self.header.iter().position(|h| h == name)
    }

    /// The column called `name`, or the error that names it missing.
    pub fn need(&self, name: &str) -> Result<usize, ResultsError> {
        self.col(name).ok_or_else(|| ResultsError::NoColumn(name.into()))
    }

    /// Row `n`'s cell of column `c` as the CSV wrote it (empty for a missing number).
    pub fn cell(&self, n: usize, c: usize) -> std::borrow::Cow<'_, str> {
        match &self.cols[c] {
            TableColumn::Num(v) => number_text(v[n]).into(),
            TableColumn::Text { values, codes, .. } => values[codes[n] as usize].as_str().into(),
        }
    }

    /// Row `n`'s cell of column `c` as a number (NaN when empty or not a number).
    pub fn num(&self, n: usize, c: usize) -> f64 {
        match &self.cols[c] {
            TableColumn::Num(v) => v[n],
            TableColumn::Text { values, codes, .. } => values[codes[n] as usize].parse().unwrap_or(f64::NAN),
        }
    }

    /// Whether row `n`'s cell of column `c` is a true boolean (1).
    pub fn is_true(&self, n: usize, c: usize) -> bool {
        self.num(n, c) == 1.0
    }

    /// Every cell as its text, row by row: for small tables (tests, tools), a string per cell.
    pub fn to_rows(&self) -> Vec<Vec<String>> {
        (0..self.len).map(|n| (0..self.cols.len()).map(|c| self.cell(n, c).into_owned()).collect()).collect()
    }

    /// A numeric column (NaN for empty or non-numeric cells).
    pub fn numbers(&self, name: &str) -> Option<Vec<f64>> {
        let c = self.col(name)?;
        Some((0..self.len).map(|n| self.num(n, c)).collect())
    }
}
