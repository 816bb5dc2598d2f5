//! A study's figures and `summary.md`, from its results and manifest only.

use super::aggregate::{Aggregates, Grid, aggregate, report_columns};
use super::class_map::{ClassMapSpec, class_map, majority};
use super::distribution::distribution_figures;
use super::heatmap::{Cell, HeatmapSpec, heatmap};
use super::numbers::{fmt, percentile};
use crate::io::write_atomic;
use crate::model::OutcomeClass;
use crate::study::file::StudyFile;
use crate::study::results::{Table, unit_of};
use crate::study::run::Manifest;
use std::collections::BTreeMap;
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

/// A case shortened for a file name.
fn short_case(case: &str) -> String {
    safe(&case.replace("observer.integrator=", "").replace("trid.method=", "trid-"))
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

/// A figure a study report wrote, with the caption that states its numbers (empty for distributions).
pub struct Figure {
    pub name: String,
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
    let mut captions: BTreeMap<String, String> = BTreeMap::new();
    let save = |name: &str, img: super::lines::Image| img.write(&figdir, name);
    let axis_names: Vec<String> = study.axis.iter().map(|a| a.param.clone()).collect();
    let mc_names: Vec<String> =
        study.monte_carlo.as_ref().map(|m| m.param.iter().map(|p| p.param.clone()).collect()).unwrap_or_default();
    let sensitivity_names: Vec<String> =
        study.sensitivity.as_ref().map(|m| m.param.iter().map(|p| p.param.clone()).collect()).unwrap_or_default();
    // heatmaps: each variant × metric × combination of the other axes
    if let (Some(Grid { xs, ys, cases }), Some(x), Some(y)) = (&agg.grid, &study.plot.x, &study.plot.y) {
        // a row's cell of the grid (xs and ys are sorted)
        let at = |xv: f64, yv: f64| -> Option<usize> {
            let i = xs.binary_search_by(|v| v.total_cmp(&xv)).ok()?;
            let j = ys.binary_search_by(|v| v.total_cmp(&yv)).ok()?;
            Some(j * xs.len() + i)
        };
        // the outcome map of each variant × combination of the other axes
        for ((variant, other), case) in cases {
            let mut bucket: Vec<Vec<OutcomeClass>> = vec![Vec::new(); xs.len() * ys.len()];
            for n in 0..case.x.len() {
                let Some(k) = at(case.x[n], case.y[n]) else { continue };
                bucket[k].push(case.class[n]);
            }
            let mut cells = vec![vec![None; xs.len()]; ys.len()];
            for (k, cl) in bucket.iter().enumerate() {
                cells[k / xs.len()][k % xs.len()] = majority(cl);
            }
            let case = case_name(variant, other);
            let (xl, yl) = (axis_label(x), axis_label(y));
            let title = format!("outcome — {case}");
            let img = class_map(&ClassMapSpec {
                title: &title,
                x_label: &xl,
                y_label: &yl,
                x_values: xs,
                y_values: ys,
                cells: &cells,
            })?;
            let name = unique_png(format!("outcome_{}", short_case(&case)), &mut used);
            save(&name, img)?;
            let counts: Vec<String> = OutcomeClass::ALL
                .iter()
                .filter_map(|c| {
                    let k = cells.iter().flatten().filter(|x| **x == Some(*c)).count();
                    (k > 0).then(|| format!("{k} {}", c.name()))
                })
                .collect();
            captions.insert(
                name.clone(),
                format!("{case}: outcome class per cell (its instances' majority): {}", counts.join(", ")),
            );
            figures.push(name);
        }
        for (m, metric) in study.plot.metrics.iter().enumerate() {
            for ((variant, other), case) in cases {
                // each cell: median over its instances (Monte Carlo samples), diverged when most diverged
                let mut cells = vec![vec![Cell { value: f64::NAN, diverged: false }; xs.len()]; ys.len()];
                let mut bucket: Vec<(Vec<f64>, usize, usize)> = vec![(Vec::new(), 0, 0); xs.len() * ys.len()];
                for n in 0..case.x.len() {
                    let Some(k) = at(case.x[n], case.y[n]) else { continue };
                    let e = &mut bucket[k];
                    e.0.push(case.metric[m][n]);
                    e.1 += case.diverged[n] as usize;
                    e.2 += 1;
                }
                for (k, (vals, div, count)) in bucket.into_iter().enumerate() {
                    if count > 0 {
                        cells[k / xs.len()][k % xs.len()] =
                            Cell { value: percentile(&vals, 50.0), diverged: 2 * div > count };
                    }
                }
                let unit = unit_of(metric);
                let case = case_name(variant, other);
                let title = format!("{metric} — {case}");
                let label = format!("{metric} ({unit})");
                let (xl, yl) = (axis_label(x), axis_label(y));
                let img = heatmap(&HeatmapSpec {
                    title: &title,
                    x_label: &xl,
                    y_label: &yl,
                    x_values: xs,
                    y_values: ys,
                    cells: &cells,
                    metric_label: &label,
                    contour: study.plot.contour,
                })?;
                let name = unique_png(format!("heatmap_{}_{}", safe(metric), short_case(&case)), &mut used);
                save(&name, img)?;
                // the caption's numbers: cells diverged, cells within the contour, range of the rest
                let flat: Vec<&Cell> = cells.iter().flatten().filter(|c| c.diverged || c.value.is_finite()).collect();
                let ndiv = flat.iter().filter(|c| c.diverged).count();
                let ok: Vec<f64> = flat.iter().filter(|c| !c.diverged).map(|c| c.value).collect();
                let mut caption = format!("{case}: {ndiv} of {} cells diverged", flat.len());
                if let Some(level) = study.plot.contour {
                    caption +=
                        &format!(", {} within {metric} ≤ {}", ok.iter().filter(|v| **v <= level).count(), fmt(level));
                }
                if !ok.is_empty() {
                    caption +=
                        &format!(", the others {}–{} {unit}", fmt(percentile(&ok, 0.0)), fmt(percentile(&ok, 100.0)));
                }
                captions.insert(name.clone(), caption);
                figures.push(name);
            }
        }
    }
    // Monte Carlo distributions per variant
    if !mc_names.is_empty() {
        for (m, metric) in study.plot.metrics.iter().enumerate() {
            if !agg.metric_present[m] {
                continue;
            }
            let per: Vec<(&str, &[f64])> = agg.groups.iter().map(|g| (g.name.as_str(), &g.settled[m][..])).collect();
            // variants with nothing to draw are named in the caption
            let empty: Vec<String> = agg
                .groups
                .iter()
                .filter(|g| g.settled[m].iter().all(|v| !v.is_finite()))
                .map(|g| format!("{} (none of {} settled)", g.name, g.instances))
                .collect();
            let (h, e) = distribution_figures(metric, &unit_of(metric), &per)?;
            for (kind, img) in [("hist", h), ("ecdf", e)] {
                let name = unique_png(format!("{kind}_{}", safe(metric)), &mut used);
                let what = if kind == "hist" { "distribution" } else { "empirical CDF" };
                let mut caption = format!("{what} of {metric} over the settled instances");
                if !empty.is_empty() {
                    caption += &format!("; not drawn: {}", empty.join(", "));
                }
                captions.insert(name.clone(), caption);
                save(&name, img)?;
                figures.push(name);
            }
        }
    }
    // a sensitivity design: its indices, their table and bar charts
    let mut sensitivity_md = String::new();
    if let Some(sa) = &study.sensitivity {
        // the design's analysis reads its rows together (a design is N·(k + 2) rows)
        let table = Table::read(&out.join("results.csv"), &report_columns(study))?;
        match super::sensitivity::analyse(&table, study) {
            Ok(Some(a)) => {
                let p = out.join("sensitivity.csv");
                write_atomic(&p, &super::sensitivity::csv(&a)?).map_err(|e| format!("{}: {e}", p.display()))?;
                for o in &a.outputs {
                    let Some(img) = super::sensitivity::figure(&a, o, sa.confidence)? else { continue };
                    let stem = if o.variant == "base" {
                        format!("sensitivity_{}", safe(&o.output))
                    } else {
                        format!("sensitivity_{}_{}", safe(&o.output), safe(&o.variant))
                    };
                    let name = unique_png(stem, &mut used);
                    save(&name, img)?;
                    captions.insert(
                        name.clone(),
                        format!("Sobol' indices of {}, variant {}: {}", o.output, o.variant, o.note),
                    );
                    figures.push(name);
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
    if !figures.is_empty() {
        md += "\n## Figures\n\n";
        if let Some(level) = study.plot.contour {
            md += &format!(
                "Heatmaps: colour = median of the metric per cell; dark grey cells with a cross diverged; the red line is the contour at {} (cells inside it meet that level).\n\n",
                fmt(level)
            );
        }
        for f in &figures {
            let link = super::style::figure_link(f);
            md += &format!("![{link}](figures/{link})\n\n");
            if let Some(c) = captions.get(f) {
                md += &format!("*{c}.*\n\n");
            }
        }
    }
    let p = out.join("summary.md");
    write_atomic(&p, md.as_bytes()).map_err(|e| format!("{}: {e}", p.display()))?;
    Ok(figures
        .into_iter()
        .map(|name| Figure { caption: captions.get(&name).cloned().unwrap_or_default(), name })
        .collect())
}
