//! Adaptive refinement of where a criterion changes on a two-axis grid: the refiner itself, which
//! asks for positions and records their values. A study's `[refine]` is checked into a plan by
//! `refine_plan`, run round by round through the engine by `refine_run`, and replayed from the
//! results (for the edge, boundary.csv and its figures) by `boundary`.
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

use std::collections::{HashMap, HashSet};

/// A lattice position at the finest level.
pub type Pos = (u32, u32);

/// The refinement of one plane (one variant × value of the study's further axes): the cells it
/// still refines, and every value it has seen.
#[derive(Clone, Debug)]
pub struct Refiner {
    /// The cells of the current level, by their lower-left corner.
    cells: Vec<Pos>,
    /// The current cells' side, in finest units.
    size: u32,
    /// The evaluated positions: value (true: the criterion holds) and the level each was added at.
    values: HashMap<Pos, (bool, u32)>,
    /// Also split the current cells next to a marked one (8-connected): follows an edge into
    /// cells whose corners happen to agree (a strip thinner than a cell crossing its side).
    halo: bool,
}

/// One edge of the lattice whose two ends disagree: `a` and `b` (b = a plus one cell side along x
/// or y), the position its midpoint stands for.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Edge {
    pub a: Pos,
    pub b: Pos,
    /// The end where the criterion holds (the failing side).
    pub fails_at_a: bool,
}

impl Edge {
    /// Its midpoint, in finest lattice units.
    pub fn mid(&self) -> (f64, f64) {
        (0.5 * (self.a.0 + self.b.0) as f64, 0.5 * (self.a.1 + self.b.1) as f64)
    }
    pub fn along_x(&self) -> bool {
        self.a.1 == self.b.1
    }
}

impl Refiner {
    /// The coarse cells `(a, b)` (cell indices: corners `(a, b)` … `(a + 1, b + 1)` of the coarse
    /// grid) it refines, on a lattice `levels` halvings finer than the coarse grid.
    pub fn new(cells: impl IntoIterator<Item = (u32, u32)>, levels: u32) -> Self {
        let s0 = 1u32 << levels;
        Self {
            cells: cells.into_iter().map(|(a, b)| (a * s0, b * s0)).collect(),
            size: s0,
            values: HashMap::new(),
            halo: false,
        }
    }

    /// With `halo`, the cells next to a marked cell are split as well.
    pub fn with_halo(mut self, halo: bool) -> Self {
        self.halo = halo;
        self
    }

    /// The coarse nodes its cells need: every corner, once, sorted.
    pub fn coarse(&self) -> Vec<Pos> {
        let s = self.size;
        let mut p: Vec<Pos> =
            self.cells.iter().flat_map(|&(x, y)| [(x, y), (x + s, y), (x, y + s), (x + s, y + s)]).collect();
        p.sort_unstable();
        p.dedup();
        p
    }

    /// Records the value at `p`, added at `level`.
    pub fn record(&mut self, p: Pos, value: bool, level: u32) {
        self.values.insert(p, (value, level));
    }

    pub fn values(&self) -> &HashMap<Pos, (bool, u32)> {
        &self.values
    }

    /// Whether the corners of the cell at `c` of side `size` (all evaluated) disagree.
    fn disagree(&self, (x, y): Pos, size: u32) -> bool {
        let v = |p: Pos| self.values.get(&p).map(|v| v.0);
        let corners = [v((x, y)), v((x + size, y)), v((x, y + size)), v((x + size, y + size))];
        corners.iter().any(|c| *c != corners[0])
    }

    /// The cells to split: those whose corners disagree, and with the halo their current
    /// neighbours; in the order of the cells.
    fn marked(&self) -> Vec<Pos> {
        let marked: Vec<Pos> = self.cells.iter().copied().filter(|&c| self.disagree(c, self.size)).collect();
        if !self.halo || marked.is_empty() {
            return marked;
        }
        let s = self.size as i64;
        let near: HashSet<Pos> = marked
            .iter()
            .flat_map(|&(x, y)| {
                (-1..=1).flat_map(move |dx| (-1..=1).map(move |dy| (x as i64 + dx * s, y as i64 + dy * s)))
            })
            .filter(|&(x, y)| x >= 0 && y >= 0)
            .map(|(x, y)| (x as u32, y as u32))
            .collect();
        self.cells.iter().copied().filter(|c| near.contains(c)).collect()
    }

    /// The positions the next level needs (each marked cell's edge midpoints and centre, those not
    /// yet evaluated), sorted; empty at the finest level or where no cell is marked.
    pub fn propose(&self) -> Vec<Pos> {
        if self.size < 2 {
            return Vec::new();
        }
        let (size, half) = (self.size, self.size / 2);
        let mut new: Vec<Pos> = Vec::new();
        for (x, y) in self.marked() {
            for p in [(x + half, y), (x, y + half), (x + half, y + half), (x + size, y + half), (x + half, y + size)] {
                if !self.values.contains_key(&p) {
                    new.push(p);
                }
            }
        }
        new.sort_unstable();
        new.dedup();
        new
    }

    /// Goes down one level, once the proposed positions are recorded: the marked cells' quarters
    /// become the cells.
    pub fn advance(&mut self) {
        let half = self.size / 2;
        self.cells = self
            .marked()
            .into_iter()
            .flat_map(|(x, y)| [(x, y), (x + half, y), (x, y + half), (x + half, y + half)])
            .collect();
        self.size = half;
    }

    /// The current cells' side in finest units (1 at the finest level).
    pub fn size(&self) -> u32 {
        self.size
    }

    /// The edges of the current cells whose ends disagree, each once, sorted by their first end.
    pub fn boundary(&self) -> Vec<Edge> {
        let s = self.size;
        let mut seen: HashSet<(Pos, Pos)> = HashSet::new();
        let mut out = Vec::new();
        for &(x, y) in &self.cells {
            for (a, b) in
                [((x, y), (x + s, y)), ((x, y + s), (x + s, y + s)), ((x, y), (x, y + s)), ((x + s, y), (x + s, y + s))]
            {
                if let (Some(va), Some(vb)) = (self.values.get(&a), self.values.get(&b))
                    && va.0 != vb.0
                    && seen.insert((a, b))
                {
                    out.push(Edge { a, b, fails_at_a: va.0 });
                }
            }
        }
        out.sort_by_key(|e| (e.a, e.b));
        out
    }

    /// The boundary as line segments through the current cells (marching squares: the midpoints of
    /// a cell's disagreeing edges joined; a saddle's two pairs cut off the failing corners), in
    /// finest lattice units.
    pub fn segments(&self) -> Vec<[(f64, f64); 2]> {
        let s = self.size;
        let v = |p: Pos| self.values.get(&p).map(|v| v.0);
        let mut out = Vec::new();
        for &(x, y) in &self.cells {
            let (ll, lr, ul, ur) = (v((x, y)), v((x + s, y)), v((x, y + s)), v((x + s, y + s)));
            let (Some(ll), Some(lr), Some(ul), Some(ur)) = (ll, lr, ul, ur) else { continue };
            let (fx, fy, h) = (x as f64, y as f64, 0.5 * s as f64);
            let bottom = (ll != lr).then_some((fx + h, fy));
            let top = (ul != ur).then_some((fx + h, fy + 2.0 * h));
            let left = (ll != ul).then_some((fx, fy + h));
            let right = (lr != ur).then_some((fx + 2.0 * h, fy + h));
            let cut: Vec<(f64, f64)> = [bottom, left, top, right].into_iter().flatten().collect();
            match cut.len() {
                2 => out.push([cut[0], cut[1]]),
                4 => {
                    let (b, l, t, r) = (cut[0], cut[1], cut[2], cut[3]);
                    if ll {
                        out.extend([[b, l], [t, r]]);
                    } else {
                        out.extend([[b, r], [t, l]]);
                    }
                }
                _ => {}
            }
        }
        out
    }
}

/// How a refinement of several planes ended.
#[derive(Clone, Debug, PartialEq)]
pub struct Ended {
    /// The positions evaluated per round (round 0: the coarse grid), over every plane.
    pub rounds: Vec<usize>,
    /// The finest level reached (0 = the coarse grid).
    pub level: u32,
    /// Whether the budget stopped it before the finest level.
    pub budget_hit: bool,
}

/// Refines the planes together, a round per level: each round's positions over every plane are one
/// call of `eval` (plane index, position), which returns their values (true: the criterion holds).
/// Stops at `levels`, where no cell is marked, or before a round that would take the evaluations
/// past `budget`.
pub fn refine_planes<E>(
    planes: &mut [Refiner],
    levels: u32,
    budget: u64,
    mut eval: impl FnMut(&[(usize, Pos)], u32) -> Result<Vec<bool>, E>,
) -> Result<Ended, E> {
    let mut round = |planes: &mut [Refiner], todo: Vec<(usize, Pos)>, level: u32| -> Result<(), E> {
        let got = eval(&todo, level)?;
        for (&(g, p), v) in todo.iter().zip(got) {
            planes[g].record(p, v, level);
        }
        Ok(())
    };
    let coarse: Vec<(usize, Pos)> =
        planes.iter().enumerate().flat_map(|(g, r)| r.coarse().into_iter().map(move |p| (g, p))).collect();
    let mut ended = Ended { rounds: vec![coarse.len()], level: 0, budget_hit: false };
    let mut used = coarse.len() as u64;
    round(planes, coarse, 0)?;
    while ended.level < levels {
        let todo: Vec<(usize, Pos)> =
            planes.iter().enumerate().flat_map(|(g, r)| r.propose().into_iter().map(move |p| (g, p))).collect();
        if todo.is_empty() {
            break;
        }
        if used + todo.len() as u64 > budget {
            ended.budget_hit = true;
            break;
        }
        used += todo.len() as u64;
        ended.rounds.push(todo.len());
        round(planes, todo, ended.level + 1)?;
        planes.iter_mut().for_each(Refiner::advance);
        ended.level += 1;
    }
    Ok(ended)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// What a refinement of one whole plane found (the planner on its own, e.g. with a stub engine).
    #[derive(Debug)]
    pub struct Refined {
        pub values: HashMap<Pos, (bool, u32)>,
        pub ended: Ended,
        pub boundary: Vec<Edge>,
    }

    /// Refines the coarse grid of `nx × ny` nodes by up to `levels` halvings with at most `budget`
    /// evaluations in all; `eval` gets each round's positions (lattice units of the finest level) and
    /// returns their values.
    pub fn refine(nx: u32, ny: u32, levels: u32, budget: u64, mut eval: impl FnMut(&[Pos]) -> Vec<bool>) -> Refined {
        let cells = (0..ny.saturating_sub(1)).flat_map(|b| (0..nx.saturating_sub(1)).map(move |a| (a, b)));
        let mut planes = [Refiner::new(cells, levels)];
        let ended = refine_planes(&mut planes, levels, budget, |todo, _| {
            let ps: Vec<Pos> = todo.iter().map(|t| t.1).collect();
            Ok::<_, ()>(eval(&ps))
        })
        .expect("the stub cannot fail");
        let [r] = planes;
        Refined { boundary: r.boundary(), values: r.values, ended }
    }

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
        let r = refine(n, n, levels, u64::MAX, |ps| ps.iter().map(at).map(|(x, y)| sdf(x, y) < 0.0).collect());
        assert_eq!(r.ended.level, levels);
        assert!(!r.ended.budget_hit);
        let h = 1.0 / fine;
        // every boundary point: the true edge within one finest spacing
        assert!(r.boundary.len() > 100, "{} boundary points", r.boundary.len());
        for e in &r.boundary {
            let (x, y) = e.mid();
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
            let near = r
                .boundary
                .iter()
                .map(Edge::mid)
                .any(|b| ((b.0 / fine - x).powi(2) + (b.1 / fine - y).powi(2)).sqrt() <= 2.0 * h);
            assert!(near, "the edge at ({x:.4}, {y:.4}) has no boundary point within 2/256");
        }
        // instances: ≤ 5 % of the uniform grid at the same resolution (257 × 257)
        let uniform = (fine as usize + 1).pow(2);
        let used = r.values.len();
        assert!(used * 20 <= uniform, "{used} of {uniform} ({:.1} %)", 100.0 * used as f64 / uniform as f64);
        // each position evaluated once, rounds in level order
        assert_eq!(r.ended.rounds.iter().sum::<usize>(), used);
        assert_eq!(r.ended.rounds.len() as u32, levels + 1);
    }

    /// The share of the true edge (finest edges whose ends disagree on the full lattice) that a
    /// refinement's boundary holds.
    fn share_found(n: u32, levels: u32, halo: bool, f: impl Fn(f64, f64) -> bool) -> (f64, usize) {
        let fine = (n - 1) << levels;
        let at = |p: Pos| f(p.0 as f64 / fine as f64, p.1 as f64 / fine as f64);
        let cells = (0..n - 1).flat_map(|b| (0..n - 1).map(move |a| (a, b)));
        let mut planes = [Refiner::new(cells, levels).with_halo(halo)];
        refine_planes(&mut planes, levels, u64::MAX, |todo, _| Ok::<_, ()>(todo.iter().map(|t| at(t.1)).collect()))
            .unwrap();
        let found: HashSet<(Pos, Pos)> = planes[0].boundary().iter().map(|e| (e.a, e.b)).collect();
        // the drawn segments join edge midpoints, and every boundary edge is an end of one
        let mids: HashSet<(u64, u64)> =
            planes[0].boundary().iter().map(|e| e.mid()).map(|m| ((2.0 * m.0) as u64, (2.0 * m.1) as u64)).collect();
        let ends: HashSet<(u64, u64)> =
            planes[0].segments().iter().flatten().map(|p| ((2.0 * p.0) as u64, (2.0 * p.1) as u64)).collect();
        assert!(ends.is_subset(&mids), "a segment ends off the boundary");
        assert_eq!(ends.len(), mids.len(), "a boundary edge no segment reaches");
        let mut truth = 0;
        let mut hit = 0;
        for j in 0..=fine {
            for i in 0..=fine {
                for b in [(i + 1, j), (i, j + 1)] {
                    if b.0 <= fine && b.1 <= fine && at((i, j)) != at(b) {
                        truth += 1;
                        hit += found.contains(&((i, j), b)) as usize;
                    }
                }
            }
        }
        (hit as f64 / truth as f64, planes[0].values().len())
    }

    #[test]
    fn the_halo_follows_a_strip_thinner_than_a_cell_that_the_corners_alone_lose() {
        // a strip 0.4 coarse cells wide along a slanted line: it holds some coarse nodes, and
        // between them crosses cells whose four corners all lie outside it
        let strip = |x: f64, y: f64| ((y - 0.3 - 0.37 * x) / (1.0f64 + 0.37 * 0.37).sqrt()).abs() < 0.2 / 16.0;
        let (plain, n_plain) = share_found(17, 4, false, strip);
        let (halo, n_halo) = share_found(17, 4, true, strip);
        println!("strip: corners alone {plain:.3} of the edge with {n_plain} instances, halo {halo:.3} with {n_halo}");
        assert!(plain < 0.9, "the corners alone find {plain:.3} of the strip's edge");
        assert!(halo >= 0.99, "the halo finds {halo:.3} of it");
        assert!(n_halo > n_plain && n_halo * 10 < 257 * 257, "{n_plain} → {n_halo} instances");
        // on a smooth edge both find all of it
        let disc = |x: f64, y: f64| (x - 0.5).powi(2) + (y - 0.5).powi(2) < 0.09;
        assert_eq!(share_found(17, 4, false, disc).0, 1.0);
        assert_eq!(share_found(17, 4, true, disc).0, 1.0);
    }

    #[test]
    fn the_budget_stops_it_between_rounds_and_an_island_inside_a_coarse_cell_is_not_seen() {
        let fine = (16u32 << 4) as f64;
        let r =
            refine(17, 17, 4, 600, |ps| ps.iter().map(|p| sdf(p.0 as f64 / fine, p.1 as f64 / fine) < 0.0).collect());
        assert!(r.ended.budget_hit && r.values.len() <= 600 && r.ended.level < 4);
        // a disc of radius 0.02 between coarse nodes (spacing 1/16): no corner sees it
        let island = |x: f64, y: f64| ((x - 0.53).powi(2) + (y - 0.53).powi(2)).sqrt() < 0.02;
        let r =
            refine(17, 17, 4, u64::MAX, |ps| ps.iter().map(|p| island(p.0 as f64 / fine, p.1 as f64 / fine)).collect());
        assert_eq!(r.values.len(), 17 * 17);
        assert!(r.boundary.is_empty());
    }
}
