//! `mrasweep sim`: one instance (a preset's, a file's, or a study's `--id`) with traces and figures.

use super::CliError;
use super::args::SimArgs;
use super::check_out_folder;
use crate::engine::engine_for;
use crate::io::{timestamp, write_atomic};
use crate::params;
use crate::report::table2::{table2_csv, table2_markdown, table2_rows};
use crate::sim::{Prepared, prepare, run_sim};
use anyhow::Context;
use std::path::{Path, PathBuf};

/// One instance of a study (`sim --study FILE --id N` or `--results DIR --id N`), labelled
/// `<study>-<id>`, with the study's replay sequence when it has one.
pub fn study_instance(study: Option<&Path>, results: Option<&Path>, id: u64) -> Result<Prepared, CliError> {
    let plan = match (study, results) {
        (Some(f), _) => crate::study::plan_from_path(f, true)?,
        (None, Some(dir)) => {
            let m = crate::study::run::Manifest::read(dir).map_err(|e| CliError::bad(format!("--results: {e}")))?;
            crate::study::plan(m.study, true)?
        }
        (None, None) => return Err(CliError::bad("--id needs --study FILE or --results DIR")),
    };
    let refined = plan.refine.as_ref().is_some_and(|r| r.locate(id).is_some());
    if id >= plan.n_instances && !refined {
        let more = match &plan.refine {
            Some(_) => " on its grid, and refined ids a results.csv lists (refine_level > 0)",
            None => "",
        };
        return Err(CliError::bad(format!(
            "--id {id}: the study {} has instances 0 to {}{more}",
            plan.file.name,
            plan.n_instances.saturating_sub(1)
        )));
    }
    let spec = plan.instance(id)?;
    let label = format!("{}-{id}", crate::study::check::folder_name(&plan.file.name));
    let replay = plan.replay_for(&spec.cfg).clone();
    Ok(Prepared { label, cfg: spec.cfg, replay })
}

pub fn sim(a: SimArgs) -> Result<(), CliError> {
    if let Some(id) = a.id {
        let prepared = study_instance(a.study.as_deref(), a.results.as_deref(), id)?;
        let out = a
            .out
            .clone()
            .unwrap_or_else(|| PathBuf::from("runs").join(format!("sim-{}-{}", prepared.label, timestamp())));
        return sim_prepared(&a, vec![prepared], Vec::new(), out);
    }
    let c = &a.config;
    let cfgs = params::load(c.preset.as_deref(), c.config.as_deref(), &c.sets).map_err(CliError::bad)?;
    let (prepared, notes) = prepare(cfgs)?;
    let preset_name = c.preset.clone().unwrap_or_else(|| params::load::DEFAULT_PRESET.into());
    if c.preset.is_none() && c.config.is_none() {
        eprintln!(
            "note: preset {preset_name} is the paper's observer with a sensored start, exact neuron compensation and the \
             pole rule; --preset paper is the literal configuration, which diverges at start-up"
        );
    }
    let out = a.out.clone().unwrap_or_else(|| PathBuf::from("runs").join(format!("sim-{preset_name}-{}", timestamp())));
    sim_prepared(&a, prepared, notes, out)
}

fn sim_prepared(a: &SimArgs, prepared: Vec<Prepared>, notes: Vec<String>, out: PathBuf) -> Result<(), CliError> {
    check_out_folder(&out)?;
    for n in notes {
        eprintln!("note: {n}");
    }
    let mut engine = engine_for(a.backend)?;
    let (results, wall_s) = run_sim(prepared, &out, a.trace_every, engine.as_mut())?;
    let rows = table2_rows(&results.iter().map(|r| (r.cfg.trid.method, &r.outcome)).collect::<Vec<_>>());
    if !rows.is_empty() {
        write_atomic(&out.join("table2.csv"), table2_csv(&rows).as_bytes()).context("writing table2.csv")?;
        let md = table2_markdown(&rows);
        write_atomic(&out.join("table2.md"), md.as_bytes()).context("writing table2.md")?;
        println!("{md}");
    }
    println!("wrote {} instance(s) to {} ({:.3} s on {})", results.len(), out.display(), wall_s, engine.describe());
    Ok(())
}
