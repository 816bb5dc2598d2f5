//! A study's `[refine]` checked against its grid, and the instances refinement adds: which plane
//! (variant × values of the further axes) and lattice position an id is, and the axis values there.
//!
//! Ids: the grid keeps its ids (`0 … n_grid − 1`); a lattice position that is no grid node has the
//! id `n_grid + plane · W · H + j · W + i` on the `W × H` finest lattice of its plane, whether or not
//! a run ever evaluates it. An id is thus a function of (study, plane, position) alone, and the level
//! a position is added at is a function of the position (its coordinates' lowest set bits), so a
//! resumed run, a shard and a merge all name the same instance by the same id.

use super::axes::{AxisValue, ResolvedAxis, num_range};
use super::error::{StudyError, field};
use super::file::{Refine, StudyFile};
use super::refine::Pos;
use super::results::{Cell, ColType, END_COLUMNS, METRIC_COLUMNS, window_columns};
use crate::model::{Outcome, OutcomeClass};
use crate::params::Config;

/// The default depth when `[refine]` gives no finest resolution: an eighth of a coarse cell.
pub const DEFAULT_LEVELS: u32 = 3;
/// At most this many halvings of a coarse cell (1/1024).
pub const MAX_LEVELS: u32 = 10;

/// When an instance counts as failing: its outcome class is one of a set, or a metric lies past a
/// level (or is missing: the run reached no steady state), or either.
#[derive(Clone, Debug, PartialEq)]
pub struct Criterion {
    pub classes: Vec<OutcomeClass>,
    pub metric: Option<Level>,
}

/// A metric and the level past which an instance fails.
#[derive(Clone, Debug, PartialEq)]
pub struct Level {
    pub metric: String,
    /// Fails above the level (else below it).
    pub above: bool,
    pub level: f64,
}

impl Criterion {
    /// The results columns it reads, in the order [`Criterion::holds`] takes their cells.
    pub fn columns(&self) -> Vec<&str> {
        let class = (!self.classes.is_empty()).then_some("outcome");
        class.into_iter().chain(self.metric.as_ref().map(|m| m.metric.as_str())).collect()
    }

    /// Whether it holds for a row's cells of [`Criterion::columns`] as the CSV holds them (the run
    /// decides on the same text, so a resumed or merged run decides alike).
    pub fn holds(&self, cells: &[&str]) -> bool {
        let mut cells = cells.iter();
        let class = !self.classes.is_empty()
            && cells.next().and_then(|c| OutcomeClass::from_name(c)).is_some_and(|c| self.classes.contains(&c));
        let metric = self.metric.as_ref().is_some_and(|m| {
            let v = cells.next().and_then(|c| c.parse::<f64>().ok()).unwrap_or(f64::NAN);
            v.is_nan() || if m.above { v > m.level } else { v < m.level }
        });
        class || metric
    }

    /// Whether it holds for an outcome: decided on the results cells the run writes for it, so a
    /// value read back from results.csv decides alike.
    pub fn holds_outcome(&self, o: &Outcome, cfg: &Config) -> bool {
        let cells: Vec<String> = self
            .columns()
            .into_iter()
            .map(|name| match METRIC_COLUMNS.iter().chain(END_COLUMNS).find(|m| m.name == name) {
                Some(m) => m.cell(o, cfg).csv(),
                None => {
                    let (_, w, m) = window_columns().find(|w| w.0 == name).expect("the criterion's column (checked)");
                    Cell::Float(m.cell(o.windows.get(w))).csv()
                }
            })
            .collect();
        self.holds(&cells.iter().map(String::as_str).collect::<Vec<_>>())
    }

    /// In words: "outcome ∈ {runaway, tripped} or ss_speed_err_max_pct > 1 (or missing)".
    pub fn describe(&self) -> String {
        let class = (!self.classes.is_empty())
            .then(|| format!("outcome ∈ {{{}}}", self.classes.iter().map(|c| c.name()).collect::<Vec<_>>().join(", ")));
        let metric = self
            .metric
            .as_ref()
            .map(|m| format!("{} {} {} (or missing)", m.metric, if m.above { ">" } else { "<" }, m.level));
        class.into_iter().chain(metric).collect::<Vec<_>>().join(" or ")
    }
}

/// A validated `[refine]`.
#[derive(Clone, Debug)]
pub struct RefinePlan {
    /// The refined axes' indices in the plan's axes.
    pub kx: usize,
    pub ky: usize,
    pub levels: u32,
    pub budget: u64,
    pub criterion: Criterion,
    /// Split the neighbours of marked cells too (`[refine] halo`).
    pub halo: bool,
    /// Coarse nodes per refined axis.
    pub nx: u32,
    pub ny: u32,
    /// The grid's instances.
    pub n_grid: u64,
    /// Planes: variants × the values of the further axes.
    pub n_planes: u64,
}

impl RefinePlan {
    /// The finest lattice's nodes per plane, (W, H).
    pub fn lattice(&self) -> (u64, u64) {
        ((((self.nx - 1) as u64) << self.levels) + 1, (((self.ny - 1) as u64) << self.levels) + 1)
    }

    /// The coarse cells of every plane: `n_planes · (nx − 1) · (ny − 1)`, numbered plane by plane,
    /// row by row (what a shard takes a contiguous range of).
    pub fn n_cells(&self) -> u64 {
        self.n_planes * (self.nx - 1) as u64 * (self.ny - 1) as u64
    }

    /// The coarse cells shard `shard` refines: a contiguous range of them; with the halo whole
    /// planes (a cell's refinement then depends on its neighbours', so a plane is not split).
    pub fn shard_cells(&self, shard: super::manifest::Shard) -> (u64, u64) {
        if self.halo {
            let per = self.n_cells() / self.n_planes.max(1);
            let (p0, p1) = shard.range(self.n_planes);
            (p0 * per, p1 * per)
        } else {
            shard.range(self.n_cells())
        }
    }

    /// Cell number `c` as (plane, (a, b)).
    pub fn cell(&self, c: u64) -> (u64, (u32, u32)) {
        let per = (self.nx - 1) as u64 * (self.ny - 1) as u64;
        let r = c % per;
        (c / per, ((r % (self.nx - 1) as u64) as u32, (r / (self.nx - 1) as u64) as u32))
    }

    /// The level a lattice position is added at (0: a grid node).
    pub fn level_of(&self, (i, j): Pos) -> u32 {
        let low = |v: u32| if v == 0 { self.levels } else { v.trailing_zeros().min(self.levels) };
        self.levels - low(i).min(low(j))
    }

    /// The id of the instance at `pos` of plane `plane`.
    pub fn id(&self, axes: &[ResolvedAxis], plane: u64, pos: Pos) -> u64 {
        let s0 = 1u32 << self.levels;
        if pos.0.is_multiple_of(s0) && pos.1.is_multiple_of(s0) {
            return self.grid_id(axes, plane, (pos.0 / s0, pos.1 / s0));
        }
        let (w, h) = self.lattice();
        self.n_grid + plane * w * h + pos.1 as u64 * w + pos.0 as u64
    }

    /// The grid id of plane `plane`'s coarse node `(a, b)` (ids: variant × axes, the last fastest).
    fn grid_id(&self, axes: &[ResolvedAxis], plane: u64, (a, b): (u32, u32)) -> u64 {
        // the plane's picks of the further axes, the last fastest, and its variant
        let mut rest = plane;
        let mut picks = vec![0u64; axes.len()];
        for k in (0..axes.len()).rev() {
            if k == self.kx || k == self.ky {
                continue;
            }
            picks[k] = rest % axes[k].values.len() as u64;
            rest /= axes[k].values.len() as u64;
        }
        picks[self.kx] = a as u64;
        picks[self.ky] = b as u64;
        axes.iter().zip(&picks).fold(rest, |id, (ax, &p)| id * ax.values.len() as u64 + p)
    }

    /// A refined id's plane and position (`None` for a grid id or one past the lattices).
    pub fn locate(&self, id: u64) -> Option<(u64, Pos)> {
        let (w, h) = self.lattice();
        let r = id.checked_sub(self.n_grid)?;
        (r < self.n_planes * w * h).then(|| (r / (w * h), (((r % (w * h)) % w) as u32, ((r % (w * h)) / w) as u32)))
    }

    /// A grid id's plane and coarse node.
    pub fn plane_of_grid(&self, axes: &[ResolvedAxis], id: u64) -> (u64, (u32, u32)) {
        let mut rest = id;
        let mut picks = vec![0u64; axes.len()];
        for k in (0..axes.len()).rev() {
            picks[k] = rest % axes[k].values.len() as u64;
            rest /= axes[k].values.len() as u64;
        }
        let plane = (0..axes.len())
            .filter(|&k| k != self.kx && k != self.ky)
            .fold(rest, |p, k| p * axes[k].values.len() as u64 + picks[k]);
        (plane, (picks[self.kx] as u32, picks[self.ky] as u32))
    }

    /// The value of an axis at lattice coordinate `c` (finest units): the grid's value on a node,
    /// between two of them linear (geometric on a logspace axis).
    pub fn value(&self, axis: &ResolvedAxis, c: u32) -> f64 {
        self.value_at(axis, c as f64)
    }

    /// [`RefinePlan::value`] at a coordinate between lattice nodes (an edge's midpoint).
    pub fn value_at(&self, axis: &ResolvedAxis, c: f64) -> f64 {
        let (lo, hi, f) = self.bracket(axis, c);
        if f == 0.0 {
            lo
        } else if axis.log {
            (lo.ln() + f * (hi.ln() - lo.ln())).exp()
        } else {
            lo + f * (hi - lo)
        }
    }

    /// Where a figure drawn over the coarse cells places coordinate `c`: linear between the two
    /// grid values around it (as a map's cells are drawn).
    pub fn plot_value(&self, axis: &ResolvedAxis, c: f64) -> f64 {
        let (lo, hi, f) = self.bracket(axis, c);
        lo + f * (hi - lo)
    }

    /// The grid values around coordinate `c` and the fraction of the way between them (the last
    /// value's bracket is itself).
    fn bracket(&self, axis: &ResolvedAxis, c: f64) -> (f64, f64, f64) {
        let s0 = (1u32 << self.levels) as f64;
        let last = axis.values.len() - 1;
        let a = ((c / s0).floor() as usize).min(last);
        let f = c / s0 - a as f64;
        let lo = num(&axis.values[a]);
        if f == 0.0 || a == last {
            return (lo, lo, 0.0);
        }
        (lo, num(&axis.values[a + 1]), f)
    }

    /// The finest spacing reached at `level` on each refined axis, in words (the largest coarse
    /// gap over 2^level; a ratio on a logspace axis).
    pub fn spacing_words(&self, axes: &[ResolvedAxis], level: u32) -> [String; 2] {
        [self.kx, self.ky].map(|k| {
            let a = &axes[k];
            let v: Vec<f64> = a.values.iter().map(num).collect();
            let div = (1u64 << level) as f64;
            if a.log {
                let r = v.windows(2).map(|w| w[1] / w[0]).fold(1.0f64, f64::max);
                format!("×{}", fmt_sig(r.powf(1.0 / div)))
            } else {
                let g = v.windows(2).map(|w| w[1] - w[0]).fold(0.0f64, f64::max);
                fmt_sig(g / div)
            }
        })
    }
}

fn num(v: &AxisValue) -> f64 {
    v.as_f64().expect("a refined axis is numeric (checked)")
}

/// Four significant digits, trailing zeros dropped.
fn fmt_sig(x: f64) -> String {
    let t = format!("{:.4e}", x);
    let v: f64 = t.parse().unwrap_or(x);
    format!("{v}")
}

/// Checks `[refine]` against the resolved grid: two distinct numeric axes of two or more rising
/// values, a criterion, a finest resolution, a budget; no random draws.
pub fn check_refine(
    file: &StudyFile,
    axes: &[ResolvedAxis],
    n_variants: usize,
    n_grid: u64,
) -> Result<Option<RefinePlan>, StudyError> {
    let Some(r) = &file.refine else { return Ok(None) };
    if file.monte_carlo.is_some() || file.sensitivity.is_some() {
        let what = if file.monte_carlo.is_some() { "[monte_carlo]" } else { "[sensitivity]" };
        return Err(field(
            "refine",
            what,
            "refines a grid's cells, and random draws make every cell's outcome a distribution: remove one of the two",
        ));
    }
    let kx = refined_axis(axes, "refine.x", &r.x)?;
    let ky = refined_axis(axes, "refine.y", &r.y)?;
    if kx == ky {
        return Err(field("refine.y", &r.y, "is refine.x as well: give two different axes"));
    }
    if r.fails.is_none() && r.metric.is_none() {
        return Err(field(
            "refine",
            "no criterion",
            "give fails = [outcome classes], or metric = \"…\" with above = or below = a level, or both",
        ));
    }
    let classes = failing_classes(r)?;
    let metric = metric_level(r)?;
    let criterion = Criterion { classes, metric };
    let levels = levels_for(r, axes, kx, ky)?;
    let n_planes = n_grid / (axes[kx].values.len() * axes[ky].values.len()) as u64;
    debug_assert_eq!(n_planes % n_variants.max(1) as u64, 0);
    let plan = RefinePlan {
        kx,
        ky,
        levels,
        budget: r.budget.unwrap_or(u64::MAX),
        criterion,
        halo: r.halo,
        nx: axes[kx].values.len() as u32,
        ny: axes[ky].values.len() as u32,
        n_grid,
        n_planes,
    };
    if let Some(b) = r.budget
        && b < n_grid
    {
        return Err(field("refine.budget", b, format!("is below the grid's own {n_grid} instances")));
    }
    let (w, h) = plan.lattice();
    let top = n_planes.checked_mul(w * h).and_then(|x| x.checked_add(n_grid));
    if top.is_none_or(|t| t > u32::MAX as u64) {
        return Err(field(
            "refine",
            format!("{n_planes} planes of {w} × {h} lattice nodes"),
            "more than 2^32 instance ids (they key the noise as 32-bit words): refine less finely or fewer planes",
        ));
    }
    Ok(Some(plan))
}

/// The axis `param` of `refine.x` / `refine.y` (`key`): one of the study's numeric, non-integer axes
/// with two or more rising values.
fn refined_axis(axes: &[ResolvedAxis], key: &str, param: &str) -> Result<usize, StudyError> {
    let k = axes.iter().position(|a| a.param == param).ok_or_else(|| {
        let names: Vec<&str> = axes.iter().map(|a| a.param.as_str()).collect();
        field(
            key,
            param,
            format!(
                "is not one of the study's [[axis]] params ({})",
                if names.is_empty() { "none".into() } else { names.join(", ") }
            ),
        )
    })?;
    let a = &axes[k];
    if a.categorical || a.values.iter().any(|v| v.as_f64().is_none()) {
        return Err(field(key, param, "is a categorical axis: refinement needs values in between"));
    }
    if num_range(param).is_some_and(|r| r.3) {
        return Err(field(key, param, "is an integer parameter: there are no values between its grid values"));
    }
    if a.values.len() < 2 {
        return Err(field(key, param, "has one value: refinement needs two or more"));
    }
    let v: Vec<f64> = a.values.iter().map(num).collect();
    if v.windows(2).any(|w| w[0] >= w[1] || w[0].is_nan() || w[1].is_nan()) {
        return Err(field(key, param, "its values must rise from first to last to be refined between"));
    }
    Ok(k)
}

/// `refine.fails`: the outcome classes that count as failing, each named once, not every class.
fn failing_classes(r: &Refine) -> Result<Vec<OutcomeClass>, StudyError> {
    let mut classes = Vec::new();
    if let Some(names) = &r.fails {
        if names.is_empty() {
            return Err(field("refine.fails", "[]", "empty: name the outcome classes that count as failing"));
        }
        for (j, n) in names.iter().enumerate() {
            let key = format!("refine.fails[{j}]");
            let c = OutcomeClass::from_name(n).ok_or_else(|| {
                let all: Vec<&str> = OutcomeClass::ALL.iter().map(|c| c.name()).collect();
                field(&key, n, format!("not an outcome class ({})", all.join(", ")))
            })?;
            if classes.contains(&c) {
                return Err(field(key, n, "names a class twice"));
            }
            classes.push(c);
        }
        if classes.len() == OutcomeClass::ALL.len() {
            return Err(field("refine.fails", "every class", "every instance would fail: there is no edge to find"));
        }
    }
    Ok(classes)
}

/// `refine.metric` with `above` or `below`: a numeric results column and a finite level.
fn metric_level(r: &Refine) -> Result<Option<Level>, StudyError> {
    Ok(match &r.metric {
        None => {
            if r.above.is_some() || r.below.is_some() {
                return Err(field(
                    "refine.above",
                    "without metric",
                    "above/below give a metric's level: name the metric",
                ));
            }
            None
        }
        Some(m) => {
            let numeric = METRIC_COLUMNS
                .iter()
                .chain(END_COLUMNS)
                .find(|c| c.name == m)
                .map(|c| c.ty)
                .or_else(|| window_columns().find(|w| &w.0 == m).map(|_| ColType::Float));
            if !matches!(numeric, Some(ColType::Float | ColType::Int)) {
                return Err(field("refine.metric", m, "is not a numeric results column (see results.schema.json)"));
            }
            let (above, level) = match (r.above, r.below) {
                (Some(l), None) => (true, l),
                (None, Some(l)) => (false, l),
                _ => return Err(field("refine.metric", m, "give exactly one of above = or below = a level")),
            };
            if !level.is_finite() {
                return Err(field(if above { "refine.above" } else { "refine.below" }, level, "needs a finite level"));
            }
            Some(Level { metric: m.clone(), above, level })
        }
    })
}

/// The halvings of a coarse cell that reach the finest resolution asked for on both axes.
fn levels_for(r: &super::file::Refine, axes: &[ResolvedAxis], kx: usize, ky: usize) -> Result<u32, StudyError> {
    let (targets, key) = match (r.finest_fraction, r.finest_step) {
        (Some(_), Some(_)) => {
            return Err(field("refine", "finest_fraction and finest_step", "give one finest resolution, not both"));
        }
        (None, None) => return Ok(DEFAULT_LEVELS),
        (Some(f), None) => ([f.0, f.1], "refine.finest_fraction"),
        (None, Some(s)) => ([s.0, s.1], "refine.finest_step"),
    };
    let mut levels = 0;
    for (n, (k, t)) in [kx, ky].into_iter().zip(targets).enumerate() {
        let a = &axes[k];
        let v: Vec<f64> = a.values.iter().map(num).collect();
        let fraction = key.ends_with("fraction");
        if !(t > 0.0 && t.is_finite()) || (fraction && t > 1.0) {
            let range = if fraction { "in (0, 1]" } else { "> 0" };
            return Err(field(format!("{key}[{n}]"), t, format!("needs a finite spacing {range}")));
        }
        // the largest coarse gap, as the target measures it
        let gap = if a.log {
            if !fraction {
                return Err(field(
                    format!("{key}[{n}]"),
                    t,
                    format!("{} is a logspace axis: give finest_fraction (of its logarithm's range)", a.param),
                ));
            }
            let span = (v[v.len() - 1] / v[0]).ln();
            v.windows(2).map(|w| (w[1] / w[0]).ln() / span).fold(0.0, f64::max)
        } else if fraction {
            let span = v[v.len() - 1] - v[0];
            v.windows(2).map(|w| (w[1] - w[0]) / span).fold(0.0, f64::max)
        } else {
            v.windows(2).map(|w| w[1] - w[0]).fold(0.0, f64::max)
        };
        let need = (gap / t * (1.0 - 1e-9)).log2().ceil().max(0.0) as u32;
        if need > MAX_LEVELS {
            return Err(field(
                format!("{key}[{n}]"),
                t,
                format!(
                    "needs {need} halvings of a coarse cell of {}; at most {MAX_LEVELS}: refine a finer grid",
                    a.param
                ),
            ));
        }
        levels = levels.max(need);
    }
    if levels == 0 {
        return Err(field(key, "", "the grid is already that fine: there is nothing to refine"));
    }
    Ok(levels)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn axis(param: &str, values: &[f64], log: bool) -> ResolvedAxis {
        ResolvedAxis {
            param: param.into(),
            values: values.iter().map(|&v| AxisValue::Num(v)).collect(),
            categorical: false,
            log,
        }
    }

    #[test]
    fn ids_name_one_instance_per_plane_and_position_and_levels_follow_the_position() {
        let axes =
            vec![axis("a", &[1.0, 2.0, 3.0], false), axis("b", &[0.0, 1.0], false), axis("c", &[1.0, 4.0], true)];
        // refine a × c; b is a further axis; 2 variants → 4 planes
        let rp = RefinePlan {
            kx: 0,
            ky: 2,
            levels: 2,
            budget: u64::MAX,
            criterion: Criterion { classes: vec![OutcomeClass::Runaway], metric: None },
            halo: false,
            nx: 3,
            ny: 2,
            n_grid: 2 * 3 * 2 * 2,
            n_planes: 4,
        };
        assert_eq!(rp.lattice(), (9, 5));
        let mut seen = std::collections::HashSet::new();
        for plane in 0..4 {
            for j in 0..5 {
                for i in 0..9 {
                    let id = rp.id(&axes, plane, (i, j));
                    assert!(seen.insert(id), "id {id} twice");
                    match rp.locate(id) {
                        Some(back) => assert_eq!(back, (plane, (i, j))),
                        None => {
                            assert!(id < rp.n_grid && i % 4 == 0 && j % 4 == 0);
                            assert_eq!(rp.plane_of_grid(&axes, id), (plane, (i / 4, j / 4)));
                        }
                    }
                }
            }
        }
        assert!((0..rp.n_grid).all(|id| seen.contains(&id)), "every grid id is some plane's node");
        assert_eq!(rp.level_of((0, 4)), 0);
        assert_eq!(rp.level_of((2, 0)), 1);
        assert_eq!(rp.level_of((2, 3)), 2);
        // values: linear on a, geometric on c, the grid's own on nodes
        assert_eq!(rp.value(&axes[0], 4), 2.0);
        assert!((rp.value(&axes[0], 5) - 2.25).abs() < 1e-15);
        assert!((rp.value(&axes[2], 2) - 2.0).abs() < 1e-12);
        assert!((rp.plot_value(&axes[2], 2.0) - 2.5).abs() < 1e-12);
    }

    #[test]
    fn the_criterion_reads_a_results_cell() {
        let c = Criterion { classes: vec![OutcomeClass::Runaway, OutcomeClass::LimitCycle], metric: None };
        assert_eq!(c.columns(), ["outcome"]);
        assert!(c.holds(&["runaway"]) && c.holds(&["limit_cycle"]) && !c.holds(&["settled"]));
        let level = |above| Some(Level { metric: "x".into(), above, level: 0.2 });
        let m = Criterion { classes: vec![], metric: level(true) };
        assert!(m.holds(&["0.3"]) && m.holds(&[""]) && !m.holds(&["0.2"]) && !m.holds(&["0.1"]));
        let b = Criterion { classes: vec![], metric: level(false) };
        assert!(b.holds(&["0.1"]) && b.holds(&[""]) && !b.holds(&["0.3"]));
        // both: a class in the set, or the metric past its level
        let both = Criterion { classes: vec![OutcomeClass::Tripped], metric: level(true) };
        assert_eq!(both.columns(), ["outcome", "x"]);
        assert!(
            both.holds(&["tripped", "0.1"]) && both.holds(&["settled", "31.4"]) && !both.holds(&["settled", "0.1"])
        );
        assert_eq!(both.describe(), "outcome ∈ {tripped} or x > 0.2 (or missing)");
    }
}
