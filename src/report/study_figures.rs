//! A study's figures, from the one pass over its results (`aggregate`): the outcome map and a map per
//! metric as small multiples, the profiles along a study's one numeric axis, the ECDFs of Monte Carlo
//! draws (docs/method.md §10 gives the rules). Each figure comes with the question it answers and a
//! caption that states its numbers.

use super::aggregate::{Aggregates, Case, Grid};
use super::axis::tick;
use super::class_map::majority;
use super::curves::{Curve, Panel, curve_panels, wants_log};
use super::distribution::ecdf_of_all;
use super::draw_error::DrawError;
use super::heatmap::{Cell, MapLine, MapSpec, Paint, flat_word, maps as draw_maps};
use super::lines::Image;
use super::numbers::{fmt, percentile};
use crate::model::OutcomeClass;
use crate::params::Config;
use crate::study::file::StudyFile;
use std::collections::BTreeSet;
use std::path::Path;

/// A figure a study report wrote: its file, the question it answers, the caption that states its
/// numbers.
pub struct Figure {
    pub name: String,
    pub question: String,
    pub caption: String,
}

/// The figures of one study folder: where they go, the names taken, what was written.
pub struct Figures<'a> {
    dir: &'a Path,
    used: BTreeSet<String>,
    pub list: Vec<Figure>,
}

impl<'a> Figures<'a> {
    pub fn new(dir: &'a Path) -> Figures<'a> {
        Figures { dir, used: BTreeSet::new(), list: Vec::new() }
    }

    /// A file name no other figure of this folder has, from `stem`.
    pub fn name(&mut self, stem: String) -> String {
        unique_png(stem, &mut self.used)
    }

    pub fn save(&self, name: &str, img: Image) -> Result<(), DrawError> {
        img.write(self.dir, name)
    }
}

/// An axis label with its unit: the derived parameters' names, else the path and its catalogue unit.
pub fn axis_label(param: &str) -> String {
    if let Some(d) = crate::study::derived::derived(param) {
        return super::typeset::label(d.label);
    }
    match crate::params::spec::find(param) {
        Some(s) if !s.unit.is_empty() && s.unit != "1" => format!("{param} ({})", s.unit),
        _ => param.to_string(),
    }
}

/// An axis's label on this study's figures: `[plot] x_label` / `y_label` where set for that axis,
/// else [`axis_label`].
pub fn study_axis_label(study: &StudyFile, param: &str) -> String {
    let p = &study.plot;
    match (&p.x, &p.x_label, &p.y, &p.y_label) {
        (Some(x), Some(l), _, _) if x == param => l.clone(),
        (_, _, Some(y), Some(l)) if y == param => l.clone(),
        _ => axis_label(param),
    }
}

pub fn safe(s: &str) -> String {
    crate::study::check::file_stem(s)
}

/// The case a figure shows: its variant and the values of the other axes (the unnamed variant
/// "base" is left out when axes tell the case).
fn case_name(variant: &str, other: &str) -> String {
    match (variant, other.is_empty()) {
        ("base", false) => other.to_string(),
        (_, true) => variant.to_string(),
        _ => format!("{variant}, {other}"),
    }
}

/// Longest figure file name stem (file systems allow 255 bytes).
const MAX_STEM: usize = 160;

/// A figure file name no other figure of this report has: the stem shortened (with a hash of the
/// whole) when long, a counter added when two cases map to the same name.
fn unique_png(stem: String, used: &mut BTreeSet<String>) -> String {
    let stem = if stem.len() > MAX_STEM {
        format!("{}-{}", &stem[..MAX_STEM - 17], crate::sample::fnv1a_hex(stem.as_bytes()))
    } else {
        stem
    };
    let mut name = format!("{stem}.png");
    let mut k = 2;
    while !used.insert(name.clone()) {
        name = format!("{stem}-{k}.png");
        k += 1;
    }
    name
}

/// The steady-state slip gain `K = R_r/(1.5·p·ψ_r*²)` of a configuration (rad/s electrical of slip
/// per N·m of air-gap torque): with the flux at ψ_r*, `ω_sl = K·T_e`.
pub fn slip_gain(cfg: &Config) -> f64 {
    let psi = cfg.controller.psi_r_ref_wb;
    cfg.rotor_resistance_ohm() / (1.5 * cfg.machine.pole_pairs * psi * psi)
}

/// The stator frequency (rad/s, electrical) of the steady state at mechanical speed `w_m` under the
/// load torque `t_l`: `ω_s = p·ω_m + K·(T_L + B·ω_m)` ([`slip_gain`]; `T_e = T_L + B·ω_m`).
pub fn steady_stator_frequency(cfg: &Config, w_m: f64, t_l: f64) -> f64 {
    let m = &cfg.machine;
    m.pole_pairs * w_m + slip_gain(cfg) * (t_l + m.b_nms * w_m)
}

/// The line of constant stator frequency `ω_s = k·ω_c` on a speed (x, mechanical) × load torque (y)
/// map for the variant `cfg`, over the loads `y0 … y1`; `None` when k ≠ 0 and its integrator has no
/// corner (the pure integrator): [`steady_stator_frequency`] solved for the speed,
/// `ω_m = (ω_s − K·T_L)/(p + K·B)`.
pub fn stator_line(cfg: &Config, k: f64, y0: f64, y1: f64) -> Option<MapLine> {
    let w_c = crate::model::integrator::corner_rad_s(cfg);
    let w_s = if k == 0.0 { 0.0 } else { k * w_c? };
    let m = &cfg.machine;
    let gain = slip_gain(cfg);
    let points = (0..=200)
        .map(|n| y0 + (y1 - y0) * n as f64 / 200.0)
        .map(|t_l| ((w_s - gain * t_l) / (m.pole_pairs + gain * m.b_nms), t_l))
        .collect();
    let label = if k == 0.0 { "ω_s = 0".to_string() } else { format!("{}ω_c", tick(k)) };
    let rgb = match k.abs() {
        0.0 => (0, 0, 0),
        a if a < 1.35 => (20, 60, 200),
        _ => (150, 0, 160),
    };
    Some(MapLine { points, label, rgb })
}

/// The outcome map, then one small multiple per metric: a panel per case (variant × the other axes'
/// values), rows by variant and columns by the other axes when both vary.
/// `overlay`: lines drawn over the panel of a case (variant, further axes' key), e.g. a refined edge.
pub fn maps(
    figs: &mut Figures,
    plan: &crate::study::expand::Plan,
    grid: &Grid,
    x: &str,
    y: &str,
    overlay: &std::collections::BTreeMap<(String, String), Vec<MapLine>>,
) -> Result<(), DrawError> {
    let study = &plan.file;
    let Grid { xs, ys, variants, others, .. } = grid;
    let cases = grid.ordered();
    let keys: Vec<&(String, String)> = cases.iter().map(|c| c.0).collect();
    let names: Vec<String> = keys.iter().map(|(v, o)| case_name(study.variant_label(v), o)).collect();
    // variants × the other axes' values as a grid of panels, when both vary and it stays readable
    let place: Vec<(usize, usize)> = keys
        .iter()
        .map(|(v, o)| {
            let r = variants.iter().position(|x| x == v).unwrap_or(0);
            (r, others.iter().position(|x| x == o).unwrap_or(0))
        })
        .collect();
    let facets = (variants.len() > 1 && (2..=6).contains(&others.len())).then_some(&place[..]);
    let (xl, yl) = (study_axis_label(study, x), study_axis_label(study, y));
    let classes: Vec<Vec<Vec<Option<OutcomeClass>>>> =
        cases.iter().map(|(_, case)| class_cells(case, xs, ys)).collect();
    let lines = map_lines(plan, &keys, ys, overlay);
    let title = format!("Outcome class per cell — {}", study.title());
    let spec_outcome = MapSpec {
        title: &title,
        x_label: &xl,
        y_label: &yl,
        x_values: xs,
        y_values: ys,
        names: &names,
        facets,
        paint: Paint::Classes { cells: &classes },
        lines: &lines,
    };
    outcome_map(figs, &spec_outcome, &classes)?;
    for (m, metric) in study.plot.metrics.iter().enumerate() {
        // each cell: the median over its settled instances (Monte Carlo samples); not settled when
        // its majority class is another (the outcome map says which)
        let cells: Vec<Vec<Vec<Cell>>> =
            cases.iter().zip(&classes).map(|((_, case), cc)| metric_cells(case, cc, xs, ys, m)).collect();
        metric_map(figs, study, &spec_outcome, metric, &cells)?;
    }
    Ok(())
}

/// A row's cell of the grid (`xs` and `ys` sorted), row-major.
fn cell_index(xs: &[f64], ys: &[f64], xv: f64, yv: f64) -> Option<usize> {
    let i = xs.binary_search_by(|v| v.total_cmp(&xv)).ok()?;
    let j = ys.binary_search_by(|v| v.total_cmp(&yv)).ok()?;
    Some(j * xs.len() + i)
}

/// A case's cells, each the majority class of its rows (None: no row), as rows of the grid.
fn class_cells(case: &Case, xs: &[f64], ys: &[f64]) -> Vec<Vec<Option<OutcomeClass>>> {
    let mut bucket: Vec<Vec<OutcomeClass>> = vec![Vec::new(); xs.len() * ys.len()];
    for n in 0..case.x.len() {
        let Some(k) = cell_index(xs, ys, case.x[n], case.y[n]) else { continue };
        bucket[k].push(case.class[n]);
    }
    bucket.chunks(xs.len()).map(|row| row.iter().map(|cl| majority(cl)).collect()).collect()
}

/// The lines over each case's panel: the stator-frequency lines of `plot.stator_lines` for its
/// variant, then the overlay's (a refined edge, a linearised study's lines).
fn map_lines(
    plan: &crate::study::expand::Plan,
    keys: &[&(String, String)],
    ys: &[f64],
    overlay: &std::collections::BTreeMap<(String, String), Vec<MapLine>>,
) -> Vec<Vec<MapLine>> {
    let study = &plan.file;
    let mut lines: Vec<Vec<MapLine>> = if study.plot.stator_lines.is_empty() {
        Vec::new()
    } else {
        let (y0, y1) = (ys[0], ys[ys.len() - 1]);
        keys.iter()
            .map(|(v, _)| {
                let cfg = plan.variants.iter().find(|(n, _)| n == v).map_or(&plan.variants[0].1, |(_, c)| c);
                study.plot.stator_lines.iter().filter_map(|&k| stator_line(cfg, k, y0, y1)).collect()
            })
            .collect()
    };
    if !overlay.is_empty() {
        lines.resize(keys.len(), Vec::new());
        for (k, key) in keys.iter().enumerate() {
            if let Some(extra) = overlay.get(*key) {
                lines[k].extend(extra.iter().cloned());
            }
        }
    }
    lines
}

/// outcome.png: a panel per case, each cell its majority class; its caption counts the cells per
/// class and names the panels of one class throughout.
fn outcome_map(
    figs: &mut Figures,
    spec: &MapSpec,
    classes: &[Vec<Vec<Option<OutcomeClass>>>],
) -> Result<(), DrawError> {
    let name = figs.name("outcome".into());
    figs.save(&name, draw_maps(spec)?)?;
    let names = spec.names;
    let counts: Vec<String> = OutcomeClass::ALL
        .iter()
        .filter_map(|c| {
            let k = classes.iter().flatten().flatten().filter(|x| **x == Some(*c)).count();
            (k > 0).then(|| format!("{k} {}", c.name()))
        })
        .collect();
    let flat: Vec<String> =
        (0..names.len()).filter_map(|k| flat_word(&spec.paint, k).map(|w| format!("{} ({w})", names[k]))).collect();
    let mut caption = format!(
        "{} panels of {} × {} cells, each cell the class most of its instances have; cells per class: {}",
        names.len(),
        spec.x_values.len(),
        spec.y_values.len(),
        counts.join(", ")
    );
    if !flat.is_empty() {
        caption += &format!("; one class in every cell: {}", flat.join(", "));
    }
    figs.list.push(Figure {
        name,
        question: "Where does each observer work, and how does it fail elsewhere?".into(),
        caption,
    });
    Ok(())
}

/// A case's cells for plotted metric `m`: the median over the settled rows where the cell mostly
/// settled, not settled (marked at the T̂_r bound where most of its rows are) where another class
/// holds it, empty where no row is.
fn metric_cells(
    case: &Case,
    class_cells: &[Vec<Option<OutcomeClass>>],
    xs: &[f64],
    ys: &[f64],
    m: usize,
) -> Vec<Vec<Cell>> {
    let mut bucket: Vec<Vec<f64>> = vec![Vec::new(); xs.len() * ys.len()];
    // per cell: its rows, and those of them held at the T̂_r bound
    let mut bound: Vec<(usize, usize)> = vec![(0, 0); xs.len() * ys.len()];
    for n in 0..case.x.len() {
        let Some(k) = cell_index(xs, ys, case.x[n], case.y[n]) else { continue };
        if case.class[n] == OutcomeClass::Settled {
            bucket[k].push(case.metric[m][n]);
        }
        bound[k].0 += 1;
        bound[k].1 += case.at_bound.get(n).copied().unwrap_or(false) as usize;
    }
    let cells: Vec<Cell> = bucket
        .into_iter()
        .zip(class_cells.iter().flatten())
        .zip(bound)
        .map(|((vals, class), (rows, at_bound))| match class {
            None => Cell { value: f64::NAN, unsettled: false, at_bound: false },
            Some(OutcomeClass::Settled) => Cell { value: percentile(&vals, 50.0), unsettled: false, at_bound: false },
            // marked "at its bound" where most of the cell's rows are
            Some(_) => Cell { value: f64::NAN, unsettled: true, at_bound: 2 * at_bound > rows },
        })
        .collect();
    cells.chunks(xs.len()).map(<[Cell]>::to_vec).collect()
}

/// map_METRIC.png: the outcome map's axes, panels and placement, painted with the metric; its
/// caption gives per panel the cells not settled, within the contour, and the range of the rest.
fn metric_map(
    figs: &mut Figures,
    study: &StudyFile,
    spec_outcome: &MapSpec,
    metric: &str,
    cells: &[Vec<Vec<Cell>>],
) -> Result<(), DrawError> {
    let label = super::typeset::metric_label(metric);
    let title = format!("{}, median per cell — {}", label, study.title());
    let paint = Paint::Metric { cells, label: &label, contour: study.plot.contour };
    let scale = super::heatmap::color_scale(cells);
    let img = draw_maps(&MapSpec { title: &title, paint, ..*spec_outcome })?;
    let name = figs.name(format!("map_{}", safe(metric)));
    figs.save(&name, img)?;
    let per: Vec<String> = spec_outcome
        .names
        .iter()
        .zip(cells)
        .map(|(case, cells)| {
            let flat: Vec<&Cell> = cells.iter().flatten().filter(|c| c.unsettled || c.value.is_finite()).collect();
            let nun = flat.iter().filter(|c| c.unsettled).count();
            let ok: Vec<f64> = flat.iter().filter(|c| !c.unsettled).map(|c| c.value).collect();
            let mut t = format!("{case}: {nun} of {} not settled", flat.len());
            if let Some(level) = study.plot.contour {
                let within = ok.iter().filter(|v| scale.within(**v, level)).count();
                let op = if scale.kind == super::heatmap::ScaleKind::Diverging { "|value| ≤" } else { "≤" };
                t += &format!(", {within} {op} {}", tick(level));
            }
            if !ok.is_empty() {
                t += &format!(
                    ", {}–{} {}",
                    fmt(percentile(&ok, 0.0)),
                    fmt(percentile(&ok, 100.0)),
                    crate::study::results::unit_of(metric)
                );
            }
            t
        })
        .collect();
    let question = match study.plot.contour {
        Some(level) => {
            format!("How large is {metric} where each observer settles, and where does it meet {}?", fmt(level))
        }
        None => format!("How large is {metric} where each observer settles?"),
    };
    figs.list.push(Figure { name, question, caption: per.join("; ") });
    Ok(())
}

/// The profile along the one numeric axis: a curve per case, its median and p5–p95 band over the
/// instances that settled at each value (Monte Carlo draws, further categorical axes), beside the
/// share that settled.
pub fn profiles(figs: &mut Figures, study: &StudyFile, grid: &Grid, x: &str) -> Result<(), DrawError> {
    let xs = &grid.xs;
    let axis_of = |p: &str| study.axis.iter().find(|a| a.param == p);
    let log_x = axis_of(x).is_some_and(|a| a.logspace.is_some());
    for (m, metric) in study.plot.metrics.iter().enumerate() {
        let (mut curves, mut shares) = (Vec::new(), Vec::new());
        let mut unsettled = Vec::new();
        for ((variant, other), case) in grid.ordered() {
            let (mut med, mut lo, mut hi) = (Vec::new(), Vec::new(), Vec::new());
            let mut share = Vec::new();
            let mut none_at = Vec::new();
            for &xv in xs {
                let at_x = (0..case.x.len()).filter(|&n| case.x[n] == xv);
                let (all, ok) =
                    at_x.fold((0, 0), |(a, o), n| (a + 1, o + (case.class[n] == OutcomeClass::Settled) as usize));
                share.push(if all > 0 { 100.0 * ok as f64 / all as f64 } else { f64::NAN });
                let vals: Vec<f64> = (0..case.x.len())
                    .filter(|&n| case.x[n] == xv && case.class[n] == OutcomeClass::Settled)
                    .map(|n| case.metric[m][n])
                    .filter(|v| v.is_finite())
                    .collect();
                if vals.is_empty() && case.x.contains(&xv) {
                    none_at.push(tick(xv));
                }
                med.push(percentile(&vals, 50.0));
                lo.push(percentile(&vals, 5.0));
                hi.push(percentile(&vals, 95.0));
            }
            let name = case_name(study.variant_label(variant), other);
            if !none_at.is_empty() {
                unsettled.push(format!("{name} at {}", none_at.join(", ")));
            }
            shares.push(Curve { name: name.clone(), x: xs.clone(), y: share, band: None, markers: true, color: None });
            curves.push(Curve { name, x: xs.clone(), y: med, band: Some((lo, hi)), markers: true, color: None });
        }
        let log_y = wants_log(curves.iter().flat_map(|c| c.y.iter().copied()));
        let panels = [
            Panel {
                title: "where settled".into(),
                x_label: study_axis_label(study, x),
                y_label: super::typeset::metric_label(metric),
                log_x,
                log_y,
                x_ticks: Some(xs.clone()),
                y_range: None,
                curves,
            },
            Panel {
                title: "instances settled".into(),
                x_label: study_axis_label(study, x),
                y_label: "share settled (%)".into(),
                log_x,
                log_y: false,
                x_ticks: Some(xs.clone()),
                y_range: Some((-3.0, 103.0)),
                curves: shares,
            },
        ];
        let img = curve_panels(&format!("{metric} along {x} — {}", study.title()), &panels)?;
        let name = figs.name(format!("profile_{}", safe(metric)));
        figs.save(&name, img)?;
        let mut caption =
            "left: the median of the settled instances at each value, the band their 5th–95th percentile; \
                           right: the share of the instances that settled"
                .to_string();
        if !unsettled.is_empty() {
            caption += &format!("; no instance settled: {}", unsettled.join("; "));
        }
        figs.list.push(Figure {
            name,
            question: format!("How does {metric} change along {x}, and where does each case stop settling?"),
            caption,
        });
    }
    Ok(())
}

/// The distributions, one panel per metric, a curve per summary group; an instance that did not
/// settle never counts as ≤ x.
pub fn ecdfs(figs: &mut Figures, study: &StudyFile, agg: &Aggregates) -> Result<(), DrawError> {
    let panels: Vec<Panel> = study
        .plot
        .metrics
        .iter()
        .enumerate()
        .filter(|(m, _)| agg.metric_present[*m])
        .map(|(m, metric)| {
            let curves: Vec<Curve> = agg
                .groups
                .iter()
                .map(|g| {
                    let (x, f) = ecdf_of_all(&g.settled[m], g.instances);
                    let share = |k: usize| 100.0 * k as f64 / g.instances.max(1) as f64;
                    let count = |c| g.count(c);
                    let not = share(g.instances - count(OutcomeClass::Settled));
                    let diverged = share(count(OutcomeClass::Runaway) + count(OutcomeClass::Tripped));
                    Curve {
                        name: format!(
                            "{}: {not:.1} % not settled, {diverged:.1} % diverged",
                            study.variant_label(&g.name)
                        ),
                        x,
                        y: f,
                        band: None,
                        markers: false,
                        color: None,
                    }
                })
                .collect();
            Panel {
                title: metric.clone(),
                x_label: super::typeset::metric_label(metric),
                y_label: "fraction of all instances ≤ x".into(),
                log_x: wants_log(agg.groups.iter().flat_map(|g| g.settled[m].iter().copied())),
                log_y: false,
                x_ticks: None,
                y_range: Some((0.0, 1.03)),
                curves,
            }
        })
        .collect();
    if !panels.is_empty() {
        let name = figs.name("ecdf".into());
        figs.save(&name, curve_panels(&format!("Empirical CDFs — {}", study.title()), &panels)?)?;
        let empty: Vec<String> = agg
            .groups
            .iter()
            .filter(|g| g.count(OutcomeClass::Settled) == 0)
            .map(|g| format!("{} (none of {} settled)", g.name, g.instances))
            .collect();
        let mut caption = "each curve: the fraction of a group's instances that settled with the metric ≤ x; \
                           it ends below 1 by the share that did not settle"
            .to_string();
        if !empty.is_empty() {
            caption += &format!("; no curve: {}", empty.join(", "));
        }
        figs.list.push(Figure {
            name,
            question: "How are the errors spread over the draws, and how often does each variant fail to settle?"
                .into(),
            caption,
        });
    }
    Ok(())
}
