//! The report's robustness studies, run through the study runner into `studies/NAME` (each with its
//! own summary.md and figures): the T̂_r0/T_r × offset grid, the Monte Carlo, four quadrants, the
//! T_r law's gains and its L_m/R_s sensitivity; each study's answer inline, every figure in the
//! appendix.

use super::runs::Facts;
use super::{PaperError, file_err};
use crate::engine::Engine;
use crate::report::study_report::{Figure, report_study};
use crate::study::file::StudyFile;
use crate::study::plan;
use crate::study::results::Table;
use crate::study::run::{Shard, run_study};
use std::path::Path;

const PAPER_TR_DC: &str = include_str!("../../studies/paper-tr-dc.toml");
const TR_LAW_GAINS: &str = include_str!("../../studies/tr-law-gains.toml");
const FOUR_QUADRANT: &str = include_str!("../../studies/four-quadrant.toml");
const TR_LAW_LM: &str = include_str!("../../studies/tr-law-lm.toml");

/// What the claims take from the studies, with the sections' text.
pub struct Robustness {
    /// The robustness sections, and the appendix listing every study figure.
    pub md: String,
    pub appendix: String,
    /// The results of the T̂_r0/T_r × offset grid, the Monte Carlo and the gain map.
    pub grid: Table,
    pub mc: Table,
    pub gains: Table,
    /// Gain-map cells within 5 % of the actual T_r, and the least K_i among them (Wb).
    pub gains_within: usize,
    pub min_ki: f64,
}

/// A study file shrunk for `--quick`: at most 7 points per grid axis (a numeric value list keeps 7
/// of its values, evenly spread over its positions, both ends among them), 100 Monte Carlo samples.
fn shrink(mut f: StudyFile) -> StudyFile {
    const MAX: usize = 7;
    for a in &mut f.axis {
        if let Some(v) = a.values.as_mut().filter(|v| v.len() > MAX && v.iter().all(|x| x.is_float() || x.is_integer()))
        {
            let n = v.len();
            *v = (0..MAX).map(|k| v[(k * (n - 1) + (MAX - 1) / 2) / (MAX - 1)].clone()).collect();
        }
        if let Some(l) = &mut a.linspace {
            l.2 = l.2.min(MAX as u32);
        }
        if let Some(l) = &mut a.logspace {
            l.2 = l.2.min(MAX as u32);
        }
    }
    if let Some(m) = &mut f.monte_carlo {
        m.n = m.n.min(100);
    }
    f
}

/// Runs a study into `dir` and draws its figures; returns its results table.
fn run_and_draw(file: StudyFile, dir: &Path, engine: &mut dyn Engine) -> Result<(Table, Vec<Figure>), PaperError> {
    let p = plan(file, false)?;
    if dir.exists() {
        std::fs::remove_dir_all(dir).map_err(file_err(dir))?;
    }
    let bar = crate::progress::steps_bar(
        &p.file.name,
        p.n_instances * p.variants.iter().map(|v| crate::model::start_sequence::run_steps(&v.1)).max().unwrap_or(0),
    );
    let (mut m, _lock) = run_study(
        &p,
        Shard::WHOLE,
        (4096, "the paper report's"),
        dir,
        engine,
        &mut |p| bar.set_position(p.steps_done),
        None,
    )?;
    bar.finish_and_clear();
    m.timings.linearise_s = crate::linear::study::stage(dir, &p)?;
    let figs = report_study(dir, &mut m)?.figures;
    // the report's claims read columns the study's own report does not keep: the whole table
    let table = Table::read(&dir.join("results.csv"), &|_| true)?;
    Ok((table, figs))
}

/// Runs the studies and writes their sections.
pub fn robustness(out: &Path, quick: bool, engine: &mut dyn Engine, facts: &Facts) -> Result<Robustness, PaperError> {
    let mut robust = String::new();
    let mut appendix = String::from(
        "## Appendix — every figure of the studies\n\nEach study folder's `summary.md` shows these with their captions; listed here by the question each answers.\n\n",
    );
    let mut inline = |dir: &str, figs: &[Figure], shown: &[&str]| -> String {
        let mut md = String::new();
        appendix += &format!("**`studies/{dir}`** ([summary](studies/{dir}/summary.md))\n\n");
        for f in figs {
            let link = format!("studies/{dir}/figures/{}", f.name);
            appendix += &format!("- [{}]({link})\n", f.question);
            if shown.contains(&f.name.as_str()) {
                md += &format!("*{}*\n\n![]({link})\n\n", f.question);
                if !f.caption.is_empty() {
                    md += &format!("*{}.*\n\n", f.caption);
                }
            }
        }
        appendix += "\n";
        md
    };
    let grid: StudyFile = toml::from_str(PAPER_TR_DC)?;
    let grid = if quick { shrink(grid) } else { grid };
    let (dt, dfigs) = run_and_draw(grid, &out.join("studies/paper-tr-dc"), engine)?;
    robust += "## Robustness maps — T̂_r0/T_r × DC offset, every observer × T_r identification\n\n";
    robust += "*A row per observer, a column per T_r law. The outcome map says where each settles and how it fails elsewhere; the error map \
               shows the median steady-state error (worst of the three windows) where it settles, the red line the 0.2 % of the paper's claim. \
               Summary: `studies/paper-tr-dc/summary.md`.*\n\n";
    robust += &inline("paper-tr-dc", &dfigs, &["outcome.png", "map_ss_speed_err_max_pct.png"]);
    let mc_text = include_str!("../../studies/monte-carlo.toml");
    let mc: StudyFile = toml::from_str(mc_text)?;
    let mc = if quick { shrink(mc) } else { mc };
    let (mt, mfigs) = run_and_draw(mc, &out.join("studies/monte-carlo"), engine)?;
    robust += "## Monte Carlo — plant parameters, load, per-phase offsets, noise\n\n*See `studies/monte-carlo/summary.md` for the counts per outcome class.*\n\n";
    robust += &inline("monte-carlo", &mfigs, &["ecdf.png"]);
    let fq: StudyFile = toml::from_str(FOUR_QUADRANT)?;
    let fq = if quick { shrink(fq) } else { fq };
    let (_, qfigs) = run_and_draw(fq, &out.join("studies/four-quadrant"), engine)?;
    robust += "## Four quadrants — speed × load, motoring and regenerating

*Each observer started at 100 rad/s in the target's \
               direction, loaded there and then run to the speed (T_r known, no offset). Black: stator frequency ω_s = 0; blue and purple: \
               ω_s = ±1.2·ω_c and ±1.5·ω_c of the integrator's corner. From `studies/four-quadrant/summary.md`; maps: the appendix (the report \
               keeps 15 figures inline); docs/method.md §8.1 says where each breaks and why.*\n\n";
    // the study summary's own statement, per variant
    let fq_summary = out.join("studies/four-quadrant/summary.md");
    let fq_md = std::fs::read_to_string(&fq_summary).map_err(file_err(&fq_summary))?;
    if let Some(at) = fq_md.find("## Four quadrants") {
        let section = &fq_md[at + "## Four quadrants".len()..];
        let end = section.find("\n## ").unwrap_or(section.len());
        robust += section[..end].trim();
        robust += "\n\n";
    }
    robust += &inline("four-quadrant", &qfigs, &[]);

    // what the T_r law's gain and excitation decide
    let gains: StudyFile = toml::from_str(TR_LAW_GAINS)?;
    let gains = if quick { shrink(gains) } else { gains };
    let (gt, gfigs) = run_and_draw(gains, &out.join("studies/tr-law-gains"), engine)?;
    let gerr = gt.numbers("t_r_abs_err_pct").unwrap_or_default();
    let g_ok = gerr.iter().filter(|e| **e <= 5.0).count();
    let gki = gt.numbers("trid.paper_ki").unwrap_or_default();
    let min_ki = gerr.iter().zip(&gki).filter(|(e, _)| **e <= 5.0).map(|(_, k)| *k).fold(f64::INFINITY, f64::min);
    robust += "## The T_r law's gain and excitation\n\n";
    robust += &format!(
        "*Actual T_r = 0.127 s, T̂_r0 = 0.0896 s, sensorless, pure integrator, no offset: law (21)'s integral gain against the i_sM* injection amplitude. \
         {g_ok} of {} cells end within 5 % of the actual T_r, none with K_i below {} Wb; at the default K_i = {} Wb (not tuned) the law ends at {:+.1} % (Fig. 11). \
         Maps: the appendix.*\n\n",
        gt.len(),
        if min_ki.is_finite() { format!("{min_ki:.3}") } else { "—".into() },
        facts.paper_ki,
        facts.wrong_tr_law.t_r_err_pct
    );
    robust += &inline("tr-law-gains", &gfigs, &[]);

    // what the correlation law identifies when L_m (saturation) and R_s are wrong
    let lm: StudyFile = toml::from_str(TR_LAW_LM)?;
    let lm = if quick { shrink(lm) } else { lm };
    let (lt, lfigs) = run_and_draw(lm.clone(), &out.join("studies/tr-law-lm"), engine)?;
    robust += &crate::report::tr_law_lm::section(&lt, &lm)?;
    robust += &inline("tr-law-lm", &lfigs, &[]);

    Ok(Robustness { md: robust, appendix, grid: dt, mc: mt, gains: gt, gains_within: g_ok, min_ki })
}
