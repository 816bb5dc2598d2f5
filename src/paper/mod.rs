//! `mrasweep report`: the seed paper's figure set and Table 2, redone, with the robustness maps and
//! Monte Carlo distributions the paper could not show, and a table of its claims against what this tool
//! measures. A driver, as `run` is: single instances run on the f64 reference ([`runs`]), the studies
//! through the study runner on the chosen engine ([`studies`]); `report/` draws what they give it.
//! report.md reads: the claims and where each observer breaks ([`claims`]), the paper's figures and
//! Table 2, the robustness studies, and an appendix of every study figure.

mod claims;
mod runs;
mod studies;

use crate::engine::Engine;
use crate::io::write_atomic;
use crate::report::draw_error::DrawError;
use crate::report::lines::Image;
use crate::report::style::{FigureFormat, figure_format};
use std::path::Path;

/// Every file the report writes, relative to its folder (the test checks them).
pub const REPORT_FIGURES: &[&str] = &[
    "fig06_flux_pure.png",
    "fig07_flux_neuron.png",
    "fig08_paper_config.png",
    "fig08_working.png",
    "fig08_reference.png",
    "fig09_startup_error.png",
    "fig10_wrong_tr.png",
    "fig11_tr_identified.png",
    "fig11_correlation.png",
    "fig11_t_r_laws.png",
    "fig12_speed_change_error.png",
    "fig13_steady_error.png",
];

/// Why the paper report could not be made: a run, a study, a figure or a file.
#[derive(Debug, thiserror::Error)]
pub enum PaperError {
    #[error(transparent)]
    Report(#[from] crate::report::ReportError),
    #[error(transparent)]
    Draw(#[from] DrawError),
    #[error(transparent)]
    Study(#[from] crate::study::StudyError),
    #[error(transparent)]
    Run(#[from] crate::study::run::RunError),
    #[error(transparent)]
    Results(#[from] crate::study::results::ResultsError),
    #[error(transparent)]
    Linear(#[from] crate::linear::study::LinearError),
    /// A configuration of the single runs.
    #[error(transparent)]
    Config(#[from] crate::params::ConfigError),
    /// A study file shipped with the tool.
    #[error("a shipped study: {0}")]
    Shipped(#[from] toml::de::Error),
    #[error("{}: {source}", path.display())]
    File { path: std::path::PathBuf, source: std::io::Error },
}

/// An I/O error on `path`.
fn file_err(path: &Path) -> impl FnOnce(std::io::Error) -> PaperError + '_ {
    move |source| PaperError::File { path: path.to_path_buf(), source }
}

/// The report's figures written so far and not yet placed: each written once, and its Markdown
/// link gathered for the section that shows it (each name in [`REPORT_FIGURES`], the list the report
/// promises).
pub struct Shown<'a> {
    out: &'a Path,
    links: String,
}

impl<'a> Shown<'a> {
    fn new(out: &'a Path) -> Self {
        Self { out, links: String::new() }
    }

    /// Writes `img` as `name` and keeps its link for the section.
    pub fn save(&mut self, name: &str, img: Image) -> Result<(), DrawError> {
        debug_assert!(REPORT_FIGURES.contains(&name), "{name} is not in REPORT_FIGURES");
        img.write(self.out, name)?;
        self.links += &format!("![]({name})\n\n");
        Ok(())
    }

    /// The links kept since the last take, for the section being written.
    pub fn take(&mut self) -> String {
        std::mem::take(&mut self.links)
    }
}

/// Writes the report into `out`; returns report.md's text.
pub fn write_paper_report(out: &Path, quick: bool, engine: &mut dyn Engine) -> Result<String, PaperError> {
    std::fs::create_dir_all(out).map_err(file_err(out))?;
    let mut md = String::from("# The seed paper, redone\n\n");
    md += "Che, Li, Huo & Wu, *Speed Measurement of Induction Motor Based on On-Line Correction of Rotor Time Constant*, \
           Electric Machines & Control Application 2019(1):101–107 — the corrected seed machine (inductances in H, 2 pole pairs), \
           T_s = 100 µs, assumptions as in docs/guide.md (Assumptions). Single instances: f64 CPU reference. ";
    md += &format!("Studies: {}{}.\n\n", engine.describe(), if quick { ", shrunk by --quick" } else { "" });

    let mut shown = Shown::new(out);
    let (singles, facts) = runs::single_runs(out, &mut shown)?;
    let (table2, rows) = runs::table2(out)?;
    let robust = studies::robustness(out, quick, engine, &facts)?;
    // the order a reader wants: the verdicts, where each observer breaks, then the evidence
    md += &claims::claims(&facts, &rows, &robust);
    md += "\n";
    md += &claims::where_each_breaks(&robust.grid);
    md += &singles;
    md += &table2;
    md += &robust.md;
    md += &robust.appendix;
    debug_assert!(shown.links.is_empty(), "figures saved but not shown: {}", shown.links);
    // with SVG only, the links name the .svg files
    if figure_format() == FigureFormat::Svg {
        md = md.replace(".png)", ".svg)");
    }
    let p = out.join("report.md");
    write_atomic(&p, md.as_bytes()).map_err(file_err(&p))?;
    Ok(md)
}
