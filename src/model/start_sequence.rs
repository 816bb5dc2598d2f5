//! The start sequence of a drive (not in the paper; docs/method.md §4.2), `controller.start`:
//!
//! - `immediate`: the scenario from t = 0 — reference and load as given, no flux yet (the paper).
//! - `premagnetise`, what drives do:
//!   1. **premagnetise** for `premag_s` (automatic: 4·T̂_r0, the rotor flux at 1 − e⁻⁴ = 98 % of ψ_r*):
//!      speed reference 0, the speed loop idle (i_sT* = 0, its integral held), i_sM* = ψ_r*/L_m builds
//!      the flux. With `brake` a holding brake keeps the rotor at standstill whatever the load
//!      (dω_m/dt = 0: the brake of a hoist or crane drive, whose load pulls from t = 0), released at
//!      the end of premagnetisation.
//!   2. **ramp** the speed reference to the scenario's initial value at `speed_ramp_rad_s2`
//!      (automatic: `T_N/(2·J)`, nominal J — half the rated torque accelerates the inertia, the rest
//!      of the current limit, 3 × rated torque here, is left for the load).
//!   3. the scenario begins at `t0`, the first multiple of [`START_GRID_S`] at or after the ramp's
//!      end (the reference holds its initial value until then): every time of `scenario`, the
//!      steady-state windows, `metrics.startup_s` and `trid.start_s` count from t0, and the run lasts
//!      t0 + `sim.t_end_s`. The grid keeps the sample timing of instances whose T̂_r0 differ common
//!      (their CPU blocks and GPU groups), at the price of a hold of at most 0.1 s.
//!
//! What the observer does meanwhile (held, released, handed over) is the start-up aid's
//! ([`super::startup`]).

use super::component::component;
use super::real::{Mask, Real, Vec2};
use crate::params::{Config, StartKind};

/// The scenario starts on this grid (s).
pub const START_GRID_S: f64 = 0.1;

/// The premagnetisation time (s): as set, or 4·T̂_r0.
pub fn premag_s(cfg: &Config) -> f64 {
    let c = &cfg.controller;
    if c.premag_s >= 0.0 { c.premag_s } else { 4.0 * cfg.nominal.t_r_hat0_s }
}

/// The speed reference's start ramp (mechanical rad/s²): as set, or `T_N/(2·J)`.
pub fn ramp_rad_s2(cfg: &Config) -> f64 {
    let c = &cfg.controller;
    if c.speed_ramp_rad_s2 > 0.0 {
        c.speed_ramp_rad_s2
    } else {
        cfg.machine.rated_torque_nm / (2.0 * cfg.nominal.j_kgm2)
    }
}

/// The timing of a `premagnetise` start.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct StartPlan {
    /// Premagnetisation (and brake) from 0 to this (s).
    pub premag_s: f64,
    /// The ramp to the initial reference takes this long (s).
    pub ramp_s: f64,
    /// The scenario's t = 0 (s): every scenario time is offset by this.
    pub t0_s: f64,
}

/// The start plan of a configuration, `None` for an `immediate` start (or a mode that follows no
/// speed reference from standstill: replay).
pub fn start_plan(cfg: &Config) -> Option<StartPlan> {
    if cfg.controller.start != StartKind::Premagnetise || cfg.controller.mode == crate::params::ControlMode::Replay {
        return None;
    }
    let premag = premag_s(cfg);
    let ramp = cfg.scenario.speed_initial_rad_s.abs() / ramp_rad_s2(cfg);
    let grid = ((premag + ramp) / START_GRID_S - 1e-9).ceil().max(0.0);
    Some(StartPlan { premag_s: premag, ramp_s: ramp, t0_s: grid * START_GRID_S })
}

/// The scenario's offset t0 (s): 0 without a start sequence.
pub fn offset_s(cfg: &Config) -> f64 {
    start_plan(cfg).map_or(0.0, |p| p.t0_s)
}

/// The scenario's offset in samples.
pub fn offset_steps(cfg: &Config) -> u32 {
    (offset_s(cfg) / cfg.sim.t_s_s).round() as u32
}

/// Samples of the whole run: the start sequence and the scenario.
pub fn run_steps(cfg: &Config) -> u64 {
    offset_steps(cfg) as u64 + cfg.sim.n_steps()
}

component! {
#[derive(Clone, Copy, Debug)]
pub struct StartSequence<T: Real> params StartParams as "StartParams" state StartState as "StartState" live "StartLive" {
    /// A `premagnetise` start.
    pub premagnetise: bool => param u32,
    pub brake: bool => param u32,
    /// The scenario's first sample.
    pub t0_step: u32 => param u32,
    /// The first sample after premagnetisation.
    pub premag_step: T::Word => param u32,
    /// The ramp's increment of |ω*| per sample (mechanical rad/s).
    pub ramp_per_step: T => param f32,
    /// The ramp's |ω*| so far.
    pub ramp_w: T => state f32,
}
}

impl<T: Real> StartSequence<T> {
    pub fn new(cfg: &Config) -> Self {
        let t_s = cfg.sim.t_s_s;
        let plan = start_plan(cfg);
        let premag = plan.map_or(0, |p| (p.premag_s / t_s).round() as u32);
        Self {
            premagnetise: plan.is_some(),
            brake: plan.is_some() && cfg.controller.brake,
            t0_step: offset_steps(cfg),
            premag_step: T::words(|_| premag),
            ramp_per_step: T::lit(ramp_rad_s2(cfg) * t_s),
            ramp_w: T::zero(),
        }
    }

    /// The instances premagnetising at sample `k`.
    #[inline(always)]
    pub fn premagnetising(&self, k: u32) -> T::Mask {
        T::word_mask(self.premag_step, |p| k < p)
    }

    /// The instances whose rotor the brake holds at sample `k`.
    #[inline(always)]
    pub fn braked(&self, k: u32) -> T::Mask {
        if self.brake { self.premagnetising(k) } else { T::Mask::splat(false) }
    }

    /// The speed reference at sample `k < t0_step`, `w0` the scenario's initial reference: 0 while
    /// premagnetising, then ramped to `w0`, held there until t0. Advances the ramp.
    #[inline(always)]
    pub fn start_reference(&mut self, k: u32, w0: T) -> T {
        let r = self.ramp_w;
        let next = (self.ramp_w + self.ramp_per_step).min(w0.abs());
        self.ramp_w = T::select(self.premagnetising(k), T::zero(), next);
        T::select(w0.lt(T::zero()), -r, r)
    }
}

/// The stator flux the current model implies, `σL_s·i_s + (L_m/L_r)·ψ̂_i`, with the voltage model's
/// constants (`l_r_over_l_m` = L_r/L_m): what a held pure integrator is seeded with.
#[inline(always)]
pub fn implied_stator_flux<T: Real>(sigma_l_s_h: T, l_r_over_l_m: T, i_s: Vec2<T>, psi_i: Vec2<T>) -> Vec2<T> {
    i_s.scale(sigma_l_s_h).add(psi_i.scale(T::one() / l_r_over_l_m))
}
