//! Outcome classes (docs/method.md §6.1): what became of a run, decided from its stop and its last
//! steady-state window. The engines accumulate the window's sums ([`super::metrics`]); this is the
//! one place, on the host, that reads them, so every engine's class follows from the same code.
//!
//! - `tripped`: the drive's protection stopped it — |i_s| above `protection.i_trip_a` (2.5 × rated
//!   peak) or the machine's |ψ_r| above `protection.psi_max_wb` (1.5·ψ_r*, saturation);
//! - `runaway`: a divergence bound or a non-finite state stopped it; or it ran to the end with the true
//!   speed reversed against the reference (the last window's mean ω_m opposite to ω* by more than the
//!   ripple level), or with the true speed and the estimate apart and growing (the largest
//!   |ω̂_m − ω_m| in the last window's second half above the ripple level, above 5 % of |ω*| and
//!   above [`GROWTH`] × the largest in its first half: an envelope, which a limit cycle faster than
//!   the half window repeats in both halves; a cycle slower than that whose rise fills the window
//!   can read as growing);
//! - `no_handover`: the start's hand-over window opened, but the observer never agreed by the timeout;
//! - `start_failed`: the start never reached the hand-over window by the timeout;
//! - `limit_cycle`: bounded, but the speed error's peak-to-peak in the last window is above
//!   `metrics.ripple_pct` of the rated speed; its dominant frequency is `(n − 1)/(2·Δt)` from the n
//!   transitions of a Schmitt trigger (hysteresis a quarter of the level) on the high-passed speed
//!   error, Δt between the first and the last (NaN for n < 3: a cycle slower than the window);
//! - `settled`: bounded with the ripple below the level. Its mean error may still be large (a T_r
//!   mismatch's slip error): the metrics say how large.

use serde::{Deserialize, Serialize};

/// Why an instance was stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Stop {
    None = 0,
    /// Divergence bounds (`metrics.div_*`) and non-finite states: the simulation has run away.
    NonFinite = 1,
    Speed = 2,
    Flux = 3,
    Current = 4,
    /// The drive's protection (`protection.*`).
    OverCurrent = 5,
    OverFlux = 6,
    /// The start did not hand over by its timeout: the window opened but the observer never agreed,
    /// or the drive never reached the window.
    NoHandover = 7,
    StartFailed = 8,
}

impl Stop {
    pub fn from_code(c: u32) -> Self {
        match c {
            1 => Self::NonFinite,
            2 => Self::Speed,
            3 => Self::Flux,
            4 => Self::Current,
            5 => Self::OverCurrent,
            6 => Self::OverFlux,
            7 => Self::NoHandover,
            8 => Self::StartFailed,
            _ => Self::None,
        }
    }
}

/// The late half's largest estimation error must exceed the early half's by this factor to count as
/// growing.
pub const GROWTH: f64 = 1.5;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OutcomeClass {
    Settled,
    LimitCycle,
    Runaway,
    Tripped,
    NoHandover,
    StartFailed,
}

impl OutcomeClass {
    pub const ALL: [OutcomeClass; 6] = [
        OutcomeClass::Settled,
        OutcomeClass::LimitCycle,
        OutcomeClass::Runaway,
        OutcomeClass::Tripped,
        OutcomeClass::NoHandover,
        OutcomeClass::StartFailed,
    ];

    /// The name results and reports use (`limit_cycle`).
    pub fn name(self) -> &'static str {
        match self {
            OutcomeClass::Settled => "settled",
            OutcomeClass::LimitCycle => "limit_cycle",
            OutcomeClass::Runaway => "runaway",
            OutcomeClass::Tripped => "tripped",
            OutcomeClass::NoHandover => "no_handover",
            OutcomeClass::StartFailed => "start_failed",
        }
    }

    pub fn from_name(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|c| c.name() == s)
    }

    /// What the `diverged` column has always meant: the run broke (ran away or was tripped).
    pub fn diverged(self) -> bool {
        matches!(self, OutcomeClass::Runaway | OutcomeClass::Tripped)
    }
}

/// Why a class was given.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Reason {
    /// settled
    None,
    /// limit_cycle
    Ripple,
    /// runaway: a bound or a non-finite state stopped it, or the trend of the last window
    NonFinite,
    SpeedBound,
    FluxBound,
    CurrentBound,
    Reversed,
    Growing,
    /// tripped
    OverCurrent,
    OverFlux,
    /// no_handover
    ObserverDisagreed,
    /// start_failed
    WindowNotReached,
}

impl Reason {
    /// In words, for summaries: `speed bound`, `over-current trip`.
    pub fn words(self) -> &'static str {
        match self {
            Reason::None => "",
            Reason::Ripple => "ripple above the level",
            Reason::NonFinite => "non-finite state",
            Reason::SpeedBound => "speed bound",
            Reason::FluxBound => "flux bound",
            Reason::CurrentBound => "current bound",
            Reason::Reversed => "speed reversed against the reference",
            Reason::Growing => "estimate and speed apart and growing",
            Reason::OverCurrent => "over-current trip",
            Reason::OverFlux => "flux trip",
            Reason::ObserverDisagreed => "the observer never agreed",
            Reason::WindowNotReached => "the hand-over window was never reached",
        }
    }

    /// The name results use (`over_current`).
    pub fn name(self) -> &'static str {
        match self {
            Reason::None => "",
            Reason::Ripple => "ripple",
            Reason::NonFinite => "nonfinite",
            Reason::SpeedBound => "speed",
            Reason::FluxBound => "flux",
            Reason::CurrentBound => "current",
            Reason::Reversed => "reversed",
            Reason::Growing => "growing",
            Reason::OverCurrent => "over_current",
            Reason::OverFlux => "over_flux",
            Reason::ObserverDisagreed => "observer_disagreed",
            Reason::WindowNotReached => "window_not_reached",
        }
    }
}

/// The last steady-state window of a run that reached its end: its sums (rad/s, mechanical) and the
/// trigger's transitions (samples after the window's start).
#[derive(Clone, Copy, Debug)]
pub struct LastWindow {
    /// Samples in the window.
    pub n: f64,
    /// The largest |ω̂_m − ω_m| in its first and its second half.
    pub est_max_early: f64,
    pub est_max_late: f64,
    /// Least and largest speed error ω_m − ω*.
    pub r_min: f64,
    pub r_max: f64,
    /// Σω_m and Σω*.
    pub w_sum: f64,
    pub ref_sum: f64,
    pub cross_n: f64,
    pub cross_first: f64,
    pub cross_last: f64,
}

/// A class, its reason and (limit cycles) the dominant frequency.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Classified {
    pub class: OutcomeClass,
    pub reason: Reason,
    pub freq_hz: f64,
}

/// The dominant frequency (Hz) of `n` trigger transitions between samples `first` and `last`: two per
/// period; NaN for fewer than three.
pub fn transition_frequency_hz(n: f64, first: f64, last: f64, t_s_s: f64) -> f64 {
    if n < 3.0 || last <= first { f64::NAN } else { (n - 1.0) / (2.0 * (last - first) * t_s_s) }
}

/// The class of a run from its stop and, when it ran to the end, its last window; `level_rad_s` is
/// the ripple level (`metrics.ripple_pct` of the rated speed).
pub fn classify(stop: Stop, last: Option<&LastWindow>, level_rad_s: f64, t_s_s: f64) -> Classified {
    let c = |class, reason| Classified { class, reason, freq_hz: f64::NAN };
    match stop {
        Stop::NonFinite => return c(OutcomeClass::Runaway, Reason::NonFinite),
        Stop::Speed => return c(OutcomeClass::Runaway, Reason::SpeedBound),
        Stop::Flux => return c(OutcomeClass::Runaway, Reason::FluxBound),
        Stop::Current => return c(OutcomeClass::Runaway, Reason::CurrentBound),
        Stop::OverCurrent => return c(OutcomeClass::Tripped, Reason::OverCurrent),
        Stop::OverFlux => return c(OutcomeClass::Tripped, Reason::OverFlux),
        Stop::NoHandover => return c(OutcomeClass::NoHandover, Reason::ObserverDisagreed),
        Stop::StartFailed => return c(OutcomeClass::StartFailed, Reason::WindowNotReached),
        Stop::None => {}
    }
    let Some(w) = last else {
        // a run that ended without its last window (it cannot, unless stopped): no trend to judge
        return c(OutcomeClass::Settled, Reason::None);
    };
    let w_mean = w.w_sum / w.n;
    let ref_mean = w.ref_sum / w.n;
    if ref_mean != 0.0 && w_mean * ref_mean.signum() < -level_rad_s {
        return c(OutcomeClass::Runaway, Reason::Reversed);
    }
    let (early, late) = (w.est_max_early, w.est_max_late);
    if late > level_rad_s.max(0.05 * ref_mean.abs()) && late > GROWTH * early {
        return c(OutcomeClass::Runaway, Reason::Growing);
    }
    if w.r_max - w.r_min > level_rad_s {
        return Classified {
            class: OutcomeClass::LimitCycle,
            reason: Reason::Ripple,
            freq_hz: transition_frequency_hz(w.cross_n, w.cross_first, w.cross_last, t_s_s),
        };
    }
    c(OutcomeClass::Settled, Reason::None)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn window(r: impl Fn(f64) -> f64, est: impl Fn(f64) -> f64, w_ref: f64) -> LastWindow {
        // a 0.3 s window at 100 µs, sampled directly (no trigger: transitions given by the caller)
        let n = 3000.0;
        let (mut w, mut e, mut el, mut lo, mut hi) = (0.0, 0.0f64, 0.0f64, f64::MAX, f64::MIN);
        for k in 0..3000 {
            let t = k as f64 * 1e-4;
            let rk = r(t);
            w += w_ref + rk;
            if k >= 1500 {
                el = el.max(est(t));
            } else {
                e = e.max(est(t));
            }
            lo = lo.min(rk);
            hi = hi.max(rk);
        }
        LastWindow {
            n,
            est_max_early: e,
            est_max_late: el,
            r_min: lo,
            r_max: hi,
            w_sum: w,
            ref_sum: w_ref * n,
            cross_n: 0.0,
            cross_first: 0.0,
            cross_last: 0.0,
        }
    }

    #[test]
    fn classes_of_hand_made_windows() {
        let level = 1.466;
        let settled = window(|_| 0.2, |_| 0.1, 80.0);
        assert_eq!(classify(Stop::None, Some(&settled), level, 1e-4).class, OutcomeClass::Settled);
        let cycle = window(|t| 14.5 * (2.0 * std::f64::consts::PI * 5.0 * t).sin(), |_| 3.0, 80.0);
        assert_eq!(classify(Stop::None, Some(&cycle), level, 1e-4).class, OutcomeClass::LimitCycle);
        let reversed = window(|_| -80.0 - 335.0, |_| 545.0, 80.0);
        assert_eq!(classify(Stop::None, Some(&reversed), level, 1e-4).reason, Reason::Reversed);
        let growing = window(|_| 0.5, |t| 2.0 * (t / 0.05).exp(), 80.0);
        assert_eq!(classify(Stop::None, Some(&growing), level, 1e-4).reason, Reason::Growing);
        assert_eq!(classify(Stop::OverCurrent, None, level, 1e-4).class, OutcomeClass::Tripped);
        assert_eq!(classify(Stop::NoHandover, None, level, 1e-4).class, OutcomeClass::NoHandover);
    }

    #[test]
    fn three_transitions_of_a_5_hz_cycle_give_5_hz() {
        // transitions every 0.1 s (two per 0.2 s period): 0.05, 0.15, 0.25 s
        let f = transition_frequency_hz(3.0, 500.0, 2500.0, 1e-4);
        assert!((f - 5.0).abs() < 1e-12, "{f}");
        assert!(transition_frequency_hz(2.0, 500.0, 1500.0, 1e-4).is_nan());
    }
}
