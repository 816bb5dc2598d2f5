//! Figures and tables from results (reads results only).

pub mod lines;
pub mod sim_figures;
pub mod style;
pub mod table2;
