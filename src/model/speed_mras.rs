//! Speed adaptation, eq (3)(4): `e_1 = ψ̂_rα ψ_rβ − ψ̂_rβ ψ_rα`, `ω̂ = (K_p + K_i/s)·e_1`.
//!
//! ω̂ here is **electrical** (rad/s): the current model needs `p·ω̂_m`; [`SpeedMras::w_e_hat`] / p
//! is the mechanical estimate. Linearised, `e_1 ≈ |ψ|²(ω_e − ω̂_e)/(s + 1/T_r)`, so a double pole
//! at `−a` needs `K_p = (2a − 1/T_r)/|ψ|²`, `K_i = a²/|ψ|²`. With normalisation e_1 is divided by
//! `|ψ̂||ψ|` and the gains are designed for |ψ|² = 1.

use super::real::{Real, Vec2};
use crate::params::Config;

/// Flux product below which normalisation divides by this floor instead (Wb²).
pub const NORM_FLOOR_WB2: f64 = 1e-4;

/// (K_p, K_i) of the speed adaptation, electrical: explicit when set, else from the pole.
pub fn speed_gains(cfg: &Config) -> (f64, f64) {
    let o = &cfg.observer;
    if o.speed_kp > 0.0 || o.speed_ki > 0.0 {
        return (o.speed_kp, o.speed_ki);
    }
    let psi2 = if o.normalise { 1.0 } else { cfg.controller.psi_r_ref_wb.powi(2) };
    let a = o.speed_pole_rad_s;
    (((2.0 * a - 1.0 / cfg.nominal.t_r_hat0_s) / psi2).max(0.0), a * a / psi2)
}

#[derive(Clone, Copy, Debug)]
pub struct SpeedMras<T> {
    pub kp: T,
    pub ki: T,
    pub normalise: bool,
    pub integral: T,
    /// Electrical speed estimate ω̂_e (rad/s).
    pub w_e_hat: T,
    /// The last error e_1 (after normalisation).
    pub e1: T,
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
}
