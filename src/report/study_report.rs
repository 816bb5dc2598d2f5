//! A study's figures and `summary.md`, from its results and manifest only.

use super::aggregate::{
    Aggregates, Grid, Layout, MAX_AUTO_MAP_VALUES, aggregate, figure_layout, report_columns, too_fine_to_map,
};
use super::axis::tick;
use super::class_map::majority;
use super::curves::{Curve, Panel, curve_panels, wants_log};
use super::distribution::ecdf_of_all;
use super::heatmap::{Cell, MapSpec, Paint, flat_word, maps};
use super::numbers::{fmt, percentile};
use crate::io::write_atomic;
use crate::model::OutcomeClass;
use crate::study::file::StudyFile;
use crate::study::results::{Table, unit_of};
use crate::study::run::Manifest;
use plotters::chart::SeriesLabelPosition;
use std::path::Path;

/// An axis label with its unit: the derived parameters' names, else the path and its catalogue unit.
fn axis_label(param: &str) -> String {
    if let Some(d) = crate::study::derived::derived(param) {
        return d.label.into();
    }
    match crate::params::spec::find(param) {
        Some(s) if !s.unit.is_empty() => format!("{param} ({})", s.unit),
        _ => param.to_string(),
    }
}

fn safe(s: &str) -> String {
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
fn unique_png(stem: String, used: &mut std::collections::BTreeSet<String>) -> String {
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

/// A figure a study report wrote: its file, the question it answers, the caption that states its
/// numbers.
pub struct Figure {
    pub name: String,
    pub question: String,
    pub caption: String,
}

/// What a study report wrote: the rows it read, how many diverged, and its figures.
pub struct Report {
    pub rows: usize,
    pub diverged: usize,
    pub figures: Vec<Figure>,
}

/// Reads `out/results.csv` (one pass, [`aggregate`]), draws the figures, writes `summary.md` and the
/// manifest with the figure time recorded: the one way a finished study folder (run, shard merge,
/// report) gets its report.
pub fn report_study(out: &Path, manifest: &mut Manifest) -> Result<Report, String> {
    let started = std::time::Instant::now();
    let agg = aggregate(&out.join("results.csv"), &manifest.study)?;
    manifest.timings.figures_s = started.elapsed().as_secs_f64();
    let figures = write_report(out, &agg, manifest)?;
    let mp = out.join("manifest.json");
    write_atomic(&mp, serde_json::to_string_pretty(manifest).expect("serialisable").as_bytes())
        .map_err(|e| format!("{}: {e}", mp.display()))?;
    Ok(Report { rows: agg.rows, diverged: agg.diverged, figures })
}

/// Draws the figures and writes `summary.md`; the figure time is added to `manifest.timings.figures_s`
/// (which holds the time the results were read in) and goes into the summary — figures are drawn once.
pub fn write_report(out: &Path, agg: &Aggregates, manifest: &mut Manifest) -> Result<Vec<Figure>, String> {
    let started = std::time::Instant::now();
    let study: &StudyFile = &manifest.study;
    let figdir = out.join("figures");
    std::fs::create_dir_all(&figdir).map_err(|e| format!("{}: {e}", figdir.display()))?;
    let mut figures = Vec::new();
    let mut used = std::collections::BTreeSet::new();
    let save = |name: &str, img: super::lines::Image| img.write(&figdir, name);
    let axis_names: Vec<String> = study.axis.iter().map(|a| a.param.clone()).collect();
    let mc_names: Vec<String> =
        study.monte_carlo.as_ref().map(|m| m.param.iter().map(|p| p.param.clone()).collect()).unwrap_or_default();
    let sensitivity_names: Vec<String> =
        study.sensitivity.as_ref().map(|m| m.param.iter().map(|p| p.param.clone()).collect()).unwrap_or_default();
    let (layout, chosen) = figure_layout(study);
    let axis_of = |p: &str| study.axis.iter().find(|a| a.param == p);
    // the maps: the outcome map, then one small multiple per metric, a panel per case
    if let (Some(grid @ Grid { xs, ys, variants, others, .. }), Layout::Maps { x, y }) = (&agg.grid, &layout) {
        let cases = grid.ordered();
        // a row's cell of the grid (xs and ys are sorted)
        let at = |xv: f64, yv: f64| -> Option<usize> {
            let i = xs.binary_search_by(|v| v.total_cmp(&xv)).ok()?;
            let j = ys.binary_search_by(|v| v.total_cmp(&yv)).ok()?;
            Some(j * xs.len() + i)
        };
        let keys: Vec<&(String, String)> = cases.iter().map(|c| c.0).collect();
        let names: Vec<String> = keys.iter().map(|(v, o)| case_name(v, o)).collect();
        // variants × the other axes' values as a grid of panels, when both vary and it stays readable
        let place: Vec<(usize, usize)> = keys
            .iter()
            .map(|(v, o)| {
                let r = variants.iter().position(|x| x == v).unwrap_or(0);
                (r, others.iter().position(|x| x == o).unwrap_or(0))
            })
            .collect();
        let facets = (variants.len() > 1 && (2..=6).contains(&others.len())).then_some(&place[..]);
        let (xl, yl) = (axis_label(x), axis_label(y));
        let classes: Vec<Vec<Vec<Option<OutcomeClass>>>> = cases
            .iter()
            .map(|(_, case)| {
                let mut bucket: Vec<Vec<OutcomeClass>> = vec![Vec::new(); xs.len() * ys.len()];
                for n in 0..case.x.len() {
                    let Some(k) = at(case.x[n], case.y[n]) else { continue };
                    bucket[k].push(case.class[n]);
                }
                bucket.chunks(xs.len()).map(|row| row.iter().map(|cl| majority(cl)).collect()).collect()
            })
            .collect();
        let spec = MapSpec {
            title: &format!("Outcome class per cell — {}", study.name),
            x_label: &xl,
            y_label: &yl,
            x_values: xs,
            y_values: ys,
            names: &names,
            facets,
            paint: Paint::Classes { cells: &classes },
        };
        let name = unique_png("outcome".into(), &mut used);
        save(&name, maps(&spec)?)?;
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
            xs.len(),
            ys.len(),
            counts.join(", ")
        );
        if !flat.is_empty() {
            caption += &format!("; one class in every cell: {}", flat.join(", "));
        }
        figures.push(Figure {
            name,
            question: "Where does each observer work, and how does it fail elsewhere?".into(),
            caption,
        });
        for (m, metric) in study.plot.metrics.iter().enumerate() {
            // each cell: the median over its settled instances (Monte Carlo samples); not settled when
            // its majority class is another (the outcome map says which)
            let cells: Vec<Vec<Vec<Cell>>> = cases
                .iter()
                .zip(&classes)
                .map(|((_, case), class_cells)| {
                    let mut bucket: Vec<Vec<f64>> = vec![Vec::new(); xs.len() * ys.len()];
                    for n in 0..case.x.len() {
                        let Some(k) = at(case.x[n], case.y[n]) else { continue };
                        if case.class[n] == OutcomeClass::Settled {
                            bucket[k].push(case.metric[m][n]);
                        }
                    }
                    let cells: Vec<Cell> = bucket
                        .into_iter()
                        .zip(class_cells.iter().flatten())
                        .map(|(vals, class)| match class {
                            None => Cell { value: f64::NAN, unsettled: false },
                            Some(OutcomeClass::Settled) => Cell { value: percentile(&vals, 50.0), unsettled: false },
                            Some(_) => Cell { value: f64::NAN, unsettled: true },
                        })
                        .collect();
                    cells.chunks(xs.len()).map(<[Cell]>::to_vec).collect()
                })
                .collect();
            let unit = unit_of(metric);
            let label = format!("{metric} ({unit})");
            let img = maps(&MapSpec {
                title: &format!("{metric}, median per cell — {}", study.name),
                x_label: &xl,
                y_label: &yl,
                x_values: xs,
                y_values: ys,
                names: &names,
                facets,
                paint: Paint::Metric { cells: &cells, label: &label, contour: study.plot.contour },
            })?;
            let name = unique_png(format!("map_{}", safe(metric)), &mut used);
            save(&name, img)?;
            // the caption's numbers per panel: cells diverged, cells within the contour, range of the rest
            let per: Vec<String> = names
                .iter()
                .zip(&cells)
                .map(|(case, cells)| {
                    let flat: Vec<&Cell> =
                        cells.iter().flatten().filter(|c| c.unsettled || c.value.is_finite()).collect();
                    let nun = flat.iter().filter(|c| c.unsettled).count();
                    let ok: Vec<f64> = flat.iter().filter(|c| !c.unsettled).map(|c| c.value).collect();
                    let mut t = format!("{case}: {nun} of {} not settled", flat.len());
                    if let Some(level) = study.plot.contour {
                        t += &format!(", {} ≤ {}", ok.iter().filter(|v| **v <= level).count(), tick(level));
                    }
                    if !ok.is_empty() {
                        t += &format!(", {}–{} {unit}", fmt(percentile(&ok, 0.0)), fmt(percentile(&ok, 100.0)));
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
            figures.push(Figure { name, question, caption: per.join("; ") });
        }
    }
    // the profile along the one numeric axis: a curve per case, its median and p5–p95 band over the
    // instances that settled at each value (Monte Carlo draws, further categorical axes)
    if let (Some(grid @ Grid { xs, .. }), Layout::Profile { x }) = (&agg.grid, &layout) {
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
                let name = case_name(variant, other);
                if !none_at.is_empty() {
                    unsettled.push(format!("{name} at {}", none_at.join(", ")));
                }
                shares.push(Curve { name: name.clone(), x: xs.clone(), y: share, band: None, markers: true });
                curves.push(Curve { name, x: xs.clone(), y: med, band: Some((lo, hi)), markers: true });
            }
            let log_y = wants_log(curves.iter().flat_map(|c| c.y.iter().copied()));
            let unit = unit_of(metric);
            let panels = [
                Panel {
                    title: format!("{metric} where settled"),
                    x_label: axis_label(x),
                    y_label: format!("{metric} ({unit})"),
                    log_x,
                    log_y,
                    x_ticks: Some(xs.clone()),
                    y_range: None,
                    curves,
                    legend: Some(SeriesLabelPosition::UpperRight),
                },
                Panel {
                    title: "instances settled".into(),
                    x_label: axis_label(x),
                    y_label: "share settled (%)".into(),
                    log_x,
                    log_y: false,
                    x_ticks: Some(xs.clone()),
                    y_range: Some((-3.0, 103.0)),
                    curves: shares,
                    legend: None,
                },
            ];
            let img = curve_panels(&format!("{metric} along {x} — {}", study.name), &panels)?;
            let name = unique_png(format!("profile_{}", safe(metric)), &mut used);
            save(&name, img)?;
            let mut caption =
                "left: the median of the settled instances at each value, the band their 5th–95th percentile; \
                               right: the share of the instances that settled"
                    .to_string();
            if !unsettled.is_empty() {
                caption += &format!("; no instance settled: {}", unsettled.join("; "));
            }
            figures.push(Figure {
                name,
                question: format!("How does {metric} change along {x}, and where does each case stop settling?"),
                caption,
            });
        }
    }
    // the distributions: Monte Carlo draws (or, with nothing else to draw, whatever varies), one
    // panel per metric, a curve per group; an instance that did not settle never counts as ≤ x
    let ecdf_wanted = !mc_names.is_empty() || (layout == Layout::Nothing && study.sensitivity.is_none());
    if ecdf_wanted {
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
                            name: format!("{}: {not:.1} % not settled, {diverged:.1} % diverged", g.name),
                            x,
                            y: f,
                            band: None,
                            markers: false,
                        }
                    })
                    .collect();
                Panel {
                    title: metric.clone(),
                    x_label: format!("{metric} ({})", unit_of(metric)),
                    y_label: "fraction of all instances ≤ x".into(),
                    log_x: wants_log(agg.groups.iter().flat_map(|g| g.settled[m].iter().copied())),
                    log_y: false,
                    x_ticks: None,
                    y_range: Some((0.0, 1.03)),
                    curves,
                    legend: (m == 0).then_some(SeriesLabelPosition::LowerRight),
                }
            })
            .collect();
        if !panels.is_empty() {
            let name = unique_png("ecdf".into(), &mut used);
            save(&name, curve_panels(&format!("Empirical CDFs — {}", study.name), &panels)?)?;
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
            figures.push(Figure {
                name,
                question: "How are the errors spread over the draws, and how often does each variant fail to settle?"
                    .into(),
                caption,
            });
        }
    }
    // a sensitivity design: its indices, their table and bar charts (a panel per variant)
    let mut sensitivity_md = String::new();
    if let Some(sa) = &study.sensitivity {
        // the design's analysis reads its rows together (a design is N·(k + 2) rows)
        let table = Table::read(&out.join("results.csv"), &report_columns(study))?;
        match super::sensitivity::analyse(&table, study) {
            Ok(Some(a)) => {
                let p = out.join("sensitivity.csv");
                write_atomic(&p, &super::sensitivity::csv(&a)?).map_err(|e| format!("{}: {e}", p.display()))?;
                let mut outputs: Vec<&str> = Vec::new();
                for o in &a.outputs {
                    if !outputs.contains(&o.output.as_str()) {
                        outputs.push(&o.output);
                    }
                }
                for output in outputs {
                    let Some(img) = super::sensitivity::figure(&a, output, sa.confidence)? else { continue };
                    let name = unique_png(format!("sensitivity_{}", safe(output)), &mut used);
                    save(&name, img)?;
                    let notes: Vec<String> = a
                        .outputs
                        .iter()
                        .filter(|o| o.output == output)
                        .map(|o| format!("{}: {}", o.variant, o.note))
                        .collect();
                    figures.push(Figure {
                        name,
                        question: format!("Which uncertain parameter drives {output}?"),
                        caption: format!("Sobol' indices, a panel per variant; {}", notes.join("; ")),
                    });
                }
                sensitivity_md = super::sensitivity::summary(&a, sa.n, sa.resamples, sa.confidence);
            }
            Ok(None) => {}
            Err(why) => sensitivity_md = format!("## Sensitivity\n\nNot analysed in this folder: {why}.\n\n"),
        }
    }
    manifest.timings.figures_s += started.elapsed().as_secs_f64();
    // summary.md
    let mut md = format!("# Study `{}`\n\n", study.name);
    if !study.description.is_empty() {
        md += &format!("{}\n\n", study.description.trim());
    }
    let t = &manifest.timings;
    md += &format!(
        "- instances: {} ({} in this folder: ids {}–{}), seed {}\n- engine: {}\n- time: expand {:.2} s, simulate {:.2} s, write {:.2} s, figures {:.2} s\n- fingerprint {}, mrasweep {} ({})\n- varied: {}\n\n",
        manifest.instances_total,
        agg.rows,
        manifest.ids.0,
        manifest.ids.1.saturating_sub(1),
        study.seed,
        manifest.engine,
        t.expand_s,
        t.simulate_s,
        t.write_s,
        t.figures_s,
        manifest.fingerprint,
        manifest.tool_version,
        manifest.git_revision,
        if axis_names.is_empty() && mc_names.is_empty() && sensitivity_names.is_empty() {
            "nothing".into()
        } else {
            axis_names.iter().chain(&mc_names).chain(&sensitivity_names).cloned().collect::<Vec<_>>().join(", ")
        },
    );
    // the compensation loop's linear stability (K_p·g < 1), per the results column
    if let Some((over, with)) = agg.comp_gain {
        if over > 0 {
            md += &format!(
                "**{over} of {with} compensated instances have K_p·g ≥ 1 at their lowest speed after the hand-over** \
                 (column `comp_loop_gain`): by the linear analysis their compensation loop is unstable there.\n\n"
            );
        } else if with > 0 {
            md += &format!(
                "All {with} compensated instances have K_p·g < 1 at their lowest speed after the hand-over.\n\n"
            );
        }
    }
    // the T_r law that never adapted: rows whose law (a `trid.method` axis, else the variant's) is on
    if agg.has_law_active {
        let lines: Vec<String> = agg
            .groups
            .iter()
            .filter(|g| g.never_adapted > 0)
            .map(|g| format!("{}: {} of {}", g.name, g.never_adapted, g.law_on))
            .collect();
        if !lines.is_empty() {
            md += &format!(
                "**The T_r law never adapted** (`t_r_law_active_s` = 0; its gate stayed shut, so T̂_r stayed T̂_r0) in: {}.\n\n",
                lines.join("; ")
            );
        }
    }
    md += "Outcome classes (docs/method.md §6.1): settled, limit_cycle (ripple above `metrics.ripple_pct`), runaway, tripped (protection), no_handover, start_failed. Percentiles over the settled instances.\n\n";
    md += "| variant | instances | settled | limit_cycle | runaway | tripped | no_handover | start_failed |";
    // (groups: variant and categorical axes)
    for m in &study.plot.metrics {
        md += &format!(" {m} p50 | p95 | max |");
    }
    md += "\n|---|---|---|---|---|---|---|---|";
    for _ in &study.plot.metrics {
        md += "---|---|---|";
    }
    md += "\n";
    for g in &agg.groups {
        md += &format!("| {} | {} |", g.name, g.instances);
        for k in &g.classes {
            md += &format!(" {k} |");
        }
        for settled in &g.settled {
            md += &format!(
                " {} | {} | {} |",
                fmt(percentile(settled, 50.0)),
                fmt(percentile(settled, 95.0)),
                fmt(percentile(settled, 100.0))
            );
        }
        md += "\n";
    }
    if !sensitivity_md.is_empty() {
        md += "\n";
        md += &sensitivity_md;
    }
    md += "\n## Figures\n\n";
    md += &match (&layout, chosen) {
        (Layout::Maps { x, y }, c) => format!(
            "Maps over {x} × {y}{}: a panel per case, one colour scale per figure; a metric's cell is the median of its settled instances, dark grey where most of them did not settle (the outcome map says how){}.\n\n",
            if c { " (chosen by the tool: the first two numeric axes; set `[plot] x/y` to choose)" } else { "" },
            study.plot.contour.map_or(String::new(), |l| format!(
                ", the red line is the contour at {} (cells inside it meet that level)",
                fmt(l)
            ))
        ),
        (Layout::Profile { x }, _) => {
            format!("Profiles along {x} (chosen by the tool: the study's one numeric axis).\n\n")
        }
        (Layout::Nothing, _) if too_fine_to_map(study) => format!(
            "No map chosen: the grid has more than {MAX_AUTO_MAP_VALUES} values on an axis (cells smaller than a pixel); \
             `[plot] x/y` draws it anyway.\n\n"
        ),
        (Layout::Nothing, _) => String::new(),
    };
    if figures.is_empty() {
        md += "No figure: nothing in this folder could be drawn.\n";
    }
    for (k, f) in figures.iter().enumerate() {
        let link = super::style::figure_link(&f.name);
        md += &format!("**{}. {}**\n\n![{link}](figures/{link})\n\n", k + 1, f.question);
        if !f.caption.is_empty() {
            md += &format!("*{}.*\n\n", f.caption);
        }
    }
    let p = out.join("summary.md");
    write_atomic(&p, md.as_bytes()).map_err(|e| format!("{}: {e}", p.display()))?;
    Ok(figures)
}
