//! A refined study's edge, from its results alone: the refinement replayed over results.csv (each
//! round's positions looked up instead of run), so a finished run, a resumed one and a merge of
//! shards all give the edge the same way; written as boundary.csv, one row per lattice edge whose
//! two ends disagree.

use super::axes::AxisValue;
use super::error::StudyError;
use super::expand::Plan;
use super::manifest::{Manifest, ManifestError};
use super::refine::{Refiner, refine_planes};
use super::refine_plan::RefinePlan;
use super::refine_run::{budget_of, planes_of, read_values};
use super::results::ResultsError;
use std::path::{Path, PathBuf};

/// Why a refined study's edge could not be replayed or checked against a uniform grid.
#[derive(Debug, thiserror::Error)]
pub enum BoundaryError {
    #[error(transparent)]
    Manifest(#[from] ManifestError),
    #[error(transparent)]
    Study(#[from] StudyError),
    #[error(transparent)]
    Results(#[from] ResultsError),
    #[error("{}: grid instance {id} is missing: the results are incomplete", path.display())]
    Incomplete { path: PathBuf, id: u64 },
    #[error("{}: not a refined study", .0.display())]
    NotRefined(PathBuf),
    /// The uniform grid's folder does not hold the refined study's lattice.
    #[error("{}: {what}", grid.display())]
    Grid { grid: PathBuf, what: String },
}

/// One plane's refinement, replayed.
#[derive(Debug)]
pub struct PlaneEdge {
    pub plane: u64,
    pub variant: String,
    /// The further axes' values (every axis but the two refined ones), as (param, value).
    pub others: Vec<(String, AxisValue)>,
    pub refiner: Refiner,
}

/// A refined folder's edge.
#[derive(Debug)]
pub struct Replayed {
    pub planes: Vec<PlaneEdge>,
    /// The finest level every plane reached, and the rounds' instance counts.
    pub level: u32,
    pub rounds: Vec<usize>,
    /// Distinct instances the results hold.
    pub instances: u64,
    /// Why the replay stopped before the finest level, when the results say so (a budget).
    pub stopped: Option<String>,
}

/// Replays the refinement of cells `[lo, hi)` over the results at `results`.
pub fn replay(plan: &Plan, rp: &RefinePlan, results: &Path, cells: (u64, u64)) -> Result<Replayed, BoundaryError> {
    let values = read_values(results, &rp.criterion)?;
    let (planes, mut refiners) = planes_of(rp, cells);
    let budget = budget_of(rp, cells);
    let mut done_level = 0;
    let mut missing: Option<(u64, u32)> = None;
    let ended = refine_planes(&mut refiners, rp.levels, budget, |todo, level| {
        let mut out = Vec::with_capacity(todo.len());
        for &(g, pos) in todo {
            let id = rp.id(&plan.axes, planes[g], pos);
            match values.get(&id) {
                Some(&v) => out.push(v),
                None => {
                    missing = Some((id, level));
                    return Err(());
                }
            }
        }
        done_level = level;
        Ok(out)
    });
    let (level, rounds, stopped) = match (ended, missing) {
        (Ok(e), _) => {
            let why = e.budget_hit.then(|| format!("the budget of {budget} instances"));
            (e.level, e.rounds, why)
        }
        (Err(()), Some((id, 0))) => {
            return Err(BoundaryError::Incomplete { path: results.to_path_buf(), id });
        }
        (Err(()), Some((id, l))) => (
            done_level,
            Vec::new(),
            Some(format!("instance {id} of level {l} is not in the results (a shard's budget)")),
        ),
        (Err(()), None) => unreachable!("the lookup fails only on a missing instance"),
    };
    let planes = planes
        .iter()
        .zip(refiners)
        .map(|(&plane, refiner)| {
            let spec = plan.instance(rp.id(&plan.axes, plane, (0, 0)))?;
            let others = spec
                .inputs
                .iter()
                .enumerate()
                .filter(|(k, _)| *k != rp.kx && *k != rp.ky)
                .map(|(_, iv)| iv.clone())
                .collect();
            Ok(PlaneEdge { plane, variant: spec.variant, others, refiner })
        })
        .collect::<Result<Vec<_>, BoundaryError>>()?;
    Ok(Replayed { planes, level, rounds, instances: values.len() as u64, stopped })
}

impl Replayed {
    /// boundary.csv's text: per plane (variant, further axes), each lattice edge whose ends
    /// disagree: its midpoint (the refined axes' values), the axis the bracket spans, the bracket's
    /// two ends on it and which end fails.
    pub fn csv(&self, plan: &Plan, rp: &RefinePlan) -> String {
        let (ax, ay) = (&plan.axes[rp.kx], &plan.axes[rp.ky]);
        let mut head = vec!["variant".to_string()];
        if let Some(p) = self.planes.first() {
            head.extend(p.others.iter().map(|o| o.0.clone()));
        }
        head.extend([ax.param.clone(), ay.param.clone()]);
        head.extend(["bracket_axis", "bracket_lo", "bracket_hi", "fails_at", "level"].map(String::from));
        let mut out = super::results::csv_line(&head);
        out.push('\n');
        for p in &self.planes {
            for e in p.refiner.boundary() {
                let (mx, my) = e.mid();
                let (axis, lo, hi) = if e.along_x() { (ax, e.a.0, e.b.0) } else { (ay, e.a.1, e.b.1) };
                let mut row = vec![p.variant.clone()];
                row.extend(p.others.iter().map(|o| o.1.to_string()));
                row.extend([rp.value_at(ax, mx), rp.value_at(ay, my)].map(|v| format!("{v}")));
                row.push(axis.param.clone());
                row.push(format!("{}", rp.value(axis, lo)));
                row.push(format!("{}", rp.value(axis, hi)));
                row.push(if e.fails_at_a { "lo" } else { "hi" }.into());
                row.push(self.level.to_string());
                out += &super::results::csv_line(&row);
                out.push('\n');
            }
        }
        out
    }

    /// A plane's edge as polylines, in finest lattice units.
    pub fn polylines(plane: &PlaneEdge) -> Vec<Vec<(f64, f64)>> {
        chain(&plane.refiner.segments())
    }

    /// Points on the edge, all planes.
    pub fn points(&self) -> usize {
        self.planes.iter().map(|p| p.refiner.boundary().len()).sum()
    }

    /// The instances a uniform grid at the reached resolution would take over these planes.
    pub fn uniform_equivalent(&self, rp: &RefinePlan) -> u64 {
        let side = |n: u32| (((n - 1) as u64) << self.level) + 1;
        self.planes.len() as u64 * side(rp.nx) * side(rp.ny)
    }

    /// The summary's statement: "edge located to ±… with N instances, a uniform grid of equal
    /// resolution would take M".
    pub fn statement(&self, plan: &Plan, rp: &RefinePlan) -> String {
        let [dx, dy] = rp.spacing_words(&plan.axes, self.level);
        let half = |w: &str| match w.strip_prefix('×') {
            // a logspace axis: half a step is the square root of its ratio
            Some(r) => format!("×{}", fmt4(r.parse::<f64>().unwrap_or(f64::NAN).sqrt())),
            None => format!("±{}", fmt4(w.parse::<f64>().unwrap_or(f64::NAN) / 2.0)),
        };
        let uniform = self.uniform_equivalent(rp);
        let mut s = format!(
            "Edge ({}) located to {} in {} and {} in {} (level {} of {}: 1/{} of a grid cell) with {} instances; a uniform grid of equal resolution would take {} ({:.1} %). {} points on the edge over {} plane(s).",
            rp.criterion.describe(),
            half(&dx),
            plan.axes[rp.kx].param,
            half(&dy),
            plan.axes[rp.ky].param,
            self.level,
            rp.levels,
            1u64 << self.level,
            self.instances,
            uniform,
            100.0 * self.instances as f64 / uniform.max(1) as f64,
            self.points(),
            self.planes.len()
        );
        if let Some(why) = &self.stopped {
            s += &format!(" Refinement stopped at level {} by {why}.", self.level);
        }
        s
    }
}

fn fmt4(x: f64) -> String {
    let t = format!("{:.3e}", x);
    format!("{}", t.parse::<f64>().unwrap_or(x))
}

/// Segments joined where they share an end (marching squares' segments meet at edge midpoints),
/// into polylines.
pub fn chain(segments: &[[(f64, f64); 2]]) -> Vec<Vec<(f64, f64)>> {
    use std::collections::HashMap;
    let key = |p: (f64, f64)| ((p.0 * 2.0) as i64, (p.1 * 2.0) as i64);
    let mut at: HashMap<(i64, i64), Vec<usize>> = HashMap::new();
    for (k, s) in segments.iter().enumerate() {
        for p in s {
            at.entry(key(*p)).or_default().push(k);
        }
    }
    let mut used = vec![false; segments.len()];
    let mut out = Vec::new();
    // from a free end first (an open line), then around closed loops
    let mut order: Vec<usize> = (0..segments.len()).collect();
    order.sort_by_key(|&k| segments[k].iter().all(|p| at[&key(*p)].len() > 1));
    for start in order {
        if used[start] {
            continue;
        }
        used[start] = true;
        let s = segments[start];
        let (first, second) = if at[&key(s[1])].len() == 1 { (s[1], s[0]) } else { (s[0], s[1]) };
        let mut line = vec![first, second];
        let mut end = second;
        while let Some(&k) = at[&key(end)].iter().find(|&&k| !used[k]) {
            used[k] = true;
            let t = segments[k];
            end = if key(t[0]) == key(end) { t[1] } else { t[0] };
            line.push(end);
        }
        out.push(line);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::chain;

    #[test]
    fn segments_chain_into_open_lines_and_closed_loops() {
        // an open line of three segments, given out of order and turned, and a closed square
        let segs = [
            [(1.0, 0.5), (2.0, 0.5)],
            [(0.0, 0.5), (1.0, 0.5)],
            [(3.0, 0.5), (2.0, 0.5)],
            [(10.0, 10.0), (11.0, 10.0)],
            [(11.0, 10.0), (11.0, 11.0)],
            [(11.0, 11.0), (10.0, 11.0)],
            [(10.0, 11.0), (10.0, 10.0)],
        ];
        let mut lines = chain(&segs);
        lines.sort_by_key(|l| l.len());
        assert_eq!(lines.len(), 2);
        let open = &lines[0];
        assert_eq!(open.len(), 4);
        let ends = [open[0].0, open[3].0];
        assert!(ends.contains(&0.0) && ends.contains(&3.0), "{open:?}");
        assert_eq!(lines[1].len(), 5);
        assert_eq!(lines[1][0], lines[1][4]);
    }
}

/// A refined folder's edge against a uniform grid's over the same plane at the refined resolution
/// (`mrasweep edge-check`): the grid's edges (neighbouring nodes that disagree) that the refined
/// edge has within its bracket, and the other way round.
#[derive(Clone, Debug, serde::Serialize)]
pub struct EdgeCheck {
    pub level: u32,
    pub planes: usize,
    pub refined_instances: u64,
    pub grid_instances: u64,
    /// Edges of the uniform grid, and how many of them have a refined edge point within one finest
    /// spacing (the bracket).
    pub grid_edges: usize,
    pub grid_edges_matched: usize,
    /// Refined edge points, and how many have a grid edge within one finest spacing.
    pub refined_edges: usize,
    pub refined_edges_matched: usize,
    /// Nodes both ran, and how many of them disagree (the two runs' instance ids, hence noise
    /// sequences, differ).
    pub common_nodes: usize,
    pub node_disagreements: usize,
    /// Grid edges missed inside a coarse cell whose four corners agree: features smaller than the
    /// coarse grid (islands, thin strips), which refinement never looks into by design.
    pub missed_unseen_by_grid: usize,
    /// Grid edges between two regions (4-connected areas of one value on the uniform grid) that
    /// each reach a grid node of the coarse grid — the edges refinement can see at all — and of
    /// them matched. The rest bound an island or strip that no coarse node lies in.
    pub grid_edges_seen: usize,
    pub grid_edges_seen_matched: usize,
    /// Per plane: (variant and further axes, grid edges, of them matched, refined edges, of them
    /// matched).
    pub per_plane: Vec<(String, usize, usize, usize, usize)>,
    /// A few grid edges the refinement missed: (variant, x, y) of their midpoints.
    pub missed: Vec<(String, f64, f64)>,
}

/// Compares the refined folder `refined` with the uniform grid's folder `grid` (a study with the
/// same variants and further axes, and the refined axes at (n − 1)·2^level + 1 values over the same
/// ranges).
pub fn edge_check(refined: &Path, grid: &Path) -> Result<EdgeCheck, BoundaryError> {
    use std::collections::HashSet;
    let (mr, mg) = (Manifest::read(refined)?, Manifest::read(grid)?);
    let plan = super::expand::plan_unvalidated(mr.study.clone())?;
    let rp = plan.refine.as_ref().ok_or_else(|| BoundaryError::NotRefined(refined.to_path_buf()))?;
    let gplan = super::expand::plan_unvalidated(mg.study.clone())?;
    let off = |what: String| BoundaryError::Grid { grid: grid.to_path_buf(), what };
    let off = &off;
    let cells = mr.refine.as_ref().map_or((0, rp.n_cells()), |r| r.cells);
    let rep = replay(&plan, rp, &refined.join("results.csv"), cells)?;
    let (ax, ay) = (&plan.axes[rp.kx], &plan.axes[rp.ky]);
    let shift = rp.levels - rep.level; // lattice units per step of the reached level
    let side = |n: u32| (((n - 1) as usize) << rep.level) + 1;
    let index_of = |a: &super::axes::ResolvedAxis, n: u32| lattice_index(&gplan, rp, a, side(n), rep.level, &off);
    let (xi, yi) = (index_of(ax, rp.nx)?, index_of(ay, rp.ny)?);
    let others: Vec<String> =
        rep.planes.first().map(|p| p.others.iter().map(|o| o.0.clone()).collect()).unwrap_or_default();
    let (gvals, grid_instances) = grid_values(grid, rp, (&ax.param, &ay.param), &others, (&xi, &yi), &off)?;
    let step = 1u32 << shift;
    let (w, h) = (((rp.nx - 1) << rp.levels) + 1, ((rp.ny - 1) << rp.levels) + 1);
    let mut check = EdgeCheck {
        level: rep.level,
        planes: rep.planes.len(),
        refined_instances: rep.instances,
        grid_instances,
        grid_edges: 0,
        grid_edges_matched: 0,
        refined_edges: 0,
        refined_edges_matched: 0,
        common_nodes: 0,
        node_disagreements: 0,
        missed_unseen_by_grid: 0,
        grid_edges_seen: 0,
        grid_edges_seen_matched: 0,
        per_plane: Vec::new(),
        missed: Vec::new(),
    };
    let s0 = 1u32 << rp.levels;
    for plane in &rep.planes {
        let key = std::iter::once(plane.variant.clone())
            .chain(plane.others.iter().map(|o| norm(&o.1.to_string())))
            .collect::<Vec<_>>()
            .join("|");
        let g = |p: (u32, u32)| gvals.get(&(key.clone(), p)).copied();
        // the uniform grid's values of this plane, by node index at the reached level
        let (gw, gh) = (((w - 1) / step + 1) as usize, ((h - 1) / step + 1) as usize);
        let mut field = vec![false; gw * gh];
        for j in 0..gh {
            for i in 0..gw {
                let p = (i as u32 * step, j as u32 * step);
                field[j * gw + i] = g(p).ok_or_else(|| off(format!("node {p:?} of {} missing", plane.variant)))?;
            }
        }
        let (gmid, gseen) = grid_edges(&field, (gw, gh), (s0 / step) as usize, step);
        let rmid: Vec<(f64, f64)> = plane.refiner.boundary().iter().map(|e| e.mid()).collect();
        for (p, (v, _)) in plane.refiner.values() {
            if let Some(gv) = g(*p) {
                check.common_nodes += 1;
                check.node_disagreements += (gv != *v) as usize;
            }
        }
        let near = |a: (f64, f64), set: &HashSet<(i64, i64)>| {
            // within one finest spacing of the reached level: any midpoint in the 5×5 half-step box
            let (ci, cj) = ((a.0 * 2.0) as i64, (a.1 * 2.0) as i64);
            let r = 2 * step as i64;
            (-r..=r).any(|di| (-r..=r).any(|dj| set.contains(&(ci + di, cj + dj))))
        };
        let as_set =
            |v: &[(f64, f64)]| v.iter().map(|p| ((p.0 * 2.0) as i64, (p.1 * 2.0) as i64)).collect::<HashSet<_>>();
        let (gset, rset) = (as_set(&gmid), as_set(&rmid));
        check.grid_edges += gmid.len();
        check.refined_edges += rmid.len();
        // the coarse cell around a point, and whether its corners (which the refinement ran) agree
        let corners_agree = |m: (f64, f64)| {
            let (a, b) =
                (((m.0 / s0 as f64).floor() as u32).min(rp.nx - 2), ((m.1 / s0 as f64).floor() as u32).min(rp.ny - 2));
            let v = |i: u32, j: u32| plane.refiner.values().get(&(i * s0, j * s0)).map(|v| v.0);
            let c = [v(a, b), v(a + 1, b), v(a, b + 1), v(a + 1, b + 1)];
            c.iter().all(|x| *x == c[0])
        };
        let mut matched = 0;
        for (&m, &seen) in gmid.iter().zip(&gseen) {
            let hit = near(m, &rset);
            check.grid_edges_seen += seen as usize;
            check.grid_edges_seen_matched += (seen && hit) as usize;
            if hit {
                matched += 1;
            } else {
                check.missed_unseen_by_grid += corners_agree(m) as usize;
                if check.missed.len() < 20 {
                    check.missed.push((plane.variant.clone(), rp.value_at(ax, m.0), rp.value_at(ay, m.1)));
                }
            }
        }
        check.grid_edges_matched += matched;
        let rmatched = rmid.iter().filter(|&&m| near(m, &gset)).count();
        check.refined_edges_matched += rmatched;
        let name = std::iter::once(plane.variant.clone())
            .chain(plane.others.iter().map(|(p, v)| format!("{p} = {v}")))
            .collect::<Vec<_>>()
            .join(", ");
        check.per_plane.push((name, gmid.len(), matched, rmid.len(), rmatched));
    }
    Ok(check)
}

/// The uniform grid's values of the refined axis `a` by their lattice position (their bits → the
/// lattice index at the finest level), checked against the lattice: `n` values, each the lattice's.
fn lattice_index(
    gplan: &Plan,
    rp: &RefinePlan,
    a: &super::axes::ResolvedAxis,
    n: usize,
    level: u32,
    off: &dyn Fn(String) -> BoundaryError,
) -> Result<std::collections::HashMap<u64, u32>, BoundaryError> {
    let param = &a.param;
    let shift = rp.levels - level;
    let g = gplan.axes.iter().find(|g| g.param == *param).ok_or_else(|| off(format!("no axis {param}")))?;
    if g.values.len() != n {
        return Err(off(format!(
            "axis {param} has {} values; the refined edge (level {level}) needs {n}",
            g.values.len()
        )));
    }
    let mut out = std::collections::HashMap::new();
    for (k, v) in g.values.iter().enumerate() {
        let x = v.as_f64().ok_or_else(|| off(format!("{param}: not numeric")))?;
        let want = rp.value(a, (k as u32) << shift);
        if (x - want).abs() > 1e-9 * want.abs().max(1e-12) {
            return Err(off(format!("{param}'s value {k} is {x}, the lattice's {want}")));
        }
        out.insert(x.to_bits(), (k as u32) << shift);
    }
    Ok(out)
}

/// A results cell as a plane's key spells it (booleans 0/1, numbers in their shortest form).
fn norm(t: &str) -> String {
    match t {
        "true" => "1".to_string(),
        "false" => "0".to_string(),
        _ => t.parse::<f64>().map_or(t.to_string(), |x| format!("{x}")),
    }
}

/// Grid values by (plane key, lattice position).
type GridValues = std::collections::HashMap<(String, (u32, u32)), bool>;

/// The uniform grid's criterion by (plane key: the variant and the further axes' values, lattice
/// position), and its instance count, from `grid/results.csv`.
fn grid_values(
    grid: &Path,
    rp: &RefinePlan,
    (x, y): (&str, &str),
    others: &[String],
    (xi, yi): (&std::collections::HashMap<u64, u32>, &std::collections::HashMap<u64, u32>),
    off: &dyn Fn(String) -> BoundaryError,
) -> Result<(GridValues, u64), BoundaryError> {
    let want = |n: &str| {
        n == "variant" || n == x || n == y || rp.criterion.columns().contains(&n) || others.iter().any(|o| o == n)
    };
    let path = grid.join("results.csv");
    let mut rows = super::results::Rows::open(&path, &want)?;
    let col = |n: &str| rows.need(n).map_err(|e| e.in_file(&path));
    let (vc, xc, yc) = (col("variant")?, col(x)?, col(y)?);
    let cc: Vec<usize> = rp.criterion.columns().into_iter().map(col).collect::<Result<_, _>>()?;
    let oc: Vec<usize> = others.iter().map(|o| col(o)).collect::<Result<_, _>>()?;
    let mut gvals = GridValues::new();
    let mut grid_instances = 0u64;
    while let Some(row) = rows.next_row().map_err(|e| e.in_file(&path))? {
        grid_instances += 1;
        let key = std::iter::once(row.cell(vc).to_string())
            .chain(oc.iter().map(|&c| norm(row.cell(c))))
            .collect::<Vec<_>>()
            .join("|");
        let (Some(&i), Some(&j)) = (xi.get(&row.num(xc).to_bits()), yi.get(&row.num(yc).to_bits())) else {
            return Err(off(format!("results.csv line {}: a value off the lattice", row.line)));
        };
        let cells: Vec<&str> = cc.iter().map(|&k| row.cell(k)).collect();
        gvals.insert((key, (i, j)), rp.criterion.holds(&cells));
    }
    Ok((gvals, grid_instances))
}

/// The edges of a plane's uniform-grid field (`gw × gh` nodes, `step` lattice units apart) as
/// midpoints in lattice units, and whether the regions on both sides are seen by the coarse grid:
/// each 4-connected region of one value holds a coarse node (every `coarse`-th node).
fn grid_edges(field: &[bool], (gw, gh): (usize, usize), coarse: usize, step: u32) -> (Vec<(f64, f64)>, Vec<bool>) {
    // its regions (4-connected, one value), and whether each holds a coarse node
    let mut region = vec![usize::MAX; gw * gh];
    let mut seen_region: Vec<bool> = Vec::new();
    for start in 0..gw * gh {
        if region[start] != usize::MAX {
            continue;
        }
        let r = seen_region.len();
        let mut has_coarse = false;
        let mut stack = vec![start];
        region[start] = r;
        while let Some(k) = stack.pop() {
            let (i, j) = (k % gw, k / gw);
            has_coarse |= i % coarse == 0 && j % coarse == 0;
            let mut push = |n: usize| {
                if region[n] == usize::MAX && field[n] == field[k] {
                    region[n] = r;
                    stack.push(n);
                }
            };
            if i > 0 {
                push(k - 1);
            }
            if i + 1 < gw {
                push(k + 1);
            }
            if j > 0 {
                push(k - gw);
            }
            if j + 1 < gh {
                push(k + gw);
            }
        }
        seen_region.push(has_coarse);
    }
    // the grid's edges, as midpoints in lattice units, and whether both regions are seen
    let mut gmid: Vec<(f64, f64)> = Vec::new();
    let mut gseen: Vec<bool> = Vec::new();
    for j in 0..gh {
        for i in 0..gw {
            let k = j * gw + i;
            for (n, ok) in [(k + 1, i + 1 < gw), (k + gw, j + 1 < gh)] {
                if ok && field[n] != field[k] {
                    let (ni, nj) = (n % gw, n / gw);
                    gmid.push((0.5 * ((i + ni) as u32 * step) as f64, 0.5 * ((j + nj) as u32 * step) as f64));
                    gseen.push(seen_region[region[k]] && seen_region[region[n]]);
                }
            }
        }
    }
    (gmid, gseen)
}
