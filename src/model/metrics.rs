//! Metrics computed while the instance runs (docs/method.md §6), and what stops a run.
//!
//! - steady-state windows: the last `ss_window_s` before each change (speed or load) and before the end;
//!   in each, the speed error `mean|ω_m − ω*|` and the estimation error `mean|ω̂_m − ω_m|`, both in % of
//!   the window's mean |ω*| (floored at 1 % of rated speed); the speed error's signed mean and its
//!   peak-to-peak apart;
//! - after `startup_s`: RMS and max of both errors (rad/s), RMS of the flux error `| |ψ_v| − |ψ_r| |`;
//! - for the outcome class ([`super::classify`]): the last window's largest estimation error in each
//!   half, its mean speed and reference, and the transitions of a Schmitt trigger on the high-passed speed
//!   error (the dominant frequency of a limit cycle);
//! - the time the T_r law adapted;
//! - stops: the first sample at which a state is non-finite or beyond a divergence bound, the drive's
//!   protection trips, or a start has not handed over by its timeout; the instance stops there.

use super::component::component;
use super::real::{Mask, Real};
use crate::params::Config;
use crate::params::validate::{MAX_WINDOWS, change_times};
use serde::{Deserialize, Serialize};

/// A threshold that is off: no f32 value a state reaches (finite, as WGSL may assume).
pub const OFF_BOUND: f64 = 1e30;

/// The rated peak stator current √((ψ_r*/L_m)² + (T_N/k_t)²), `k_t = 1.5·p·(L_m/L_r)·ψ_r*` on the
/// nominal parameters (A).
pub fn rated_current_a(cfg: &Config) -> f64 {
    let n = &cfg.nominal;
    let psi = cfg.controller.psi_r_ref_wb;
    let k_t = 1.5 * cfg.machine.pole_pairs * n.l_m_h / n.l_r_h * psi;
    (psi / n.l_m_h).hypot(cfg.machine.rated_torque_nm / k_t)
}

/// The controller's own current limit √((ψ_r*/L_m)² + i_T,max²): the largest |i_s*| it commands (A).
pub fn current_limit_a(cfg: &Config) -> f64 {
    (cfg.controller.psi_r_ref_wb / cfg.nominal.l_m_h).hypot(cfg.controller.i_t_max_a)
}

/// The automatic trip sits at 2.5 × the rated peak current, but at least this factor above the
/// controller's own current limit: a trip must not fire on currents the controller itself commands
/// plus a current loop's transient (here the limit, i_T ≤ 6 A, is 2.46 × rated: the trip is 7.4 A).
pub const TRIP_MARGIN_OVER_LIMIT: f64 = 1.2;

/// The over-current trip level (A): as set, or max(2.5 × the rated peak current, 1.2 × the
/// controller's current limit); [`OFF_BOUND`] when off.
pub fn i_trip_a(cfg: &Config) -> f64 {
    match cfg.protection.i_trip_a {
        x if x > 0.0 => x,
        x if x == 0.0 => OFF_BOUND,
        _ => (2.5 * rated_current_a(cfg)).max(TRIP_MARGIN_OVER_LIMIT * current_limit_a(cfg)),
    }
}

/// The flux trip level (Wb): as set, or 1.5·ψ_r*; [`OFF_BOUND`] when off.
pub fn psi_max_wb(cfg: &Config) -> f64 {
    match cfg.protection.psi_max_wb {
        x if x > 0.0 => x,
        x if x == 0.0 => OFF_BOUND,
        _ => 1.5 * cfg.controller.psi_r_ref_wb,
    }
}

/// The ripple level (mechanical rad/s): `metrics.ripple_pct` of the rated speed.
pub fn ripple_level_rad_s(cfg: &Config) -> f64 {
    0.01 * cfg.metrics.ripple_pct * cfg.machine.rated_speed_rad_s
}

/// The Schmitt trigger's hysteresis is a quarter of the ripple level (a cycle at the level swings
/// ±level/2: twice the hysteresis), and its high-pass a first-order low-pass subtracted, with time
/// constant a third of the window (corner ≈ 0.5 Hz at 0.3 s).
pub const HYSTERESIS_PER_LEVEL: f64 = 0.25;
pub const HIGH_PASS_TAU_PER_WINDOW: f64 = 1.0 / 3.0;

component! {
/// Running sums, in the instance's float type (the WGSL twin keeps the same).
#[derive(Clone, Copy, Debug)]
pub struct MetricAcc<T: Real> params MetricParams as "MetricParams" state MetricState as "MetricState" live "MetricLive" {
    pub n_windows: usize => param u32,
    pub win_start: [u32; MAX_WINDOWS] => param [u32; MAX_WINDOWS],
    pub win_end: [u32; MAX_WINDOWS] => param [u32; MAX_WINDOWS],
    pub win_speed_err: [T; MAX_WINDOWS] => state [f32; MAX_WINDOWS],
    pub win_est_err: [T; MAX_WINDOWS] => state [f32; MAX_WINDOWS],
    pub win_ref_abs: [T; MAX_WINDOWS] => state [f32; MAX_WINDOWS],
    pub win_flux_err: [T; MAX_WINDOWS] => state [f32; MAX_WINDOWS],
    pub win_n: [u32; MAX_WINDOWS] => state [u32; MAX_WINDOWS],
    /// Σ(ω_m − ω*) (signed) and the least and largest ω_m − ω* (in replay: ω̂_m − ω_m).
    pub win_err_sum: [T; MAX_WINDOWS] => state [f32; MAX_WINDOWS],
    pub win_r_min: [T; MAX_WINDOWS] => state [f32; MAX_WINDOWS],
    pub win_r_max: [T; MAX_WINDOWS] => state [f32; MAX_WINDOWS],
    /// The last flushed window's largest |ω̂_m − ω_m| in its first and its second half, Σω_m, Σω*,
    /// and its Schmitt transitions (count, first and last as samples after the window's start).
    pub last_est_max_early: T => state f32,
    pub last_est_max_late: T => state f32,
    pub last_w_sum: T => state f32,
    pub last_ref_sum: T => state f32,
    pub last_cross_n: T => state f32,
    pub last_cross_first: T => state f32,
    pub last_cross_last: T => state f32,
    /// The open window (the one being filled; windows are disjoint and in time order), its sample range, and its
    /// running sums — scalars, so the per-sample path indexes no array; flushed when it ends.
    pub win_open: u32 => state u32,
    pub open_start: u32 => state u32,
    pub open_end: u32 => state u32,
    pub open_speed_err: T => state f32,
    pub open_est_err: T => state f32,
    pub open_ref_abs: T => state f32,
    pub open_flux_err: T => state f32,
    pub open_n: u32 => state u32,
    pub open_mid: u32 => state u32,
    pub open_err_sum: T => state f32,
    pub open_r_min: T => state f32,
    pub open_r_max: T => state f32,
    pub open_est_max_early: T => state f32,
    pub open_est_max_late: T => state f32,
    pub open_w_sum: T => state f32,
    pub open_ref_sum: T => state f32,
    pub open_cross_n: T => state f32,
    pub open_cross_first: T => state f32,
    pub open_cross_last: T => state f32,
    /// The speed error is the estimation error ω̂_m − ω_m instead (replay: no reference).
    pub replay: bool,
    /// The high-pass's low-pass state and rate T_s/τ, the trigger's state (±1, 0 before the first
    /// excursion) and hysteresis (rad/s).
    pub hp_lp: T => state f32,
    pub hp_rate: T => param f32,
    pub schmitt: T => state f32,
    pub hysteresis: T => param f32,
    /// Samples the T_r law adapted at.
    pub tr_active_n: T => state f32,
    pub startup_step: u32 => param u32,
    pub n_after: u32 => state u32,
    pub speed_err_sq: T => state f32,
    pub est_err_sq: T => state f32,
    pub flux_err_sq: T => state f32,
    pub speed_err_max: T => state f32,
    pub est_err_max: T => state f32,
    pub bound_speed: T => param f32,
    pub bound_flux: T => param f32,
    pub bound_current: T => param f32,
    /// Reciprocal bounds, and the largest ratio of a watched quantity to its bound so far.
    pub inv_bound_speed: T => param f32,
    pub inv_bound_flux: T => param f32,
    pub inv_bound_current: T => param f32,
    pub peak_ratio: T => state f32,
    /// The protection's trip levels (|i_s| in A, the machine's |ψ_r| in Wb; [`OFF_BOUND`] when off).
    pub i_trip: T => param f32,
    pub psi_max: T => param f32,
    pub ref_floor: T,
    /// Instances still running (in a block, a lane that stopped stops accumulating).
    pub alive: T::Mask,
    /// [`Stop`] code (0 = none), the sample it happened at, and T̂_r then.
    pub diverged: T::Word => state u32,
    pub diverged_step: T::Word => state u32,
    pub t_r_hat_at_stop: T,
}
}

/// One sample's quantities the metrics look at.
#[derive(Clone, Copy, Debug)]
pub struct Sample<T: Real> {
    pub w_ref: T,
    pub w_m: T,
    pub w_m_hat: T,
    pub psi_plant: T,
    pub psi_v: T,
    pub psi_i: T,
    pub i_s: T,
    pub t_r_hat: T,
    pub finite: T::Mask,
    /// The start-up aid's stop code at this sample ([`Stop::NoHandover`], [`Stop::StartFailed`] or 0).
    pub start_stop: T::Word,
    /// The T_r law adapted at this sample.
    pub tr_active: T::Mask,
}

impl<T: Real> MetricAcc<T> {
    pub fn new(cfg: &Config) -> Self {
        let t_s = cfg.sim.t_s_s;
        let step = |t: f64| (t / t_s).round() as u32;
        // scenario times count from the end of the start sequence
        let t0 = super::start_sequence::offset_s(cfg);
        let big = T::lit(OFF_BOUND);
        let level = ripple_level_rad_s(cfg);
        let mut acc = Self {
            n_windows: 0,
            win_start: [0; MAX_WINDOWS],
            win_end: [0; MAX_WINDOWS],
            win_speed_err: [T::zero(); MAX_WINDOWS],
            win_est_err: [T::zero(); MAX_WINDOWS],
            win_ref_abs: [T::zero(); MAX_WINDOWS],
            win_flux_err: [T::zero(); MAX_WINDOWS],
            win_n: [0; MAX_WINDOWS],
            win_err_sum: [T::zero(); MAX_WINDOWS],
            win_r_min: [big; MAX_WINDOWS],
            win_r_max: [-big; MAX_WINDOWS],
            last_est_max_early: T::zero(),
            last_est_max_late: T::zero(),
            last_w_sum: T::zero(),
            last_ref_sum: T::zero(),
            last_cross_n: T::zero(),
            last_cross_first: T::zero(),
            last_cross_last: T::zero(),
            win_open: 0,
            open_start: u32::MAX,
            open_end: u32::MAX,
            open_speed_err: T::zero(),
            open_est_err: T::zero(),
            open_ref_abs: T::zero(),
            open_flux_err: T::zero(),
            open_n: 0,
            open_mid: u32::MAX,
            open_err_sum: T::zero(),
            open_r_min: big,
            open_r_max: -big,
            open_est_max_early: T::zero(),
            open_est_max_late: T::zero(),
            open_w_sum: T::zero(),
            open_ref_sum: T::zero(),
            open_cross_n: T::zero(),
            open_cross_first: T::zero(),
            open_cross_last: T::zero(),
            replay: cfg.controller.mode == crate::params::ControlMode::Replay,
            hp_lp: T::zero(),
            hp_rate: T::lit(t_s / (HIGH_PASS_TAU_PER_WINDOW * cfg.metrics.ss_window_s)),
            schmitt: T::zero(),
            hysteresis: T::lit(HYSTERESIS_PER_LEVEL * level),
            tr_active_n: T::zero(),
            startup_step: step(t0 + cfg.metrics.startup_s),
            n_after: 0,
            speed_err_sq: T::zero(),
            est_err_sq: T::zero(),
            flux_err_sq: T::zero(),
            speed_err_max: T::zero(),
            est_err_max: T::zero(),
            bound_speed: T::lit(cfg.metrics.div_speed_factor * cfg.machine.rated_speed_rad_s),
            bound_flux: T::lit(cfg.metrics.div_flux_factor * cfg.controller.psi_r_ref_wb),
            bound_current: T::lit(cfg.metrics.div_current_a),
            inv_bound_speed: T::lit(1.0 / (cfg.metrics.div_speed_factor * cfg.machine.rated_speed_rad_s)),
            inv_bound_flux: T::lit(1.0 / (cfg.metrics.div_flux_factor * cfg.controller.psi_r_ref_wb)),
            inv_bound_current: T::lit(1.0 / cfg.metrics.div_current_a),
            peak_ratio: T::zero(),
            i_trip: T::lit(i_trip_a(cfg)),
            psi_max: T::lit(psi_max_wb(cfg)),
            ref_floor: T::lit(0.01 * cfg.machine.rated_speed_rad_s),
            alive: T::Mask::splat(true),
            diverged: T::words(|_| Stop::None as u32),
            diverged_step: T::words(|_| 0),
            t_r_hat_at_stop: T::zero(),
        };
        for (w, t_end) in change_times(cfg).into_iter().take(MAX_WINDOWS).enumerate() {
            acc.win_start[w] = step(t0 + t_end - cfg.metrics.ss_window_s);
            acc.win_end[w] = step(t0 + t_end);
            acc.n_windows = w + 1;
        }
        if acc.n_windows > 0 {
            acc.open_window(0);
        }
        acc
    }

    /// Makes window `w` the open one (its sample range and the start of its second half).
    fn open_window(&mut self, w: usize) {
        self.open_start = self.win_start[w];
        self.open_end = self.win_end[w];
        self.open_mid = self.open_start + (self.open_end - self.open_start) / 2;
    }

    /// Checks the bounds, the trips and the start's timeout, then accumulates sample `k`. Returns
    /// which instances still run: one that stops, stops at this sample, before accumulating it.
    #[inline(always)]
    pub fn metrics_step(&mut self, k: u32, s: &Sample<T>) -> T::Mask {
        let live = self.alive;
        let ratio = (s.w_m.abs().max(s.w_m_hat.abs()) * self.inv_bound_speed)
            .max(s.psi_plant.max(s.psi_v).max(s.psi_i) * self.inv_bound_flux)
            .max(s.i_s * self.inv_bound_current);
        self.peak_ratio = T::select(live, self.peak_ratio.max(ratio), self.peak_ratio);
        let speed_out = s.w_m.abs().gt(self.bound_speed) | s.w_m_hat.abs().gt(self.bound_speed);
        let flux_out = s.psi_plant.gt(self.bound_flux) | s.psi_v.gt(self.bound_flux) | s.psi_i.gt(self.bound_flux);
        let current_out = s.i_s.gt(self.bound_current);
        let over_current = s.i_s.gt(self.i_trip);
        let over_flux = s.psi_plant.gt(self.psi_max);
        let start_out = T::word_mask(s.start_stop, |c| c != Stop::None as u32);
        let stops = live & (!s.finite | speed_out | flux_out | current_out | over_current | over_flux | start_out);
        if stops.any() {
            // the first that applies: a runaway, then a trip, then a bound beyond the trips, then the start
            let code = |d: Stop| T::words(|_| d as u32);
            let mut reason = s.start_stop;
            for (hit, d) in [
                (current_out, Stop::Current),
                (flux_out, Stop::Flux),
                (over_flux, Stop::OverFlux),
                (over_current, Stop::OverCurrent),
                (speed_out, Stop::Speed),
                (!s.finite, Stop::NonFinite),
            ] {
                reason = T::select_word(hit, code(d), reason);
            }
            self.diverged = T::select_word(stops, reason, self.diverged);
            self.diverged_step = T::select_word(stops, T::words(|_| k), self.diverged_step);
            self.t_r_hat_at_stop = T::select(stops, s.t_r_hat, self.t_r_hat_at_stop);
            self.alive = live & !stops;
            if !self.alive.any() {
                return self.alive;
            }
        }
        let live = self.alive;
        let add = |acc: T, x: T| T::select(live, acc + x, acc);
        let speed_err = (s.w_m - s.w_ref).abs();
        let est_err = (s.w_m_hat - s.w_m).abs();
        let flux_err = (s.psi_v - s.psi_plant).abs();
        // the outcome class's speed error (signed) and its Schmitt trigger on the high-passed error
        let r = if self.replay { s.w_m_hat - s.w_m } else { s.w_m - s.w_ref };
        let hp = r - self.hp_lp;
        self.hp_lp = add(self.hp_lp, self.hp_rate * hp);
        let up = hp.gt(self.hysteresis);
        let down = (-hp).gt(self.hysteresis);
        let flip = live & ((up & self.schmitt.lt(T::zero())) | (down & self.schmitt.gt(T::zero())));
        let one = T::one();
        self.schmitt = T::select(live & up, one, T::select(live & down, -one, self.schmitt));
        self.tr_active_n = T::select(live & s.tr_active, self.tr_active_n + one, self.tr_active_n);
        // the sample counters count the block's samples; a stopped lane's own counts follow from
        // `diverged_step` (see `outcome`)
        if k >= self.open_start {
            self.open_speed_err = add(self.open_speed_err, speed_err);
            self.open_est_err = add(self.open_est_err, est_err);
            self.open_ref_abs = add(self.open_ref_abs, s.w_ref.abs());
            self.open_flux_err = add(self.open_flux_err, flux_err);
            self.open_err_sum = add(self.open_err_sum, r);
            self.open_r_min = T::select(live, self.open_r_min.min(r), self.open_r_min);
            self.open_r_max = T::select(live, self.open_r_max.max(r), self.open_r_max);
            self.open_w_sum = add(self.open_w_sum, s.w_m);
            self.open_ref_sum = add(self.open_ref_sum, s.w_ref);
            if k >= self.open_mid {
                self.open_est_max_late = T::select(live, self.open_est_max_late.max(est_err), self.open_est_max_late);
            } else {
                self.open_est_max_early =
                    T::select(live, self.open_est_max_early.max(est_err), self.open_est_max_early);
            }
            let at = T::lit((k - self.open_start) as f64);
            let first = flip & self.open_cross_n.lt(T::lit(0.5));
            self.open_cross_first = T::select(first, at, self.open_cross_first);
            self.open_cross_last = T::select(flip, at, self.open_cross_last);
            self.open_cross_n = T::select(flip, self.open_cross_n + one, self.open_cross_n);
            self.open_n += 1;
            if k + 1 >= self.open_end {
                self.flush_window();
            }
        }
        if k >= self.startup_step {
            self.n_after += 1;
            self.speed_err_sq = add(self.speed_err_sq, speed_err * speed_err);
            self.est_err_sq = add(self.est_err_sq, est_err * est_err);
            self.flux_err_sq = add(self.flux_err_sq, flux_err * flux_err);
            self.speed_err_max = T::select(live, self.speed_err_max.max(speed_err), self.speed_err_max);
            self.est_err_max = T::select(live, self.est_err_max.max(est_err), self.est_err_max);
        }
        live
    }
}

impl<T: Real> MetricAcc<T> {
    /// Stores the finished window's sums and moves on to the next window (rare: once per window).
    pub fn flush_window(&mut self) {
        let w = self.win_open as usize;
        self.win_speed_err[w] = self.open_speed_err;
        self.win_est_err[w] = self.open_est_err;
        self.win_ref_abs[w] = self.open_ref_abs;
        self.win_flux_err[w] = self.open_flux_err;
        self.win_n[w] = self.open_n;
        self.win_err_sum[w] = self.open_err_sum;
        self.win_r_min[w] = self.open_r_min;
        self.win_r_max[w] = self.open_r_max;
        self.last_est_max_early = self.open_est_max_early;
        self.last_est_max_late = self.open_est_max_late;
        self.last_w_sum = self.open_w_sum;
        self.last_ref_sum = self.open_ref_sum;
        self.last_cross_n = self.open_cross_n;
        self.last_cross_first = self.open_cross_first;
        self.last_cross_last = self.open_cross_last;
        let big = T::lit(OFF_BOUND);
        self.open_speed_err = T::zero();
        self.open_est_err = T::zero();
        self.open_ref_abs = T::zero();
        self.open_flux_err = T::zero();
        self.open_n = 0;
        self.open_err_sum = T::zero();
        self.open_r_min = big;
        self.open_r_max = -big;
        self.open_est_max_early = T::zero();
        self.open_est_max_late = T::zero();
        self.open_w_sum = T::zero();
        self.open_ref_sum = T::zero();
        self.open_cross_n = T::zero();
        self.open_cross_first = T::zero();
        self.open_cross_last = T::zero();
        self.win_open += 1;
        if (self.win_open as usize) < self.n_windows {
            self.open_window(self.win_open as usize);
        } else {
            self.open_start = u32::MAX;
            self.open_end = u32::MAX;
            self.open_mid = u32::MAX;
        }
    }
}

/// One steady-state window's result.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct WindowMetrics {
    pub t_start_s: f64,
    pub t_end_s: f64,
    /// `mean|ω_m − ω*|` in % of mean |ω*|; NaN (null in JSON) when the window was not reached.
    pub speed_err_pct: f64,
    /// `mean|ω̂_m − ω_m|` in % of mean |ω*|.
    pub est_err_pct: f64,
    /// `mean| |ψ_v| − |ψ_r| |` (Wb).
    pub flux_err_wb: f64,
    /// `|mean(ω_m − ω*)|` in % of mean |ω*|: the offset, without the ripple.
    pub speed_err_mean_pct: f64,
    /// Peak-to-peak of ω_m − ω* in % of the rated speed: the ripple.
    pub speed_ripple_pp_pct: f64,
}

/// What one instance reports.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Outcome {
    pub windows: Vec<WindowMetrics>,
    /// Largest steady-state errors over the windows (%).
    pub ss_speed_err_max_pct: f64,
    pub ss_est_err_max_pct: f64,
    /// Largest signed-mean speed error and largest speed ripple over the windows (%, the windows').
    pub ss_speed_err_mean_pct: f64,
    pub ss_speed_ripple_pp_pct: f64,
    /// After start-up (rad/s, mechanical).
    pub speed_err_rms_rad_s: f64,
    pub speed_err_max_rad_s: f64,
    pub est_err_rms_rad_s: f64,
    pub est_err_max_rad_s: f64,
    pub flux_err_rms_wb: f64,
    pub t_r_actual_s: f64,
    pub t_r_hat_final_s: f64,
    /// `(T̂_r − T_r)/T_r` in %.
    pub t_r_err_pct: f64,
    /// How long the T_r law adapted (s; 0 when it never did or is off).
    pub t_r_law_active_s: f64,
    /// The outcome class, why, and when it was decided (s).
    pub outcome: OutcomeClass,
    pub outcome_reason: Reason,
    pub outcome_at_s: f64,
    /// A limit cycle's dominant frequency in the last window (Hz; NaN with fewer than three
    /// transitions of the trigger).
    pub ripple_freq_hz: f64,
    /// `runaway` or `tripped`.
    pub diverged: bool,
    /// Why the run was stopped (`none` when it ran to the end).
    pub stop: Stop,
    /// Time of the first out-of-bound sample or the decision (NaN when not diverged).
    pub diverged_at_s: f64,
    pub steps_run: u64,
    /// Largest ratio of |ω|, |ψ| or |i_s| to its divergence bound over the run (> 1 when diverged).
    pub peak_bound_ratio: f64,
    /// When the loop closed on ω̂ (s): 0 without a start-up aid, the hand-over time with one; NaN when
    /// it never did (an aid that never handed over, or not sensorless).
    pub handover_at_s: f64,
    /// The scenario's t = 0 (s): the end of the start sequence (0 for an immediate start).
    pub scenario_t0_s: f64,
}

impl Outcome {
    /// The class in words, with when and why: `runaway (speed bound) at 0.0665 s`, `limit_cycle at
    /// 5.0 Hz, ripple 19.8 % of rated speed`, `settled`.
    pub fn headline(&self) -> String {
        let class = self.outcome.name();
        match self.outcome {
            OutcomeClass::Settled => class.into(),
            OutcomeClass::LimitCycle => {
                let f = if self.ripple_freq_hz.is_finite() {
                    format!(" at {:.1} Hz", self.ripple_freq_hz)
                } else {
                    " (slower than the window)".into()
                };
                let pp = self.windows.last().map_or(f64::NAN, |w| w.speed_ripple_pp_pct);
                format!("{class}{f}, ripple {pp:.2} % of rated speed peak-to-peak in the last window")
            }
            _ => format!("{class} ({}) at {:.4} s", self.outcome_reason.words(), self.outcome_at_s),
        }
    }

    /// Blanks (NaN, an empty cell) the metrics that do not apply to a run's controller mode: a
    /// replayed voltage follows no speed reference, so its speed errors and the errors in % of the
    /// reference mean nothing; the estimation errors in rad/s, flux and T_r metrics stay.
    pub fn keep_applicable(&mut self, mode: crate::params::ControlMode) {
        if mode != crate::params::ControlMode::Replay {
            return;
        }
        self.ss_speed_err_max_pct = f64::NAN;
        self.ss_est_err_max_pct = f64::NAN;
        self.ss_speed_err_mean_pct = f64::NAN;
        self.ss_speed_ripple_pp_pct = f64::NAN;
        self.speed_err_rms_rad_s = f64::NAN;
        self.speed_err_max_rad_s = f64::NAN;
        for w in &mut self.windows {
            w.speed_err_pct = f64::NAN;
            w.est_err_pct = f64::NAN;
            w.speed_err_mean_pct = f64::NAN;
            w.speed_ripple_pp_pct = f64::NAN;
        }
    }
}

impl<T: Real> MetricAcc<T> {
    /// The outcome of instance `lane`: `t_r_hat_s` is its T̂_r now, `k` the block's sample count (a
    /// stopped instance reports its values at the sample it stopped at), `level_rad_s` the ripple
    /// level and `rated_rad_s` the rated speed.
    pub fn outcome(
        &self,
        lane: usize,
        t_s_s: f64,
        t_r_actual_s: f64,
        t_r_hat_s: f64,
        k: u32,
        level_rad_s: f64,
        rated_rad_s: f64,
    ) -> Outcome {
        let code = T::word_lane(self.diverged, lane);
        let stopped = code != Stop::None as u32;
        let stop = if stopped { T::word_lane(self.diverged_step, lane) } else { k };
        let t_r_hat_s = if stopped { self.t_r_hat_at_stop.lane(lane) } else { t_r_hat_s };
        let mut windows = Vec::new();
        let mut last_full = None;
        for w in 0..self.n_windows {
            // samples this instance accumulated: the block's, up to the one it stopped at
            let n_w = self.win_n[w].min(stop.saturating_sub(self.win_start[w]));
            let n = n_w as f64;
            let full = n_w == self.win_end[w] - self.win_start[w] && n > 0.0;
            let ref_mean = (self.win_ref_abs[w].lane(lane) / n).max(self.ref_floor.lane(lane));
            let pct = |s: T| if full { 100.0 * s.lane(lane) / n / ref_mean } else { f64::NAN };
            let ripple = self.win_r_max[w].lane(lane) - self.win_r_min[w].lane(lane);
            if full {
                last_full = Some(w);
            }
            windows.push(WindowMetrics {
                t_start_s: self.win_start[w] as f64 * t_s_s,
                t_end_s: self.win_end[w] as f64 * t_s_s,
                speed_err_pct: pct(self.win_speed_err[w]),
                est_err_pct: pct(self.win_est_err[w]),
                flux_err_wb: if full { self.win_flux_err[w].lane(lane) / n } else { f64::NAN },
                speed_err_mean_pct: if full { pct(self.win_err_sum[w]).abs() } else { f64::NAN },
                speed_ripple_pp_pct: if full { 100.0 * ripple / rated_rad_s } else { f64::NAN },
            });
        }
        // NaN windows (not reached) are skipped; NaN when none was reached.
        let worst =
            |f: fn(&WindowMetrics) -> f64| windows.iter().map(f).filter(|x| !x.is_nan()).fold(f64::NAN, f64::max);
        let n_after = self.n_after.min(stop.saturating_sub(self.startup_step));
        let n = (n_after as f64).max(1.0);
        let nan_if_none = |x: f64| if n_after == 0 { f64::NAN } else { x };
        // the last window, when the run reached its end (the last flushed window is the last one)
        let last = match last_full {
            Some(w) if !stopped && w + 1 == self.n_windows => Some(super::classify::LastWindow {
                n: (self.win_end[w] - self.win_start[w]) as f64,
                est_max_early: self.last_est_max_early.lane(lane),
                est_max_late: self.last_est_max_late.lane(lane),
                r_min: self.win_r_min[w].lane(lane),
                r_max: self.win_r_max[w].lane(lane),
                w_sum: self.last_w_sum.lane(lane),
                ref_sum: self.last_ref_sum.lane(lane),
                cross_n: self.last_cross_n.lane(lane),
                cross_first: self.last_cross_first.lane(lane),
                cross_last: self.last_cross_last.lane(lane),
            }),
            _ => None,
        };
        let c = super::classify::classify(Stop::from_code(code), last.as_ref(), level_rad_s, t_s_s);
        let outcome_at_s = if stopped { stop as f64 * t_s_s } else { k as f64 * t_s_s };
        let diverged = c.class.diverged();
        Outcome {
            ss_speed_err_max_pct: worst(|w| w.speed_err_pct),
            ss_est_err_max_pct: worst(|w| w.est_err_pct),
            ss_speed_err_mean_pct: worst(|w| w.speed_err_mean_pct),
            ss_speed_ripple_pp_pct: worst(|w| w.speed_ripple_pp_pct),
            windows,
            speed_err_rms_rad_s: nan_if_none((self.speed_err_sq.lane(lane) / n).sqrt()),
            speed_err_max_rad_s: nan_if_none(self.speed_err_max.lane(lane)),
            est_err_rms_rad_s: nan_if_none((self.est_err_sq.lane(lane) / n).sqrt()),
            est_err_max_rad_s: nan_if_none(self.est_err_max.lane(lane)),
            flux_err_rms_wb: nan_if_none((self.flux_err_sq.lane(lane) / n).sqrt()),
            t_r_actual_s,
            t_r_hat_final_s: t_r_hat_s,
            t_r_err_pct: 100.0 * (t_r_hat_s - t_r_actual_s) / t_r_actual_s,
            t_r_law_active_s: self.tr_active_n.lane(lane) * t_s_s,
            outcome: c.class,
            outcome_reason: c.reason,
            outcome_at_s,
            ripple_freq_hz: c.freq_hz,
            diverged,
            stop: Stop::from_code(code),
            diverged_at_s: if diverged { outcome_at_s } else { f64::NAN },
            steps_run: stop as u64,
            peak_bound_ratio: self.peak_ratio.lane(lane),
            handover_at_s: f64::NAN,
            scenario_t0_s: 0.0,
        }
    }
}

pub use super::classify::{OutcomeClass, Reason, Stop};
