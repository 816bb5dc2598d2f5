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
        0.0 => OFF_BOUND,
        _ => (2.5 * rated_current_a(cfg)).max(TRIP_MARGIN_OVER_LIMIT * current_limit_a(cfg)),
    }
}

/// The flux trip level (Wb): as set, or 1.5·ψ_r*; [`OFF_BOUND`] when off.
pub fn psi_max_wb(cfg: &Config) -> f64 {
    match cfg.protection.psi_max_wb {
        x if x > 0.0 => x,
        0.0 => OFF_BOUND,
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
    /// Each window's sums, flushed from the open window's when it ends: Σ|ω_m − ω*|, Σ|ω̂_m − ω_m|,
    /// Σ|ω*|, Σ| |ψ_v| − |ψ_r| |, the samples.
    pub win_speed_err: [T; MAX_WINDOWS] => state [f32; MAX_WINDOWS],
    pub win_est_err: [T; MAX_WINDOWS] => state [f32; MAX_WINDOWS],
    pub win_ref_abs: [T; MAX_WINDOWS] => state [f32; MAX_WINDOWS],
    pub win_flux_err: [T; MAX_WINDOWS] => state [f32; MAX_WINDOWS],
    pub win_n: [u32; MAX_WINDOWS] => state [u32; MAX_WINDOWS],
    /// Σ(ω_m − ω*) (signed), the least and largest ω_m − ω* (in replay: ω̂_m − ω_m), Σω*.
    pub win_err_sum: [T; MAX_WINDOWS] => state [f32; MAX_WINDOWS],
    pub win_r_min: [T; MAX_WINDOWS] => state [f32; MAX_WINDOWS],
    pub win_r_max: [T; MAX_WINDOWS] => state [f32; MAX_WINDOWS],
    pub win_ref_sum: [T; MAX_WINDOWS] => state [f32; MAX_WINDOWS],
    /// The largest |ω̂_m − ω_m| in the first and in the second half.
    pub win_est_max_early: [T; MAX_WINDOWS] => state [f32; MAX_WINDOWS],
    pub win_est_max_late: [T; MAX_WINDOWS] => state [f32; MAX_WINDOWS],
    /// The Schmitt triggers' dominant frequency in cycles per sample, (n − 1)/(2·(last − first)) of
    /// their n transitions (0: fewer than three), on the speed error and on the estimate ω̂_m − ω*.
    pub win_cycle: [T; MAX_WINDOWS] => state [f32; MAX_WINDOWS],
    pub win_est_cycle: [T; MAX_WINDOWS] => state [f32; MAX_WINDOWS],
    /// The peak-to-peak of ω̂_m − ω*.
    pub win_est_pp: [T; MAX_WINDOWS] => state [f32; MAX_WINDOWS],
    /// The peak-to-peaks of ω_m − ω* and of ω̂_m − ω* over the second half (a cycle holds them, a
    /// decaying transient does not).
    pub win_r_pp_late: [T; MAX_WINDOWS] => state [f32; MAX_WINDOWS],
    pub win_e_pp_late: [T; MAX_WINDOWS] => state [f32; MAX_WINDOWS],
    /// Σ|Δ²ω̂_m|/4 and Σ|Δ²i_T*|/4: the sample-rate (f_s/2) components.
    pub win_p2_w: [T; MAX_WINDOWS] => state [f32; MAX_WINDOWS],
    pub win_p2_i: [T; MAX_WINDOWS] => state [f32; MAX_WINDOWS],
    /// Σ|ψ_r| of the machine; samples with the speed PI at its limit, with the voltage limited.
    pub win_psi: [T; MAX_WINDOWS] => state [f32; MAX_WINDOWS],
    pub win_i_lim: [T; MAX_WINDOWS] => state [f32; MAX_WINDOWS],
    pub win_u_lim: [T; MAX_WINDOWS] => state [f32; MAX_WINDOWS],
    /// ΣT̂_r over the first and over the second half.
    pub win_tr_early: [T; MAX_WINDOWS] => state [f32; MAX_WINDOWS],
    pub win_tr_late: [T; MAX_WINDOWS] => state [f32; MAX_WINDOWS],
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
    pub open_ref_sum: T => state f32,
    pub open_est_max_early: T => state f32,
    pub open_est_max_late: T => state f32,
    pub open_cross_n: T => state f32,
    pub open_cross_first: T => state f32,
    pub open_cross_last: T => state f32,
    pub open_e_min: T => state f32,
    pub open_e_max: T => state f32,
    pub open_ecross_n: T => state f32,
    pub open_ecross_first: T => state f32,
    pub open_ecross_last: T => state f32,
    pub open_p2_w: T => state f32,
    pub open_p2_i: T => state f32,
    pub open_psi: T => state f32,
    pub open_i_lim: T => state f32,
    pub open_u_lim: T => state f32,
    pub open_tr_early: T => state f32,
    pub open_tr_late: T => state f32,
    pub open_r_min_late: T => state f32,
    pub open_r_max_late: T => state f32,
    pub open_e_min_late: T => state f32,
    pub open_e_max_late: T => state f32,
    /// The speed error is the estimation error ω̂_m − ω_m instead (replay: no reference).
    pub replay: bool,
    /// The high-passes' low-pass states (speed error, estimate) and rate T_s/τ, the triggers' states
    /// (±1, 0 before the first excursion) and hysteresis (rad/s).
    pub hp_lp: T => state f32,
    pub ehp_lp: T => state f32,
    pub hp_rate: T => param f32,
    pub schmitt: T => state f32,
    pub eschmitt: T => state f32,
    pub hysteresis: T => param f32,
    /// ω̂_m and i_T* of the two samples before (the second differences' history).
    pub w_hat_1: T => state f32,
    pub w_hat_2: T => state f32,
    pub i_t_1: T => state f32,
    pub i_t_2: T => state f32,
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
    /// The controller's last output (the sample before): i_sT*, its speed PI at the limit, its voltage
    /// limited.
    pub i_t_ref: T,
    pub i_limited: T::Mask,
    pub u_limited: T::Mask,
}

/// What an instance's outcome is judged against (host-only): its true T_r, the levels of
/// docs/method.md §6.1 and the flux reference (Wb). A block keeps lane 0's, for its snapshot; each
/// lane is judged by its own, which the callers pass to `Instance::lane_outcome`.
#[derive(Clone, Copy, Debug)]
pub struct Judging {
    pub t_r_actual_s: f64,
    pub levels: Levels,
    pub psi_ref_wb: f64,
}

/// The levels a run of `cfg` is judged by (docs/method.md §6.1).
pub fn levels(cfg: &Config) -> Levels {
    use crate::params::ControlMode;
    let rated = cfg.machine.rated_speed_rad_s;
    let ripple = ripple_level_rad_s(cfg);
    let n = &cfg.nominal;
    // the speed PI's proportional gain (controller.rs): 2·ω_n·J/k_t
    let k_t = 1.5 * cfg.machine.pole_pairs * n.l_m_h / n.l_r_h * cfg.controller.psi_r_ref_wb;
    let kp_speed = 2.0 * 2.0 * std::f64::consts::PI * cfg.controller.speed_bw_hz * n.j_kgm2 / k_t;
    let mode = cfg.controller.mode;
    Levels {
        t_s_s: cfg.sim.t_s_s,
        rated_rad_s: rated,
        ripple_rad_s: ripple,
        ripple_i_t_a: kp_speed * ripple,
        wrong_speed_rad_s: 0.01 * cfg.metrics.wrong_speed_pct * rated,
        flux_off: 0.01 * cfg.metrics.flux_off_pct,
        tr_moving: 0.01 * cfg.metrics.tr_moving_pct,
        t_r_bounds: (cfg.trid.method != crate::params::TrIdMethod::Off)
            .then_some((cfg.trid.t_r_min_s, cfg.trid.t_r_max_s)),
        judges_drive: matches!(mode, ControlMode::Sensorless | ControlMode::ObserverOnly),
        replay: mode == ControlMode::Replay,
        sensorless: mode == ControlMode::Sensorless,
    }
}

impl<T: Real> MetricAcc<T> {
    pub fn new(cfg: &Config) -> Self {
        let t_s = cfg.sim.t_s_s;
        let step = |t: f64| (t / t_s).round() as u32;
        // scenario times count from the end of the start sequence
        let t0 = super::start_sequence::offset_s(cfg);
        let big = T::lit(OFF_BOUND);
        let level = ripple_level_rad_s(cfg);
        let z = T::zero();
        let mut acc = Self {
            n_windows: 0,
            win_start: [0; MAX_WINDOWS],
            win_end: [0; MAX_WINDOWS],
            win_speed_err: [z; MAX_WINDOWS],
            win_est_err: [z; MAX_WINDOWS],
            win_ref_abs: [z; MAX_WINDOWS],
            win_flux_err: [z; MAX_WINDOWS],
            win_n: [0; MAX_WINDOWS],
            win_err_sum: [z; MAX_WINDOWS],
            win_r_min: [big; MAX_WINDOWS],
            win_r_max: [-big; MAX_WINDOWS],
            win_ref_sum: [z; MAX_WINDOWS],
            win_est_max_early: [z; MAX_WINDOWS],
            win_est_max_late: [z; MAX_WINDOWS],
            win_cycle: [z; MAX_WINDOWS],
            win_est_cycle: [z; MAX_WINDOWS],
            win_est_pp: [z; MAX_WINDOWS],
            win_r_pp_late: [z; MAX_WINDOWS],
            win_e_pp_late: [z; MAX_WINDOWS],
            win_p2_w: [z; MAX_WINDOWS],
            win_p2_i: [z; MAX_WINDOWS],
            win_psi: [z; MAX_WINDOWS],
            win_i_lim: [z; MAX_WINDOWS],
            win_u_lim: [z; MAX_WINDOWS],
            win_tr_early: [z; MAX_WINDOWS],
            win_tr_late: [z; MAX_WINDOWS],
            win_open: 0,
            open_start: u32::MAX,
            open_end: u32::MAX,
            open_speed_err: z,
            open_est_err: z,
            open_ref_abs: z,
            open_flux_err: z,
            open_n: 0,
            open_mid: u32::MAX,
            open_err_sum: z,
            open_r_min: big,
            open_r_max: -big,
            open_ref_sum: z,
            open_est_max_early: z,
            open_est_max_late: z,
            open_cross_n: z,
            open_cross_first: z,
            open_cross_last: z,
            open_e_min: big,
            open_e_max: -big,
            open_ecross_n: z,
            open_ecross_first: z,
            open_ecross_last: z,
            open_p2_w: z,
            open_p2_i: z,
            open_psi: z,
            open_i_lim: z,
            open_u_lim: z,
            open_tr_early: z,
            open_tr_late: z,
            open_r_min_late: big,
            open_r_max_late: -big,
            open_e_min_late: big,
            open_e_max_late: -big,
            replay: cfg.controller.mode == crate::params::ControlMode::Replay,
            hp_lp: z,
            ehp_lp: z,
            hp_rate: T::lit(t_s / (HIGH_PASS_TAU_PER_WINDOW * cfg.metrics.ss_window_s)),
            schmitt: z,
            eschmitt: z,
            hysteresis: T::lit(HYSTERESIS_PER_LEVEL * level),
            w_hat_1: z,
            w_hat_2: z,
            i_t_1: z,
            i_t_2: z,
            tr_active_n: z,
            startup_step: step(t0 + cfg.metrics.startup_s),
            n_after: 0,
            speed_err_sq: z,
            est_err_sq: z,
            flux_err_sq: z,
            speed_err_max: z,
            est_err_max: z,
            bound_speed: T::lit(cfg.metrics.div_speed_factor * cfg.machine.rated_speed_rad_s),
            bound_flux: T::lit(cfg.metrics.div_flux_factor * cfg.controller.psi_r_ref_wb),
            bound_current: T::lit(cfg.metrics.div_current_a),
            inv_bound_speed: T::lit(1.0 / (cfg.metrics.div_speed_factor * cfg.machine.rated_speed_rad_s)),
            inv_bound_flux: T::lit(1.0 / (cfg.metrics.div_flux_factor * cfg.controller.psi_r_ref_wb)),
            inv_bound_current: T::lit(1.0 / cfg.metrics.div_current_a),
            peak_ratio: z,
            i_trip: T::lit(i_trip_a(cfg)),
            psi_max: T::lit(psi_max_wb(cfg)),
            ref_floor: T::lit(0.01 * cfg.machine.rated_speed_rad_s),
            alive: T::Mask::splat(true),
            diverged: T::words(|_| Stop::None as u32),
            diverged_step: T::words(|_| 0),
            t_r_hat_at_stop: z,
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
        // the outcome class's speed error (signed) and its Schmitt trigger on the high-passed error;
        // the estimate against the reference and its own trigger
        let r = if self.replay { s.w_m_hat - s.w_m } else { s.w_m - s.w_ref };
        let e = s.w_m_hat - s.w_ref;
        let one = T::one();
        let (flip, hp_lp, schmitt) = schmitt_step(r, self.hp_lp, self.schmitt, self.hp_rate, self.hysteresis, live);
        let (eflip, ehp_lp, eschmitt) =
            schmitt_step(e, self.ehp_lp, self.eschmitt, self.hp_rate, self.hysteresis, live);
        (self.hp_lp, self.schmitt, self.ehp_lp, self.eschmitt) = (hp_lp, schmitt, ehp_lp, eschmitt);
        // the sample-rate components: |Δ²x|/4 is a (−1)^k oscillation's amplitude
        let quarter = T::lit(0.25);
        let p2_w = (s.w_m_hat - (self.w_hat_1 + self.w_hat_1) + self.w_hat_2).abs() * quarter;
        let p2_i = (s.i_t_ref - (self.i_t_1 + self.i_t_1) + self.i_t_2).abs() * quarter;
        self.w_hat_2 = T::select(live, self.w_hat_1, self.w_hat_2);
        self.w_hat_1 = T::select(live, s.w_m_hat, self.w_hat_1);
        self.i_t_2 = T::select(live, self.i_t_1, self.i_t_2);
        self.i_t_1 = T::select(live, s.i_t_ref, self.i_t_1);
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
            self.open_ref_sum = add(self.open_ref_sum, s.w_ref);
            self.open_e_min = T::select(live, self.open_e_min.min(e), self.open_e_min);
            self.open_e_max = T::select(live, self.open_e_max.max(e), self.open_e_max);
            self.open_p2_w = add(self.open_p2_w, p2_w);
            self.open_p2_i = add(self.open_p2_i, p2_i);
            self.open_psi = add(self.open_psi, s.psi_plant);
            self.open_i_lim = T::select(live & s.i_limited, self.open_i_lim + one, self.open_i_lim);
            self.open_u_lim = T::select(live & s.u_limited, self.open_u_lim + one, self.open_u_lim);
            if k >= self.open_mid {
                self.open_est_max_late = T::select(live, self.open_est_max_late.max(est_err), self.open_est_max_late);
                self.open_tr_late = add(self.open_tr_late, s.t_r_hat);
                self.open_r_min_late = T::select(live, self.open_r_min_late.min(r), self.open_r_min_late);
                self.open_r_max_late = T::select(live, self.open_r_max_late.max(r), self.open_r_max_late);
                self.open_e_min_late = T::select(live, self.open_e_min_late.min(e), self.open_e_min_late);
                self.open_e_max_late = T::select(live, self.open_e_max_late.max(e), self.open_e_max_late);
            } else {
                self.open_est_max_early =
                    T::select(live, self.open_est_max_early.max(est_err), self.open_est_max_early);
                self.open_tr_early = add(self.open_tr_early, s.t_r_hat);
            }
            let at = T::lit((k - self.open_start) as f64);
            let first = flip & self.open_cross_n.lt(T::lit(0.5));
            self.open_cross_first = T::select(first, at, self.open_cross_first);
            self.open_cross_last = T::select(flip, at, self.open_cross_last);
            self.open_cross_n = T::select(flip, self.open_cross_n + one, self.open_cross_n);
            let efirst = eflip & self.open_ecross_n.lt(T::lit(0.5));
            self.open_ecross_first = T::select(efirst, at, self.open_ecross_first);
            self.open_ecross_last = T::select(eflip, at, self.open_ecross_last);
            self.open_ecross_n = T::select(eflip, self.open_ecross_n + one, self.open_ecross_n);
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

/// One step of a Schmitt trigger on the high-passed `x`: (flipped, the high-pass's low-pass state,
/// the trigger's state), each kept where `live` is false.
#[inline(always)]
fn schmitt_step<T: Real>(x: T, lp: T, state: T, rate: T, hysteresis: T, live: T::Mask) -> (T::Mask, T, T) {
    let hp = x - lp;
    let lp = T::select(live, lp + rate * hp, lp);
    let up = hp.gt(hysteresis);
    let down = (-hp).gt(hysteresis);
    let flip = live & ((up & state.lt(T::zero())) | (down & state.gt(T::zero())));
    let state = T::select(live & up, T::one(), T::select(live & down, -T::one(), state));
    (flip, lp, state)
}

/// A trigger's dominant frequency in cycles per sample from its `n` transitions between samples
/// `first` and `last`: (n − 1)/(2·(last − first)), 0 for fewer than three (the shader's twin).
#[inline(always)]
fn cycles_per_sample<T: Real>(n: T, first: T, last: T) -> T {
    let some = n.gt(T::lit(2.5)) & last.gt(first);
    let span = T::select(some, last - first, T::one());
    T::select(some, (n - T::one()) / (span + span), T::zero())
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
        self.win_ref_sum[w] = self.open_ref_sum;
        self.win_est_max_early[w] = self.open_est_max_early;
        self.win_est_max_late[w] = self.open_est_max_late;
        self.win_cycle[w] = cycles_per_sample(self.open_cross_n, self.open_cross_first, self.open_cross_last);
        self.win_est_cycle[w] = cycles_per_sample(self.open_ecross_n, self.open_ecross_first, self.open_ecross_last);
        self.win_est_pp[w] = self.open_e_max - self.open_e_min;
        self.win_r_pp_late[w] = self.open_r_max_late - self.open_r_min_late;
        self.win_e_pp_late[w] = self.open_e_max_late - self.open_e_min_late;
        self.win_p2_w[w] = self.open_p2_w;
        self.win_p2_i[w] = self.open_p2_i;
        self.win_psi[w] = self.open_psi;
        self.win_i_lim[w] = self.open_i_lim;
        self.win_u_lim[w] = self.open_u_lim;
        self.win_tr_early[w] = self.open_tr_early;
        self.win_tr_late[w] = self.open_tr_late;
        let (big, z) = (T::lit(OFF_BOUND), T::zero());
        self.open_speed_err = z;
        self.open_est_err = z;
        self.open_ref_abs = z;
        self.open_flux_err = z;
        self.open_n = 0;
        self.open_err_sum = z;
        self.open_r_min = big;
        self.open_r_max = -big;
        self.open_ref_sum = z;
        self.open_est_max_early = z;
        self.open_est_max_late = z;
        self.open_cross_n = z;
        self.open_cross_first = z;
        self.open_cross_last = z;
        self.open_e_min = big;
        self.open_e_max = -big;
        self.open_ecross_n = z;
        self.open_ecross_first = z;
        self.open_ecross_last = z;
        self.open_p2_w = z;
        self.open_p2_i = z;
        self.open_psi = z;
        self.open_i_lim = z;
        self.open_u_lim = z;
        self.open_tr_early = z;
        self.open_tr_late = z;
        self.open_r_min_late = big;
        self.open_r_max_late = -big;
        self.open_e_min_late = big;
        self.open_e_max_late = -big;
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

/// What one instance reports.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Outcome {
    /// Every steady-state window as measured, with its verdict where it was judged.
    pub windows: Vec<WindowMetrics>,
    /// Largest steady-state errors over the judged windows (%; NaN unless the run settled).
    pub ss_speed_err_max_pct: f64,
    pub ss_est_err_max_pct: f64,
    /// The same in % of the rated speed.
    pub ss_speed_err_max_pct_rated: f64,
    pub ss_est_err_max_pct_rated: f64,
    /// Largest signed-mean speed error and largest speed ripple over the judged windows (%, the
    /// windows'; NaN unless the run settled).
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
    /// The outcome class, why, when it was decided (s: the stop, the end of the deciding window, or
    /// for a settled run the end of the run) and the deciding window (1-based; None for a stop).
    pub outcome: OutcomeClass,
    pub outcome_reason: Reason,
    pub outcome_at_s: f64,
    pub outcome_window: Option<u32>,
    /// A settled run's flags (deviations below a class's level, in any judged window).
    pub outcome_flags: Vec<Flag>,
    /// A limit cycle's dominant frequency in its window (Hz; NaN with fewer than three transitions
    /// of the trigger; f_s/2 for `period2`).
    pub ripple_freq_hz: f64,
    /// A limit cycle's peak-to-peak in the quantity that cycles, in % of the rated speed.
    pub cycle_pp_pct_rated: f64,
    /// A failed window's mean speed error ω_m − ω* (signed) and largest |ω_m − ω*|, in % of the rated
    /// speed (NaN for a settled run or a stop).
    pub fail_speed_err_pct_rated: f64,
    pub fail_speed_err_peak_pct_rated: f64,
    /// The deciding window's (settled: the last judged window's) flux ratio, limit shares and T̂_r
    /// motion.
    pub psi_r_ratio: f64,
    pub i_limit_share: f64,
    pub u_limit_share: f64,
    pub t_r_move_pct: f64,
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
    /// 5.0 Hz, …`, `settled`.
    pub fn headline(&self) -> String {
        let class = self.outcome.name();
        let window = self.outcome_window.map(|w| format!(" in window {w}")).unwrap_or_default();
        match self.outcome {
            OutcomeClass::Settled => {
                if self.outcome_flags.is_empty() {
                    class.into()
                } else {
                    format!("{class} (flags: {})", self.flag_names())
                }
            }
            OutcomeClass::LimitCycle => {
                let f = if self.ripple_freq_hz.is_finite() {
                    format!(" at {:.1} Hz", self.ripple_freq_hz)
                } else {
                    " (slower than the window)".into()
                };
                let what = match self.outcome_reason {
                    Reason::Period2 => "of ω̂ sample to sample",
                    Reason::EstimateRipple => "of the estimate (the shaft steady)",
                    _ => "of the speed",
                };
                format!(
                    "{class}{f}, {:.2} % of rated speed peak-to-peak {what}{window} (to {:.4} s)",
                    self.cycle_pp_pct_rated, self.outcome_at_s
                )
            }
            OutcomeClass::WrongSpeed | OutcomeClass::Unsettled => {
                let detail = match self.outcome_reason {
                    Reason::FluxOff => format!("|ψ_r| = {:.2} ψ_r*", self.psi_r_ratio),
                    Reason::TrMoving => format!("T̂_r moving {:+.1} % per window", self.t_r_move_pct),
                    Reason::TrAtBound => format!("T̂_r = {:.4} s", self.t_r_hat_final_s),
                    _ => format!("mean speed error {:+.2} % of rated speed", self.fail_speed_err_pct_rated),
                };
                format!("{class} ({}: {detail}){window} (to {:.4} s)", self.outcome_reason.words(), self.outcome_at_s)
            }
            _ => format!("{class} ({}) at {:.4} s", self.outcome_reason.words(), self.outcome_at_s),
        }
    }

    /// The flags joined by `;` (results) — empty when none.
    pub fn flag_names(&self) -> String {
        self.outcome_flags.iter().map(|f| f.name()).collect::<Vec<_>>().join(";")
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
        self.ss_speed_err_max_pct_rated = f64::NAN;
        self.ss_speed_err_mean_pct = f64::NAN;
        self.ss_speed_ripple_pp_pct = f64::NAN;
        self.speed_err_rms_rad_s = f64::NAN;
        self.speed_err_max_rad_s = f64::NAN;
        self.fail_speed_err_pct_rated = f64::NAN;
        self.fail_speed_err_peak_pct_rated = f64::NAN;
        for w in &mut self.windows {
            w.speed_err_pct = f64::NAN;
            w.est_err_pct = f64::NAN;
            w.speed_err_mean_pct = f64::NAN;
            w.speed_ripple_pp_pct = f64::NAN;
        }
    }
}

impl<T: Real> MetricAcc<T> {
    /// The windows of instance `lane` as measured (unjudged): `k` the block's sample count (a stopped
    /// instance reports its values at the sample it stopped at), `rated_rad_s` the rated speed,
    /// `psi_ref_wb` the flux reference.
    pub fn windows(&self, lane: usize, t_s_s: f64, k: u32, rated_rad_s: f64, psi_ref_wb: f64) -> Vec<WindowMetrics> {
        let stopped = T::word_lane(self.diverged, lane) != Stop::None as u32;
        let stop = if stopped { T::word_lane(self.diverged_step, lane) } else { k };
        let l = |x: T| x.lane(lane);
        (0..self.n_windows)
            .map(|w| {
                // samples this instance accumulated: the block's, up to the one it stopped at
                let n_w = self.win_n[w].min(stop.saturating_sub(self.win_start[w]));
                let len = self.win_end[w] - self.win_start[w];
                let complete = n_w == len && n_w > 0;
                let n = len as f64;
                let v = |x: f64| if complete { x } else { f64::NAN };
                let ref_mean_abs = (l(self.win_ref_abs[w]) / n).max(l(self.ref_floor));
                let pct = |x: T| v(100.0 * l(x) / n / ref_mean_abs);
                let ripple = l(self.win_r_max[w]) - l(self.win_r_min[w]);
                let half = (len / 2) as f64;
                let (tr_early, tr_late) = (l(self.win_tr_early[w]) / half, l(self.win_tr_late[w]) / (n - half));
                let hz = |c: T| if l(c) > 0.0 { l(c) / t_s_s } else { f64::NAN };
                WindowMetrics {
                    t_start_s: self.win_start[w] as f64 * t_s_s,
                    t_end_s: self.win_end[w] as f64 * t_s_s,
                    complete,
                    speed_err_pct: pct(self.win_speed_err[w]),
                    speed_err_rad_s: v(l(self.win_speed_err[w]) / n),
                    est_err_rad_s: v(l(self.win_est_err[w]) / n),
                    est_err_pct: pct(self.win_est_err[w]),
                    flux_err_wb: v(l(self.win_flux_err[w]) / n),
                    speed_err_mean_pct: v(pct(self.win_err_sum[w]).abs()),
                    speed_ripple_pp_pct: v(100.0 * ripple / rated_rad_s),
                    speed_err_mean_rad_s: v(l(self.win_err_sum[w]) / n),
                    ref_mean_rad_s: v(l(self.win_ref_sum[w]) / n),
                    speed_err_peak_rad_s: v(l(self.win_r_max[w]).abs().max(l(self.win_r_min[w]).abs())),
                    speed_ripple_pp_rad_s: v(ripple),
                    est_err_early_max_rad_s: v(l(self.win_est_max_early[w])),
                    est_err_late_max_rad_s: v(l(self.win_est_max_late[w])),
                    cycle_hz: v(hz(self.win_cycle[w])),
                    est_cycle_hz: v(hz(self.win_est_cycle[w])),
                    est_swing_pp_rad_s: v(l(self.win_est_pp[w])),
                    speed_ripple_late_pp_rad_s: v(l(self.win_r_pp_late[w])),
                    est_swing_late_pp_rad_s: v(l(self.win_e_pp_late[w])),
                    period2_w_hat_rad_s: v(l(self.win_p2_w[w]) / n),
                    period2_i_t_ref_a: v(l(self.win_p2_i[w]) / n),
                    psi_r_ratio: v(l(self.win_psi[w]) / n / psi_ref_wb),
                    i_limit_share: v(l(self.win_i_lim[w]) / n),
                    u_limit_share: v(l(self.win_u_lim[w]) / n),
                    t_r_move_pct: v(200.0 * (tr_late - tr_early) / tr_late),
                    judged: false,
                    verdict: None,
                    reason: Reason::None,
                    flags: Vec::new(),
                    margin: f64::NAN,
                }
            })
            .collect()
    }

    /// The outcome of instance `lane`: `t_r_hat_s` is its T̂_r now, `k` the block's sample count,
    /// `handover_s` when the loop closed on ω̂ (NaN: never), `judging` what it is judged against.
    pub fn outcome(
        &self,
        lane: usize,
        t_s_s: f64,
        t_r_hat_s: f64,
        k: u32,
        handover_s: f64,
        judging: &Judging,
    ) -> Outcome {
        let Judging { t_r_actual_s, levels: ref lv, psi_ref_wb } = *judging;
        let code = T::word_lane(self.diverged, lane);
        let stopped = code != Stop::None as u32;
        let stop = if stopped { T::word_lane(self.diverged_step, lane) } else { k };
        let t_r_hat_s = if stopped { self.t_r_hat_at_stop.lane(lane) } else { t_r_hat_s };
        let rated = lv.rated_rad_s;
        let mut windows = self.windows(lane, t_s_s, k, rated, psi_ref_wb);
        let v = super::classify::verdict(Stop::from_code(code), &mut windows, lv, handover_s, t_r_hat_s);
        let j = &v.judgement;
        let settled = j.class == OutcomeClass::Settled;
        // the accuracies: over the judged windows of a settled run
        let worst = |f: fn(&WindowMetrics) -> f64| {
            if !settled {
                return f64::NAN;
            }
            windows.iter().filter(|w| w.counts()).map(f).filter(|x| !x.is_nan()).fold(f64::NAN, f64::max)
        };
        let n_after = self.n_after.min(stop.saturating_sub(self.startup_step));
        let n = (n_after as f64).max(1.0);
        let nan_if_none = |x: f64| if n_after == 0 { f64::NAN } else { x };
        let outcome_at_s = if stopped {
            stop as f64 * t_s_s
        } else if settled {
            k as f64 * t_s_s
        } else {
            v.window.map_or(k as f64 * t_s_s, |w| windows[w].t_end_s)
        };
        let diverged = j.class.diverged();
        let pct_rated = |x: f64| 100.0 * x / rated;
        // the window that describes the run: the deciding one, for a settled run its last judged one
        let described = if settled { windows.iter().rposition(|w| w.judged) } else { v.window };
        let of = |f: fn(&WindowMetrics) -> f64| described.map_or(f64::NAN, |w| f(&windows[w]));
        let failed_window = if settled { None } else { v.window };
        let fail = |f: fn(&WindowMetrics) -> f64| failed_window.map_or(f64::NAN, |w| pct_rated(f(&windows[w])));
        Outcome {
            ss_speed_err_max_pct: worst(|w| w.speed_err_pct),
            ss_est_err_max_pct: worst(|w| w.est_err_pct),
            ss_speed_err_max_pct_rated: pct_rated(worst(|w| w.speed_err_rad_s)),
            ss_est_err_max_pct_rated: pct_rated(worst(|w| w.est_err_rad_s)),
            ss_speed_err_mean_pct: worst(|w| w.speed_err_mean_pct),
            ss_speed_ripple_pp_pct: worst(|w| w.speed_ripple_pp_pct),
            speed_err_rms_rad_s: nan_if_none((self.speed_err_sq.lane(lane) / n).sqrt()),
            speed_err_max_rad_s: nan_if_none(self.speed_err_max.lane(lane)),
            est_err_rms_rad_s: nan_if_none((self.est_err_sq.lane(lane) / n).sqrt()),
            est_err_max_rad_s: nan_if_none(self.est_err_max.lane(lane)),
            flux_err_rms_wb: nan_if_none((self.flux_err_sq.lane(lane) / n).sqrt()),
            t_r_actual_s,
            t_r_hat_final_s: t_r_hat_s,
            t_r_err_pct: 100.0 * (t_r_hat_s - t_r_actual_s) / t_r_actual_s,
            t_r_law_active_s: self.tr_active_n.lane(lane) * t_s_s,
            outcome: j.class,
            outcome_reason: j.reason,
            outcome_at_s,
            outcome_window: v.window.filter(|_| !stopped).map(|w| w as u32 + 1),
            outcome_flags: j.flags.clone(),
            ripple_freq_hz: j.freq_hz,
            cycle_pp_pct_rated: pct_rated(j.cycle_pp_rad_s),
            fail_speed_err_pct_rated: fail(|w| w.speed_err_mean_rad_s),
            fail_speed_err_peak_pct_rated: fail(|w| w.speed_err_peak_rad_s),
            psi_r_ratio: of(|w| w.psi_r_ratio),
            i_limit_share: of(|w| w.i_limit_share),
            u_limit_share: of(|w| w.u_limit_share),
            t_r_move_pct: of(|w| w.t_r_move_pct),
            windows,
            diverged,
            stop: Stop::from_code(code),
            diverged_at_s: if diverged { outcome_at_s } else { f64::NAN },
            steps_run: stop as u64,
            peak_bound_ratio: self.peak_ratio.lane(lane),
            handover_at_s: handover_s,
            scenario_t0_s: 0.0,
        }
    }
}

pub use super::classify::{Flag, Levels, OutcomeClass, Reason, Stop, WindowMetrics};
