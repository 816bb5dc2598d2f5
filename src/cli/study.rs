//! The study commands: `run` (with `--dry-run`), `merge` and `report`.

use super::CliError;
use super::args::{MergeArgs, ReportArgs, RunArgs};
use super::check_out_folder;
use super::shard::resolve_shard;
use crate::engine::engine_for;
use crate::io::timestamp;
use crate::report::study_report::report_study;
use crate::study::check::folder_name;
use crate::study::estimate::{cost_check, dry_run, max_steps_sampled};
use crate::study::{self, run::run_study};
use std::path::PathBuf;

pub fn run(a: RunArgs) -> Result<(), CliError> {
    let started = std::time::Instant::now();
    let shard = resolve_shard(&a).map_err(CliError::bad)?;
    // a folder another run holds is refused before the study is planned
    if let Some(out) = a.out.as_deref().filter(|_| !a.dry_run) {
        crate::study::run::FolderLock::check_free(out)?;
    }
    // the study's text first (a file, or a shipped study by name), so that a missing file is said
    // before the engine's notices
    let (text, name) = match &a.study {
        Some(p) => study::shipped::read(p)?,
        None => (study::DEFAULT_STUDY.to_string(), "built-in default study (studies/default.toml)".to_string()),
    };
    // then the engine: without --force, the run's estimated time on it decides whether it may run
    let mut engine = if a.dry_run { None } else { Some(engine_for(a.backend)?) };
    let mut gate = |p: &study::Plan| match engine.as_mut() {
        Some(e) if !a.force => {
            let (lo, hi) = shard.range(p.n_instances);
            cost_check(p, lo, hi, e.as_mut())
        }
        _ => Ok(()),
    };
    let plan = study::expand::plan_from_str_gated(&text, &name, &mut gate)?;
    if let Some(out) = &a.out {
        check_out_folder(out)?;
    }
    for n in &plan.notes {
        eprintln!("note: {n}");
    }
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("runs").join(format!("{}-{}", folder_name(&plan.file.name), timestamp())));
    if a.dry_run {
        let d = dry_run(&plan, a.study.as_deref(), shard, a.batch_size.unwrap_or(1 << 18), &out)?;
        if a.json {
            println!("{}", serde_json::to_string_pretty(&d)?);
        } else {
            print!("{}", d.text());
        }
        return Ok(());
    }
    let (lo, hi) = shard.range(plan.n_instances);
    let steps = max_steps_sampled(&plan, lo, hi);
    let mut engine = engine.expect("an engine unless a dry run");
    let (batch, batch_from) = crate::study::run::choose_batch_size(a.batch_size, &out, engine.as_ref());
    let (threads, from) = crate::threads::chosen();
    eprintln!(
        "{}: {} instances (shard {}/{}) on {} ({threads} CPU threads, from {from}) in batches of {batch} ({batch_from}) → {}",
        plan.file.name,
        hi - lo,
        shard.index,
        shard.count,
        engine.describe(),
        out.display()
    );
    let plan_s = started.elapsed().as_secs_f64();
    let abort_after = std::env::var("MRASWEEP_ABORT_AFTER_BATCHES").ok().and_then(|v| v.parse().ok());
    let mut reporter = crate::progress::Reporter::new(a.progress, "run", (hi - lo) * steps);
    reporter.counts.instances_total.store(hi - lo, std::sync::atomic::Ordering::Relaxed);
    let (counts, shown) = (reporter.counts.clone(), out.display().to_string());
    crate::interrupt::on_interrupt(move || {
        let (_, _, written, total) = counts.get();
        format!(
            "interrupted: {written} of {total} instances done (their rows are durable in {shown}); rerun the same command to resume"
        )
    });
    let (mut manifest, _lock) = run_study(
        &plan,
        shard,
        (batch, &batch_from),
        &out,
        engine.as_mut(),
        &mut |p| reporter.update(&p),
        abort_after,
    )?;
    reporter.finish();
    manifest.timings.plan_s = plan_s;
    manifest.timings.linearise_s = crate::linear::study::stage(&out, &plan).map_err(CliError::failure)?;
    let report = report_study(&out, &mut manifest).map_err(CliError::failure)?;
    let t = &manifest.timings;
    let wall = t.plan_s + t.expand_s + t.simulate_s + t.write_s + t.linearise_s + t.figures_s;
    print_warnings(&report.warnings, report.rows);
    if a.json {
        let v = serde_json::json!({
            "study": plan.file.name,
            "out": out.display().to_string(),
            "instances": report.rows,
            "diverged": report.diverged,
            "engine": manifest.engine,
            "timings": manifest.timings,
            "wall_s": wall,
            "figures": report.figures.iter().map(|f| f.name.clone()).collect::<Vec<_>>(),
            "fingerprint": manifest.fingerprint,
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    println!(
        "{} instances in {wall:.2} s (plan {:.2} s, simulate {:.2} s, figures {:.2} s): {}/results.csv (and .parquet), {} figures, {}/summary.md",
        report.rows,
        t.plan_s,
        t.simulate_s,
        t.figures_s,
        out.display(),
        report.figures.len(),
        out.display()
    );
    Ok(())
}

/// The configurations' warnings on stderr, a line per kind: what `sim` would print for each.
fn print_warnings(warnings: &[(String, usize, i64)], rows: usize) {
    for (kind, n, id) in warnings {
        let words = crate::model::warnings::Kind::from_name(kind).map_or(kind.as_str(), |k| k.words());
        eprintln!(
            "warning: {words} ({kind}): {n} of {rows} instances, e.g. id {id} (`mrasweep sim --results DIR --id {id}` prints it in full; summary.md lists them)"
        );
    }
}

pub fn merge(a: MergeArgs) -> Result<(), CliError> {
    let merged = study::merge::merge(&a.dirs).map_err(CliError::bad)?;
    let out = a.out.clone().unwrap_or_else(|| {
        PathBuf::from("runs").join(format!("{}-merged-{}", folder_name(&merged.manifest.study.name), timestamp()))
    });
    check_out_folder(&out)?;
    study::merge::empty_out(&out).map_err(CliError::bad)?;
    merged.write(&out).map_err(CliError::failure)?;
    let mut manifest = merged.manifest.clone();
    let plan = study::expand::plan_unvalidated(manifest.study.clone())?;
    manifest.timings.linearise_s = crate::linear::study::stage(&out, &plan).map_err(CliError::failure)?;
    let report = report_study(&out, &mut manifest).map_err(CliError::failure)?;
    print_warnings(&report.warnings, report.rows);
    let figures = report.figures;
    if a.json {
        let v = serde_json::json!({
            "shards": a.dirs.len(),
            "instances": merged.instances(),
            "out": out.display().to_string(),
            "engine": manifest.engine,
            "figures": figures.iter().map(|f| f.name.clone()).collect::<Vec<_>>(),
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    println!(
        "merged {} shard folder(s), {} instances: {}/results.csv (and .parquet), {} figures",
        a.dirs.len(),
        merged.instances(),
        out.display(),
        figures.len()
    );
    Ok(())
}

pub fn report(a: ReportArgs) -> Result<(), CliError> {
    let out = a.out.unwrap_or_else(|| PathBuf::from("runs").join(format!("report-{}", timestamp())));
    check_out_folder(&out)?;
    let mut engine = engine_for(a.backend)?;
    let t0 = std::time::Instant::now();
    crate::paper::write_paper_report(&out, a.quick, engine.as_mut()).map_err(CliError::failure)?;
    println!("wrote {}/report.md in {:.1} s", out.display(), t0.elapsed().as_secs_f64());
    Ok(())
}

pub fn edge_check(refined: &std::path::Path, grid: &std::path::Path, json: bool) -> Result<(), CliError> {
    let c = study::boundary::edge_check(refined, grid).map_err(CliError::bad)?;
    if json {
        println!("{}", serde_json::to_string_pretty(&c)?);
        return Ok(());
    }
    let pct = |a: usize, b: usize| if b == 0 { 100.0 } else { 100.0 * a as f64 / b as f64 };
    println!(
        "level {}, {} plane(s): the refined edge used {} instances, the uniform grid {} ({:.1} %)\n\
         grid edges with a refined edge point within one finest spacing: {} of {} ({:.1} %)\n\
         refined edge points with a grid edge within one finest spacing: {} of {} ({:.1} %)\n\
         grid edges between regions that reach a coarse node (what refinement can see): {} of {} ({:.1} %) matched\n\
         grid edges missed inside a coarse cell whose corners agree (features smaller than the coarse grid, not looked into): {}\n\
         nodes both ran: {}, of which {} disagree (their instance ids, hence noise sequences, differ)",
        c.level,
        c.planes,
        c.refined_instances,
        c.grid_instances,
        pct(c.refined_instances as usize, c.grid_instances as usize),
        c.grid_edges_matched,
        c.grid_edges,
        pct(c.grid_edges_matched, c.grid_edges),
        c.refined_edges_matched,
        c.refined_edges,
        pct(c.refined_edges_matched, c.refined_edges),
        c.grid_edges_seen_matched,
        c.grid_edges_seen,
        pct(c.grid_edges_seen_matched, c.grid_edges_seen),
        c.missed_unseen_by_grid,
        c.common_nodes,
        c.node_disagreements
    );
    for (name, g, gm, r, rm) in &c.per_plane {
        println!(
            "  {name}: grid edges {gm} of {g} ({:.1} %) matched, refined edge points {rm} of {r} ({:.1} %)",
            pct(*gm, *g),
            pct(*rm, *r)
        );
    }
    for (v, x, y) in c.missed.iter().take(10) {
        println!("  missed, e.g.: {v} at ({x}, {y})");
    }
    Ok(())
}
