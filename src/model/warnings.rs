//! What a configuration warns of: settings that run but whose results a reader should doubt. `sim`
//! prints each in full; a study counts them per kind (its `warnings` column, summary.md and `run`'s
//! stderr).

use super::classify::named_set;
use crate::params::Config;

named_set! {
/// A kind of warning.
pub enum Kind {
    CorrNoInjection => "corr_no_injection", "correlation T_r law without injection: it holds T̂_r";
    CorrWindowEmpty => "corr_window_empty", "correlation T_r law: the injection window is empty";
    CorrOutsideWindow => "corr_outside_window", "correlation T_r law: the injection lies outside its window";
}
}

/// One warning: its kind and its text.
#[derive(Clone, Debug, PartialEq)]
pub struct Warning {
    pub kind: Kind,
    pub text: String,
}

/// The warnings of a configuration, in a fixed order.
pub fn warnings(cfg: &Config) -> Vec<Warning> {
    let mut out = Vec::new();
    if let Some((kind, note)) = super::tr_correlation::injection_window_check(cfg)
        && let Some(kind) = kind
    {
        out.push(Warning { kind, text: note });
    }
    out
}

/// The kinds of a configuration's warnings joined by `;` (the results column; empty when none).
pub fn kinds(cfg: &Config) -> String {
    warnings(cfg).iter().map(|w| w.kind.name()).collect::<Vec<_>>().join(";")
}
