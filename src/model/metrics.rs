//! Metrics computed while the instance runs (METHOD.md §6), and divergence detection.
//!
//! - steady-state windows: the last `ss_window_s` before each change (speed or load) and before the end;
//!   in each, the speed error `mean|ω_m − ω*|` and the estimation error `mean|ω̂_m − ω_m|`, both in % of
//!   the window's mean |ω*| (floored at 1 % of rated speed);
//! - after `startup_s`: RMS and max of both errors (rad/s), RMS of the flux error `| |ψ_v| − |ψ_r| |`;
//! - divergence: the first sample at which a state is non-finite or beyond a bound; the instance stops.

use super::real::Real;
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
pub struct MetricAcc<T> {
    pub n_windows: usize,
    pub win_start: [u32; MAX_WINDOWS],
    pub win_end: [u32; MAX_WINDOWS],
    pub win_speed_err: [T; MAX_WINDOWS],
    pub win_est_err: [T; MAX_WINDOWS],
    pub win_ref_abs: [T; MAX_WINDOWS],
    pub win_flux_err: [T; MAX_WINDOWS],
    pub win_n: [u32; MAX_WINDOWS],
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
    pub ref_floor: T,
    pub diverged: Divergence,
    pub diverged_step: u32,
}

/// One sample's quantities the metrics look at.
#[derive(Clone, Copy, Debug)]
pub struct Sample<T> {
    pub w_ref: T,
    pub w_m: T,
    pub w_m_hat: T,
    pub psi_plant: T,
    pub psi_v: T,
    pub psi_i: T,
    pub i_s: T,
    pub finite: bool,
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
            ref_floor: T::lit(0.01 * cfg.machine.rated_speed_rad_s),
            diverged: Divergence::None,
            diverged_step: 0,
        };
        for (w, t_end) in change_times(cfg).into_iter().take(MAX_WINDOWS).enumerate() {
            acc.win_start[w] = step(t_end - cfg.metrics.ss_window_s);
            acc.win_end[w] = step(t_end);
            acc.n_windows = w + 1;
        }
        acc
    }

    /// Checks the bounds, then accumulates sample `k`. Returns false once the instance has diverged.
    #[inline(always)]
    pub fn metrics_step(&mut self, k: u32, s: &Sample<T>) -> bool {
        let reason = if !s.finite {
            Divergence::NonFinite
        } else if s.w_m.abs() > self.bound_speed || s.w_m_hat.abs() > self.bound_speed {
            Divergence::Speed
        } else if s.psi_plant > self.bound_flux || s.psi_v > self.bound_flux || s.psi_i > self.bound_flux {
            Divergence::Flux
        } else if s.i_s > self.bound_current {
            Divergence::Current
        } else {
            Divergence::None
        };
        if reason != Divergence::None {
            self.diverged = reason;
            self.diverged_step = k;
            return false;
        }
        let speed_err = (s.w_m - s.w_ref).abs();
        let est_err = (s.w_m_hat - s.w_m).abs();
        let flux_err = (s.psi_v - s.psi_plant).abs();
        for w in 0..self.n_windows {
            if k >= self.win_start[w] && k < self.win_end[w] {
                self.win_speed_err[w] = self.win_speed_err[w] + speed_err;
                self.win_est_err[w] = self.win_est_err[w] + est_err;
                self.win_ref_abs[w] = self.win_ref_abs[w] + s.w_ref.abs();
                self.win_flux_err[w] = self.win_flux_err[w] + flux_err;
                self.win_n[w] += 1;
            }
        }
        if k >= self.startup_step {
            self.n_after += 1;
            self.speed_err_sq = self.speed_err_sq + speed_err * speed_err;
            self.est_err_sq = self.est_err_sq + est_err * est_err;
            self.flux_err_sq = self.flux_err_sq + flux_err * flux_err;
            self.speed_err_max = self.speed_err_max.max(speed_err);
            self.est_err_max = self.est_err_max.max(est_err);
        }
        true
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
}

impl<T: Real> MetricAcc<T> {
    pub fn outcome(&self, t_s_s: f64, t_r_actual_s: f64, t_r_hat_s: f64, steps_run: u64) -> Outcome {
        let mut windows = Vec::new();
        for w in 0..self.n_windows {
            let n = self.win_n[w] as f64;
            let full = self.win_n[w] == self.win_end[w] - self.win_start[w] && n > 0.0;
            let ref_mean = (self.win_ref_abs[w].as_f64() / n).max(self.ref_floor.as_f64());
            let pct = |s: T| if full { 100.0 * s.as_f64() / n / ref_mean } else { f64::NAN };
            windows.push(WindowMetrics {
                t_start_s: self.win_start[w] as f64 * t_s_s,
                t_end_s: self.win_end[w] as f64 * t_s_s,
                speed_err_pct: pct(self.win_speed_err[w]),
                est_err_pct: pct(self.win_est_err[w]),
                flux_err_wb: if full { self.win_flux_err[w].as_f64() / n } else { f64::NAN },
            });
        }
        // NaN windows (not reached) are skipped; NaN when none was reached.
        let worst =
            |f: fn(&WindowMetrics) -> f64| windows.iter().map(f).filter(|x| !x.is_nan()).fold(f64::NAN, f64::max);
        let n = (self.n_after as f64).max(1.0);
        let nan_if_none = |x: f64| if self.n_after == 0 { f64::NAN } else { x };
        let diverged = self.diverged != Divergence::None;
        Outcome {
            ss_speed_err_max_pct: worst(|w| w.speed_err_pct),
            ss_est_err_max_pct: worst(|w| w.est_err_pct),
            windows,
            speed_err_rms_rad_s: nan_if_none((self.speed_err_sq.as_f64() / n).sqrt()),
            speed_err_max_rad_s: nan_if_none(self.speed_err_max.as_f64()),
            est_err_rms_rad_s: nan_if_none((self.est_err_sq.as_f64() / n).sqrt()),
            est_err_max_rad_s: nan_if_none(self.est_err_max.as_f64()),
            flux_err_rms_wb: nan_if_none((self.flux_err_sq.as_f64() / n).sqrt()),
            t_r_actual_s,
            t_r_hat_final_s: t_r_hat_s,
            t_r_err_pct: 100.0 * (t_r_hat_s - t_r_actual_s) / t_r_actual_s,
            diverged,
            diverged_reason: self.diverged,
            diverged_at_s: if diverged { self.diverged_step as f64 * t_s_s } else { f64::NAN },
            steps_run,
        }
    }
}
