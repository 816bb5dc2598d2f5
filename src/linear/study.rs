//! `[linearise]`: every grid instance of a study linearised (docs/method.md §11.4) — linear.csv,
//! the ρ = 1 contour and the no-equilibrium line over the outcome map, and the summary's count of
//! where the linear verdict and the simulated outcome disagree, and why.
//!
//! Each instance is simulated again on the f64 reference to its end state. Newton starts there,
//! then from the instance's sensored twin ([`super::sensored_twin_start`]), then — continuation along
//! the study's axes — from the fixed points of its grid neighbours (same variant, one axis one value
//! apart), in passes until no instance gains a fixed point.

use super::{LinClass, Linearised, linearise, mode_growth, sensored_twin_start, simulate};
use crate::model::{Instance, OutcomeClass};
use crate::report::heatmap::MapLine;
use crate::study::axes::AxisValue;
use crate::study::expand::Plan;
use crate::study::file::StudyFile;
use plotters::style::RGBColor;
use rayon::prelude::*;
use std::collections::{BTreeMap, HashMap};
use std::path::Path;

/// The ρ = 1 contour's colour (white: the maps' stator-frequency lines are black, blue and purple),
/// and the no-equilibrium line's.
const RHO_RGB: RGBColor = RGBColor(255, 255, 255);
const FOLD_RGB: RGBColor = RGBColor(240, 140, 0);

/// A named starting point for Newton (every coordinate).
type Start = (String, Vec<f64>);

/// One instance of the pass.
struct Item {
    id: u64,
    variant: usize,
    picks: Vec<usize>,
    inputs: Vec<(String, AxisValue)>,
    cfg: crate::params::Config,
    end: Instance<f64>,
    sim: OutcomeClass,
    /// The last steady-state window's speed ripple (% peak to peak).
    ripple_pct: f64,
    lin: Linearised,
}

impl Item {
    /// Its verdict against the simulated outcome, and the disagreement's kind.
    fn verdict(&self) -> (&'static str, &'static str) {
        let l = &self.lin;
        let class = l.lin_class.expect("every instance gets a class");
        compare(class, self.sim, l.lin_sigma_per_s, self.ripple_pct, self.cfg.sim.t_end_s)
    }
}

/// How a linear verdict compares with the simulated outcome.
pub fn compare(
    lin: LinClass,
    sim: OutcomeClass,
    sigma: f64,
    ripple_pct: f64,
    run_s: f64,
) -> (&'static str, &'static str) {
    use LinClass as L;
    use OutcomeClass as S;
    let failed = matches!(sim, S::LimitCycle | S::Runaway | S::Tripped);
    match lin {
        L::Stable if sim == S::Settled => ("agree", ""),
        L::Unstable | L::NoEquilibrium if failed => ("agree", ""),
        L::Stable if failed => ("disagree", "large_signal"),
        L::Unstable if sim == S::Settled => {
            if ripple_pct > 0.05 {
                ("disagree", "bounded_oscillation")
            } else if sigma * run_s < (1e6f64).ln() {
                ("disagree", "slow_drift")
            } else {
                ("disagree", "never_excited")
            }
        }
        L::NoEquilibrium if sim == S::Settled => ("disagree", "equilibrium_missed"),
        _ => ("not_compared", ""),
    }
}

/// What the report takes from the pass.
pub struct LinearReport {
    pub markdown: String,
    /// Per map case (variant, the further axes' key), the ρ = 1 contour and the no-equilibrium line.
    pub overlay: BTreeMap<(String, String), Vec<MapLine>>,
}

/// Runs the pass over the grid instances of `out/results.csv` (a shard's own, a merged folder's every
/// one) and writes linear.csv.
pub fn linearise_study(
    out: &Path,
    study: &StudyFile,
    map: Option<(&str, &str)>,
) -> Result<Option<LinearReport>, String> {
    let Some(cfg_lin) = &study.linearise else { return Ok(None) };
    let plan = crate::study::expand::plan_unvalidated(study.clone()).map_err(|e| e.to_string())?;
    let started = std::time::Instant::now();
    // the grid ids this folder holds (a shard's, a merge's: every one)
    let held =
        crate::study::results::Table::read(&out.join("results.csv"), &|c| c == "id").map_err(|e| e.to_string())?;
    let id_col = held.col("id").ok_or("results.csv has no id column")?;
    let ids: Vec<u64> =
        (0..held.len()).map(|n| held.num(n, id_col) as u64).filter(|&id| id < plan.n_instances).collect();
    let mut items: Vec<Item> = ids
        .par_iter()
        .map(|&id| -> Result<Item, String> {
            let spec = plan.instance(id).map_err(|e| e.to_string())?;
            let (variant, picks, _) = plan.grid_position(id);
            let replay = plan.replay_for(&spec.cfg).clone();
            let end = simulate(&spec.cfg, replay.clone());
            let o = end.outcome();
            let starts: Vec<_> = sensored_twin_start(&spec.cfg, replay).into_iter().collect();
            let lin = linearise(&spec.cfg, &end, &starts);
            Ok(Item {
                id,
                variant,
                picks,
                inputs: spec.inputs,
                cfg: spec.cfg,
                end,
                sim: o.outcome,
                ripple_pct: o.windows.last().map_or(f64::NAN, |w| w.speed_ripple_pp_pct),
                lin,
            })
        })
        .collect::<Result<_, _>>()?;
    let continued = continuation(&mut items);
    // the mode check on instances spread over the linearised ones
    let checkable: Vec<usize> = (0..items.len())
        .filter(|&k| matches!(items[k].lin.lin_class, Some(LinClass::Stable | LinClass::Unstable)))
        .collect();
    let n_checks = (cfg_lin.mode_checks as usize).min(checkable.len());
    let picked: Vec<usize> = (0..n_checks).map(|c| checkable[c * checkable.len() / n_checks.max(1)]).collect();
    let checks: Vec<(u64, f64, f64)> = picked
        .par_iter()
        .filter_map(|&k| {
            let it = &items[k];
            let (p, m) = mode_growth(&it.cfg, &it.end, it.lin.fixed_point.as_ref()?)?;
            Some((it.id, p, m))
        })
        .collect();
    let csv = write_csv(out, &plan, &items)?;
    let md = summary(&plan, &items, &checks, continued, started.elapsed().as_secs_f64(), &csv);
    let overlay = map.map(|(x, y)| overlay(&plan, &items, x, y)).unwrap_or_default();
    Ok(Some(LinearReport { markdown: md, overlay }))
}

/// Continuation: instances without a fixed point try their neighbours' (same variant, one axis one
/// value apart), in passes while any gains one. Returns how many did.
fn continuation(items: &mut [Item]) -> usize {
    let at: HashMap<(usize, Vec<usize>), usize> =
        items.iter().enumerate().map(|(k, it)| ((it.variant, it.picks.clone()), k)).collect();
    let mut gained = 0;
    loop {
        let todo: Vec<(usize, Vec<Start>)> = items
            .iter()
            .enumerate()
            .filter(|(_, it)| it.lin.lin_class == Some(LinClass::NoEquilibrium))
            .map(|(k, it)| {
                let mut starts = Vec::new();
                for a in 0..it.picks.len() {
                    for d in [-1i64, 1] {
                        let p = it.picks[a] as i64 + d;
                        if p < 0 {
                            continue;
                        }
                        let mut picks = it.picks.clone();
                        picks[a] = p as usize;
                        if let Some(&n) = at.get(&(it.variant, picks))
                            && let Some(z) = &items[n].lin.fixed_point
                        {
                            starts.push((format!("neighbour {}", items[n].id), z.clone()));
                        }
                    }
                }
                (k, starts)
            })
            .filter(|(_, s)| !s.is_empty())
            .collect();
        let results: Vec<(usize, Linearised)> = todo
            .into_par_iter()
            .filter_map(|(k, starts)| {
                let it = &items[k];
                let l = linearise(&it.cfg, &it.end, &starts);
                (l.lin_class != Some(LinClass::NoEquilibrium)).then_some((k, l))
            })
            .collect();
        if results.is_empty() {
            return gained;
        }
        gained += results.len();
        for (k, l) in results {
            items[k].lin = l;
        }
    }
}

const COLUMNS: [&str; 15] = [
    "lin_class",
    "lin_rho",
    "lin_sigma_per_s",
    "lin_mode_hz",
    "lin_mode_states",
    "lin_kink",
    "lin_kink_margin",
    "lin_active",
    "lin_newton_iters",
    "lin_start",
    "lin_states",
    "lin_held",
    "lin_note",
    "verdict",
    "disagreement",
];

fn num(x: f64) -> String {
    if x.is_finite() { format!("{x}") } else { String::new() }
}

/// Writes linear.csv; returns its name.
fn write_csv(out: &Path, plan: &Plan, items: &[Item]) -> Result<String, String> {
    let mut w = csv::Writer::from_writer(Vec::new());
    let mut head: Vec<String> = vec!["id".into(), "variant".into()];
    head.extend(plan.axes.iter().map(|a| a.param.clone()));
    head.push("outcome".into());
    head.extend(COLUMNS.iter().map(|c| c.to_string()));
    w.write_record(&head).map_err(|e| e.to_string())?;
    for it in items {
        let l = &it.lin;
        let class = l.lin_class.expect("every instance gets a class");
        let (verdict, kind) = it.verdict();
        let mut row: Vec<String> = vec![it.id.to_string(), plan.variants[it.variant].0.clone()];
        row.extend(it.inputs.iter().take(plan.axes.len()).map(|(_, v)| v.to_string()));
        row.push(it.sim.name().into());
        row.extend([
            class.name().into(),
            num(l.lin_rho),
            num(l.lin_sigma_per_s),
            num(l.lin_mode_hz),
            l.lin_mode_states.clone(),
            l.lin_kink.clone(),
            num(l.lin_kink_margin),
            l.lin_active.clone(),
            l.lin_newton_iters.to_string(),
            l.lin_start.clone(),
            l.lin_states.to_string(),
            l.lin_held.clone(),
            l.lin_note.clone(),
            verdict.into(),
            kind.into(),
        ]);
        w.write_record(&row).map_err(|e| e.to_string())?;
    }
    let bytes = w.into_inner().map_err(|e| e.to_string())?;
    let p = out.join("linear.csv");
    crate::io::write_atomic(&p, &bytes).map_err(|e| format!("{}: {e}", p.display()))?;
    Ok("linear.csv".into())
}

/// The summary's section.
fn summary(
    plan: &Plan,
    items: &[Item],
    checks: &[(u64, f64, f64)],
    continued: usize,
    wall_s: f64,
    csv: &str,
) -> String {
    let mut md = String::from("\n## Linearised loop\n\n");
    md += &format!(
        "Every grid instance's closed loop linearised at the state its run ends in (docs/method.md §11; {} instances in {wall_s:.1} s on the f64 reference, {continued} of them by continuation from a neighbour; per instance in {csv}). \
         The linear verdict against the simulated outcome (the f64 reference's): agree = stable and settled, or unstable / no equilibrium and limit_cycle, runaway or tripped. \
         Disagreements: large_signal (stable equilibrium, the run did not settle on it), bounded_oscillation (unstable, settled with a ripple above 0.05 % in its last window), slow_drift (unstable, too slow to grow out of the run), never_excited (unstable, a noise-free symmetric run never excited the mode), equilibrium_missed (settled where Newton found none). \
         neutral (|σ| < {} 1/s), not_smooth and not_applicable are not compared. The outcome map carries the ρ = 1 contour (white) and the line beyond which no equilibrium was found (orange).\n\n",
        items.len(),
        super::NEUTRAL_SIGMA
    );
    md += "| variant | stable | unstable | neutral | no_equilibrium | not_smooth | not_applicable | compared | agree | disagreements |\n|---|---|---|---|---|---|---|---|---|---|\n";
    for (v, (name, _)) in plan.variants.iter().enumerate() {
        let mine: Vec<&Item> = items.iter().filter(|it| it.variant == v).collect();
        let count = |c: LinClass| mine.iter().filter(|it| it.lin.lin_class == Some(c)).count();
        let mut kinds: BTreeMap<&str, usize> = BTreeMap::new();
        let (mut compared, mut agree) = (0, 0);
        for it in &mine {
            let (verdict, kind) = it.verdict();
            match verdict {
                "agree" => {
                    compared += 1;
                    agree += 1;
                }
                "disagree" => {
                    compared += 1;
                    *kinds.entry(kind).or_default() += 1;
                }
                _ => {}
            }
        }
        let share = if compared > 0 {
            format!("{agree} ({:.1} %)", 100.0 * agree as f64 / compared as f64)
        } else {
            "–".into()
        };
        let kinds = kinds.iter().map(|(k, n)| format!("{n} {k}")).collect::<Vec<_>>().join(", ");
        md += &format!(
            "| {name} | {} | {} | {} | {} | {} | {} | {compared} | {share} | {} |\n",
            count(LinClass::Stable),
            count(LinClass::Unstable),
            count(LinClass::Neutral),
            count(LinClass::NoEquilibrium),
            count(LinClass::NotSmooth),
            count(LinClass::NotApplicable),
            if kinds.is_empty() { "–".into() } else { kinds }
        );
    }
    let notes: BTreeMap<&str, usize> = items
        .iter()
        .filter(|it| it.lin.lin_class == Some(LinClass::NotApplicable))
        .fold(BTreeMap::new(), |mut m, it| {
            *m.entry(it.lin.lin_note.as_str()).or_default() += 1;
            m
        });
    for (why, n) in notes {
        md += &format!("\nnot_applicable ({n}): {why}.\n");
    }
    if !checks.is_empty() {
        let worst = checks.iter().map(|(_, p, m)| ((m - p) / p).abs()).fold(0.0, f64::max);
        md += &format!(
            "\nMode check (a push of 1e-7 of the scales along the dominant mode, run through the full nonlinear step): on {} instances the measured growth rate matches ln ρ / T_s within {:.3} % (worst).\n\n| id | variant | predicted σ (1/s) | measured σ (1/s) | deviation |\n|---|---|---|---|---|\n",
            checks.len(),
            100.0 * worst
        );
        for (id, p, m) in checks {
            let v = items.iter().find(|it| it.id == *id).map_or("", |it| plan.variants[it.variant].0.as_str());
            md += &format!("| {id} | {v} | {p:+.5} | {m:+.5} | {:+.3} % |\n", 100.0 * (m - p) / p);
        }
    }
    md
}

/// The ρ = 1 contour and the no-equilibrium line of each map case, over the map's axes `x`, `y`
/// (the refiner's marching squares between cell centres, as the outcome map draws its cells).
fn overlay(plan: &Plan, items: &[Item], x: &str, y: &str) -> BTreeMap<(String, String), Vec<MapLine>> {
    let mut out = BTreeMap::new();
    let (Some(kx), Some(ky)) =
        (plan.axes.iter().position(|a| a.param == x), plan.axes.iter().position(|a| a.param == y))
    else {
        return out;
    };
    let (xs, ys) = (&plan.axes[kx].values, &plan.axes[ky].values);
    let (Some(xv), Some(yv)) = (
        xs.iter().map(AxisValue::as_f64).collect::<Option<Vec<f64>>>(),
        ys.iter().map(AxisValue::as_f64).collect::<Option<Vec<f64>>>(),
    ) else {
        return out;
    };
    // the map's cells are the sorted values
    let order = |v: &[f64]| {
        let mut o: Vec<usize> = (0..v.len()).collect();
        o.sort_by(|a, b| v[*a].total_cmp(&v[*b]));
        o
    };
    let (ox, oy) = (order(&xv), order(&yv));
    let (sx, sy): (Vec<f64>, Vec<f64>) = (ox.iter().map(|&i| xv[i]).collect(), oy.iter().map(|&j| yv[j]).collect());
    let mut planes: BTreeMap<(usize, Vec<usize>), Vec<&Item>> = BTreeMap::new();
    for it in items {
        let mut rest = it.picks.clone();
        rest[kx] = 0;
        rest[ky] = 0;
        planes.entry((it.variant, rest)).or_default().push(it);
    }
    let value_at = |vals: &[f64], f: f64| {
        let i = f.floor() as usize;
        if i + 1 >= vals.len() { vals[vals.len() - 1] } else { vals[i] + (f - i as f64) * (vals[i + 1] - vals[i]) }
    };
    for ((v, _), members) in planes {
        let (nx, ny) = (sx.len(), sy.len());
        let mut grid: Vec<Option<&Linearised>> = vec![None; nx * ny];
        let mut further = String::new();
        for it in &members {
            let i = ox.iter().position(|&o| o == it.picks[kx]).expect("a pick is a value");
            let j = oy.iter().position(|&o| o == it.picks[ky]).expect("a pick is a value");
            grid[j * nx + i] = Some(&it.lin);
            further = it
                .inputs
                .iter()
                .enumerate()
                .filter(|(a, _)| *a != kx && *a != ky && *a < plan.axes.len() && plan.axes[*a].values.len() > 1)
                .map(|(_, (p, val))| format!("{p}={}", crate::report::boundary_map::key_text(p, val)))
                .collect::<Vec<_>>()
                .join(",");
        }
        let mut lines = Vec::new();
        for (test, rgb, label) in [
            (
                (|l: &Linearised| match l.lin_class {
                    Some(LinClass::Stable) => Some(true),
                    Some(LinClass::Unstable | LinClass::Neutral) => Some(false),
                    _ => None,
                }) as fn(&Linearised) -> Option<bool>,
                RHO_RGB,
                "ρ = 1",
            ),
            (
                |l: &Linearised| match l.lin_class {
                    Some(LinClass::NoEquilibrium) => Some(false),
                    Some(LinClass::NotApplicable) | None => None,
                    _ => Some(true),
                },
                FOLD_RGB,
                "no equilibrium",
            ),
        ] {
            // the refiner's marching squares over the grid as its coarse cells (no refinement)
            let cells =
                (0..ny.saturating_sub(1)).flat_map(|j| (0..nx.saturating_sub(1)).map(move |i| (i as u32, j as u32)));
            let mut r = crate::study::refine::Refiner::new(cells, 0);
            for j in 0..ny {
                for i in 0..nx {
                    if let Some(v) = grid[j * nx + i].and_then(test) {
                        r.record((i as u32, j as u32), v, 0);
                    }
                }
            }
            let segs = r.segments();
            for (n, line) in crate::study::boundary::chain(&segs).into_iter().enumerate() {
                let points = line.into_iter().map(|(fi, fj)| (value_at(&sx, fi), value_at(&sy, fj))).collect();
                lines.push(MapLine { points, label: if n == 0 { label.into() } else { String::new() }, rgb });
            }
        }
        out.insert((plan.variants[v].0.clone(), further), lines);
    }
    out
}
