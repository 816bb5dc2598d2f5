//! The reduced-order flux observer with speed adaptation (Verghese & Sanders 1988; Harnefors 2001;
//! Hinkkanen, Harnefors & Luomi, IEEE TPEL 2010), the field's reference observer for sensorless
//! induction-motor drives, in the inverse-Γ model (docs/method.md §3.6).
//!
//! Inverse-Γ parameters from the drive's nominal T model: `L_M = L_m²/L_r`, `L_σ = σL_s`,
//! `R_R = (L_m/L_r)²R_r`, `α = R_R/L_M = 1/T̂_r0`; the rotor flux `ψ_R = (L_m/L_r)·ψ_r`. The rotor flux
//! has two models, the stator side's `v = u_s − R_s i_s − L_σ di_s/dt` and the rotor side's
//! `v̂ = R_R i_s − (α − jω̂_m)ψ̂_R`; the observer
//!
//! `dψ̂_R/dt = v + k·(v̂ − v) + k·(v̂ − v)*` (the conjugate taken in the frame of ψ̂_R)
//!
//! with `k₁ = k₂ = k` is *inherently sensorless*: in ψ̂_R's frame `(v̂ − v) + (v̂ − v)* = 2·Re(v̂ − v)`,
//! and the speed term jω̂_m ψ̂_R of v̂ is imaginary there, so the speed estimate does not enter the
//! flux estimate (only the gain). In stator coordinates with `f = ψ̂_R/|ψ̂_R|`:
//!
//! `dψ̂_R/dt = v + 2k·f·(R_R·(i_s·f) − α|ψ̂_R| − v·f)`,  `k = (g_α·α + g_ω·|ω̂_m|)/(α − jω̂_m)`
//!
//! (Hinkkanen 2010's gain, g_α = 0.5, g_ω = 0.2). The speed is what the flux's rotation and the slip
//! leave: `ω_m,raw = ω_s − R_R·(f × i_s)/|ψ̂_R|`, filtered to `ω̂_m` at the bandwidth α_o (40 Hz).
//! Over a sample both ω_s and ī belong to its middle, so the slip takes the mean of the two flux
//! estimates.
//!
//! Discretisation over sample k−1 → k (the voltage model's inputs: the voltage applied over k−1,
//! the currents at k−1 and k): the stator side integrated exactly for a held voltage and a
//! trapezoidal current, `∫v dt = T_s(u − R_s ī) − L_σ(i_k − i_{k−1})` (no derivative of the current
//! is formed), the correction by forward Euler at the previous estimate (its rate |2kα| + … is below
//! 300 /s against 1/T_s = 10⁴ /s), ω_s from the angle between the two estimates, the speed filter
//! exactly (`1 − e^{−α_o T_s}`). ω̂ is electrical, as the MRAS's.

use super::component::component;
use super::real::{Real, Vec2, unit_or_alpha};
use crate::params::Config;

/// The flux magnitude below which the slip divides by this floor (a fraction of the reference, in
/// the inverse-Γ scale).
pub const SLIP_FLUX_FLOOR: f64 = 0.1;

/// The step `1 − e^{−2π·f·T_s}` of a first-order low-pass at `f_hz` sampled exactly at `t_s_s` (the
/// one-flux observers' speed filters).
pub fn lowpass_step(f_hz: f64, t_s_s: f64) -> f64 {
    let w = 2.0 * std::f64::consts::PI * f_hz;
    -(-w * t_s_s).exp_m1()
}

/// The angle from `a` to `b` (rad) by its half-angle tangent `t = (a × b)/(|a||b| + a·b)`,
/// `θ = 2·atan t`, the arctangent as its series to t⁹ (|t| ≤ 0.05 at 1000 rad/s and 100 µs:
/// error below 1e-12; clamped to |t| ≤ 1). Zero while either vector is zero.
#[inline(always)]
pub fn angle_between<T: Real>(a: Vec2<T>, b: Vec2<T>) -> T {
    let den = a.norm() * b.norm() + a.dot(b);
    let ok = den.gt(T::lit(1e-12));
    let t = (a.cross(b) / den.max(T::lit(1e-12))).max(-T::one()).min(T::one());
    let t2 = t * t;
    // t − t³/3 + t⁵/5 − t⁷/7 + t⁹/9, Horner form
    let mut s = T::lit(1.0 / 9.0);
    for n in [7.0, 5.0, 3.0, 1.0] {
        s = T::lit(1.0 / n) - t2 * s;
    }
    T::select(ok, T::lit(2.0) * t * s, T::zero())
}

component! {
#[derive(Clone, Copy, Debug, Default)]
pub struct ReducedOrder<T> params RoParams as "RoParams" state RoState as "RoState" live "RoLive" {
    pub r_s_ohm: T => param f32,
    /// R_R = (L_m/L_r)²·R_r of the inverse-Γ model (Ω).
    pub r_rr_ohm: T => param f32,
    /// L_σ = σL_s (H).
    pub l_sigma_h: T => param f32,
    /// α = R_R/L_M = 1/T̂_r0 (1/s).
    pub alpha: T => param f32,
    pub gain_alpha: T => param f32,
    pub gain_speed: T => param f32,
    /// `1 − e^{−α_o T_s}`: the speed filter's step.
    pub speed_step: T => param f32,
    /// L_r/L_m: the T model's rotor flux from ψ_R.
    pub t_scale: T => param f32,
    /// The slip's flux floor (inverse-Γ scale, Wb).
    pub psi_floor_wb: T => param f32,
    /// Rotor flux estimate ψ̂_R (inverse-Γ scale, Wb).
    pub psi_rr: Vec2<T> => state Vec2<f32> as vector,
    /// Electrical speed estimate ω̂_e (rad/s).
    pub w_e_hat: T => state f32 as scalar,
    /// The flux estimate's rotation over the last sample, ω_s (rad/s el).
    pub w_s: T,
}
}

impl<T: Real> ReducedOrder<T> {
    pub fn new(cfg: &Config) -> Self {
        let n = &cfg.nominal;
        let o = &cfg.observer;
        let k = n.l_m_h / n.l_r_h;
        let l_mm = n.l_m_h * k;
        let alpha = 1.0 / n.t_r_hat0_s;
        Self {
            r_s_ohm: T::lit(n.r_s_ohm),
            r_rr_ohm: T::lit(alpha * l_mm),
            l_sigma_h: T::lit(n.sigma() * n.l_s_h),
            alpha: T::lit(alpha),
            gain_alpha: T::lit(o.ro_gain_alpha),
            gain_speed: T::lit(o.ro_gain_speed),
            speed_step: T::lit(lowpass_step(o.ro_speed_bw_hz, cfg.sim.t_s_s)),
            t_scale: T::lit(1.0 / k),
            psi_floor_wb: T::lit(SLIP_FLUX_FLOOR * k * cfg.controller.psi_r_ref_wb),
            psi_rr: Vec2::zero(),
            w_e_hat: T::zero(),
            w_s: T::zero(),
        }
    }

    /// The gain `k = (g_α·α + g_ω·|ω̂|)/(α − jω̂)` at the electrical speed estimate `w`.
    #[inline(always)]
    pub fn gain(&self, w: T) -> Vec2<T> {
        let num = self.gain_alpha * self.alpha + self.gain_speed * w.abs();
        Vec2::new(self.alpha, w).scale(num / (self.alpha * self.alpha + w * w))
    }

    /// One sample k−1 → k: `u` the voltage applied over k−1, `i0`, `i1` the currents at k−1 and k.
    /// Returns the rotor flux estimate in the T model's scale (what the drive orients on).
    #[inline(always)]
    pub fn reduced_order_step(&mut self, u: Vec2<T>, i0: Vec2<T>, i1: Vec2<T>, t_s: T) -> Vec2<T> {
        let i_mean = i0.add(i1).scale(T::lit(0.5));
        let psi = self.psi_rr;
        let f = unit_or_alpha(psi);
        // the stator side over the sample (V·s), and both sides' parts along f (V)
        let v_dt = u.sub(i_mean.scale(self.r_s_ohm)).scale(t_s).sub(i1.sub(i0).scale(self.l_sigma_h));
        let v_rotor = self.r_rr_ohm * i_mean.dot(f) - self.alpha * psi.norm();
        let v_stator = v_dt.dot(f) / t_s;
        let k = self.gain(self.w_e_hat);
        let next = psi.add(v_dt).add(k.cmul(f).scale(T::lit(2.0) * (v_rotor - v_stator) * t_s));
        // the speed: the estimate's rotation less the slip, filtered
        self.w_s = angle_between(psi, next) / t_s;
        // the slip at the sample's middle, where ī and the rotation belong (at `next` it would lag
        // by ω_s T_s/2: a 0.1 % speed bias at 20 rad/s)
        let mid = psi.add(next).scale(T::lit(0.5));
        let slip = self.r_rr_ohm * unit_or_alpha(mid).cross(i_mean) / mid.norm().max(self.psi_floor_wb);
        self.w_e_hat = self.w_e_hat + self.speed_step * (self.w_s - slip - self.w_e_hat);
        self.psi_rr = next;
        next.scale(self.t_scale)
    }

    /// Holds the speed estimate at `w_e` for the instances in `hold` (a held start).
    #[inline(always)]
    pub fn reduced_order_hold(&mut self, hold: T::Mask, w_e: T) {
        self.w_e_hat = T::select(hold, w_e, self.w_e_hat);
    }
}
