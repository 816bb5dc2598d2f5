//! Start-up aids of a sensorless run and their hand-over to the observer (not in the paper: the
//! working point, docs/method.md §4.1). `controller.startup`:
//!
//! - `none`: closed on ω̂ from t = 0 (the paper).
//! - `sensored` (idealised): until the hand-over the controller runs as `observer_only` does — speed
//!   loop on the plant's speed, field from a current model fed that speed and T̂_r0 — while the
//!   observer runs from t = 0. The hand-over window opens at the first sample with
//!   `t ≥ handover_t_s` and `|ω̂_e| ≥ handover_min_w_e_rad_s`; the loop closes on ω̂ (and orients on
//!   the observer's flux) once `|ω̂_e − ω_e| ≤ handover_agree_pct` % of the reference, with the same
//!   sign, has held for `handover_agree_s` (0: at once, as before the check). Bumpless: every PI
//!   integral is kept as it is.
//! - `if`: the current vector (`i_M* = ψ_r*/L_m`, `i_T* = if_i_t_a`) sits on an angle `θ = ∫ω_if dt`,
//!   ω_if ramped at `if_ramp_rad_s2` toward `p·ω*`, through the same current PIs and decoupling. The
//!   observer's speed integral is held at ω_if while `|ω_if| < if_release_w_e_rad_s`; the hand-over
//!   window opens `if_handover_delay_s` after the release, and the agreement checked is the
//!   observer's synchronous frequency ω̂_f against ω_if (an I-f drive has no speed sensor): then the
//!   speed-PI integral is set to the measured i_T in the observer's flux frame, the current-PI
//!   integral vector is rotated from the θ frame into it.
//!
//! A start that has not handed over by `handover_timeout_s` ends the run: `no_handover` when the
//! window opened but the observer never agreed, `start_failed` when the drive never reached it.
//!
//! With a `premagnetise` start ([`super::start_sequence`]) the observer's speed integral is also held
//! under `sensored` (at p·ω_m, the sensor's speed) and `none` (at 0) until premagnetisation has
//! ended and the stator frequency |ω̂_f| is inside the observer's valid range ([`valid_w_e`]);
//! meanwhile a pure integrator, which never forgets, is seeded each sample with the stator flux the
//! current model implies (the LPF and the neuron chain forget what they integrated at zero
//! frequency within a few 1/ω_c and run on). Without it the observer free-runs at zero stator
//! frequency, where the neuron voltage model means nothing (measured: ω̂ drifts to −330 rad/s
//! while the brake holds the rotor).
//!
//! The hand-over sample is recorded (`NEVER` until it happens) and reported as `handover_at_s`.

use super::classify::Stop;
use super::component::component;
use super::integrator::{neuron_corner_rad_s, neuron_t1};
use super::real::{Real, Vec2, wrap_angle};
use crate::params::{Config, ControlMode, IntegratorKind, ObserverKind, StartKind, Startup};

/// A step word that no sample reaches: not (yet) released or handed over.
pub const NEVER: u32 = u32::MAX;

/// The lowest electrical frequency the observer is trusted at, as a multiple of the DC-blocking
/// corner ω_c: the automatic hand-over threshold ([`handover_min_w_e`]), the release of a held
/// observer ([`valid_w_e`]) and the frequency the speed adaptation's pole rule keeps its margin down
/// to (`speed_mras::pole_rule_rad_s`).
pub const RULE_W_MIN_PER_W_C: f64 = 1.5;

/// The hand-over's speed threshold |ω̂_e| (electrical rad/s) of a sensored start: as set, or for the
/// automatic value (negative) 1.5·ω_c of the neuron chain with the neuron integrator, 0 otherwise.
/// (1.5·ω_c, not 2·ω_c: that is exactly the paper's 80 rad/s and would make the hand-over depend on
/// the last digit of ω̂.)
pub fn handover_min_w_e(cfg: &Config) -> f64 {
    let c = &cfg.controller;
    if c.handover_min_w_e_rad_s >= 0.0 {
        return c.handover_min_w_e_rad_s;
    }
    if cfg.observer.kind != ObserverKind::Mras {
        // the reduced-order observer has no DC-blocking corner: valid at any frequency but zero
        return 0.0;
    }
    match cfg.observer.integrator {
        IntegratorKind::Neuron => {
            RULE_W_MIN_PER_W_C * neuron_corner_rad_s(neuron_t1(&cfg.observer, cfg.sim.t_s_s), cfg.sim.t_s_s)
        }
        _ => 0.0,
    }
}

/// The lowest stator frequency |ω_s| (electrical rad/s) the observer is valid at, where a held
/// observer is released: 1.5·ω_c of the DC-blocking corner — the neuron chain's or the LPF's, where
/// the compensation has faded in and the pole rule keeps its margin — and 0 for the pure integrator,
/// valid at any frequency but zero.
pub fn valid_w_e(cfg: &Config) -> f64 {
    RULE_W_MIN_PER_W_C * super::integrator::corner_rad_s(cfg).unwrap_or(0.0)
}

/// When a start that has not handed over ends the run (s): as set, or 1 s after the earliest
/// hand-over or the end of the start sequence, whichever is later. `None` without an aid.
pub fn handover_timeout_s(cfg: &Config) -> Option<f64> {
    let kind = startup_kind(cfg);
    if kind == Startup::None {
        return None;
    }
    let c = &cfg.controller;
    if c.handover_timeout_s >= 0.0 {
        return Some(c.handover_timeout_s);
    }
    let earliest = earliest_handover_s(cfg).unwrap_or(0.0);
    Some(earliest.max(crate::model::start_sequence::offset_s(cfg)) + 1.0)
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

component! {
#[derive(Clone, Copy, Debug)]
pub struct StartupAid<T: Real> params StartupParams as "StartupParams" state StartupState as "StartupState" live "StartupLive" {
    pub kind: Startup => param u32,
    /// `sensored`: the earliest hand-over sample and the |ω̂_e| it waits for.
    pub handover_step_min: u32 => param u32,
    pub handover_min_w_e: T => param f32,
    /// `if`: the I-f vector's torque current, the frequency ramp per sample, the release frequency and
    /// the hand-over delay in samples.
    pub if_i_t_a: T => param f32,
    pub if_ramp_per_step: T => param f32,
    pub if_release_w_e: T => param f32,
    pub if_delay_steps: u32 => param u32,
    /// `sensored`/`none` with a `premagnetise` start: the observer is held until released.
    pub hold_start: bool => param u32,
    /// The |ω̂_f| a held observer is released at (electrical rad/s, [`valid_w_e`]).
    pub valid_w_e: T => param f32,
    /// The hand-over check: the tolerance (electrical rad/s) per mechanical rad/s of |ω*|, |ω*|'s
    /// floor (1 % of rated speed), and the samples the agreement must last.
    pub agree_frac: T => param f32,
    pub agree_floor_rad_s: T => param f32,
    pub agree_steps: T => param f32,
    /// The sample a start that has not handed over ends the run at ([`NEVER`]: no aid).
    pub timeout_step: T::Word => param u32,
    /// The sample the loop closed on ω̂ at ([`NEVER`] before; 0 without an aid).
    pub handover_step: T::Word => state u32,
    /// The sample the observer's speed integral was released at ([`NEVER`] while held; 0 when it is
    /// never held).
    pub release_step: T::Word => state u32,
    /// The first sample of the hand-over window ([`NEVER`] before), and the agreeing samples in a row.
    pub check_step: T::Word => state u32,
    pub agree_n: T => state f32,
    /// `if`: the I-f frequency ω_if (electrical rad/s) and angle θ (kept in [−π, π]).
    pub if_w_e: T => state f32,
    pub if_angle: T => state f32,
}
}

impl<T: Real> StartupAid<T> {
    pub fn new(cfg: &Config) -> Self {
        let c = &cfg.controller;
        let t_s = cfg.sim.t_s_s;
        let kind = startup_kind(cfg);
        let sensorless_from_start = cfg.controller.mode == ControlMode::Sensorless && kind == Startup::None;
        let hold_start = c.start == StartKind::Premagnetise
            && cfg.controller.mode == ControlMode::Sensorless
            && matches!(kind, Startup::Sensored | Startup::None);
        let held = hold_start || kind == Startup::If;
        let timeout = handover_timeout_s(cfg).map_or(NEVER, |t| (t / t_s).round() as u32);
        Self {
            kind,
            handover_step_min: (c.handover_t_s / t_s).round() as u32,
            handover_min_w_e: T::lit(handover_min_w_e(cfg)),
            if_i_t_a: T::lit(c.if_i_t_a),
            if_ramp_per_step: T::lit(c.if_ramp_rad_s2 * t_s),
            if_release_w_e: T::lit(c.if_release_w_e_rad_s),
            if_delay_steps: (c.if_handover_delay_s / t_s).round() as u32,
            hold_start,
            valid_w_e: T::lit(valid_w_e(cfg)),
            agree_frac: T::lit(0.01 * c.handover_agree_pct * cfg.machine.pole_pairs),
            agree_floor_rad_s: T::lit(0.01 * cfg.machine.rated_speed_rad_s),
            agree_steps: T::lit((c.handover_agree_s / t_s).round()),
            timeout_step: T::words(|_| timeout),
            handover_step: T::words(|_| if sensorless_from_start { 0 } else { NEVER }),
            release_step: T::words(|_| if held { NEVER } else { 0 }),
            check_step: T::words(|_| NEVER),
            agree_n: T::zero(),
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

    /// Whether the observer's speed integral is still held (an I-f start before its release, or a
    /// held `premagnetise` start).
    #[inline(always)]
    pub fn observer_held(&self) -> T::Mask {
        T::word_mask(self.release_step, |s| s == NEVER)
    }

    /// A held `premagnetise` start: releases the observer of the `live` instances once
    /// premagnetisation has ended (`premag` false) and |ω̂_f| ≥ the valid frequency.
    #[inline(always)]
    pub fn observer_release(&mut self, k: u32, premag: T::Mask, w_f: T, live: T::Mask) {
        let release = self.observer_held() & live & !premag & w_f.abs().ge(self.valid_w_e);
        self.release_step = T::select_word(release, T::words(|_| k), self.release_step);
    }

    /// The hand-over check at sample `k` for the instances whose window is open: counts the samples
    /// in a row at which `est` agrees with `truth` (electrical; within the tolerance of the reference
    /// |`w_ref`|, mechanical, and of the same sign) and returns those that have agreed long enough.
    #[inline(always)]
    fn agreed(&mut self, k: u32, window: T::Mask, est: T, truth: T, w_ref: T) -> T::Mask {
        let first = window & T::word_mask(self.check_step, |s| s == NEVER);
        self.check_step = T::select_word(first, T::words(|_| k), self.check_step);
        let tol = self.agree_frac * w_ref.abs().max(self.agree_floor_rad_s);
        let agree = tol.ge((est - truth).abs()) & (est * truth).gt(T::zero());
        self.agree_n = T::select(window & agree, self.agree_n + T::one(), T::zero());
        window & self.agree_n.ge(self.agree_steps)
    }

    /// `sensored`: hands over the aided instances whose window is open (time, |ω̂_e|, observer released)
    /// once ω̂_e has agreed with the plant's ω_e long enough; returns the instances still aided.
    /// `w_ref` is the reference ω* (mechanical). Only `live` instances hand over (in a block, a lane
    /// that has stopped runs on unmeasured).
    #[inline(always)]
    pub fn sensored_step(&mut self, k: u32, w_e_hat: T, w_e: T, w_ref: T, live: T::Mask) -> T::Mask {
        let aided = self.aided();
        if k >= self.handover_step_min {
            let window = aided & live & !self.observer_held() & w_e_hat.abs().ge(self.handover_min_w_e);
            let now = self.agreed(k, window, w_e_hat, w_e, w_ref);
            self.hand_over(now, k);
            return aided & !now;
        }
        aided
    }

    /// `if`, at sample `k` before the controller runs: releases the observer once |ω_if| has reached
    /// the release frequency; `if_delay_steps` later the window opens and the instances whose
    /// synchronous-frequency estimate `w_f` has agreed with ω_if long enough hand over. Returns
    /// (instances handed over at this sample, instances still on I-f). Only `live` instances are
    /// released or hand over.
    #[inline(always)]
    pub fn if_step(&mut self, k: u32, w_f: T, w_ref: T, live: T::Mask) -> (T::Mask, T::Mask) {
        let aided = self.aided();
        let release = aided & live & self.observer_held() & self.if_w_e.abs().ge(self.if_release_w_e);
        self.release_step = T::select_word(release, T::words(|_| k), self.release_step);
        let delay = self.if_delay_steps;
        let due = T::word_mask(self.release_step, |r| r != NEVER && k >= r.saturating_add(delay));
        let now = self.agreed(k, aided & live & due, w_f, self.if_w_e, w_ref);
        self.hand_over(now, k);
        (now, aided & !now)
    }

    /// The stop code at sample `k` of the instances whose start has not handed over by the timeout:
    /// [`Stop::NoHandover`] where the window opened, [`Stop::StartFailed`] where it never did, else
    /// [`Stop::None`].
    #[inline(always)]
    pub fn start_stop(&self, k: u32) -> T::Word {
        let code = |s: Stop| T::words(|_| s as u32);
        let out = self.aided() & T::word_mask(self.timeout_step, |t| k >= t);
        let checked = T::word_mask(self.check_step, |s| s != NEVER);
        T::select_word(out, T::select_word(checked, code(Stop::NoHandover), code(Stop::StartFailed)), code(Stop::None))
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
