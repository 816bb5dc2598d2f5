//! Figures, tables and summaries from what was computed: a study folder's report from its results,
//! manifest and stage files (`study_report`, `sensitivity`, `linear_lines`), single-run figures
//! (`sim_figures`), Table 2 (`table2`), and the charts the paper driver (`crate::paper`) draws with.
//! Nothing here simulates: the drivers run the instances and the stages, this room reads and draws.

pub mod aggregate;
pub mod axis;
pub mod axis_effect;
pub mod bars;
pub mod boundary_map;
pub mod class_map;
pub mod curves;
pub mod distribution;
pub mod draw_error;
pub mod error;
pub mod heatmap;
pub mod linear_lines;
pub mod lines;
pub mod numbers;
pub mod quadrants;
pub mod reasons;
pub mod sensitivity;
pub mod sim_figures;
pub mod study_figures;
pub mod study_report;
pub mod style;
pub mod table2;
pub mod tr_law_lm;
pub mod typeset;
pub mod why;

pub use error::ReportError;
