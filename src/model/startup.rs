//! Start-up aids of a sensorless run and their hand-over to the observer (not in the paper: the
//! working point, docs/method.md §4.1). `controller.startup`:
//!
//! - `none`: closed on ω̂ from t = 0 (the paper).
//! - `sensored` (idealised): until the hand-over the controller runs as `observer_only` does — speed
//!   loop on the plant's speed, field from a current model fed that speed and T̂_r0 — while the
//!   observer runs from t = 0 unchanged. The hand-over happens at the first sample with
//!   `t ≥ handover_t_s` and `|ω̂_e| ≥ handover_min_w_e_rad_s`; from then on the loop closes on ω̂ and
//!   orients on the observer's flux. Bumpless: every PI integral is kept as it is.
//! - `if`: the current vector (`i_M* = ψ_r*/L_m`, `i_T* = if_i_t_a`) sits on an angle `θ = ∫ω_if dt`,
//!   ω_if ramped at `if_ramp_rad_s2` toward `p·ω*`, through the same current PIs and decoupling. The
//!   observer's speed integral is held at ω_if while `|ω_if| < if_release_w_e_rad_s`; the hand-over
//!   follows the release by `if_handover_delay_s`: the speed-PI integral is set to the measured i_T in
//!   the observer's flux frame, the current-PI integral vector is rotated from the θ frame into it.
//!
//! The hand-over sample is recorded (`NEVER` until it happens) and reported as `handover_at_s`.

use super::integrator::{neuron_corner_rad_s, neuron_t1};
use super::real::{Real, Vec2, wrap_angle};
use crate::params::{Config, ControlMode, IntegratorKind, Startup};

/// A step word that no sample reaches: not (yet) released or handed over.
pub const NEVER: u32 = u32::MAX;

/// The hand-over's speed threshold |ω̂_e| (electrical rad/s) of a sensored start: as set, or for the
/// automatic value (negative) 1.5·ω_c of the neuron chain with the neuron integrator, 0 otherwise.
/// (1.5·ω_c, not 2·ω_c: that is exactly the paper's 80 rad/s and would make the hand-over depend on
/// the last digit of ω̂.)
pub fn handover_min_w_e(cfg: &Config) -> f64 {
    let c = &cfg.controller;
    if c.handover_min_w_e_rad_s >= 0.0 {
        return c.handover_min_w_e_rad_s;
    }
    match cfg.observer.integrator {
        IntegratorKind::Neuron => {
            crate::model::speed_mras::RULE_W_MIN_PER_W_C
                * neuron_corner_rad_s(neuron_t1(&cfg.observer, cfg.sim.t_s_s), cfg.sim.t_s_s)
        }
        _ => 0.0,
    }
}

/// The start-up aid in force: `none` outside sensorless mode.
pub fn startup_kind(cfg: &Config) -> Startup {
    if cfg.controller.mode == ControlMode::Sensorless { cfg.controller.startup } else { Startup::None }
}

/// The earliest time the loop can be closed on ω̂ (s): 0 without an aid, the hand-over time of a
/// sensored start, the ramp to the release frequency plus the delay of an I-f start. `None` outside
/// sensorless mode.
pub fn earliest_handover_s(cfg: &Config) -> Option<f64> {
    if cfg.controller.mode != ControlMode::Sensorless {
        return None;
    }
    let c = &cfg.controller;
    Some(match c.startup {
        Startup::None => 0.0,
        Startup::Sensored => c.handover_t_s,
        Startup::If => c.if_release_w_e_rad_s / c.if_ramp_rad_s2 + c.if_handover_delay_s,
    })
}

/// The lowest |p·ω*| (electrical rad/s) of the speed profile from `t0_s` to the end of the run.
pub fn lowest_w_e_after(cfg: &Config, t0_s: f64) -> f64 {
    let s = &cfg.scenario;
    let t_end = cfg.sim.t_end_s;
    // breakpoints (t, value) of the piecewise-linear profile
    let mut pts = vec![(0.0, s.speed_initial_rad_s)];
    let mut prev = s.speed_initial_rad_s;
    for c in &s.speed_changes {
        pts.push((c.at_s, prev));
        pts.push((c.at_s + c.ramp_s, c.to));
        prev = c.to;
    }
    pts.push((t_end.max(t0_s), prev));
    let value_at = |t: f64| {
        let mut v = s.speed_initial_rad_s;
        for w in pts.windows(2) {
            let ((ta, va), (tb, vb)) = (w[0], w[1]);
            if t >= ta {
                v = if t < tb && tb > ta { va + (vb - va) * (t - ta) / (tb - ta) } else { vb };
            }
        }
        v
    };
    let mut seg: Vec<f64> = vec![value_at(t0_s)];
    seg.extend(pts.iter().filter(|p| p.0 > t0_s).map(|p| p.1));
    let crosses = seg.windows(2).any(|w| w[0] * w[1] <= 0.0);
    let low = if crosses { 0.0 } else { seg.iter().map(|v| v.abs()).fold(f64::INFINITY, f64::min) };
    cfg.machine.pole_pairs * low
}

#[derive(Clone, Copy, Debug)]
pub struct StartupAid<T: Real> {
    pub kind: Startup,
    /// `sensored`: the earliest hand-over sample and the |ω̂_e| it waits for.
    pub handover_step_min: u32,
    pub handover_min_w_e: T,
    /// `if`: the I-f vector's torque current, the frequency ramp per sample, the release frequency and
    /// the hand-over delay in samples.
    pub if_i_t_a: T,
    pub if_ramp_per_step: T,
    pub if_release_w_e: T,
    pub if_delay_steps: u32,
    /// The sample the loop closed on ω̂ at ([`NEVER`] before; 0 without an aid).
    pub handover_step: T::Word,
    /// `if`: the sample the observer's speed integral was released at ([`NEVER`] before).
    pub release_step: T::Word,
    /// `if`: the I-f frequency ω_if (electrical rad/s) and angle θ (kept in [−π, π]).
    pub if_w_e: T,
    pub if_angle: T,
}

impl<T: Real> StartupAid<T> {
    pub fn new(cfg: &Config) -> Self {
        let c = &cfg.controller;
        let t_s = cfg.sim.t_s_s;
        let kind = startup_kind(cfg);
        let sensorless_from_start = cfg.controller.mode == ControlMode::Sensorless && kind == Startup::None;
        Self {
            kind,
            handover_step_min: (c.handover_t_s / t_s).round() as u32,
            handover_min_w_e: T::lit(handover_min_w_e(cfg)),
            if_i_t_a: T::lit(c.if_i_t_a),
            if_ramp_per_step: T::lit(c.if_ramp_rad_s2 * t_s),
            if_release_w_e: T::lit(c.if_release_w_e_rad_s),
            if_delay_steps: (c.if_handover_delay_s / t_s).round() as u32,
            handover_step: T::words(|_| if sensorless_from_start { 0 } else { NEVER }),
            release_step: T::words(|_| NEVER),
            if_w_e: T::zero(),
            if_angle: T::zero(),
        }
    }

    /// The instances still on the start-up aid.
    #[inline(always)]
    pub fn aided(&self) -> T::Mask {
        T::word_mask(self.handover_step, |s| s == NEVER)
    }

    /// Records the hand-over at sample `k` of the instances in `now`.
    #[inline(always)]
    fn hand_over(&mut self, now: T::Mask, k: u32) {
        self.handover_step = T::select_word(now, T::words(|_| k), self.handover_step);
    }

    /// `sensored`: hands over the aided instances whose time has come and whose |ω̂_e| has reached the
    /// threshold; returns the instances still aided. Only `live` instances hand over (in a block, a
    /// lane that has stopped runs on unmeasured).
    #[inline(always)]
    pub fn sensored_step(&mut self, k: u32, w_e_hat: T, live: T::Mask) -> T::Mask {
        let aided = self.aided();
        if k >= self.handover_step_min {
            let now = aided & live & w_e_hat.abs().ge(self.handover_min_w_e);
            self.hand_over(now, k);
            return aided & !now;
        }
        aided
    }

    /// `if`: whether the observer's speed integral is still held at ω_if.
    #[inline(always)]
    pub fn if_holding(&self) -> T::Mask {
        T::word_mask(self.release_step, |s| s == NEVER)
    }

    /// `if`, at sample `k` before the controller runs: releases the observer once |ω_if| has reached
    /// the release frequency and hands over `if_delay_steps` later. Returns (instances handed over at
    /// this sample, instances still on I-f). Only `live` instances are released or hand over.
    #[inline(always)]
    pub fn if_step(&mut self, k: u32, live: T::Mask) -> (T::Mask, T::Mask) {
        let aided = self.aided();
        let release = aided & live & self.if_holding() & self.if_w_e.abs().ge(self.if_release_w_e);
        self.release_step = T::select_word(release, T::words(|_| k), self.release_step);
        let delay = self.if_delay_steps;
        let due = T::word_mask(self.release_step, |r| r != NEVER && k >= r.saturating_add(delay));
        let now = aided & live & due;
        self.hand_over(now, k);
        (now, aided & !now)
    }

    /// `if`: the unit phasor of θ at this sample.
    #[inline(always)]
    pub fn if_field(&self) -> Vec2<T> {
        Vec2::new(self.if_angle.cos(), self.if_angle.sin())
    }

    /// `if`: advances θ by ω_if·T_s and ramps ω_if toward `w_e_target` (the instances in `on`).
    #[inline(always)]
    pub fn if_advance(&mut self, on: T::Mask, w_e_target: T, t_s: T) {
        let angle = wrap_angle(self.if_angle + self.if_w_e * t_s);
        let dw = (w_e_target - self.if_w_e).max(-self.if_ramp_per_step).min(self.if_ramp_per_step);
        self.if_angle = T::select(on, angle, self.if_angle);
        self.if_w_e = T::select(on, self.if_w_e + dw, self.if_w_e);
    }
}
