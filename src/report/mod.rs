//! Figures and tables from results (reads results only).

pub mod bars;
pub mod distribution;
pub mod heatmap;
pub mod lines;
pub mod paper_report;
pub mod sensitivity;
pub mod sim_figures;
pub mod study_report;
pub mod style;
pub mod table2;
