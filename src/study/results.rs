//! One results row per instance: id, variant, every varied input, every metric, divergence.
//! Rows are written and read through the `csv` crate, so a cell holding a comma or a quote (a file
//! path on a categorical axis) is quoted and read back as written.

use super::expand::{InstanceSpec, Plan};
use crate::model::Outcome;
use crate::model::speed_mras::AdaptationDesign;
use crate::params::validate::MAX_WINDOWS;

/// The metric columns, in order (window columns w1…w8 follow the summary metrics).
pub const METRIC_COLUMNS: &[(&str, &str)] = &[
    ("ss_speed_err_max_pct", "%"),
    ("ss_est_err_max_pct", "%"),
    ("speed_err_rms_rad_s", "rad/s"),
    ("speed_err_max_rad_s", "rad/s"),
    ("est_err_rms_rad_s", "rad/s"),
    ("est_err_max_rad_s", "rad/s"),
    ("flux_err_rms_wb", "Wb"),
    ("t_r_actual_s", "s"),
    ("t_r_hat_final_s", "s"),
    ("t_r_err_pct", "%"),
    ("t_r_abs_err_pct", "%"),
    ("peak_bound_ratio", "1"),
    ("handover_at_s", "s"),
    ("comp_loop_gain", "1"),
];

pub fn unit_of(metric: &str) -> &'static str {
    METRIC_COLUMNS.iter().find(|m| m.0 == metric).map(|m| m.1).unwrap_or(if metric.ends_with("_pct") {
        "%"
    } else {
        ""
    })
}

pub fn header(plan: &Plan) -> String {
    let mut cols: Vec<String> = vec!["id".into(), "variant".into()];
    cols.extend(plan.input_columns());
    cols.extend(METRIC_COLUMNS.iter().map(|m| m.0.to_string()));
    for w in 1..=MAX_WINDOWS {
        cols.push(format!("w{w}_speed_err_pct"));
        cols.push(format!("w{w}_est_err_pct"));
    }
    cols.extend(["diverged", "diverged_reason", "diverged_at_s", "steps_run"].map(String::from));
    csv_line(&cols)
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

fn num(x: f64) -> String {
    if x.is_nan() { String::new() } else { format!("{x}") }
}

pub fn row(spec: &InstanceSpec, o: &Outcome) -> String {
    let mut f: Vec<String> = vec![spec.id.to_string(), spec.variant.clone()];
    f.extend(spec.inputs.iter().map(|(_, v)| v.to_string()));
    for x in [
        o.ss_speed_err_max_pct,
        o.ss_est_err_max_pct,
        o.speed_err_rms_rad_s,
        o.speed_err_max_rad_s,
        o.est_err_rms_rad_s,
        o.est_err_max_rad_s,
        o.flux_err_rms_wb,
        o.t_r_actual_s,
        o.t_r_hat_final_s,
        o.t_r_err_pct,
        o.t_r_err_pct.abs(),
        o.peak_bound_ratio,
        o.handover_at_s,
        AdaptationDesign::of(&spec.cfg).comp_loop_gain,
    ] {
        f.push(num(x));
    }
    for w in 0..MAX_WINDOWS {
        let win = o.windows.get(w);
        f.push(win.map_or(String::new(), |w| num(w.speed_err_pct)));
        f.push(win.map_or(String::new(), |w| num(w.est_err_pct)));
    }
    f.push(o.diverged.to_string());
    f.push(format!("{:?}", o.diverged_reason).to_lowercase());
    f.push(num(o.diverged_at_s));
    f.push(o.steps_run.to_string());
    csv_line(&f)
}

/// A results table read back (for reports and merges): header and rows as strings.
pub struct Table {
    pub header: Vec<String>,
    pub rows: Vec<Vec<String>>,
}

impl Table {
    pub fn parse(text: &str) -> Result<Self, String> {
        if text.trim().is_empty() {
            return Err("empty results file".into());
        }
        let mut r = csv::ReaderBuilder::new().has_headers(true).flexible(true).from_reader(text.as_bytes());
        let header: Vec<String> = r.headers().map_err(|e| e.to_string())?.iter().map(String::from).collect();
        let mut rows = Vec::new();
        for (i, rec) in r.records().enumerate() {
            let rec = rec.map_err(|e| format!("row {}: {e}", i + 2))?;
            if rec.len() != header.len() {
                return Err(format!("row {} has {} fields, the header {}", i + 2, rec.len(), header.len()));
            }
            rows.push(rec.iter().map(String::from).collect());
        }
        Ok(Self { header, rows })
    }

    pub fn col(&self, name: &str) -> Option<usize> {
        self.header.iter().position(|h| h == name)
    }

    /// A numeric column (NaN for empty or non-numeric cells).
    pub fn numbers(&self, name: &str) -> Option<Vec<f64>> {
        let c = self.col(name)?;
        Some(self.rows.iter().map(|r| r[c].parse().unwrap_or(f64::NAN)).collect())
    }
}
