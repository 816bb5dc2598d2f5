//! Speed adaptation, eq (3)(4): `e_1 = ψ̂_rα ψ_rβ − ψ̂_rβ ψ_rα`, `ω̂ = (K_p + K_i/s)·e_1`.
//!
//! ω̂ here is **electrical** (rad/s): the current model needs `p·ω̂_m`; [`SpeedMras::w_e_hat`] / p
//! is the mechanical estimate. Linearised, `e_1 ≈ |ψ|²(ω_e − ω̂_e)/(s + 1/T_r)`, so a double pole
//! at `−a` needs `K_p = (2a − 1/T_r)/|ψ|²`, `K_i = a²/|ψ|²`. With normalisation e_1 is divided by
//! `|ψ̂||ψ|` and the gains are designed for |ψ|² = 1.
//!
//! With a compensated integrator evaluated at ω̂ the loop ω̂ → Cⁿ → ψ_v → e_1 → ω̂ has the static gain
//! `K_p·g`, `g = ∂arg Cⁿ/∂ω = n·ω_c/(ω_e² + ω_c²)`; linearised the characteristic polynomial is
//! `(1 − K_p g)s² + (K_p − K_i g)s + K_i`, which needs `K_p·g < 1`. The pole rule keeps a 2× margin,
//! `K_p·g ≤ 1/2`, down to the lowest frequency the compensated observer runs sensorless at, the
//! automatic hand-over threshold `ω_e,min = 1.5·ω_c` (below it `|C|² = 1 + (ω_c/ω)²` grows fast):
//! `K_p ≤ (ω_e,min² + ω_c²)/(2n·ω_c) = 13ω_c/(8n)`, i.e. `a ≤ 13ω_c/(16n) + 1/(2T̂_r0)` (38 rad/s for
//! the neuron chain at t1 = 0.004, 100 µs). Evaluated at 2·ω_c instead the rule gives 55 rad/s, which
//! the closed sensorless loop does not hold at 80 rad/s: the observer's speed response then has a
//! high-frequency gain of −K_p g/(1 − K_p g) (the estimate first moves against the true speed), and
//! with the 5 Hz speed loop a 1.2 Hz oscillation grows (measured: stable for a ∈ [15, 52] there).
//! The rule bounds a from above; the speed loop, closed on ω̂, bounds it from below: the observer's
//! double pole is kept at least at the speed loop's natural frequency ω_n (bandwidth separation —
//! with a lower corner the upper bound falls below it, e.g. 13 rad/s at 3 Hz against ω_n = 31 rad/s,
//! and the sensorless loop then fails at high speed: measured). Where the two conflict the speed
//! loop's bound wins, and K_p·g ≤ 1/2 then holds only above 1.5·ω_c (`comp_loop_gain` reports it).
//! A faster speed loop narrows the stable range from above too (measured at 80 rad/s: a ∈ [15, 52]
//! at 5 Hz, [30, 35] at 10 Hz).

use super::component::component;
use super::integrator::compensated_stages;
use super::real::{Real, Vec2};
use super::startup::RULE_W_MIN_PER_W_C;
use crate::params::Config;

/// Flux product below which normalisation divides by this floor instead (Wb²).
pub const NORM_FLOOR_WB2: f64 = 1e-4;

/// The pole rule's largest pole (rad/s) for `n` compensated stages of corner `w_c_rad_s`: `K_p·g ≤ 1/2`
/// at `ω_e,min = 1.5·ω_c`, i.e. `a ≤ (ω_e,min² + ω_c²)/(4n·ω_c) + 1/(2T̂_r0)`, rounded down to a whole
/// rad/s.
pub fn pole_rule_rad_s(n: u32, w_c_rad_s: f64, t_r_hat0_s: f64) -> f64 {
    let w_min = RULE_W_MIN_PER_W_C * w_c_rad_s;
    ((w_min * w_min + w_c_rad_s * w_c_rad_s) / (4.0 * n as f64 * w_c_rad_s) + 0.5 / t_r_hat0_s).floor()
}

/// The double pole `a` the gains are placed at: with `speed_pole_auto` and a compensated integrator the
/// compensation-loop rule's value, but not below the speed loop's natural frequency `2π·speed_bw_hz`
/// (rounded down); else `speed_pole_rad_s`.
pub fn speed_pole(cfg: &Config) -> f64 {
    let o = &cfg.observer;
    match compensated_stages(cfg) {
        Some((n, w_c)) if o.speed_pole_auto => {
            let w_n = (2.0 * std::f64::consts::PI * cfg.controller.speed_bw_hz).floor();
            pole_rule_rad_s(n, w_c, cfg.nominal.t_r_hat0_s).max(w_n)
        }
        _ => o.speed_pole_rad_s,
    }
}

/// (K_p, K_i) of the speed adaptation, electrical: explicit when set, else from the pole.
pub fn speed_gains(cfg: &Config) -> (f64, f64) {
    let o = &cfg.observer;
    if o.speed_kp > 0.0 || o.speed_ki > 0.0 {
        return (o.speed_kp, o.speed_ki);
    }
    let psi2 = if o.normalise { 1.0 } else { cfg.controller.psi_r_ref_wb.powi(2) };
    let a = speed_pole(cfg);
    (((2.0 * a - 1.0 / cfg.nominal.t_r_hat0_s) / psi2).max(0.0), a * a / psi2)
}

/// `K_p·g` at electrical frequency `w_e`: the compensation loop's static gain (< 1 needed), or
/// `None` without compensation. K_p is taken per unit flux (normalised or divided by ψ_r*²).
pub fn comp_loop_gain(cfg: &Config, w_e: f64) -> Option<f64> {
    let (n, w_c) = compensated_stages(cfg)?;
    let psi2 = if cfg.observer.normalise { 1.0 } else { cfg.controller.psi_r_ref_wb.powi(2) };
    let kp = speed_gains(cfg).0 * psi2;
    Some(kp * n as f64 * w_c / (w_e * w_e + w_c * w_c))
}

/// ω_0 of the fade-in: `observer.comp_fade_w_rad_s`, the corner `w_c_rad_s` when that is 0, the
/// fade rule's ([`fade_rule_w_rad_s`]) when it is negative.
pub fn fade_w_rad_s(cfg: &Config, w_c_rad_s: f64) -> f64 {
    let w = cfg.observer.comp_fade_w_rad_s;
    if w > 0.0 {
        w
    } else if w < 0.0 {
        fade_rule_w_rad_s(cfg, w_c_rad_s)
    } else {
        w_c_rad_s
    }
}

/// The fade rule (docs/method.md §11.5): the fade's slope makes ∂arg(C_bⁿ)/∂ω̂_f inside the fade
/// several times the compensation's own `g`, and with the pole rule's K_p the loop ω̂ → C_bⁿ → e_1
/// → ω̂ is then unstable there (a sample-to-sample mode); so the fade sits below every frequency the
/// fully compensated loop holds at: its top `1.5·ω_0` at `ω_1`, where `K_p·g(ω_1) = 1`
/// (`ω_1² = n·K_p·ω_c − ω_c²`), rounded down to a whole rad/s, and not below 0.1·ω_c.
pub fn fade_rule_w_rad_s(cfg: &Config, w_c_rad_s: f64) -> f64 {
    let n = compensated_stages(cfg).map_or(1, |s| s.0) as f64;
    let psi2 = if cfg.observer.normalise { 1.0 } else { cfg.controller.psi_r_ref_wb.powi(2) };
    let kp = speed_gains(cfg).0 * psi2;
    let w_1 = (n * kp * w_c_rad_s - w_c_rad_s * w_c_rad_s).max(0.0).sqrt();
    (w_1 / RULE_W_MIN_PER_W_C).floor().max(0.1 * w_c_rad_s)
}

/// The speed adaptation a configuration runs with, and its compensation-loop margin.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct AdaptationDesign {
    /// The double pole the gains were placed at (rad/s); NaN with explicit gains.
    pub pole_rad_s: f64,
    /// Electrical, per unit e_1 (normalised) or per Wb² of flux product.
    pub kp: f64,
    pub ki: f64,
    /// Where K_p·g is evaluated: the lowest |p·ω*| from the earliest hand-over on, but not below the
    /// frequency 1.5·ω_0 where the compensation is fully faded in (electrical rad/s); NaN without
    /// compensation.
    pub w_e_min_rad_s: f64,
    /// `K_p·g` there (< 1 needed, the pole rule keeps ≤ 1/2 down to 1.5·ω_c); NaN without compensation.
    pub comp_loop_gain: f64,
}

impl AdaptationDesign {
    pub fn of(cfg: &Config) -> Self {
        let o = &cfg.observer;
        let (kp, ki) = speed_gains(cfg);
        let explicit = o.speed_kp > 0.0 || o.speed_ki > 0.0;
        let t0 = crate::model::startup::earliest_handover_s(cfg).unwrap_or(0.0);
        let w_low = crate::model::startup::lowest_w_e_after(cfg, t0);
        let (w_e_min, gain) = match compensated_stages(cfg) {
            Some((_, w_c)) => {
                let w = w_low.max(1.5 * fade_w_rad_s(cfg, w_c));
                (w, comp_loop_gain(cfg, w).unwrap_or(f64::NAN))
            }
            None => (f64::NAN, f64::NAN),
        };
        Self {
            pole_rad_s: if explicit { f64::NAN } else { speed_pole(cfg) },
            kp,
            ki,
            w_e_min_rad_s: w_e_min,
            comp_loop_gain: gain,
        }
    }

    /// One line for `sim`: the gains, and the margin where there is compensation.
    pub fn describe(&self) -> String {
        let pole =
            if self.pole_rad_s.is_nan() { "explicit gains".into() } else { format!("pole {} rad/s", self.pole_rad_s) };
        let mut s = format!("speed adaptation: {pole}, K_p = {:.4}, K_i = {:.4} (electrical)", self.kp, self.ki);
        if !self.comp_loop_gain.is_nan() {
            s += &format!(
                "; compensation loop K_p·g = {:.3} at {:.1} rad/s (el), the lowest speed after the hand-over",
                self.comp_loop_gain, self.w_e_min_rad_s
            );
            if self.comp_loop_gain >= 1.0 {
                s += " — K_p·g ≥ 1: by the linear analysis the compensation loop is unstable there";
            }
        }
        s
    }
}

component! {
#[derive(Clone, Copy, Debug)]
pub struct SpeedMras<T> params MrasParams as "MrasParams" state MrasState as "MrasState" live "MrasLive" {
    pub kp: T => param f32,
    pub ki: T => param f32,
    pub normalise: bool => param u32,
    pub integral: T => state f32 as scalar,
    /// Electrical speed estimate ω̂_e (rad/s).
    pub w_e_hat: T => state f32 as scalar,
    /// The last error e_1 (after normalisation).
    pub e1: T,
}
}

impl<T: Real> SpeedMras<T> {
    pub fn new(cfg: &Config) -> Self {
        let (kp, ki) = speed_gains(cfg);
        Self {
            kp: T::lit(kp),
            ki: T::lit(ki),
            normalise: cfg.observer.normalise,
            integral: T::zero(),
            w_e_hat: T::zero(),
            e1: T::zero(),
        }
    }

    /// One adaptation step from the current-model flux `psi_i` and voltage-model flux `psi_v`.
    #[inline(always)]
    pub fn speed_mras_step(&mut self, psi_i: Vec2<T>, psi_v: Vec2<T>, t_s: T) -> T {
        let mut e1 = psi_i.cross(psi_v);
        if self.normalise {
            e1 = e1 / (psi_i.norm() * psi_v.norm()).max(T::lit(NORM_FLOOR_WB2));
        }
        self.e1 = e1;
        self.integral = self.integral + self.ki * e1 * t_s;
        self.w_e_hat = self.kp * e1 + self.integral;
        self.w_e_hat
    }

    /// Holds the integral at `w_e` for the instances in `hold` (an I-f start before its release).
    #[inline(always)]
    pub fn speed_mras_hold(&mut self, hold: T::Mask, w_e: T) {
        self.integral = T::select(hold, w_e, self.integral);
        self.w_e_hat = T::select(hold, self.kp * self.e1 + w_e, self.w_e_hat);
    }

    /// Holds the estimate itself, and its integral, at `w_e` for the instances in `hold` (a held
    /// `premagnetise` start: the current model then runs at the speed the aid knows, whatever e_1 —
    /// meaningless below the voltage model's valid frequency — says).
    #[inline(always)]
    pub fn speed_mras_hold_estimate(&mut self, hold: T::Mask, w_e: T) {
        self.integral = T::select(hold, w_e, self.integral);
        self.w_e_hat = T::select(hold, w_e, self.w_e_hat);
    }
}
