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
    SpeedAboveRated => "speed_above_2x_rated", "a speed reference above twice the rated speed (a value in r/min given as rad/s?)";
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
    if let Some((Some(fault), note)) = super::tr_correlation::injection_window_check(cfg) {
        use super::tr_correlation::InjectionFault as F;
        let kind = match fault {
            F::NoInjection => Kind::CorrNoInjection,
            F::WindowEmpty => Kind::CorrWindowEmpty,
            F::OutsideWindow => Kind::CorrOutsideWindow,
        };
        out.push(Warning { kind, text: note });
    }
    let sc = &cfg.scenario;
    let top = sc.speed_changes.iter().map(|c| c.to.abs()).fold(sc.speed_initial_rad_s.abs(), f64::max);
    let rated = cfg.machine.rated_speed_rad_s;
    if top > 2.0 * rated {
        out.push(Warning {
            kind: Kind::SpeedAboveRated,
            text: format!(
                "the speed reference reaches {top} rad/s, {:.1} × the rated {rated:.1} rad/s ({:.0} r/min); speeds are mechanical rad/s (r/min × π/30 = {:.1} rad/s if {top} was meant in r/min)",
                top / rated,
                rated * 30.0 / std::f64::consts::PI,
                top * std::f64::consts::PI / 30.0
            ),
        });
    }
    out
}

/// The kinds of a configuration's warnings joined by `;` (the results column; empty when none).
pub fn kinds(cfg: &Config) -> String {
    warnings(cfg).iter().map(|w| w.kind.name()).collect::<Vec<_>>().join(";")
}
