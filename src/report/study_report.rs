//! A study's report, from its folder only (results.csv, the manifest, and the stage files its run
//! wrote: linear.md and linear.csv): its figures (`study_figures`), a refined study's edge, the
//! sensitivity analysis of a `[sensitivity]` design, and `summary.md`. The study is planned once
//! and every section reads that plan.

use super::aggregate::{
    Aggregates, Layout, MAX_AUTO_MAP_VALUES, aggregate, figure_layout, report_columns, too_fine_to_map,
};
use super::axis::tick;
use super::error::{ReportError, file_err};
use super::numbers::{fmt, percentile};
pub use super::study_figures::Figure;
use super::study_figures::{self, Figures, safe};
use crate::io::write_atomic;
use crate::model::OutcomeClass;
use crate::study::estimate::LINEAR_SECTION;
use crate::study::expand::{Plan, plan_unvalidated};
use crate::study::file::StudyFile;
use crate::study::results::Table;
use crate::study::run::Manifest;
use std::path::Path;

/// What a study report wrote: the rows it read, how many diverged, its figures, and the warnings
/// the configurations drew (kind, instances, an example id).
pub struct Report {
    pub rows: usize,
    pub diverged: usize,
    pub figures: Vec<Figure>,
    pub warnings: Vec<(String, usize, i64)>,
}

/// Reads `out/results.csv` (one pass, [`aggregate`]), draws the figures, writes `summary.md` and the
/// manifest with the figure time recorded: the one way a finished study folder (run, shard merge,
/// report) gets its report. The study is planned once here (without validating its instances again:
/// the run did) and every section reads that plan.
pub fn report_study(out: &Path, manifest: &mut Manifest) -> Result<Report, ReportError> {
    let started = std::time::Instant::now();
    let plan = plan_unvalidated(manifest.study.clone())?;
    let agg = aggregate(&out.join("results.csv"), &plan)?;
    manifest.timings.figures_s = started.elapsed().as_secs_f64();
    let figures = write_report(out, &plan, &agg, manifest)?;
    manifest.write(out)?;
    let warnings = agg.warnings.iter().map(|(k, t)| (k.clone(), t.count, t.example_id)).collect();
    Ok(Report { rows: agg.rows, diverged: agg.diverged, figures, warnings })
}

/// What the figures' sections hand to summary.md.
struct Drawn {
    refined: Option<super::boundary_map::RefinedEdge>,
    /// A linearised study's section (linear.md, written by the run's stage).
    linear: Option<String>,
    why_md: String,
    sensitivity_md: String,
    figures: Vec<Figure>,
}

/// Draws the figures and writes `summary.md`; the figure time is added to `manifest.timings.figures_s`
/// (which holds the time the results were read in) and goes into the summary — figures are drawn once.
pub fn write_report(
    out: &Path,
    plan: &Plan,
    agg: &Aggregates,
    manifest: &mut Manifest,
) -> Result<Vec<Figure>, ReportError> {
    let started = std::time::Instant::now();
    let drawn = draw_figures(out, plan, agg, manifest)?;
    manifest.timings.figures_s += started.elapsed().as_secs_f64();
    let md = summary_md(plan, agg, manifest, &drawn);
    let p = out.join("summary.md");
    write_atomic(&p, md.as_bytes()).map_err(file_err(&p))?;
    Ok(drawn.figures)
}

/// Every figure of the folder, in the order summary.md lists them: a refined study's edge first
/// (boundary.csv, the figure of every variant's edge), the maps or profiles with the edge and a
/// linearised study's lines drawn over them, Monte Carlo distributions, why the runs fail, and a
/// sensitivity design's indices.
fn draw_figures(out: &Path, plan: &Plan, agg: &Aggregates, manifest: &Manifest) -> Result<Drawn, ReportError> {
    let study = &plan.file;
    let figdir = out.join("figures");
    std::fs::create_dir_all(&figdir).map_err(file_err(&figdir))?;
    let mut figs = Figures::new(&figdir);
    let (layout, _) = figure_layout(study);
    let refined = super::boundary_map::refined_edge(out, plan, manifest, &mut figs)?;
    let mut overlay = refined.as_ref().map(|r| r.overlay.clone()).unwrap_or_default();
    // a linearised study (its run's stage wrote linear.csv and linear.md): the ρ = 1 contour and
    // the no-equilibrium line over the maps
    let linear = match study.linearise {
        Some(_) => {
            let p = out.join(LINEAR_SECTION);
            Some(std::fs::read_to_string(&p).map_err(file_err(&p))?)
        }
        None => None,
    };
    if let (Some(_), Layout::Maps { x, y }) = (&linear, &layout) {
        for (key, lines) in super::linear_lines::overlay(out, plan, x, y)? {
            overlay.entry(key).or_default().extend(lines);
        }
    }
    match (&agg.grid, &layout) {
        (Some(grid), Layout::Maps { x, y }) => study_figures::maps(&mut figs, plan, grid, x, y, &overlay)?,
        (Some(grid), Layout::Profile { x }) => study_figures::profiles(&mut figs, study, grid, x)?,
        _ => {}
    }
    // Monte Carlo draws, or with nothing else to draw, whatever varies
    if study.monte_carlo.as_ref().is_some_and(|m| !m.param.is_empty())
        || (layout == Layout::Nothing && study.sensitivity.is_none())
    {
        study_figures::ecdfs(&mut figs, study, agg)?;
    }
    // and why its runs fail: each class's share along each drawn parameter, and the rank test
    let why_md = why_it_fails(out, study, &mut figs)?;
    let sensitivity_md = sensitivity_figures(out, study, &mut figs)?;
    Ok(Drawn { refined, linear, why_md, sensitivity_md, figures: figs.list })
}

/// A sensitivity design's indices: sensitivity.csv, a bar chart per output (a panel per variant) and
/// summary.md's section; the section says why where this folder cannot be analysed (a shard's).
fn sensitivity_figures(out: &Path, study: &StudyFile, figs: &mut Figures) -> Result<String, ReportError> {
    let Some(sa) = &study.sensitivity else { return Ok(String::new()) };
    // the design's analysis reads its rows together (a design is N·(k + 2) rows)
    let table = Table::read(&out.join("results.csv"), &report_columns(study))?;
    let a = match super::sensitivity::analyse(&table, study) {
        Ok(Some(a)) => a,
        Ok(None) => return Ok(String::new()),
        Err(why) => return Ok(format!("## Sensitivity\n\nNot analysed in this folder: {why}.\n\n")),
    };
    let p = out.join("sensitivity.csv");
    write_atomic(&p, &super::sensitivity::csv(&a)?).map_err(file_err(&p))?;
    let mut outputs: Vec<&str> = Vec::new();
    for o in &a.outputs {
        if !outputs.contains(&o.output.as_str()) {
            outputs.push(&o.output);
        }
    }
    for output in outputs {
        let Some(img) = super::sensitivity::figure(&a, output, sa.confidence)? else { continue };
        let name = figs.name(format!("sensitivity_{}", safe(output)));
        figs.save(&name, img)?;
        let notes: Vec<String> =
            a.outputs.iter().filter(|o| o.output == output).map(|o| format!("{}: {}", o.variant, o.note)).collect();
        figs.list.push(Figure {
            name,
            question: format!("Which uncertain parameter drives {output}?"),
            caption: format!("Sobol' indices, a panel per variant; {}", notes.join("; ")),
        });
    }
    Ok(super::sensitivity::summary(&a, sa.n, sa.resamples, sa.confidence))
}

/// summary.md: the run, the drive-level notes, the outcome table, reasons, why, the sections of the
/// layout, and the figures with their questions.
fn summary_md(plan: &Plan, agg: &Aggregates, manifest: &Manifest, drawn: &Drawn) -> String {
    let study = &plan.file;
    let mut md = format!("# Study `{}`\n\n", study.name);
    if !study.description.is_empty() {
        md += &format!("{}\n\n", study.description.trim());
    }
    md += &run_lines(study, agg, manifest);
    md += &drive_notes(agg);
    md += &outcome_table(study, agg);
    md += &super::reasons::markdown(agg);
    if !drawn.why_md.is_empty() {
        md += "\n";
        md += &drawn.why_md;
    }
    let (layout, chosen) = figure_layout(study);
    if let (Some(grid), Layout::Maps { x, y }) = (&agg.grid, &layout) {
        let along = super::axis_effect::summary(grid, x, y, study.plot.metrics.first().map(String::as_str));
        if !along.is_empty() {
            md += "\n";
            md += &along;
        }
    }
    if let Some(grid) = &agg.grid {
        let quadrants = super::quadrants::summary(plan, grid);
        if !quadrants.is_empty() {
            md += "\n";
            md += &quadrants;
        }
    }
    if let Some(r) = &drawn.refined {
        md += &format!(
            "\n## Refined edge\n\n{}\n\nThe tables and maps above count the grid's instances only ({} refined instances are in results.csv with `refine_level` > 0, and every point of the edge with its bracket in boundary.csv).\n",
            r.statement, agg.refined
        );
    }
    if let Some(l) = &drawn.linear {
        md += l;
    }
    if !drawn.sensitivity_md.is_empty() {
        md += "\n";
        md += &drawn.sensitivity_md;
    }
    md += "\n## Figures\n\n";
    md += &layout_words(study, &layout, chosen);
    if drawn.figures.is_empty() {
        md += "No figure: nothing in this folder could be drawn.\n";
    }
    for (k, f) in drawn.figures.iter().enumerate() {
        let link = super::style::figure_link(&f.name);
        md += &format!("**{}. {}**\n\n![{link}](figures/{link})\n\n", k + 1, f.question);
        if !f.caption.is_empty() {
            md += &format!("*{}.*\n\n", f.caption);
        }
    }
    md
}

/// The run's lines: instances, seed, engine, times, fingerprint and build, what varies.
fn run_lines(study: &StudyFile, agg: &Aggregates, manifest: &Manifest) -> String {
    let names = |ps: Option<Vec<String>>| ps.unwrap_or_default();
    let axis_names: Vec<String> = study.axis.iter().map(|a| a.param.clone()).collect();
    let mc_names = names(study.monte_carlo.as_ref().map(|m| m.param.iter().map(|p| p.param.clone()).collect()));
    let sensitivity_names =
        names(study.sensitivity.as_ref().map(|m| m.param.iter().map(|p| p.param.clone()).collect()));
    let t = &manifest.timings;
    let what = match &manifest.refine {
        Some(r) => format!(
            "{} on the grid, {} added by refinement ({} in this folder: coarse cells {}–{}; rounds of {})",
            manifest.instances_total,
            agg.refined,
            agg.rows,
            r.cells.0,
            r.cells.1.saturating_sub(1),
            r.rounds.iter().map(|n| n.to_string()).collect::<Vec<_>>().join(", ")
        ),
        None => format!(
            "{} ({} in this folder: ids {}–{})",
            manifest.instances_total,
            agg.rows,
            manifest.ids.0,
            manifest.ids.1.saturating_sub(1)
        ),
    };
    let linearise = if t.linearise_s > 0.0 { format!(", linearise {:.2} s", t.linearise_s) } else { String::new() };
    format!(
        "- instances: {what}, seed {}\n- engine: {}\n- time: expand {:.2} s, simulate {:.2} s, write {:.2} s{linearise}, figures {:.2} s\n- fingerprint {}, mrasweep {} ({})\n- varied: {}\n\n",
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
    )
}

/// The compensation loop's linear stability (K_p·g < 1, per the results column) and the T_r law
/// that never adapted (rows whose law, a `trid.method` axis or else the variant's, is on).
fn drive_notes(agg: &Aggregates) -> String {
    let mut md = String::new();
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
    md
}

/// The outcome table: a row per summary group (variant and categorical axes), a column per
/// outcome class, and each plotted metric's percentiles over the settled instances.
fn outcome_table(study: &StudyFile, agg: &Aggregates) -> String {
    let mut md = format!(
        "Outcome classes (docs/method.md §6.1): {} — each run judged over every steady-state window after the hand-over, its class the worst window's. Percentiles over the settled instances (steady-state errors exist only for them; `_pct` columns are in % of the window's reference speed).\n\n",
        OutcomeClass::names(", ")
    );
    md += "| variant | instances |";
    for c in OutcomeClass::ALL {
        md += &format!(" {} |", c.name());
    }
    for m in &study.plot.metrics {
        md += &format!(" {m} p50 | p95 | max |");
    }
    md += "\n|---|---|";
    for _ in OutcomeClass::ALL {
        md += "---|";
    }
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
    md
}

/// How the figures are laid out, in words (the "Figures" section's first paragraph).
fn layout_words(study: &StudyFile, layout: &Layout, chosen: bool) -> String {
    match (layout, chosen) {
        (Layout::Maps { x, y }, c) => format!(
            "Maps over {x} × {y}{}: a panel per case, one colour scale per figure; a metric's cell is the median of its settled instances, dark grey where most of them did not settle (the outcome map says how){}.\n\n",
            if c { " (chosen by the tool: the first two numeric axes; set `[plot] x/y` to choose)" } else { "" },
            study.plot.contour.map_or(String::new(), |l| format!(
                ", the red line is the contour at {} (cells inside it meet that level)",
                tick(l)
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
    }
}

/// A Monte Carlo's figures of why its runs fail (one per variant with failures) and summary.md's
/// section naming the parameters that separate them ([`super::why`]).
fn why_it_fails(out: &Path, study: &StudyFile, figs: &mut Figures) -> Result<String, ReportError> {
    let draws = super::why::read_draws(&out.join("results.csv"), study)?;
    if draws.is_empty() {
        return Ok(String::new());
    }
    let seps = super::why::separations(&draws);
    let mut variants: Vec<&str> = Vec::new();
    for d in &draws {
        if !variants.contains(&d.variant.as_str()) {
            variants.push(&d.variant);
        }
    }
    for v in variants {
        let failed = seps.iter().find(|s| s.variant == v).map_or(0, |s| s.failed);
        if failed == 0 {
            continue;
        }
        let mine: Vec<&super::why::Draws> = draws.iter().filter(|d| d.variant == v).collect();
        let title = format!("Outcome along each drawn parameter — {}, {}", study.variant_label(v), study.title());
        let Some(img) = super::why::figure(&mine, &title)? else { continue };
        let name = figs.name(format!("why_{}", safe(v)));
        figs.save(&name, img)?;
        let named: Vec<String> = seps
            .iter()
            .filter(|s| s.variant == v && s.separates)
            .map(|s| format!("{} ({})", s.param, s.effect()))
            .collect();
        figs.list.push(Figure {
            name,
            question: format!("Which drawn parameter decides whether {v} settles?"),
            caption: format!(
                "a panel per drawn parameter: the share of each outcome class in ten equal-count bins of its draws; {failed} runs failed; {}",
                if named.is_empty() { "no parameter separates them (rank test, summary.md)".to_string() } else { format!("separated by {}", named.join(", ")) }
            ),
        });
    }
    Ok(super::why::summary(&seps))
}
