//! A study with `[refine]` run round by round: the grid (this shard's coarse cells' corners), then
//! one round per level, each round's instances over every plane one sequence of batches for the
//! engine, so a GPU sees a few large dispatches rather than many small ones. A round's ids run in
//! ascending order; rounds follow each other, so a whole run's rows are in (level, id) order.
//!
//! A shard takes a contiguous range of the coarse cells (plane by plane, row by row): its cells'
//! corners and everything refinement adds inside them. A node on the edge between two shards'
//! cells is run by both, with one id and one result (the engines are deterministic), and a merge
//! keeps it once.
//!
//! A resumed run replays the rounds: the batches its folder holds are not run again, and their
//! instances' values are read back from the results part, so it plans the very rounds the
//! interrupted run planned.

use super::dataset::CSV_PART;
use super::manifest::{RefineRecord, RunError};
use super::pipeline::Pipeline;
use super::refine::{Ended, Refiner, refine_planes};
use super::refine_plan::{Criterion, RefinePlan};
use super::results::{ResultsError, Rows};
use std::collections::HashMap;

/// The budget of a folder that refines cells `[lo, hi)`: the study's, or a shard's share of it.
pub fn budget_of(rp: &RefinePlan, (lo, hi): (u64, u64)) -> u64 {
    let n = rp.n_cells();
    if rp.budget == u64::MAX || (lo, hi) == (0, n) {
        rp.budget
    } else {
        ((rp.budget as u128 * (hi - lo) as u128) / n as u128) as u64
    }
}

/// The planes cells `[lo, hi)` touch, each with its refiner over its cells among them.
pub fn planes_of(rp: &RefinePlan, (lo, hi): (u64, u64)) -> (Vec<u64>, Vec<Refiner>) {
    let mut by_plane: std::collections::BTreeMap<u64, Vec<(u32, u32)>> = Default::default();
    for c in lo..hi {
        let (g, cell) = rp.cell(c);
        by_plane.entry(g).or_default().push(cell);
    }
    let planes = by_plane.keys().copied().collect();
    let refiners = by_plane.into_values().map(|cells| Refiner::new(cells, rp.levels).with_halo(rp.halo)).collect();
    (planes, refiners)
}

/// Every row's id and whether the criterion holds, from a results CSV (the run's part, or a
/// finished results.csv).
pub fn read_values(path: &std::path::Path, c: &Criterion) -> Result<HashMap<u64, bool>, ResultsError> {
    let cols = c.columns();
    let want = |n: &str| n == "id" || cols.contains(&n);
    let mut rows = Rows::open(path, &want)?;
    let column = |rows: &Rows<_>, n: &str| rows.need(n).map_err(|e| e.in_file(path));
    let ic = column(&rows, "id")?;
    let vc: Vec<usize> = cols.iter().map(|n| column(&rows, n)).collect::<Result<_, _>>()?;
    let mut out = HashMap::new();
    while let Some(row) = rows.next_row().map_err(|e| e.in_file(path))? {
        let id: u64 = row.cell(ic).parse().map_err(|_| ResultsError::NoId(row.line).in_file(path))?;
        let cells: Vec<&str> = vc.iter().map(|&k| row.cell(k)).collect();
        out.insert(id, c.holds(&cells));
    }
    Ok(out)
}

/// Runs this folder's cells `[lo, hi)`: the grid nodes they need, then a round per level.
pub fn run_rounds(p: &mut Pipeline, rp: &RefinePlan, cells: (u64, u64)) -> Result<RefineRecord, RunError> {
    let plan = p.plan;
    let (planes, mut refiners) = planes_of(rp, cells);
    let budget = budget_of(rp, cells);
    // a resumed run: the values of the instances its folder already holds
    let held: HashMap<u64, bool> = if p.skip > 0 {
        read_values(&p.out.join(CSV_PART), &rp.criterion).map_err(|e| RunError::Refused(e.to_string()))?
    } else {
        HashMap::new()
    };
    let bs = p.batch_size as usize;
    let ended: Ended = refine_planes(&mut refiners, rp.levels, budget, |todo, _level| {
        let ids: Vec<u64> = todo.iter().map(|&(g, pos)| rp.id(&plan.axes, planes[g], pos)).collect();
        let mut sorted = ids.clone();
        sorted.sort_unstable();
        p.grow(sorted.len() as u64);
        let n_batches = sorted.len().div_ceil(bs) as u64;
        let batch = |b: u64| sorted[b as usize * bs..((b as usize + 1) * bs).min(sorted.len())].to_vec();
        let ran: HashMap<u64, bool> = p.run(n_batches, &batch, Some(&rp.criterion), false)?.into_iter().collect();
        ids.iter()
            .map(|id| {
                ran.get(id).or_else(|| held.get(id)).copied().ok_or_else(|| {
                    RunError::Refused(format!(
                        "{}: instance {id} is neither in the folder's results nor run now: the folder is damaged; choose another --out",
                        p.out.display()
                    ))
                })
            })
            .collect()
    })?;
    Ok(RefineRecord {
        cells,
        rounds: ended.rounds.iter().map(|&n| n as u64).collect(),
        level: ended.level,
        levels: rp.levels,
        budget: (budget != u64::MAX).then_some(budget),
        budget_hit: ended.budget_hit,
    })
}
