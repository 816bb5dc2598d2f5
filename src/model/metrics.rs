//! Metrics computed while the instance runs (docs/method.md §6), and divergence detection.
//!
//! - steady-state windows: the last `ss_window_s` before each change (speed or load) and before the end;
//!   in each, the speed error `mean|ω_m − ω*|` and the estimation error `mean|ω̂_m − ω_m|`, both in % of
//!   the window's mean |ω*| (floored at 1 % of rated speed);
//! - after `startup_s`: RMS and max of both errors (rad/s), RMS of the flux error `| |ψ_v| − |ψ_r| |`;
//! - divergence: the first sample at which a state is non-finite or beyond a bound; the instance stops.

use super::real::{Mask, Real};
use crate::params::Config;
use crate::params::validate::{MAX_WINDOWS, change_times};
use serde::{Deserialize, Serialize};

/// Why an instance was stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Divergence {
    None = 0,
    NonFinite = 1,
    Speed = 2,
    Flux = 3,
    Current = 4,
}

impl Divergence {
    pub fn from_code(c: u32) -> Self {
        match c {
            1 => Self::NonFinite,
            2 => Self::Speed,
            3 => Self::Flux,
            4 => Self::Current,
            _ => Self::None,
        }
    }
}

/// Running sums, in the instance's float type (the WGSL twin keeps the same).
#[derive(Clone, Copy, Debug)]
pub struct MetricAcc<T: Real> {
    pub n_windows: usize,
    pub win_start: [u32; MAX_WINDOWS],
    pub win_end: [u32; MAX_WINDOWS],
    pub win_speed_err: [T; MAX_WINDOWS],
    pub win_est_err: [T; MAX_WINDOWS],
    pub win_ref_abs: [T; MAX_WINDOWS],
    pub win_flux_err: [T; MAX_WINDOWS],
    pub win_n: [u32; MAX_WINDOWS],
    /// The open window (the one being filled; windows are disjoint and in time order), its sample range, and its
    /// running sums — scalars, so the per-sample path indexes no array; flushed when it ends.
    pub win_open: u32,
    pub open_start: u32,
    pub open_end: u32,
    pub open_speed_err: T,
    pub open_est_err: T,
    pub open_ref_abs: T,
    pub open_flux_err: T,
    pub open_n: u32,
    pub startup_step: u32,
    pub n_after: u32,
    pub speed_err_sq: T,
    pub est_err_sq: T,
    pub flux_err_sq: T,
    pub speed_err_max: T,
    pub est_err_max: T,
    pub bound_speed: T,
    pub bound_flux: T,
    pub bound_current: T,
    /// Reciprocal bounds, and the largest ratio of a watched quantity to its bound so far.
    pub inv_bound_speed: T,
    pub inv_bound_flux: T,
    pub inv_bound_current: T,
    pub peak_ratio: T,
    pub ref_floor: T,
    /// Instances still running (in a block, a lane that diverged stops accumulating).
    pub alive: T::Mask,
    /// [`Divergence`] code (0 = none), the sample it happened at, and T̂_r then.
    pub diverged: T::Word,
    pub diverged_step: T::Word,
    pub t_r_hat_at_stop: T,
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
}

impl<T: Real> MetricAcc<T> {
    pub fn new(cfg: &Config) -> Self {
        let t_s = cfg.sim.t_s_s;
        let step = |t: f64| (t / t_s).round() as u32;
        let mut acc = Self {
            n_windows: 0,
            win_start: [0; MAX_WINDOWS],
            win_end: [0; MAX_WINDOWS],
            win_speed_err: [T::zero(); MAX_WINDOWS],
            win_est_err: [T::zero(); MAX_WINDOWS],
            win_ref_abs: [T::zero(); MAX_WINDOWS],
            win_flux_err: [T::zero(); MAX_WINDOWS],
            win_n: [0; MAX_WINDOWS],
            win_open: 0,
            open_start: u32::MAX,
            open_end: u32::MAX,
            open_speed_err: T::zero(),
            open_est_err: T::zero(),
            open_ref_abs: T::zero(),
            open_flux_err: T::zero(),
            open_n: 0,
            startup_step: step(cfg.metrics.startup_s),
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
            ref_floor: T::lit(0.01 * cfg.machine.rated_speed_rad_s),
            alive: T::Mask::splat(true),
            diverged: T::words(|_| Divergence::None as u32),
            diverged_step: T::words(|_| 0),
            t_r_hat_at_stop: T::zero(),
        };
        for (w, t_end) in change_times(cfg).into_iter().take(MAX_WINDOWS).enumerate() {
            acc.win_start[w] = step(t_end - cfg.metrics.ss_window_s);
            acc.win_end[w] = step(t_end);
            acc.n_windows = w + 1;
        }
        if acc.n_windows > 0 {
            acc.open_start = acc.win_start[0];
            acc.open_end = acc.win_end[0];
        }
        acc
    }

    /// Checks the bounds, then accumulates sample `k`. Returns which instances still run: one that
    /// diverges stops at this sample, before accumulating it.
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
        let stops = live & (!s.finite | speed_out | flux_out | current_out);
        if stops.any() {
            let code = |d: Divergence| T::words(|_| d as u32);
            let reason = T::select_word(
                !s.finite,
                code(Divergence::NonFinite),
                T::select_word(
                    speed_out,
                    code(Divergence::Speed),
                    T::select_word(flux_out, code(Divergence::Flux), code(Divergence::Current)),
                ),
            );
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
        // the sample counters count the block's samples; a stopped lane's own counts follow from
        // `diverged_step` (see `outcome`)
        if k >= self.open_start {
            self.open_speed_err = add(self.open_speed_err, speed_err);
            self.open_est_err = add(self.open_est_err, est_err);
            self.open_ref_abs = add(self.open_ref_abs, s.w_ref.abs());
            self.open_flux_err = add(self.open_flux_err, flux_err);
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
        self.open_speed_err = T::zero();
        self.open_est_err = T::zero();
        self.open_ref_abs = T::zero();
        self.open_flux_err = T::zero();
        self.open_n = 0;
        self.win_open += 1;
        if (self.win_open as usize) < self.n_windows {
            self.open_start = self.win_start[self.win_open as usize];
            self.open_end = self.win_end[self.win_open as usize];
        } else {
            self.open_start = u32::MAX;
            self.open_end = u32::MAX;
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
}

/// What one instance reports.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Outcome {
    pub windows: Vec<WindowMetrics>,
    /// Largest steady-state errors over the windows (%).
    pub ss_speed_err_max_pct: f64,
    pub ss_est_err_max_pct: f64,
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
    pub diverged: bool,
    pub diverged_reason: Divergence,
    /// Time of the first out-of-bound sample (NaN when not diverged).
    pub diverged_at_s: f64,
    pub steps_run: u64,
    /// Largest ratio of |ω|, |ψ| or |i_s| to its divergence bound over the run (> 1 when diverged).
    pub peak_bound_ratio: f64,
    /// When the loop closed on ω̂ (s): 0 without a start-up aid, the hand-over time with one; NaN when
    /// it never did (an aid that never handed over, or not sensorless).
    pub handover_at_s: f64,
}

impl Outcome {
    /// Blanks (NaN, an empty cell) the metrics that do not apply to a run's controller mode: a
    /// replayed voltage follows no speed reference, so its speed errors and the errors in % of the
    /// reference mean nothing; the estimation errors in rad/s, flux and T_r metrics stay.
    pub fn keep_applicable(&mut self, mode: crate::params::ControlMode) {
        if mode != crate::params::ControlMode::Replay {
            return;
        }
        self.ss_speed_err_max_pct = f64::NAN;
        self.ss_est_err_max_pct = f64::NAN;
        self.speed_err_rms_rad_s = f64::NAN;
        self.speed_err_max_rad_s = f64::NAN;
        for w in &mut self.windows {
            w.speed_err_pct = f64::NAN;
            w.est_err_pct = f64::NAN;
        }
    }
}

impl<T: Real> MetricAcc<T> {
    /// The outcome of instance `lane`: `t_r_hat_s` is its T̂_r now and `k` the block's sample count
    /// (a diverged instance reports its values at the sample it stopped at).
    pub fn outcome(&self, lane: usize, t_s_s: f64, t_r_actual_s: f64, t_r_hat_s: f64, k: u32) -> Outcome {
        let code = T::word_lane(self.diverged, lane);
        let diverged = code != Divergence::None as u32;
        let stop = if diverged { T::word_lane(self.diverged_step, lane) } else { k };
        let t_r_hat_s = if diverged { self.t_r_hat_at_stop.lane(lane) } else { t_r_hat_s };
        let mut windows = Vec::new();
        for w in 0..self.n_windows {
            // samples this instance accumulated: the block's, up to the one it stopped at
            let n_w = self.win_n[w].min(stop.saturating_sub(self.win_start[w]));
            let n = n_w as f64;
            let full = n_w == self.win_end[w] - self.win_start[w] && n > 0.0;
            let ref_mean = (self.win_ref_abs[w].lane(lane) / n).max(self.ref_floor.lane(lane));
            let pct = |s: T| if full { 100.0 * s.lane(lane) / n / ref_mean } else { f64::NAN };
            windows.push(WindowMetrics {
                t_start_s: self.win_start[w] as f64 * t_s_s,
                t_end_s: self.win_end[w] as f64 * t_s_s,
                speed_err_pct: pct(self.win_speed_err[w]),
                est_err_pct: pct(self.win_est_err[w]),
                flux_err_wb: if full { self.win_flux_err[w].lane(lane) / n } else { f64::NAN },
            });
        }
        // NaN windows (not reached) are skipped; NaN when none was reached.
        let worst =
            |f: fn(&WindowMetrics) -> f64| windows.iter().map(f).filter(|x| !x.is_nan()).fold(f64::NAN, f64::max);
        let n_after = self.n_after.min(stop.saturating_sub(self.startup_step));
        let n = (n_after as f64).max(1.0);
        let nan_if_none = |x: f64| if n_after == 0 { f64::NAN } else { x };
        Outcome {
            ss_speed_err_max_pct: worst(|w| w.speed_err_pct),
            ss_est_err_max_pct: worst(|w| w.est_err_pct),
            windows,
            speed_err_rms_rad_s: nan_if_none((self.speed_err_sq.lane(lane) / n).sqrt()),
            speed_err_max_rad_s: nan_if_none(self.speed_err_max.lane(lane)),
            est_err_rms_rad_s: nan_if_none((self.est_err_sq.lane(lane) / n).sqrt()),
            est_err_max_rad_s: nan_if_none(self.est_err_max.lane(lane)),
            flux_err_rms_wb: nan_if_none((self.flux_err_sq.lane(lane) / n).sqrt()),
            t_r_actual_s,
            t_r_hat_final_s: t_r_hat_s,
            t_r_err_pct: 100.0 * (t_r_hat_s - t_r_actual_s) / t_r_actual_s,
            diverged,
            diverged_reason: Divergence::from_code(code),
            diverged_at_s: if diverged { stop as f64 * t_s_s } else { f64::NAN },
            steps_run: stop as u64,
            peak_bound_ratio: self.peak_ratio.lane(lane),
            handover_at_s: f64::NAN,
        }
    }
}
