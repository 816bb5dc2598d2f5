//! A plan's results row: its columns, in order, and one instance's cells (what the run writes; the
//! column catalogue they come from is `results`).

use super::axes::AxisValue;
use super::expand::{InstanceSpec, Plan};
use super::results::{
    Cell, ColType, Column, END_COLUMNS, METRIC_COLUMNS, WINDOW_METRICS, column, csv_line, window_columns,
};
use crate::model::Outcome;
use crate::params::validate::MAX_WINDOWS;

/// The column of a refined study that says at which refinement level an instance was added (0: the
/// grid).
pub const REFINE_LEVEL: &str = "refine_level";

/// The columns of a plan's results, in order.
pub fn columns(plan: &Plan) -> Vec<Column> {
    column_names(plan).iter().map(|n| column(n)).collect()
}

fn column_names(plan: &Plan) -> Vec<String> {
    let mut cols: Vec<String> = vec!["id".into(), "variant".into()];
    cols.extend(plan.input_columns());
    if plan.refine.is_some() {
        cols.push(REFINE_LEVEL.into());
    }
    cols.extend(METRIC_COLUMNS.iter().map(|m| m.name.to_string()));
    cols.extend(window_columns().map(|w| w.0));
    cols.extend(END_COLUMNS.iter().map(|m| m.name.to_string()));
    cols
}

pub fn header(plan: &Plan) -> String {
    csv_line(&column_names(plan))
}

/// The types of a plan's input columns, in results order (what [`cells`] needs of them, looked up
/// once per run rather than once per row).
pub fn input_types(plan: &Plan) -> Vec<ColType> {
    plan.input_columns().iter().map(|n| column(n).ty).collect()
}

/// The cells of one instance's row, in [`columns`] order; `input_types` from [`input_types`].
pub fn cells(spec: &InstanceSpec, o: &Outcome, input_types: &[ColType]) -> Vec<Cell> {
    let mut f: Vec<Cell> = vec![Cell::Int(spec.id as i64), Cell::Text(spec.variant.clone())];
    f.extend(spec.inputs.iter().zip(input_types).map(|((_, v), ty)| match v {
        AxisValue::Num(x) if *ty == ColType::Int => Cell::Int(*x as i64),
        AxisValue::Num(x) => Cell::Float(*x),
        AxisValue::Text(t) if *ty == ColType::Bool => Cell::Bool(t == "true"),
        AxisValue::Text(t) => Cell::Text(t.clone()),
    }));
    if let Some(level) = spec.level {
        f.push(Cell::Int(level as i64));
    }
    f.extend(METRIC_COLUMNS.iter().map(|m| m.cell(o, &spec.cfg)));
    // the window columns in window_columns()'s order, without building their names
    f.extend(
        (0..MAX_WINDOWS)
            .flat_map(|w| WINDOW_METRICS.iter().map(move |m| (w, m)))
            .map(|(w, m)| Cell::Float(o.windows.get(w).map_or(f64::NAN, m.value))),
    );
    f.extend(END_COLUMNS.iter().map(|m| m.cell(o, &spec.cfg)));
    f
}
