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
use crate::study::axes::AxisValue;
use crate::study::expand::Plan;
use rayon::prelude::*;
use std::collections::{BTreeMap, HashMap};
use std::path::Path;

/// Why the linearisation pass over a folder could not be done.
#[derive(Debug, thiserror::Error)]
pub enum LinearError {
    #[error(transparent)]
    Study(#[from] crate::study::StudyError),
    #[error(transparent)]
    Results(#[from] crate::study::results::ResultsError),
    #[error("linear.csv: {0}")]
    Csv(#[from] csv::Error),
    #[error("writing {}: {source}", path.display())]
    Write { path: std::path::PathBuf, source: std::io::Error },
}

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

use crate::study::estimate::LINEAR_SECTION;

/// The run stage of a study with `[linearise]` (after its instances, before its report): the pass
/// over the grid instances of `out/results.csv` (a shard's own, a merged folder's every one), written
/// as linear.csv and its summary section linear.md. Returns the seconds it took (0 for a study
/// without `[linearise]`).
pub fn stage(out: &Path, plan: &Plan) -> Result<f64, LinearError> {
    let study = &plan.file;
    let Some(cfg_lin) = &study.linearise else { return Ok(0.0) };
    let started = std::time::Instant::now();
    // the grid ids this folder holds (a shard's, a merge's: every one)
    let results = out.join("results.csv");
    let held = crate::study::results::Table::read(&results, &|c| c == "id")?;
    let id_col = held.need("id").map_err(|e| e.in_file(&results))?;
    let ids: Vec<u64> =
        (0..held.len()).map(|n| held.num(n, id_col) as u64).filter(|&id| id < plan.n_instances).collect();
    let mut items: Vec<Item> = ids
        .par_iter()
        .map(|&id| -> Result<Item, LinearError> {
            let spec = plan.instance(id)?;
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
    let csv = write_csv(out, plan, &items)?;
    let md = summary(plan, &items, &checks, continued, started.elapsed().as_secs_f64(), &csv);
    let p = out.join(LINEAR_SECTION);
    crate::io::write_atomic(&p, md.as_bytes()).map_err(|source| LinearError::Write { path: p.clone(), source })?;
    Ok(started.elapsed().as_secs_f64())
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
fn write_csv(out: &Path, plan: &Plan, items: &[Item]) -> Result<String, LinearError> {
    let mut w = csv::Writer::from_writer(Vec::new());
    let mut head: Vec<String> = vec!["id".into(), "variant".into()];
    head.extend(plan.axes.iter().map(|a| a.param.clone()));
    head.push("outcome".into());
    head.extend(COLUMNS.iter().map(|c| c.to_string()));
    w.write_record(&head)?;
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
        w.write_record(&row)?;
    }
    let bytes = w.into_inner().map_err(|e| csv::Error::from(e.into_error()))?;
    let p = out.join("linear.csv");
    crate::io::write_atomic(&p, &bytes).map_err(|source| LinearError::Write { path: p.clone(), source })?;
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
