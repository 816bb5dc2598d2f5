//! One pass over a study's results: what its summary and figures need, gathered row by row. The
//! report's memory grows with its groups and with the values it draws (a plotted metric's settled
//! values, a heatmap's points), not with every row's columns: a study with no plotted metric and no
//! heatmap is reported in memory independent of its size.

use super::error::ReportError;
use crate::model::OutcomeClass;
use crate::study::expand::Plan;
use crate::study::file::StudyFile;
use crate::study::results::{ColType, Row, Rows, column};
use std::collections::{BTreeMap, HashMap};
use std::path::Path;

/// A summary group: a variant plus the value of every categorical axis ("v, trid.method=off").
pub struct Group {
    pub name: String,
    /// Its variant's name.
    pub variant: String,
    pub instances: usize,
    /// Instances per outcome class, in the order of [`OutcomeClass::ALL`].
    pub classes: [usize; OutcomeClass::ALL.len()],
    /// Per plotted metric: the settled instances' values, in row order (NaN kept: not reached).
    pub settled: Vec<Vec<f64>>,
    /// Instances whose T_r law is on, and of them those not diverged whose law never adapted.
    pub law_on: usize,
    pub never_adapted: usize,
}

impl Group {
    /// Its instances of class `c`.
    pub fn count(&self, c: OutcomeClass) -> usize {
        self.classes[OutcomeClass::ALL.iter().position(|x| *x == c).expect("a class")]
    }
}

/// The rows of one heatmap case (a variant and one combination of the other axes), the columns a
/// heatmap reads.
#[derive(Default)]
pub struct Case {
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub class: Vec<OutcomeClass>,
    pub diverged: Vec<bool>,
    /// Whether the row did not settle because T̂_r sat at its bound (reason `tr_at_bound`).
    pub at_bound: Vec<bool>,
    /// Per plotted metric, one value per row.
    pub metric: Vec<Vec<f64>>,
}

/// What a report reads from a study's results.
pub struct Aggregates {
    pub rows: usize,
    pub diverged: usize,
    /// The groups in order of first appearance.
    pub groups: Vec<Group>,
    /// Whether each plotted metric is a results column.
    pub metric_present: Vec<bool>,
    /// `comp_loop_gain`: instances with K_p·g ≥ 1, and with a finite gain (None without the column).
    pub comp_gain: Option<(usize, usize)>,
    /// Whether the results have `t_r_law_active_s`.
    pub has_law_active: bool,
    /// With `[plot] x` and `y`: the heatmaps' grid.
    pub grid: Option<Grid>,
    /// Rows `[refine]` added between the grid's values (counted in `rows`, left out of the rest).
    pub refined: usize,
    /// Per (group, class, reason) of the runs that did not settle, and per (group, flag) of those
    /// that settled with flags: their count, scenario-time range and first id.
    pub reasons: BTreeMap<(usize, OutcomeClass, String), Tally>,
    pub flags: BTreeMap<(usize, String), Tally>,
    /// Per warning kind (the `warnings` column): its count and first id.
    pub warnings: BTreeMap<String, Tally>,
}

/// How often something happened, when (scenario time, s) and an instance it happened to.
#[derive(Clone, Debug)]
pub struct Tally {
    pub count: usize,
    pub t_min: f64,
    pub t_max: f64,
    pub example_id: i64,
}

impl Tally {
    fn new(id: i64) -> Self {
        Self { count: 0, t_min: f64::INFINITY, t_max: f64::NEG_INFINITY, example_id: id }
    }

    fn add(&mut self, t: f64) {
        self.count += 1;
        if t.is_finite() {
            self.t_min = self.t_min.min(t);
            self.t_max = self.t_max.max(t);
        }
    }
}

/// The distinct values of the drawn axes x and y (sorted; y is `[0]` for a profile) and each case's
/// rows, keyed by (variant, the other axes' `name=value` joined by commas).
pub struct Grid {
    pub xs: Vec<f64>,
    pub ys: Vec<f64>,
    pub cases: BTreeMap<(String, String), Case>,
    /// The variants and the other axes' combinations, in order of first appearance (the plan's).
    pub variants: Vec<String>,
    pub others: Vec<String>,
}

/// One cell of a case on its grid: the majority class of its rows (None: no row) and the median of
/// the first plotted metric over its settled rows (NaN: none, or the cell did not mostly settle).
#[derive(Clone, Copy, Debug)]
pub struct CellSummary {
    pub class: Option<OutcomeClass>,
    pub value: f64,
}

impl Grid {
    /// A case's cells, row by row (y outer, x inner: index `j·xs.len() + i`).
    pub fn cells(&self, case: &Case) -> Vec<CellSummary> {
        let n_cells = self.xs.len() * self.ys.len();
        let mut classes: Vec<Vec<OutcomeClass>> = vec![Vec::new(); n_cells];
        let mut values: Vec<Vec<f64>> = vec![Vec::new(); n_cells];
        let find = |axis: &[f64], v: f64| axis.binary_search_by(|a| a.total_cmp(&v)).ok();
        for n in 0..case.x.len() {
            let (Some(i), Some(j)) = (find(&self.xs, case.x[n]), find(&self.ys, case.y[n])) else { continue };
            let k = j * self.xs.len() + i;
            classes[k].push(case.class[n]);
            let settled = case.class[n] == OutcomeClass::Settled;
            if let Some(v) = case.metric.first().map(|m| m[n]).filter(|v| v.is_finite() && settled) {
                values[k].push(v);
            }
        }
        classes
            .iter()
            .zip(&values)
            .map(|(c, v)| {
                let class = super::class_map::majority(c);
                let mostly_settled = class == Some(OutcomeClass::Settled) && !v.is_empty();
                let value = if mostly_settled { super::numbers::percentile(v, 50.0) } else { f64::NAN };
                CellSummary { class, value }
            })
            .collect()
    }

    /// The cases in the plan's order: by variant, then by the other axes' values.
    pub fn ordered(&self) -> Vec<(&(String, String), &Case)> {
        let pos = |list: &[String], x: &str| list.iter().position(|v| v == x).unwrap_or(usize::MAX);
        let mut v: Vec<(&(String, String), &Case)> = self.cases.iter().collect();
        v.sort_by_key(|((variant, other), _)| (pos(&self.variants, variant), pos(&self.others, other)));
        v
    }
}

fn is_categorical(a: &crate::study::file::Axis) -> bool {
    a.values.as_ref().is_some_and(|v| v.iter().any(|x| x.is_str() || x.is_bool()))
}

/// How many values an axis takes.
fn axis_len(a: &crate::study::file::Axis) -> usize {
    a.linspace
        .map(|l| l.2 as usize)
        .or(a.logspace.map(|l| l.2 as usize))
        .or(a.values.as_ref().map(Vec::len))
        .unwrap_or(0)
}

/// What a study's grid is drawn as: maps over two numeric axes (small multiples over the others), a
/// profile along one, or nothing (no numeric axis with two values or more).
#[derive(Clone, Debug, PartialEq)]
pub enum Layout {
    Maps { x: String, y: String },
    Profile { x: String },
    Nothing,
}

/// The most values an axis the tool maps by itself may have: a map panel is ≈ 256 pixels wide, so a
/// finer grid would draw cells smaller than a pixel (and hold every row for it). `[plot] x/y` maps any
/// grid.
pub const MAX_AUTO_MAP_VALUES: usize = 256;

/// The numeric grid axes with two values or more, in the study's order.
fn numeric_axes(study: &StudyFile) -> Vec<&crate::study::file::Axis> {
    study.axis.iter().filter(|a| !is_categorical(a) && axis_len(a) > 1).collect()
}

/// Whether the tool drew no map because the first two numeric axes are too fine for one.
pub fn too_fine_to_map(study: &StudyFile) -> bool {
    study.plot.x.is_none()
        && matches!(numeric_axes(study)[..], [x, y, ..] if axis_len(x).max(axis_len(y)) > MAX_AUTO_MAP_VALUES)
}

/// The layout, and whether the tool chose it (no `[plot] x/y`: the first two numeric axes with two
/// values or more are x and y, if neither has more than [`MAX_AUTO_MAP_VALUES`]; one such axis is a
/// profile's x).
pub fn figure_layout(study: &StudyFile) -> (Layout, bool) {
    if let (Some(x), Some(y)) = (&study.plot.x, &study.plot.y) {
        return (Layout::Maps { x: x.clone(), y: y.clone() }, false);
    }
    let numeric = numeric_axes(study);
    let layout = match numeric[..] {
        [] => Layout::Nothing,
        [x] => Layout::Profile { x: x.param.clone() },
        [x, y, ..] if axis_len(x).max(axis_len(y)) <= MAX_AUTO_MAP_VALUES => {
            Layout::Maps { x: x.param.clone(), y: y.param.clone() }
        }
        _ => Layout::Nothing,
    };
    (layout, true)
}

/// The results columns a study's report reads: the variant, the outcome, divergence and the summary's
/// own columns; the metrics it plots or analyses; the categorical axes (they name the groups), every
/// axis when it draws heatmaps, and the id of a sensitivity design. The rest stays on disk.
pub fn report_columns(study: &StudyFile) -> impl Fn(&str) -> bool + use<> {
    let mut wanted: std::collections::HashSet<String> = [
        "id",
        "variant",
        "diverged",
        "outcome",
        "outcome_reason",
        "outcome_at_s",
        "outcome_flags",
        "scenario_t0_s",
        "warnings",
        "comp_loop_gain",
        "t_r_law_active_s",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    wanted.insert(crate::study::row::REFINE_LEVEL.into());
    wanted.extend(study.plot.metrics.iter().cloned());
    let drawn = figure_layout(study).0 != Layout::Nothing;
    for a in &study.axis {
        if drawn || is_categorical(a) {
            wanted.insert(a.param.clone());
        }
    }
    if let Some(sa) = &study.sensitivity {
        wanted.insert("id".into());
        wanted.extend(sa.metrics(&study.plot).iter().cloned());
    }
    move |name: &str| wanted.contains(name)
}

/// A key column of the results: its index, its name, whether its type is text.
type KeyCol = (usize, String, bool);

/// The columns of a results file the report reads (None: the file has none of that name).
struct Columns {
    variant: usize,
    diverged: usize,
    outcome: Option<usize>,
    id: Option<usize>,
    reason: Option<usize>,
    at: Option<usize>,
    t0: Option<usize>,
    flags: Option<usize>,
    warnings: Option<usize>,
    refine_level: Option<usize>,
    /// The categorical axes, which name the summary groups.
    cat: Vec<KeyCol>,
    metrics: Vec<Option<usize>>,
    gain: Option<usize>,
    law_active: Option<usize>,
    law: Option<usize>,
    /// A figure's x and y axes and the further axes that name its cases.
    grid: Option<(usize, Option<usize>, Vec<KeyCol>)>,
}

impl Columns {
    fn find<R: std::io::Read>(rows: &Rows<R>, study: &StudyFile, path: &Path) -> Result<Self, ReportError> {
        let needs = |name: &str| rows.need(name).map_err(|e| e.in_file(path));
        let plot =
            |key: &'static str, value: &str| ReportError::PlotColumn { path: path.into(), key, value: value.into() };
        let key_col = |a: &crate::study::file::Axis| {
            Some((rows.col(&a.param)?, a.param.clone(), column(&a.param).ty == ColType::Text))
        };
        let (layout, _) = figure_layout(study);
        let (x, y) = match &layout {
            Layout::Maps { x, y } => (Some(x.as_str()), Some(y.as_str())),
            Layout::Profile { x } => (Some(x.as_str()), None),
            Layout::Nothing => (None, None),
        };
        let grid = match x {
            Some(x) => Some((
                rows.col(x).ok_or_else(|| plot("x", x))?,
                match y {
                    Some(y) => Some(rows.col(y).ok_or_else(|| plot("y", y))?),
                    None => None,
                },
                study.axis.iter().filter(|a| a.param != x && Some(a.param.as_str()) != y).filter_map(key_col).collect(),
            )),
            None => None,
        };
        let metrics: Vec<Option<usize>> = study.plot.metrics.iter().map(|m| rows.col(m)).collect();
        if grid.is_some()
            && let Some(m) = study.plot.metrics.iter().zip(&metrics).find(|(_, c)| c.is_none())
        {
            return Err(plot("metrics", m.0));
        }
        Ok(Columns {
            variant: needs("variant")?,
            diverged: needs("diverged")?,
            outcome: rows.col("outcome"),
            id: rows.col("id"),
            reason: rows.col("outcome_reason"),
            at: rows.col("outcome_at_s"),
            t0: rows.col("scenario_t0_s"),
            flags: rows.col("outcome_flags"),
            warnings: rows.col("warnings"),
            refine_level: rows.col(crate::study::row::REFINE_LEVEL),
            cat: study.axis.iter().filter(|a| is_categorical(a)).filter_map(key_col).collect(),
            metrics,
            gain: rows.col("comp_loop_gain"),
            law_active: rows.col("t_r_law_active_s"),
            law: rows.col("trid.method"),
            grid,
        })
    }
}

/// A figure's grid as it is gathered: the axis values met, each case's rows, the variants and the
/// further axes' combinations in order of first appearance.
#[derive(Default)]
struct GridAcc {
    xs: std::collections::HashSet<u64>,
    ys: std::collections::HashSet<u64>,
    cases: BTreeMap<(String, String), Case>,
    variants: Vec<String>,
    others: Vec<String>,
    // (what is already in `variants` and `others`: looked up by &str, a String made only when new)
    seen_variants: std::collections::HashSet<String>,
    seen_others: std::collections::HashSet<String>,
}

/// One row as the grid takes it.
struct GridRow<'a> {
    variant: &'a str,
    other: String,
    x: f64,
    y: f64,
    class: OutcomeClass,
    diverged: bool,
    at_bound: bool,
    values: &'a [f64],
}

impl GridAcc {
    fn add(&mut self, r: GridRow) {
        if !self.seen_variants.contains(r.variant) {
            self.seen_variants.insert(r.variant.to_string());
            self.variants.push(r.variant.to_string());
        }
        if !self.seen_others.contains(&r.other) {
            self.seen_others.insert(r.other.clone());
            self.others.push(r.other.clone());
        }
        let case = self.cases.entry((r.variant.to_string(), r.other)).or_default();
        if !r.x.is_nan() {
            self.xs.insert(r.x.to_bits());
        }
        if !r.y.is_nan() {
            self.ys.insert(r.y.to_bits());
        }
        case.x.push(r.x);
        case.y.push(r.y);
        case.class.push(r.class);
        case.diverged.push(r.diverged);
        case.at_bound.push(r.at_bound);
        case.metric.resize(r.values.len(), Vec::new());
        for (m, v) in case.metric.iter_mut().zip(r.values) {
            m.push(*v);
        }
    }

    /// The grid, its axes sorted, its panels in `plot.panel_order` (its variants first, the rest as
    /// they came).
    fn finish(mut self, order: &[String]) -> Grid {
        let sorted = |s: std::collections::HashSet<u64>| {
            let mut v: Vec<f64> = s.into_iter().map(f64::from_bits).collect();
            v.sort_by(f64::total_cmp);
            v.dedup();
            v
        };
        self.variants.sort_by_key(|v| order.iter().position(|o| o == v).unwrap_or(usize::MAX));
        Grid {
            xs: sorted(self.xs),
            ys: sorted(self.ys),
            cases: self.cases,
            variants: self.variants,
            others: self.others,
        }
    }
}

/// Reads `path` (a results CSV) once and gathers what the report of `plan`'s study needs.
pub fn aggregate(path: &Path, plan: &Plan) -> Result<Aggregates, ReportError> {
    let study = &plan.file;
    let needed = report_columns(study);
    let mut rows = Rows::open(path, &needed)?;
    let cols = Columns::find(&rows, study, path)?;
    // the T_r law of each variant, for results without a `trid.method` axis
    let law_of_variant = |v: &str| {
        plan.variants.iter().find(|x| x.0 == v).is_some_and(|x| x.1.trid.method != crate::params::TrIdMethod::Off)
    };
    let mut agg = Aggregates {
        rows: 0,
        diverged: 0,
        groups: Vec::new(),
        metric_present: cols.metrics.iter().map(Option::is_some).collect(),
        comp_gain: cols.gain.map(|_| (0, 0)),
        has_law_active: cols.law_active.is_some(),
        grid: None,
        refined: 0,
        reasons: BTreeMap::new(),
        flags: BTreeMap::new(),
        warnings: BTreeMap::new(),
    };
    let mut index: HashMap<String, usize> = HashMap::new();
    let mut law_on_of_variant: HashMap<String, bool> = HashMap::new();
    let mut grid = GridAcc::default();
    while let Some(row) = rows.next_row().map_err(|e| e.in_file(path))? {
        agg.rows += 1;
        // the grid's statistics and maps: instances refinement added sit near the edge by design
        if cols.refine_level.is_some_and(|c| row.num(c) > 0.0) {
            agg.refined += 1;
            continue;
        }
        let variant = row.cell(cols.variant);
        let g = agg.group_of(&row, variant, &cols, &mut index);
        let diverged = row.num(cols.diverged) == 1.0;
        agg.diverged += diverged as usize;
        // results before schema 3 have no outcome column: then not diverged = settled
        let class = match cols.outcome {
            Some(c) => OutcomeClass::from_name(row.cell(c)).unwrap_or(OutcomeClass::Runaway),
            None if diverged => OutcomeClass::Runaway,
            None => OutcomeClass::Settled,
        };
        let values: Vec<f64> = cols.metrics.iter().map(|c| c.map_or(f64::NAN, |c| row.num(c))).collect();
        let reason = cols.reason.map_or("", |c| row.cell(c));
        agg.tally(&row, &cols, g, class, reason);
        let group = &mut agg.groups[g];
        group.instances += 1;
        group.classes[OutcomeClass::ALL.iter().position(|c| *c == class).expect("a class")] += 1;
        if class == OutcomeClass::Settled {
            for (s, v) in group.settled.iter_mut().zip(&values) {
                s.push(*v);
            }
        }
        if let (Some(c), Some(count)) = (cols.gain, agg.comp_gain.as_mut()) {
            let gain = row.num(c);
            count.0 += (gain >= 1.0) as usize;
            count.1 += gain.is_finite() as usize;
        }
        if let Some(c) = cols.law_active {
            let on = match cols.law {
                Some(l) => row.cell(l) != "off",
                None => *law_on_of_variant.entry(variant.to_string()).or_insert_with(|| law_of_variant(variant)),
            };
            if on {
                group.law_on += 1;
                group.never_adapted += (row.num(c) == 0.0 && !diverged) as usize;
            }
        }
        if let Some((xc, yc, other_cols)) = &cols.grid {
            let key: Vec<String> =
                other_cols.iter().map(|(c, p, text)| format!("{p}={}", row.key(*c, *text))).collect();
            grid.add(GridRow {
                variant,
                other: key.join(","),
                x: row.num(*xc),
                y: yc.map_or(0.0, |c| row.num(c)),
                class,
                diverged,
                at_bound: class == OutcomeClass::Unsettled && reason == "tr_at_bound",
                values: &values,
            });
        }
    }
    if cols.grid.is_some() {
        agg.grid = Some(grid.finish(&study.plot.panel_order));
    }
    Ok(agg)
}

impl Aggregates {
    /// The summary group of a row (its variant and categorical axes' values), made when new.
    fn group_of(&mut self, row: &Row, variant: &str, cols: &Columns, index: &mut HashMap<String, usize>) -> usize {
        let mut name = variant.to_string();
        for (c, param, text) in &cols.cat {
            name += &format!(", {param}={}", row.key(*c, *text));
        }
        if let Some(&g) = index.get(&name) {
            return g;
        }
        self.groups.push(Group {
            name: name.clone(),
            variant: variant.to_string(),
            instances: 0,
            classes: [0; OutcomeClass::ALL.len()],
            settled: vec![Vec::new(); cols.metrics.len()],
            law_on: 0,
            never_adapted: 0,
        });
        index.insert(name, self.groups.len() - 1);
        self.groups.len() - 1
    }

    /// A row's reason (when it did not settle) or flags (when it did), and its warnings, counted
    /// with an example id and the scenario time.
    fn tally(&mut self, row: &Row, cols: &Columns, g: usize, class: OutcomeClass, reason: &str) {
        let id = cols.id.map_or(-1, |c| row.num(c) as i64);
        let t_scenario = cols.at.map_or(f64::NAN, |c| row.num(c)) - cols.t0.map_or(0.0, |c| row.num(c));
        if class != OutcomeClass::Settled {
            let reason = reason.to_string();
            self.reasons.entry((g, class, reason)).or_insert_with(|| Tally::new(id)).add(t_scenario);
        } else if let Some(c) = cols.flags {
            for f in row.cell(c).split(';').filter(|f| !f.is_empty()) {
                self.flags.entry((g, f.to_string())).or_insert_with(|| Tally::new(id)).add(t_scenario);
            }
        }
        if let Some(c) = cols.warnings {
            for w in row.cell(c).split(';').filter(|w| !w.is_empty()) {
                self.warnings.entry(w.to_string()).or_insert_with(|| Tally::new(id)).add(f64::NAN);
            }
        }
    }
}
