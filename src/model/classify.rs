//! Outcome classes (docs/method.md §6.1): what became of a run, decided from its stop and from every
//! steady-state window after the hand-over. The engines accumulate each window's sums
//! ([`super::metrics`]); this is the one place, on the host, that judges them, so every engine's
//! class follows from the same code.
//!
//! A run stopped by the drive's protection is `tripped`, by a divergence bound `runaway`, by its
//! start's timeout `no_handover` or `start_failed`. A run that reached its end is judged window by
//! window — only the windows in which the observer held the loop (from the hand-over on) — and its
//! outcome is the worst window's verdict, with that window and its time. A window's verdict is the
//! first rule that applies ([`judge_window`]):
//!
//! 1. `runaway/reversed`: the mean ω_m opposite to ω* by more than the ripple level;
//! 2. `runaway/growing`: the largest |ω̂_m − ω_m| in the window's second half above the ripple level,
//!    above 5 % of |ω*| and above [`GROWTH`] × the largest in its first half;
//! 3. `limit_cycle/period2`: the estimate or the controller alternates from one sample to the next —
//!    twice the sample-rate component `mean|ω̂_k − 2ω̂_{k−1} + ω̂_{k−2}|/4` (exactly the amplitude of
//!    a (−1)^k oscillation) above the ripple level, or that of i_T* above the i_T* swing a
//!    ripple-level swing of ω̂ commands through the speed PI's K_p; the shaft, smoothed by inertia,
//!    does not show it;
//! 4. `limit_cycle/ripple`: the speed error's peak-to-peak above the ripple level
//!    (`metrics.ripple_pct` of the rated speed);
//! 5. `limit_cycle/estimate_ripple`: the estimate's peak-to-peak (ω̂_m − ω*) above the ripple level
//!    while the shaft is steady;
//! 6. `wrong_speed`: |mean(ω_m − ω*)| above `metrics.wrong_speed_pct` of the rated speed, with the
//!    reason `current_limit` (the speed PI at its limit for half the window or more),
//!    `voltage_limit` (the voltage limited for half the window or more) or `speed_offset`;
//! 7. `unsettled/flux_off`: the machine's mean |ψ_r| off ψ_r* by more than `metrics.flux_off_pct`;
//! 8. in the last window, with a T_r law on: `unsettled/tr_moving` (T̂_r's mean moved by more than
//!    `metrics.tr_moving_pct` per window) or `unsettled/tr_at_bound` (T̂_r ends at its clamp);
//! 9. otherwise `settled`, with [`Flag`]s for smaller deviations worth a look.
//!
//! A limit cycle's frequency is `(n − 1)/(2·Δt)` from the n transitions of a Schmitt trigger
//! (hysteresis a quarter of the level) on the high-passed speed error (the estimate's for
//! `estimate_ripple`), Δt between the first and the last (NaN for n < 3: slower than the window);
//! f_s/2 for `period2`.

use serde::{Deserialize, Serialize};

/// Declares a closed set of names once: the enum, its `ALL` (in severity order where it has one),
/// the name results and reports use (also its serde spelling), and the words summaries use.
macro_rules! named_set {
    ($(#[$m:meta])* pub enum $e:ident { $($(#[$vm:meta])* $v:ident => $name:literal, $words:literal;)* }) => {
        $(#[$m])*
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize)]
        pub enum $e { $($(#[$vm])* #[serde(rename = $name)] $v,)* }
        impl $e {
            /// Every member, in declaration order.
            pub const ALL: &'static [$e] = &[$($e::$v,)*];
            /// The name results use (`limit_cycle`).
            pub fn name(self) -> &'static str {
                match self { $($e::$v => $name,)* }
            }
            /// In words, for summaries.
            pub fn words(self) -> &'static str {
                match self { $($e::$v => $words,)* }
            }
            pub fn from_name(s: &str) -> Option<Self> {
                Self::ALL.iter().copied().find(|c| c.name() == s)
            }
            /// Every name, joined by `sep` (for column meanings and messages).
            pub fn names(sep: &str) -> String {
                Self::ALL.iter().map(|c| c.name()).collect::<Vec<_>>().join(sep)
            }
        }
    };
}
pub(crate) use named_set;

named_set! {
/// Why an instance was stopped (its code is the discriminant's position in `ALL`).
pub enum Stop {
    None => "none", "";
    /// Divergence bounds (`metrics.div_*`) and non-finite states: the simulation has run away.
    NonFinite => "nonfinite", "non-finite state";
    Speed => "speed", "speed bound";
    Flux => "flux", "flux bound";
    Current => "current", "current bound";
    /// The drive's protection (`protection.*`).
    OverCurrent => "over_current", "over-current trip";
    OverFlux => "over_flux", "flux trip";
    /// The start did not hand over by its timeout: the window opened but the observer never agreed,
    /// or the drive never reached the window.
    NoHandover => "no_handover", "the observer never agreed";
    StartFailed => "start_failed", "the hand-over window was never reached";
}
}

impl Stop {
    /// The code the engines store (0 = none).
    pub fn code(self) -> u32 {
        Self::ALL.iter().position(|s| *s == self).expect("a member") as u32
    }

    pub fn from_code(c: u32) -> Self {
        Self::ALL.get(c as usize).copied().unwrap_or_else(|| panic!("stop code {c} is not a Stop"))
    }
}

named_set! {
/// What became of a run, from best to worst: a cell of several instances takes the worse on a tie,
/// and a run's window verdicts combine to the worst.
pub enum OutcomeClass {
    Settled => "settled", "settled";
    /// Bounded and steady in speed, but not at a steady operating point: the identification still
    /// moving or at its bound, or the machine's flux off its reference.
    Unsettled => "unsettled", "unsettled";
    /// Steady, at a wrong speed.
    WrongSpeed => "wrong_speed", "wrong speed";
    LimitCycle => "limit_cycle", "limit cycle";
    Runaway => "runaway", "runaway";
    Tripped => "tripped", "tripped";
    NoHandover => "no_handover", "no hand-over";
    StartFailed => "start_failed", "start failed";
}
}

impl OutcomeClass {
    /// What the `diverged` column has always meant: the run broke (ran away or was tripped).
    pub fn diverged(self) -> bool {
        matches!(self, OutcomeClass::Runaway | OutcomeClass::Tripped)
    }
}

named_set! {
/// Why a class was given.
pub enum Reason {
    /// settled
    None => "", "";
    /// limit_cycle
    Ripple => "ripple", "speed ripple above the level";
    Period2 => "period2", "the estimate alternates sample to sample (f_s/2)";
    EstimateRipple => "estimate_ripple", "the estimate oscillates, the shaft does not";
    /// runaway: a bound or a non-finite state stopped it, or a window's trend
    NonFinite => "nonfinite", "non-finite state";
    SpeedBound => "speed", "speed bound";
    FluxBound => "flux", "flux bound";
    CurrentBound => "current", "current bound";
    Reversed => "reversed", "speed reversed against the reference";
    Growing => "growing", "estimate and speed apart and growing";
    /// tripped
    OverCurrent => "over_current", "over-current trip";
    OverFlux => "over_flux", "flux trip";
    /// no_handover
    ObserverDisagreed => "observer_disagreed", "the observer never agreed";
    /// start_failed
    WindowNotReached => "window_not_reached", "the hand-over window was never reached";
    /// wrong_speed
    CurrentLimit => "current_limit", "the speed controller in its current limit";
    VoltageLimit => "voltage_limit", "the drive at its voltage limit";
    SpeedOffset => "speed_offset", "a steady speed offset";
    /// unsettled
    FluxOff => "flux_off", "the machine's flux off its reference";
    TrMoving => "tr_moving", "T̂_r still moving";
    TrAtBound => "tr_at_bound", "T̂_r at its bound";
}
}

named_set! {
/// A linear verdict (`linear`, docs/method.md §11): the closed loop linearised at the state its run
/// ends in. Beside the outcome classes, as linear.csv and the report read it.
pub enum LinClass {
    /// Every eigenvalue inside the unit circle.
    Stable => "stable", "every eigenvalue inside the unit circle";
    /// One outside.
    Unstable => "unstable", "an eigenvalue outside the unit circle";
    /// The largest on it within `linear::NEUTRAL_SIGMA` (the pure integrator's DC mode with exact R_s).
    Neutral => "neutral", "the largest eigenvalue on the unit circle";
    /// Newton found no fixed point from any start it was given.
    NoEquilibrium => "no_equilibrium", "no fixed point found";
    /// The operating point sits on a non-smooth point (within the differencing step, or the
    /// Jacobian changes with the step).
    NotSmooth => "not_smooth", "the operating point is not smooth";
    /// No fixed point to look for: not a closed observer loop, not handed over, or not invariant
    /// under rotation (its steady state is periodic).
    NotApplicable => "not_applicable", "no fixed point to look for";
}
}

named_set! {
/// Settled, but worth a look: a deviation below its class's level.
pub enum Flag {
    SpeedOffset => "speed_offset", "a mean speed error above 1 % of rated speed";
    FluxOff => "flux_off", "the machine's flux more than 5 % off ψ_r*";
    TrMoving => "tr_moving", "T̂_r moving by more than 1 % per window";
    CurrentLimit => "current_limit", "the speed controller touched its current limit";
    VoltageLimit => "voltage_limit", "the voltage limit touched";
    Period2 => "period2", "a sample-to-sample component above a tenth of the level";
    EstimateSwing => "estimate_swing", "the estimate swings by more than half the level";
    Decaying => "decaying", "a swing above the level that decayed within the window";
}
}

/// The late half's largest estimation error must exceed the early half's by this factor to count as
/// growing.
pub const GROWTH: f64 = 1.5;
/// A swing whose second half is less than this share of the whole window's swing decays: its envelope
/// halves within half a window (0.15 s), a time constant of 0.22 s or less, below 1 % of itself
/// within a second. A sustained cycle keeps its swing in the second half wherever that half holds a
/// period (above ≈ 3.3 Hz at 0.3 s windows).
pub const DECAY_SHARE: f64 = 0.5;
/// A window whose speed PI sits at its limit (or whose voltage is limited) for this share of its
/// samples or more is held there: the reason of a wrong speed.
pub const HELD_SHARE: f64 = 0.5;
/// Flag levels: a speed offset above the ripple level, the flux 5 % off, T̂_r moving by 1 % per
/// window, a sample-to-sample component a tenth of the level, an estimate swing half the level.
pub const FLAG_FLUX_SHARE: f64 = 0.05;
pub const FLAG_TR_MOVE_SHARE: f64 = 0.01;
pub const FLAG_PERIOD2_PER_LEVEL: f64 = 0.1;
pub const FLAG_SWING_PER_LEVEL: f64 = 0.5;
/// T̂_r within this share of a clamp is at it.
pub const AT_BOUND_SHARE: f64 = 1e-3;

/// The levels a run is judged by (from its configuration; `metrics::Levels::of`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Levels {
    pub t_s_s: f64,
    pub rated_rad_s: f64,
    /// The ripple level (mechanical rad/s).
    pub ripple_rad_s: f64,
    /// The i_T* swing a ripple-level swing of ω̂ commands: K_p of the speed PI × the level (A).
    pub ripple_i_t_a: f64,
    /// The wrong-speed bound (mechanical rad/s).
    pub wrong_speed_rad_s: f64,
    /// Shares: the flux's bound, T̂_r's motion per window.
    pub flux_off: f64,
    pub tr_moving: f64,
    /// T̂_r's clamps, when a T_r law runs.
    pub t_r_bounds: Option<(f64, f64)>,
    /// The speed and flux rules apply: a vector-controlled drive (sensorless or observer-only).
    pub judges_drive: bool,
    /// Replay: no reference; the "speed error" is the estimation error.
    pub replay: bool,
    /// The observer closes the loop (sensorless): only windows from the hand-over on are judged.
    pub sensorless: bool,
}

/// One steady-state window as the engines measured it (rad/s mechanical unless named otherwise).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct WindowMetrics {
    pub t_start_s: f64,
    pub t_end_s: f64,
    /// Whether the instance ran the whole window (else every value below is NaN).
    pub complete: bool,
    /// `mean|ω_m − ω*|` in % of mean |ω*| (floored at 1 % of rated speed).
    pub speed_err_pct: f64,
    /// `mean|ω̂_m − ω_m|` in % of mean |ω*|.
    pub est_err_pct: f64,
    /// The same two means in rad/s.
    pub speed_err_rad_s: f64,
    pub est_err_rad_s: f64,
    /// `mean| |ψ_v| − |ψ_r| |` (Wb).
    pub flux_err_wb: f64,
    /// `|mean(ω_m − ω*)|` in % of mean |ω*|: the offset, without the ripple.
    pub speed_err_mean_pct: f64,
    /// Peak-to-peak of ω_m − ω* in % of the rated speed: the ripple.
    pub speed_ripple_pp_pct: f64,
    /// mean(ω_m − ω*) (signed) and mean ω* (signed).
    pub speed_err_mean_rad_s: f64,
    pub ref_mean_rad_s: f64,
    /// The largest |ω_m − ω*|.
    pub speed_err_peak_rad_s: f64,
    /// The speed error's peak-to-peak.
    pub speed_ripple_pp_rad_s: f64,
    /// The largest |ω̂_m − ω_m| in the first and in the second half.
    pub est_err_early_max_rad_s: f64,
    pub est_err_late_max_rad_s: f64,
    /// The dominant frequency of the speed error and of the estimate (Hz; NaN: fewer than three
    /// transitions).
    pub cycle_hz: f64,
    pub est_cycle_hz: f64,
    /// Peak-to-peak of ω̂_m − ω*.
    pub est_swing_pp_rad_s: f64,
    /// The peak-to-peaks of ω_m − ω* and of ω̂_m − ω* over the window's second half.
    pub speed_ripple_late_pp_rad_s: f64,
    pub est_swing_late_pp_rad_s: f64,
    /// The sample-rate components `mean|Δ²x|/4` of ω̂_m (rad/s) and of i_T* (A).
    pub period2_w_hat_rad_s: f64,
    pub period2_i_t_ref_a: f64,
    /// The machine's mean |ψ_r| / ψ_r*.
    pub psi_r_ratio: f64,
    /// Shares of the samples with the speed PI at its limit and with the voltage limited.
    pub i_limit_share: f64,
    pub u_limit_share: f64,
    /// T̂_r's motion over the window: its second half's mean less its first half's, × 2, in % of
    /// the second half's mean.
    pub t_r_move_pct: f64,
    /// Judged: the observer held the loop (from the hand-over on; every window of a run it does not
    /// close); the verdict, its reason and flags.
    pub judged: bool,
    pub verdict: Option<OutcomeClass>,
    pub reason: Reason,
    pub flags: Vec<Flag>,
    /// How near the verdict came to another: the smallest relative distance of a class rule's
    /// quantity from its threshold (rules 1–7, [`threshold_margin`]); NaN until judged. An engine
    /// whose rounding moves a quantity by less than this cannot change the window's class.
    pub margin: f64,
}

impl WindowMetrics {
    /// Its accuracies count: judged and settled.
    pub fn counts(&self) -> bool {
        self.judged && self.verdict == Some(OutcomeClass::Settled)
    }
}

/// A window's (or a run's) verdict.
#[derive(Clone, Debug, PartialEq)]
pub struct Judgement {
    pub class: OutcomeClass,
    pub reason: Reason,
    /// A limit cycle's frequency (Hz; NaN otherwise or slower than the window).
    pub freq_hz: f64,
    /// A limit cycle's peak-to-peak in the quantity that cycles (mechanical rad/s; for `period2`
    /// twice the sample-rate component of ω̂).
    pub cycle_pp_rad_s: f64,
    pub flags: Vec<Flag>,
}

/// The dominant frequency (Hz) of `n` trigger transitions between samples `first` and `last`: two per
/// period; NaN for fewer than three.
pub fn transition_frequency_hz(n: f64, first: f64, last: f64, t_s_s: f64) -> f64 {
    if n < 3.0 || last <= first { f64::NAN } else { (n - 1.0) / (2.0 * (last - first) * t_s_s) }
}

/// The verdict of one complete window; `t_r_end` is T̂_r at the end of the run when this is its last
/// window (the convergence rules judge only that one).
pub fn judge_window(w: &WindowMetrics, lv: &Levels, t_r_end: Option<f64>) -> Judgement {
    let level = lv.ripple_rad_s;
    let j =
        |class, reason, freq_hz, cycle_pp_rad_s| Judgement { class, reason, freq_hz, cycle_pp_rad_s, flags: vec![] };
    let nan = f64::NAN;
    let ref_mean = w.ref_mean_rad_s;
    let w_mean = ref_mean + w.speed_err_mean_rad_s;
    if !lv.replay && ref_mean != 0.0 && w_mean * ref_mean.signum() < -level {
        return j(OutcomeClass::Runaway, Reason::Reversed, nan, nan);
    }
    let (early, late) = (w.est_err_early_max_rad_s, w.est_err_late_max_rad_s);
    if late > level.max(0.05 * ref_mean.abs()) && late > GROWTH * early {
        return j(OutcomeClass::Runaway, Reason::Growing, nan, nan);
    }
    let p2_w = 2.0 * w.period2_w_hat_rad_s;
    let p2_i = 2.0 * w.period2_i_t_ref_a;
    if !lv.replay && (p2_w > level || p2_i > lv.ripple_i_t_a) {
        return j(OutcomeClass::LimitCycle, Reason::Period2, 0.5 / lv.t_s_s, p2_w);
    }
    // a swing counts as a cycle when the window's second half alone still swings by more than the
    // level and by more than DECAY_SHARE of the whole window's swing: a transient that decays within
    // the window is not one (flag `decaying`)
    let sustained = |whole: f64, late: f64| whole > level && late > level && late > DECAY_SHARE * whole;
    if sustained(w.speed_ripple_pp_rad_s, w.speed_ripple_late_pp_rad_s) {
        return j(OutcomeClass::LimitCycle, Reason::Ripple, w.cycle_hz, w.speed_ripple_pp_rad_s);
    }
    if !lv.replay && sustained(w.est_swing_pp_rad_s, w.est_swing_late_pp_rad_s) {
        return j(OutcomeClass::LimitCycle, Reason::EstimateRipple, w.est_cycle_hz, w.est_swing_pp_rad_s);
    }
    if lv.judges_drive && w.speed_err_mean_rad_s.abs() > lv.wrong_speed_rad_s {
        let reason = if w.i_limit_share >= HELD_SHARE {
            Reason::CurrentLimit
        } else if w.u_limit_share >= HELD_SHARE {
            Reason::VoltageLimit
        } else {
            Reason::SpeedOffset
        };
        return j(OutcomeClass::WrongSpeed, reason, nan, nan);
    }
    let flux_dev = (w.psi_r_ratio - 1.0).abs();
    if lv.judges_drive && flux_dev > lv.flux_off {
        return j(OutcomeClass::Unsettled, Reason::FluxOff, nan, nan);
    }
    let tr_move = 0.01 * w.t_r_move_pct.abs();
    if let (Some((lo, hi)), Some(t_r)) = (lv.t_r_bounds, t_r_end) {
        if tr_move > lv.tr_moving {
            return j(OutcomeClass::Unsettled, Reason::TrMoving, nan, nan);
        }
        if t_r <= lo * (1.0 + AT_BOUND_SHARE) || t_r >= hi * (1.0 - AT_BOUND_SHARE) {
            return j(OutcomeClass::Unsettled, Reason::TrAtBound, nan, nan);
        }
    }
    let mut flags = Vec::new();
    let mut flag = |on: bool, f: Flag| {
        if on {
            flags.push(f);
        }
    };
    flag(lv.judges_drive && w.speed_err_mean_rad_s.abs() > level, Flag::SpeedOffset);
    flag(lv.judges_drive && flux_dev > FLAG_FLUX_SHARE, Flag::FluxOff);
    flag(lv.t_r_bounds.is_some() && tr_move > FLAG_TR_MOVE_SHARE, Flag::TrMoving);
    flag(w.i_limit_share > 0.0, Flag::CurrentLimit);
    flag(w.u_limit_share > 0.0, Flag::VoltageLimit);
    flag(
        !lv.replay && (p2_w > FLAG_PERIOD2_PER_LEVEL * level || p2_i > FLAG_PERIOD2_PER_LEVEL * lv.ripple_i_t_a),
        Flag::Period2,
    );
    flag(!lv.replay && w.est_swing_pp_rad_s > FLAG_SWING_PER_LEVEL * level, Flag::EstimateSwing);
    flag(w.speed_ripple_pp_rad_s > level || (!lv.replay && w.est_swing_pp_rad_s > level), Flag::Decaying);
    Judgement { flags, ..j(OutcomeClass::Settled, Reason::None, nan, nan) }
}

/// The smallest relative distance `|a − b|/|b|` between a class rule's quantity `a` and its
/// threshold `b` in this window (rules 1–7 of [`judge_window`]; the held share of a wrong speed's
/// reason included): how far rounding would have to move a quantity to change the verdict.
pub fn threshold_margin(w: &WindowMetrics, lv: &Levels) -> f64 {
    let level = lv.ripple_rad_s;
    let ref_mean = w.ref_mean_rad_s;
    let mut pairs: Vec<(f64, f64)> = vec![
        (w.est_err_late_max_rad_s, level.max(0.05 * ref_mean.abs())),
        (w.est_err_late_max_rad_s, GROWTH * w.est_err_early_max_rad_s),
        (w.speed_ripple_pp_rad_s, level),
        (w.speed_ripple_late_pp_rad_s, level),
        (w.speed_ripple_late_pp_rad_s, DECAY_SHARE * w.speed_ripple_pp_rad_s),
    ];
    if !lv.replay {
        pairs.extend([
            ((ref_mean + w.speed_err_mean_rad_s) * ref_mean.signum(), -level),
            (2.0 * w.period2_w_hat_rad_s, level),
            (2.0 * w.period2_i_t_ref_a, lv.ripple_i_t_a),
            (w.est_swing_pp_rad_s, level),
            (w.est_swing_late_pp_rad_s, level),
            (w.est_swing_late_pp_rad_s, DECAY_SHARE * w.est_swing_pp_rad_s),
        ]);
    }
    if lv.judges_drive {
        pairs.extend([
            (w.speed_err_mean_rad_s.abs(), lv.wrong_speed_rad_s),
            (w.i_limit_share, HELD_SHARE),
            (w.u_limit_share, HELD_SHARE),
            (w.psi_r_ratio, 1.0 - lv.flux_off),
            (w.psi_r_ratio, 1.0 + lv.flux_off),
        ]);
    }
    pairs
        .iter()
        .filter(|(a, b)| a.is_finite() && b.is_finite() && *b != 0.0)
        .map(|(a, b)| (a - b).abs() / b.abs())
        .fold(f64::INFINITY, f64::min)
}

/// A run's verdict: its class, why, the window that decided it (index into the windows; None for a
/// stop or a run without a complete window) and the flags of a settled run.
#[derive(Clone, Debug, PartialEq)]
pub struct Verdict {
    pub judgement: Judgement,
    pub window: Option<usize>,
}

/// The class a stop gives, and its reason (None: no stop).
pub fn stop_class(stop: Stop) -> Option<(OutcomeClass, Reason)> {
    Some(match stop {
        Stop::None => return None,
        Stop::NonFinite => (OutcomeClass::Runaway, Reason::NonFinite),
        Stop::Speed => (OutcomeClass::Runaway, Reason::SpeedBound),
        Stop::Flux => (OutcomeClass::Runaway, Reason::FluxBound),
        Stop::Current => (OutcomeClass::Runaway, Reason::CurrentBound),
        Stop::OverCurrent => (OutcomeClass::Tripped, Reason::OverCurrent),
        Stop::OverFlux => (OutcomeClass::Tripped, Reason::OverFlux),
        Stop::NoHandover => (OutcomeClass::NoHandover, Reason::ObserverDisagreed),
        Stop::StartFailed => (OutcomeClass::StartFailed, Reason::WindowNotReached),
    })
}

/// Judges a run: a stop decides it; otherwise every judged window is given its verdict (stored in
/// the window) and the worst decides, the earliest of equals. A window is judged when it is
/// complete and, in a sensorless run, begins a window's length or more after the hand-over
/// `handover_s` (NaN: never), so that the hand-over's own transient has had a window to decay; when
/// none qualifies, the last complete window that begins after the hand-over, else the last complete
/// window, is judged. `t_r_end`: T̂_r at the end.
pub fn verdict(stop: Stop, windows: &mut [WindowMetrics], lv: &Levels, handover_s: f64, t_r_end: f64) -> Verdict {
    if let Some((class, reason)) = stop_class(stop) {
        let judgement = Judgement { class, reason, freq_hz: f64::NAN, cycle_pp_rad_s: f64::NAN, flags: vec![] };
        return Verdict { judgement, window: None };
    }
    let steady = |w: &WindowMetrics| !lv.sensorless || w.t_start_s >= handover_s + (w.t_end_s - w.t_start_s);
    let held = |w: &WindowMetrics| !lv.sensorless || w.t_start_s >= handover_s;
    let mut judged: Vec<usize> = (0..windows.len()).filter(|&i| windows[i].complete && steady(&windows[i])).collect();
    if judged.is_empty()
        && let Some(i) =
            windows.iter().rposition(|w| w.complete && held(w)).or_else(|| windows.iter().rposition(|w| w.complete))
    {
        judged.push(i);
    }
    let last = windows.iter().rposition(|w| w.complete);
    let mut worst: Option<(usize, Judgement)> = None;
    let mut flags: Vec<Flag> = Vec::new();
    for &i in &judged {
        let t_r = (Some(i) == last).then_some(t_r_end);
        let v = judge_window(&windows[i], lv, t_r);
        let w = &mut windows[i];
        w.judged = true;
        w.verdict = Some(v.class);
        w.reason = v.reason;
        w.flags = v.flags.clone();
        w.margin = threshold_margin(w, lv);
        for f in &v.flags {
            if !flags.contains(f) {
                flags.push(*f);
            }
        }
        if worst.as_ref().is_none_or(|(_, b)| v.class > b.class) {
            worst = Some((i, v));
        }
    }
    match worst {
        Some((i, mut judgement)) => {
            if judgement.class == OutcomeClass::Settled {
                flags.sort();
                judgement.flags = flags;
            }
            Verdict { judgement, window: Some(i) }
        }
        None => Verdict {
            judgement: Judgement {
                class: OutcomeClass::Settled,
                reason: Reason::None,
                freq_hz: f64::NAN,
                cycle_pp_rad_s: f64::NAN,
                flags: vec![],
            },
            window: None,
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn levels() -> Levels {
        Levels {
            t_s_s: 1e-4,
            rated_rad_s: 146.6,
            ripple_rad_s: 1.466,
            ripple_i_t_a: 0.37,
            wrong_speed_rad_s: 7.33,
            flux_off: 0.2,
            tr_moving: 0.05,
            t_r_bounds: Some((0.02, 0.5)),
            judges_drive: true,
            replay: false,
            sensorless: true,
        }
    }

    /// A steady window at 80 rad/s: everything at its working value.
    fn steady() -> WindowMetrics {
        WindowMetrics {
            t_start_s: 1.4,
            t_end_s: 1.7,
            complete: true,
            speed_err_pct: 0.01,
            est_err_pct: 0.01,
            speed_err_rad_s: 0.008,
            est_err_rad_s: 0.008,
            flux_err_wb: 1e-4,
            speed_err_mean_pct: 0.01,
            speed_ripple_pp_pct: 0.01,
            speed_err_mean_rad_s: 0.008,
            ref_mean_rad_s: 80.0,
            speed_err_peak_rad_s: 0.02,
            speed_ripple_pp_rad_s: 0.02,
            est_err_early_max_rad_s: 0.01,
            est_err_late_max_rad_s: 0.01,
            cycle_hz: f64::NAN,
            est_cycle_hz: f64::NAN,
            est_swing_pp_rad_s: 0.02,
            speed_ripple_late_pp_rad_s: 0.02,
            est_swing_late_pp_rad_s: 0.02,
            period2_w_hat_rad_s: 1e-5,
            period2_i_t_ref_a: 1e-6,
            psi_r_ratio: 1.0,
            i_limit_share: 0.0,
            u_limit_share: 0.0,
            t_r_move_pct: 0.0,
            judged: false,
            verdict: None,
            reason: Reason::None,
            flags: vec![],
            margin: f64::NAN,
        }
    }

    fn class_of(w: WindowMetrics) -> (OutcomeClass, Reason) {
        let v = judge_window(&w, &levels(), Some(0.09));
        (v.class, v.reason)
    }

    #[test]
    fn each_rule_gives_its_class_and_reason() {
        use OutcomeClass::*;
        assert_eq!(class_of(steady()), (Settled, Reason::None));
        assert_eq!(class_of(WindowMetrics { speed_err_mean_rad_s: -90.0, ..steady() }), (Runaway, Reason::Reversed));
        let growing = WindowMetrics { est_err_early_max_rad_s: 2.0, est_err_late_max_rad_s: 9.0, ..steady() };
        assert_eq!(class_of(growing), (Runaway, Reason::Growing));
        // instance 30101 of four-quadrant-refined: ω̂ 27.8 / 66.9 rad/s from one sample to the next
        let p2 = WindowMetrics {
            period2_w_hat_rad_s: 19.55,
            est_swing_pp_rad_s: 39.1,
            est_swing_late_pp_rad_s: 39.1,
            ..steady()
        };
        let v = judge_window(&p2, &levels(), None);
        assert_eq!((v.class, v.reason, v.freq_hz), (LimitCycle, Reason::Period2, 5000.0));
        let p2_i = WindowMetrics { period2_i_t_ref_a: 0.2, ..steady() };
        assert_eq!(class_of(p2_i), (LimitCycle, Reason::Period2));
        let cycle =
            WindowMetrics { speed_ripple_pp_rad_s: 23.4, speed_ripple_late_pp_rad_s: 23.0, cycle_hz: 7.1, ..steady() };
        assert_eq!(class_of(cycle), (LimitCycle, Reason::Ripple));
        assert_eq!(
            class_of(WindowMetrics { est_swing_pp_rad_s: 3.0, est_swing_late_pp_rad_s: 2.9, ..steady() }),
            (LimitCycle, Reason::EstimateRipple)
        );
        let held = WindowMetrics { speed_err_mean_rad_s: -20.0, i_limit_share: 1.0, ..steady() };
        assert_eq!(class_of(held), (WrongSpeed, Reason::CurrentLimit));
        let volts = WindowMetrics { speed_err_mean_rad_s: -20.0, u_limit_share: 0.7, ..steady() };
        assert_eq!(class_of(volts), (WrongSpeed, Reason::VoltageLimit));
        assert_eq!(
            class_of(WindowMetrics { speed_err_mean_rad_s: 8.0, ..steady() }),
            (WrongSpeed, Reason::SpeedOffset)
        );
        assert_eq!(class_of(WindowMetrics { psi_r_ratio: 0.75, ..steady() }), (Unsettled, Reason::FluxOff));
        assert_eq!(class_of(WindowMetrics { t_r_move_pct: 6.0, ..steady() }), (Unsettled, Reason::TrMoving));
        let bound = judge_window(&steady(), &levels(), Some(0.5));
        assert_eq!((bound.class, bound.reason), (Unsettled, Reason::TrAtBound));
        // T̂_r's rules judge only the last window
        let moving = judge_window(&WindowMetrics { t_r_move_pct: 6.0, ..steady() }, &levels(), None);
        assert_eq!((moving.class, moving.flags), (Settled, vec![Flag::TrMoving]));
    }

    #[test]
    fn a_swing_that_decays_below_the_level_within_the_window_is_not_a_cycle() {
        // 3.1 rad/s peak-to-peak over the window, 1.40 over its second half (the level: 1.47)
        let w =
            WindowMetrics { speed_ripple_pp_rad_s: 3.1, speed_ripple_late_pp_rad_s: 1.40, cycle_hz: 29.0, ..steady() };
        let v = judge_window(&w, &levels(), Some(0.09));
        assert_eq!(v.class, OutcomeClass::Settled);
        assert!(v.flags.contains(&Flag::Decaying), "{:?}", v.flags);
        let w = WindowMetrics { speed_ripple_late_pp_rad_s: 1.6, ..w };
        assert_eq!(judge_window(&w, &levels(), Some(0.09)).class, OutcomeClass::LimitCycle);
        // above the level in the second half too, but a third of the window's swing: pure-rs-10's
        // 29 Hz estimate swing after the hand-over (10.1 rad/s over the window, 3.3 over its second half)
        let w =
            WindowMetrics { est_swing_pp_rad_s: 10.1, est_swing_late_pp_rad_s: 3.3, est_cycle_hz: 29.4, ..steady() };
        let v = judge_window(&w, &levels(), Some(0.09));
        assert_eq!(v.class, OutcomeClass::Settled);
        assert!(v.flags.contains(&Flag::Decaying), "{:?}", v.flags);
    }

    #[test]
    fn the_margin_is_the_nearest_rule_threshold() {
        // the verification batch's instance 240: the late half's largest estimation error 1.498 × the
        // early half's, against GROWTH = 1.5 (f32 rounding on the GPU put it at 1.502)
        let w = WindowMetrics { est_err_early_max_rad_s: 18.41, est_err_late_max_rad_s: 27.574, ..steady() };
        let m = threshold_margin(&w, &levels());
        assert!((m - (1.0 - 27.574 / (1.5 * 18.41))).abs() < 1e-12, "{m}");
        // a steady window is far from every threshold: its nearest is the flux's 1.2 × ψ_r*
        assert!((threshold_margin(&steady(), &levels()) - 0.2 / 1.2).abs() < 1e-12);
    }

    #[test]
    fn smaller_deviations_are_flags_of_a_settled_window() {
        let w = WindowMetrics {
            speed_err_mean_rad_s: 2.0,
            psi_r_ratio: 1.08,
            i_limit_share: 0.01,
            period2_w_hat_rad_s: 0.1,
            ..steady()
        };
        let v = judge_window(&w, &levels(), Some(0.09));
        assert_eq!(v.class, OutcomeClass::Settled);
        assert_eq!(v.flags, vec![Flag::SpeedOffset, Flag::FluxOff, Flag::CurrentLimit, Flag::Period2]);
    }

    #[test]
    fn the_run_takes_its_worst_window_after_the_hand_over() {
        let cycling =
            WindowMetrics { speed_ripple_pp_rad_s: 5.0, speed_ripple_late_pp_rad_s: 5.0, cycle_hz: 9.0, ..steady() };
        let before = WindowMetrics { t_start_s: 0.2, t_end_s: 0.5, ..cycling.clone() };
        // begins 0.1 s after the hand-over at 0.6 s: the hand-over's transient, not a steady state
        let just_after = WindowMetrics { t_start_s: 0.7, t_end_s: 1.0, ..cycling.clone() };
        let mut ws = vec![before, just_after, steady(), cycling.clone(), steady()];
        let v = verdict(Stop::None, &mut ws, &levels(), 0.6, 0.09);
        assert_eq!((v.judgement.class, v.window), (OutcomeClass::LimitCycle, Some(3)));
        assert!(!ws[0].judged && !ws[1].judged && ws[2].judged && ws[4].judged);
        assert_eq!(ws[4].verdict, Some(OutcomeClass::Settled));
        // the hand-over's window alone: settled, since the cycle has decayed by the last window
        let mut ws = vec![WindowMetrics { t_start_s: 0.7, t_end_s: 1.0, ..cycling.clone() }, steady()];
        let v = verdict(Stop::None, &mut ws, &levels(), 0.6, 0.09);
        assert_eq!((v.judgement.class, v.window), (OutcomeClass::Settled, Some(1)));
        // a stop decides whatever the windows say
        let v = verdict(Stop::OverFlux, &mut ws, &levels(), 0.6, 0.09);
        assert_eq!((v.judgement.class, v.judgement.reason, v.window), (OutcomeClass::Tripped, Reason::OverFlux, None));
    }

    #[test]
    fn stops_and_classes_round_trip_their_names_and_codes() {
        for s in Stop::ALL {
            assert_eq!(Stop::from_code(s.code()), *s);
            assert_eq!(Stop::from_name(s.name()), Some(*s));
        }
        for c in OutcomeClass::ALL {
            assert_eq!(OutcomeClass::from_name(c.name()), Some(*c));
            assert_eq!(serde_json::to_value(c).unwrap(), c.name());
        }
        assert!(OutcomeClass::Settled < OutcomeClass::Unsettled && OutcomeClass::LimitCycle < OutcomeClass::Runaway);
    }

    #[test]
    fn three_transitions_of_a_5_hz_cycle_give_5_hz() {
        // transitions every 0.1 s (two per 0.2 s period): 0.05, 0.15, 0.25 s
        let f = transition_frequency_hz(3.0, 500.0, 2500.0, 1e-4);
        assert!((f - 5.0).abs() < 1e-12, "{f}");
        assert!(transition_frequency_hz(2.0, 500.0, 1500.0, 1e-4).is_nan());
    }
}
