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
    let shadowed = shadowed_metrics(plan);
    cols.extend(METRIC_COLUMNS.iter().zip(&shadowed).filter(|(_, s)| !**s).map(|(m, _)| m.name.to_string()));
    cols.extend(window_columns().map(|w| w.0));
    cols.extend(END_COLUMNS.iter().map(|m| m.name.to_string()));
    cols
}

pub fn header(plan: &Plan) -> String {
    csv_line(&column_names(plan))
}

/// Per [`METRIC_COLUMNS`] entry: an input column of the plan has its name (an axis `t_r_actual_s`),
/// so the input's column stands for both and the metric is not written again.
fn shadowed_metrics(plan: &Plan) -> Vec<bool> {
    let inputs = plan.input_columns();
    METRIC_COLUMNS.iter().map(|m| inputs.iter().any(|n| n == m.name)).collect()
}

/// What [`cells`] needs of a plan, looked up once per run rather than once per row: the types of its
/// input columns, in results order, and which metric columns an input shadows.
pub struct RowLayout {
    input_types: Vec<ColType>,
    shadowed: Vec<bool>,
}

pub fn layout(plan: &Plan) -> RowLayout {
    RowLayout {
        input_types: plan.input_columns().iter().map(|n| column(n).ty).collect(),
        shadowed: shadowed_metrics(plan),
    }
}

/// The cells of one instance's row, in [`columns`] order; `layout` from [`layout`].
pub fn cells(spec: &InstanceSpec, o: &Outcome, layout: &RowLayout) -> Vec<Cell> {
    let mut f: Vec<Cell> = vec![Cell::Int(spec.id as i64), Cell::Text(spec.variant.clone())];
    f.extend(spec.inputs.iter().zip(&layout.input_types).map(|((_, v), ty)| match v {
        AxisValue::Num(x) if *ty == ColType::Int => Cell::Int(*x as i64),
        AxisValue::Num(x) => Cell::Float(*x),
        AxisValue::Text(t) if *ty == ColType::Bool => Cell::Bool(t == "true"),
        AxisValue::Text(t) => Cell::Text(t.clone()),
    }));
    if let Some(level) = spec.level {
        f.push(Cell::Int(level as i64));
    }
    f.extend(METRIC_COLUMNS.iter().zip(&layout.shadowed).filter(|(_, s)| !**s).map(|(m, _)| m.cell(o, &spec.cfg)));
    // the window columns in window_columns()'s order, without building their names
    f.extend(
        (0..MAX_WINDOWS)
            .flat_map(|w| WINDOW_METRICS.iter().map(move |m| (w, m)))
            .map(|(w, m)| Cell::Float(m.cell(o.windows.get(w)))),
    );
    f.extend(END_COLUMNS.iter().map(|m| m.cell(o, &spec.cfg)));
    f
}
