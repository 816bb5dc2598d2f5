//! Adaptive refinement of where a criterion changes on a two-axis grid (issue 28; the planner only:
//! not yet wired into `[refine]`, rounds through the engine, results or figures).
//!
//! Positions live on a dyadic lattice over the coarse grid: at the finest level `L`, node `(i, j)`
//! with `0 ≤ i ≤ (nx − 1)·2^L`, `0 ≤ j ≤ (ny − 1)·2^L`; a coarse node `(a, b)` is `(a·2^L, b·2^L)`.
//! A position is thus one integer pair whatever the level it was added at, which is what keeps an
//! instance's id a function of (study, position) for resume, shards and merge.
//!
//! The algorithm (docs/method.md §10.1): evaluate the coarse grid; mark every cell of the current
//! level whose four corners disagree; split each marked cell into four, evaluating the five new
//! nodes (its edge midpoints and centre) that no other cell has asked for — all of a level's new
//! nodes are one round, one batch for the engine; repeat down to the finest level or until the next
//! round would exceed the budget. The boundary is then the set of finest-level edges whose ends
//! disagree, each a point (its midpoint) with a bracket of one finest spacing.
//!
//! What it cannot see: a region smaller than a coarse cell that touches none of its corners (an
//! island, or a thin strip crossing an edge twice between two nodes) leaves the corners agreeing and
//! is never refined; the coarse spacing is the size of the smallest feature it is sure to find.

use std::collections::HashMap;

/// A lattice position at the finest level.
pub type Pos = (u32, u32);

/// What a refinement found: every evaluated position with its value and the level it was added
/// at (0 = the coarse grid), the rounds (positions per round, in order), the boundary, and why it
/// stopped.
#[derive(Debug)]
pub struct Refined {
    pub values: HashMap<Pos, (bool, u32)>,
    pub rounds: Vec<Vec<Pos>>,
    /// Boundary points: the midpoint of each finest edge whose ends disagree, in lattice units of
    /// the finest level (so a bracket of 1 = one finest spacing), with the edge's direction
    /// (true: along x).
    pub boundary: Vec<(f64, f64, bool)>,
    /// The finest level reached.
    pub level: u32,
    /// Whether the budget stopped it before `levels`.
    pub budget_hit: bool,
}

/// Refines the coarse grid of `nx × ny` nodes by up to `levels` halvings with at most `budget`
/// evaluations in all; `eval` gets each round's positions (lattice units of the finest level) and
/// returns their values (true: the criterion holds, e.g. the instance failed).
pub fn refine(nx: u32, ny: u32, levels: u32, budget: usize, mut eval: impl FnMut(&[Pos]) -> Vec<bool>) -> Refined {
    let s0 = 1u32 << levels; // the coarse spacing in finest units
    let coarse: Vec<Pos> = (0..ny).flat_map(|b| (0..nx).map(move |a| (a * s0, b * s0))).collect();
    let mut values: HashMap<Pos, (bool, u32)> = HashMap::new();
    let mut rounds = Vec::new();
    let got = eval(&coarse);
    for (p, v) in coarse.iter().zip(got) {
        values.insert(*p, (v, 0));
    }
    rounds.push(coarse);
    // the cells of the current level, by their lower-left corner, and their size
    let mut cells: Vec<Pos> =
        (0..ny.saturating_sub(1)).flat_map(|b| (0..nx - 1).map(move |a| (a * s0, b * s0))).collect();
    let (mut size, mut level, mut budget_hit) = (s0, 0u32, false);
    while level < levels {
        let marked: Vec<Pos> = cells.iter().copied().filter(|&c| disagree(&values, c, size)).collect();
        if marked.is_empty() {
            break;
        }
        let half = size / 2;
        let mut new: Vec<Pos> = Vec::new();
        for &(x, y) in &marked {
            for p in [(x + half, y), (x, y + half), (x + half, y + half), (x + size, y + half), (x + half, y + size)] {
                if !values.contains_key(&p) {
                    new.push(p);
                }
            }
        }
        new.sort_unstable();
        new.dedup();
        let total: usize = values.len() + new.len();
        if total > budget {
            budget_hit = true;
            break;
        }
        let got = eval(&new);
        for (p, v) in new.iter().zip(got) {
            values.insert(*p, (v, level + 1));
        }
        rounds.push(new);
        cells =
            marked.iter().flat_map(|&(x, y)| [(x, y), (x + half, y), (x, y + half), (x + half, y + half)]).collect();
        size = half;
        level += 1;
    }
    // the boundary: edges of the last level's cells (a finest cell when no budget or early stop)
    // whose ends disagree, each once
    let mut boundary = Vec::new();
    let mut seen: std::collections::HashSet<(Pos, bool)> = std::collections::HashSet::new();
    for &(x, y) in &cells {
        let edges = [((x, y), true), ((x, y + size), true), ((x, y), false), ((x + size, y), false)];
        for (a, along_x) in edges {
            let b = if along_x { (a.0 + size, a.1) } else { (a.0, a.1 + size) };
            let (Some(va), Some(vb)) = (values.get(&a), values.get(&b)) else { continue };
            if va.0 != vb.0 && seen.insert((a, along_x)) {
                let h = 0.5 * size as f64;
                let m = if along_x { (a.0 as f64 + h, a.1 as f64) } else { (a.0 as f64, a.1 as f64 + h) };
                boundary.push((m.0, m.1, along_x));
            }
        }
    }
    Refined { values, rounds, boundary, level, budget_hit }
}

/// Whether the corners of the cell at `c` of side `size` (all evaluated) disagree.
fn disagree(values: &HashMap<Pos, (bool, u32)>, (x, y): Pos, size: u32) -> bool {
    let v = |p: Pos| values.get(&p).map(|v| v.0);
    let corners = [v((x, y)), v((x + size, y)), v((x, y + size)), v((x + size, y + size))];
    corners.iter().any(|c| *c != corners[0])
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The failing region of the test: inside a circle or below a line that crosses it twice, on
    /// the unit square; its signed distance is negative inside.
    fn sdf(x: f64, y: f64) -> f64 {
        let circle = ((x - 0.5).powi(2) + (y - 0.55).powi(2)).sqrt() - 0.3;
        // the line y = 0.25 + 0.4·x, distance with its normal
        let line = (y - 0.25 - 0.4 * x) / (1.0f64 + 0.16).sqrt();
        circle.min(line)
    }

    #[test]
    fn the_refined_edge_of_a_circle_and_a_line_lies_within_the_finest_spacing_with_few_instances() {
        let (n, levels) = (17u32, 4u32); // 16 coarse intervals, 1/256 at the finest level
        let fine = ((n - 1) << levels) as f64; // 256
        let at = |p: &Pos| (p.0 as f64 / fine, p.1 as f64 / fine);
        let r = refine(n, n, levels, usize::MAX, |ps| ps.iter().map(at).map(|(x, y)| sdf(x, y) < 0.0).collect());
        assert_eq!(r.level, levels);
        assert!(!r.budget_hit);
        let h = 1.0 / fine;
        // every boundary point: the true edge within one finest spacing
        assert!(r.boundary.len() > 100, "{} boundary points", r.boundary.len());
        for &(x, y, _) in &r.boundary {
            let d = sdf(x / fine, y / fine).abs();
            assert!(d <= h, "({x}, {y}): {d} from the edge");
        }
        // every point of the true edge: a boundary point within two finest spacings
        let mut edge: Vec<(f64, f64)> = (0..2000)
            .map(|k| 2.0 * std::f64::consts::PI * k as f64 / 2000.0)
            .map(|t| (0.5 + 0.3 * t.cos(), 0.55 + 0.3 * t.sin()))
            .collect();
        edge.extend((0..=1000).map(|k| k as f64 / 1000.0).map(|x| (x, 0.25 + 0.4 * x)));
        let on_edge: Vec<(f64, f64)> = edge.into_iter().filter(|&(x, y)| sdf(x, y).abs() < 1e-9).collect();
        assert!(on_edge.len() > 1000);
        for (x, y) in on_edge {
            let near =
                r.boundary.iter().any(|b| ((b.0 / fine - x).powi(2) + (b.1 / fine - y).powi(2)).sqrt() <= 2.0 * h);
            assert!(near, "the edge at ({x:.4}, {y:.4}) has no boundary point within 2/256");
        }
        // instances: ≤ 5 % of the uniform grid at the same resolution (257 × 257)
        let uniform = (fine as usize + 1).pow(2);
        let used = r.values.len();
        assert!(used * 20 <= uniform, "{used} of {uniform} ({:.1} %)", 100.0 * used as f64 / uniform as f64);
        // each position evaluated once, rounds in level order
        assert_eq!(r.rounds.iter().map(Vec::len).sum::<usize>(), used);
        assert_eq!(r.rounds.len() as u32, levels + 1);
    }

    #[test]
    fn the_budget_stops_it_between_rounds_and_an_island_inside_a_coarse_cell_is_not_seen() {
        let fine = (16u32 << 4) as f64;
        let r =
            refine(17, 17, 4, 600, |ps| ps.iter().map(|p| sdf(p.0 as f64 / fine, p.1 as f64 / fine) < 0.0).collect());
        assert!(r.budget_hit && r.values.len() <= 600 && r.level < 4);
        // a disc of radius 0.02 between coarse nodes (spacing 1/16): no corner sees it
        let island = |x: f64, y: f64| ((x - 0.53).powi(2) + (y - 0.53).powi(2)).sqrt() < 0.02;
        let r = refine(17, 17, 4, usize::MAX, |ps| {
            ps.iter().map(|p| island(p.0 as f64 / fine, p.1 as f64 / fine)).collect()
        });
        assert_eq!(r.values.len(), 17 * 17);
        assert!(r.boundary.is_empty());
    }
}
