//! The adaptive full-order flux observer (Kubota, Matsuse & Nakano, IEEE TIA 1993), the field's
//! second reference observer, in the inverse-Γ model (docs/method.md §3.7), in two gain designs.
//!
//! The machine in stator coordinates (the parameters those of the reduced-order observer,
//! [`super::reduced_order`]: `L_σ = σL_s`, `R_R = (L_m/L_r)²R_r`, `α = R_R/L_M = 1/T̂_r0`,
//! `R_σ = R_s + R_R`), with the stator flux `ψ_s = L_σ i_s + ψ_R` as the first state:
//!
//! `dψ_s/dt = u_s − R_s i_s`,  `dψ_R/dt = R_R i_s − (α − jω_m)ψ_R`.
//!
//! The observer runs the same model on its estimates, corrected by the current error
//! `e = i_s − î_s`, `î_s = (ψ̂_s − ψ̂_R)/L_σ`:
//!
//! `dψ̂_s/dt = u_s − R_s î_s + k_s·e`,  `dψ̂_R/dt = R_R î_s − (α − jω̂_m)ψ̂_R + k_r·e`,
//!
//! and adapts its speed so that the error's part across the flux vanishes (Kubota's law,
//! normalised by |ψ̂_R|²): `ε = (e × ψ̂_R)/|ψ̂_R|²`, `ω̂_m = K_p·ε + K_i∫ε dt`.
//!
//! The gains (Ω), both affine in the speed estimate, `k = k₀ + j·k₁·sat(ω̂_m)`:
//!
//! - **Kubota's** (`full_order_kubota`): the observer's poles κ times the machine's. In the current
//!   form `L_σ dî/dt = … + L_σ g_s e`, `dψ̂_R/dt = … + g_r e` that is
//!   `g_s = (κ − 1)(R_σ/L_σ + α − jω̂_m)`, `g_r = (κ² − 1)R_s − L_σ g_s`; here
//!   `k_s = L_σ g_s + g_r = (κ² − 1)R_s`, `k_r = g_r` (no saturation of ω̂_m).
//! - **Stabilised** (`full_order_stabilised`): `k_s = j·sat(ω̂_m)·R_s/α`, `k_r = 0`, with
//!   `sat` clamping ω̂_m to ±ω_λ. Derived in docs/method.md §3.7 from the steady-state sign
//!   condition of the speed adaptation (the design rule of Suwankawin & Sangwongwanich 2002 and
//!   Hinkkanen & Luomi 2004): the speed error's steady-state effect on ε has the sign of ω̂ − ω at
//!   every nonzero stator frequency while |ω̂_m| ≤ ω_λ, and above ω_λ wherever the slip is below
//!   ω_λ (ω_λ defaults to the slip at the controller's current limit).
//!
//! The adaptation's PI from the error's high-speed gain `g₀ = ∂ε/∂(ω − ω̂) = 1/(R_R + L_σα)` at no
//! load and zero observer gain: `K_p = 2α_ω/g₀`, `K_i = α_ω²/g₀` (a double pole at α_ω on that
//! gain). Sampled, one step of ω̂ moves ε by `−T_s/L_σ` per rad/s within the same sample, so the
//! loop's multiplier there is `1 − R_σT_s/L_σ − K_pT_s/L_σ`: α_ω is lowered where `K_pT_s/L_σ`
//! would exceed 1 ([`adaptation_gains`]).
//!
//! The drive (speed loop, hand-over check, metrics) reads ω̂ low-passed at α_f = 2π·40 Hz
//! (`observer.fo_speed_filter_hz`, as the reduced-order observer's speed estimate): the PI's
//! proportional path passes the current sensors' noise straight into ω̂ (5 mA of noise: ±4.6 % of
//! 80 rad/s sample to sample, and the hand-over check never agrees); the observer's own model and
//! gain use the unfiltered ω̂.
//!
//! Discretisation over sample k−1 → k: Heun's method (the trapezoidal predictor–corrector) with
//! the voltage applied over k−1 held and the measured current going from `i_{k−1}` (predictor) to
//! `i_k` (corrector), ω̂ of k−1 held; then ε from `i_k` and the new estimates, and the PI (the
//! integral takes this sample's ε first, like the drive's PIs). ω̂ is electrical, as the MRAS's.

use super::component::component;
use super::real::{Real, Vec2};
use super::reduced_order::angle_between;
use crate::params::{Config, ObserverKind};

/// The flux magnitude below which ε divides by this floor (a fraction of the reference, in the
/// inverse-Γ scale), as the reduced-order observer's slip.
pub const EPS_FLUX_FLOOR: f64 = 0.1;

/// The speed adaptation's gain `g₀ = 1/(R_R + L_σα)` (A/Wb per rad/s), its double pole α_ω (rad/s)
/// and its PI `(K_p, K_i)`, with the nominal parameters: α_ω = 2π·`observer.fo_speed_bw_hz`, lowered
/// where the sampled proportional step `K_p·T_s/L_σ` would exceed 1 (the fast mode's multiplier
/// `1 − R_σT_s/L_σ − K_pT_s/L_σ` then stays ≥ −R_σT_s/L_σ: it does not alternate sample to sample;
/// at 2 it would grow).
pub fn adaptation_gains(cfg: &Config) -> (f64, f64, f64, f64) {
    let n = &cfg.nominal;
    let k = n.l_m_h / n.l_r_h;
    let alpha = 1.0 / n.t_r_hat0_s;
    let r_rr = alpha * n.l_m_h * k;
    let l_sigma = n.sigma() * n.l_s_h;
    let g0 = 1.0 / (r_rr + l_sigma * alpha);
    let w_max = l_sigma * g0 / (2.0 * cfg.sim.t_s_s);
    let w_a = (2.0 * std::f64::consts::PI * cfg.observer.fo_speed_bw_hz).min(w_max);
    (g0, w_a, 2.0 * w_a / g0, w_a * w_a / g0)
}

/// The sampled adaptation's proportional step `K_p·T_s/L_σ` (at most 1 by [`adaptation_gains`]).
pub fn kp_step(cfg: &Config) -> f64 {
    let (_, _, kp, _) = adaptation_gains(cfg);
    kp * cfg.sim.t_s_s / (cfg.nominal.sigma() * cfg.nominal.l_s_h)
}

/// ω_λ of the stabilised gain (rad/s el): `observer.fo_gain_speed_rad_s`, or (−1) the slip at the
/// controller's torque-current limit with the nominal parameters, `L_m·i_T,max/(T̂_r0·ψ_r*)`.
pub fn gain_speed_rad_s(cfg: &Config) -> f64 {
    let o = &cfg.observer;
    if o.fo_gain_speed_rad_s >= 0.0 {
        return o.fo_gain_speed_rad_s;
    }
    cfg.nominal.l_m_h * cfg.controller.i_t_max_a / (cfg.nominal.t_r_hat0_s * cfg.controller.psi_r_ref_wb)
}

component! {
#[derive(Clone, Copy, Debug, Default)]
pub struct FullOrder<T> params FoParams as "FoParams" state FoState as "FoState" live "FoLive" {
    pub r_s_ohm: T => param f32,
    /// R_R = (L_m/L_r)²·R_r of the inverse-Γ model (Ω).
    pub r_rr_ohm: T => param f32,
    /// 1/L_σ (1/H).
    pub inv_l_sigma: T => param f32,
    /// α = R_R/L_M = 1/T̂_r0 (1/s).
    pub alpha: T => param f32,
    /// The stator gain `k_s = ks0 + j·ks1·sat(ω̂)` (Ω; ks1 in Ω per rad/s).
    pub ks0: T => param f32,
    pub ks1: T => param f32,
    /// The rotor gain `k_r = kr0 + j·kr1·sat(ω̂)`.
    pub kr0: T => param f32,
    pub kr1: T => param f32,
    /// ω_λ: the gain's speed clamp (rad/s el).
    pub w_lambda: T => param f32,
    /// The speed adaptation's PI on ε (rad/s per A/Wb, and per s).
    pub kp: T => param f32,
    pub ki: T => param f32,
    /// L_r/L_m: the T model's rotor flux from ψ_R.
    pub t_scale: T => param f32,
    /// ε's flux floor squared (inverse-Γ scale, Wb²).
    pub psi_floor2: T => param f32,
    /// `1 − e^{−α_f T_s}`: the step of the drive's speed filter.
    pub filter_step: T => param f32,
    /// Stator flux estimate ψ̂_s (Wb).
    pub psi_s: Vec2<T> => state Vec2<f32> as vector,
    /// Rotor flux estimate ψ̂_R (inverse-Γ scale, Wb).
    pub psi_rr: Vec2<T> => state Vec2<f32> as vector,
    /// The speed adaptation's integral (rad/s el).
    pub integral: T => state f32 as scalar,
    /// The adaptation's electrical speed estimate ω̂_e (rad/s): what the observer's model and gain use.
    pub w_e_hat: T => state f32 as scalar,
    /// ω̂_e low-passed at α_f: what the drive reads (speed loop, hand-over, metrics).
    pub w_e_filt: T => state f32 as scalar,
    /// The flux estimate's rotation over the last sample, ω_s (rad/s el).
    pub w_s: T,
}
}

/// The dynamics `(dψ̂_s/dt, dψ̂_R/dt)` at the estimates `(psi_s, psi_rr)`, voltage `u`, measured
/// current `i`, gains `k_s`, `k_r` and speed `w`.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn derivative<T: Real>(
    o: &FullOrder<T>,
    psi_s: Vec2<T>,
    psi_rr: Vec2<T>,
    u: Vec2<T>,
    i: Vec2<T>,
    k_s: Vec2<T>,
    k_r: Vec2<T>,
    w: T,
) -> (Vec2<T>, Vec2<T>) {
    let i_hat = psi_s.sub(psi_rr).scale(o.inv_l_sigma);
    let e = i.sub(i_hat);
    let d_s = u.sub(i_hat.scale(o.r_s_ohm)).add(k_s.cmul(e));
    // −(α − jω)ψ̂_R = −αψ̂_R + jωψ̂_R
    let d_r = i_hat.scale(o.r_rr_ohm).sub(psi_rr.scale(o.alpha)).add(psi_rr.j().scale(w)).add(k_r.cmul(e));
    (d_s, d_r)
}

impl<T: Real> FullOrder<T> {
    pub fn new(cfg: &Config) -> Self {
        let n = &cfg.nominal;
        let k = n.l_m_h / n.l_r_h;
        let alpha = 1.0 / n.t_r_hat0_s;
        let r_rr = alpha * n.l_m_h * k;
        let l_sigma = n.sigma() * n.l_s_h;
        let (_, _, kp, ki) = adaptation_gains(cfg);
        let kappa = cfg.observer.fo_pole_ratio;
        // (ks0, ks1, kr0, kr1, ω_λ); the MRAS's and the reduced-order observer's instances carry
        // Kubota's constants unused
        let (ks0, ks1, kr0, kr1, w_lambda) = match cfg.observer.kind {
            ObserverKind::FullOrderStabilised => (0.0, n.r_s_ohm / alpha, 0.0, 0.0, gain_speed_rad_s(cfg)),
            _ => {
                let k2 = (kappa * kappa - 1.0) * n.r_s_ohm;
                // g_r = k2 − (κ−1)(R_σ + L_σα) + j(κ−1)L_σω̂
                let kr0 = k2 - (kappa - 1.0) * (n.r_s_ohm + r_rr + l_sigma * alpha);
                (k2, 0.0, kr0, (kappa - 1.0) * l_sigma, 1e30)
            }
        };
        Self {
            r_s_ohm: T::lit(n.r_s_ohm),
            r_rr_ohm: T::lit(r_rr),
            inv_l_sigma: T::lit(1.0 / l_sigma),
            alpha: T::lit(alpha),
            ks0: T::lit(ks0),
            ks1: T::lit(ks1),
            kr0: T::lit(kr0),
            kr1: T::lit(kr1),
            w_lambda: T::lit(w_lambda),
            kp: T::lit(kp),
            ki: T::lit(ki),
            t_scale: T::lit(1.0 / k),
            psi_floor2: T::lit((EPS_FLUX_FLOOR * k * cfg.controller.psi_r_ref_wb).powi(2)),
            filter_step: T::lit(super::reduced_order::lowpass_step(cfg.observer.fo_speed_filter_hz, cfg.sim.t_s_s)),
            psi_s: Vec2::zero(),
            psi_rr: Vec2::zero(),
            integral: T::zero(),
            w_e_hat: T::zero(),
            w_e_filt: T::zero(),
            w_s: T::zero(),
        }
    }

    /// The gains `(k_s, k_r)` at the electrical speed estimate `w`.
    #[inline(always)]
    pub fn gains(&self, w: T) -> (Vec2<T>, Vec2<T>) {
        let ws = w.max(-self.w_lambda).min(self.w_lambda);
        (Vec2::new(self.ks0, self.ks1 * ws), Vec2::new(self.kr0, self.kr1 * ws))
    }

    /// One sample k−1 → k: `u` the voltage applied over k−1, `i0`, `i1` the currents at k−1 and k.
    /// Returns the rotor flux estimate in the T model's scale (what the drive orients on).
    #[inline(always)]
    pub fn full_order_step(&mut self, u: Vec2<T>, i0: Vec2<T>, i1: Vec2<T>, t_s: T) -> Vec2<T> {
        let w = self.w_e_hat;
        let (k_s, k_r) = self.gains(w);
        let (s0, r0) = (self.psi_s, self.psi_rr);
        let (ds0, dr0) = derivative(self, s0, r0, u, i0, k_s, k_r, w);
        let (s1, r1) = (s0.add(ds0.scale(t_s)), r0.add(dr0.scale(t_s)));
        let (ds1, dr1) = derivative(self, s1, r1, u, i1, k_s, k_r, w);
        let h = t_s * T::lit(0.5);
        let psi_s = s0.add(ds0.add(ds1).scale(h));
        let psi_rr = r0.add(dr0.add(dr1).scale(h));
        self.w_s = angle_between(r0, psi_rr) / t_s;
        // the speed adaptation on the error at k
        let e = i1.sub(psi_s.sub(psi_rr).scale(self.inv_l_sigma));
        let eps = e.cross(psi_rr) / psi_rr.norm2().max(self.psi_floor2);
        self.integral = self.integral + self.ki * t_s * eps;
        self.w_e_hat = self.kp * eps + self.integral;
        self.w_e_filt = self.w_e_filt + self.filter_step * (self.w_e_hat - self.w_e_filt);
        self.psi_s = psi_s;
        self.psi_rr = psi_rr;
        psi_rr.scale(self.t_scale)
    }

    /// Holds the speed estimate at `w_e` for the instances in `hold` (a held start): the integral
    /// and the filter take it, so that the release goes on from it.
    #[inline(always)]
    pub fn full_order_hold(&mut self, hold: T::Mask, w_e: T) {
        self.w_e_hat = T::select(hold, w_e, self.w_e_hat);
        self.w_e_filt = T::select(hold, w_e, self.w_e_filt);
        self.integral = T::select(hold, w_e, self.integral);
    }
}
