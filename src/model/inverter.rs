//! The inverter between the controller and the machine (docs/method.md §2.1).
//!
//! `ideal`: the machine gets the commanded voltage exactly. `averaged`: a two-level inverter averaged
//! over one PWM period. Each leg's pole voltage loses, against its reference,
//!
//! `e_x = U_e·s(i_x) + r_on·i_x`, `U_e = t_d·f_sw·U_dc + v_on`, x = a, b, c,
//!
//! the dead time (during t_d per switching edge the freewheeling diode, chosen by the current's sign,
//! sets the pole voltage) and the device's on-state drop. `s(i) = clamp(i/I_b, −1, 1)`: the averaged
//! model's sign, linear within the zero-current band |i| < I_b where the PWM ripple carries the
//! current across zero within a period and the true error lies between its two signed values. The
//! error's αβ vector is the Clarke transform of the three (the machine's floating neutral removes
//! their common part), of magnitude `(4/3)·U_e` in each current sector and fundamental `(4/π)·U_e`.
//! Evaluated once per sample from the phase currents at its start (the plant holds the voltage over
//! the sample), so a current crossing zero within a sample keeps the old sign until the next one.
//!
//! With `inverter.ripple_band` the band is each phase's own, per carrier period: half the
//! peak-to-peak ripple of its current, from the three legs' duties of that sample ([`ripple_bands`]).
//!
//! Dead-time compensation adds the drive's estimate `Û_e·ŝ(î_x)` (its own t̂_d, v̂_on and band, signed
//! by the measured current) to the modulator's reference; it leaves the residual
//! `U_e·s(i_x) − Û_e·ŝ(î_x) + r_on·i_x` (the slope is part of the machine's apparent R_s).

use super::component::component;
use super::real::{Mask, Real, Vec2};
use super::sensors::{clarke, phases};
use crate::params::{Config, InverterModel};

/// The averaged model's sign `clamp(i·inv_band, −1, 1)` (`inv_band` = 1/I_b).
#[inline(always)]
pub fn band_sign<T: Real>(i: T, inv_band: T) -> T {
    (i * inv_band).max(-T::one()).min(T::one())
}

/// The αβ vector of `u_e·s(i_x)` over the three phases of the current `i`.
#[inline(always)]
pub fn signed_error<T: Real>(i: Vec2<T>, u_e: T, inv_band: T) -> Vec2<T> {
    let [a, b, c] = phases(i).map(|x| band_sign(x, inv_band));
    clarke(a, b, c).scale(u_e)
}

/// The αβ vector of `u_e·s_x(i_x)` with each phase's own `1/I_b` (`inv_bands`).
#[inline(always)]
pub fn signed_error_banded<T: Real>(i: Vec2<T>, u_e: T, inv_bands: [T; 3]) -> Vec2<T> {
    let p = phases(i);
    let [a, b, c] = [0, 1, 2].map(|x| band_sign(p[x], inv_bands[x]));
    clarke(a, b, c).scale(u_e)
}

/// The duties of the three legs for the reference `u_mod` (V): space-vector PWM (min-max zero
/// sequence), `d_x = 1/2 + (u_x − (max + min)/2)/U_dc`, clamped to [0, 1].
#[inline(always)]
pub fn duties<T: Real>(u_mod: Vec2<T>, inv_u_dc: T) -> [T; 3] {
    let [a, b, c] = phases(u_mod);
    let mid = (a.max(b).max(c) + a.min(b).min(c)) * T::lit(0.5);
    [a, b, c].map(|x| (T::lit(0.5) + (x - mid) * inv_u_dc).max(T::zero()).min(T::one()))
}

/// Each phase's half peak-to-peak current ripple over a carrier period (A), for centre-aligned PWM
/// with duties `d`; `scale` = `U_dc/(f_sw·σL_s)`. In the first half of the period, θ ∈ [0, ½] (units
/// of the carrier period), leg y is on from `θ_y = (1 − d_y)/2`, so the ripple of phase x is
/// `r_x(θ) = scale·[(θ − θ_x)⁺ − ⅓·Σ_y (θ − θ_y)⁺ − (d_x − d̄)·θ]`: piecewise linear, zero at 0 and ½
/// and odd about ½, so its extremes lie at the θ_y and the band is `max_y |r_x(θ_y)|`.
#[inline(always)]
pub fn ripple_bands<T: Real>(d: [T; 3], scale: T) -> [T; 3] {
    let third = T::lit(1.0 / 3.0);
    let mean = (d[0] + d[1] + d[2]) * third;
    let theta = d.map(|dy| (T::one() - dy) * T::lit(0.5));
    let ramp = |t: T, t0: T| (t - t0).max(T::zero());
    [0, 1, 2].map(|x| {
        let r = |t: T| {
            let all = ramp(t, theta[0]) + ramp(t, theta[1]) + ramp(t, theta[2]);
            (ramp(t, theta[x]) - all * third - (d[x] - mean) * t).abs()
        };
        r(theta[0]).max(r(theta[1])).max(r(theta[2])) * scale
    })
}

/// `1/I_b`, where a band of 0 is the sign itself.
fn inverse_band(band_a: f64) -> f64 {
    if band_a > 0.0 { 1.0 / band_a } else { 1e30 }
}

component! {
/// The inverter of one instance.
#[derive(Clone, Copy, Debug)]
pub struct Inverter<T: Real> params InverterParams as "InverterParams" state InvState as "InvState" live "InvLive" {
    /// `inverter.model = averaged`.
    pub averaged: T::Mask => param u32,
    /// `U_e = t_d·f_sw·U_dc + v_on` (V) and the slope r_on (Ω).
    pub u_e_v: T => param f32,
    pub r_on_ohm: T => param f32,
    /// 1/I_b of the plant's zero-current band (1/A).
    pub inv_band: T => param f32,
    /// `inverter.comp`: the modulator adds the drive's estimate.
    pub comp: T::Mask => param u32,
    /// The drive's estimate: Û_e and 1/Î_b.
    pub comp_u_e_v: T => param f32,
    pub comp_inv_band: T => param f32,
    /// `inverter.ripple_band`: the plant's band per carrier period from the duties; `1/U_dc` and the
    /// ripple's scale `U_dc/(f_sw·σL_s)` (A).
    pub ripple: bool => param u32,
    pub inv_u_dc: T => param f32,
    pub ripple_scale_a: T => param f32,
    /// `inverter.delay_samples = 1`: a command reaches the modulator one sample after it is computed;
    /// `pending` is the one computed at the previous sample.
    pub delay: bool => param u32,
    pub pending: Vec2<T> => state Vec2<f32> as vector_if(delay),
}
}

impl<T: Real> Inverter<T> {
    pub fn new(cfg: &Config) -> Self {
        let inv = &cfg.inverter;
        let or_actual = |x: f64, actual: f64| if x < 0.0 { actual } else { x };
        let comp_t_d = or_actual(inv.comp_dead_time_s, inv.dead_time_s);
        let comp_v_on = or_actual(inv.comp_v_on_v, inv.v_on_v);
        Self {
            averaged: T::Mask::splat(inv.model == InverterModel::Averaged),
            u_e_v: T::lit(cfg.inverter_error_v()),
            r_on_ohm: T::lit(inv.r_on_ohm),
            inv_band: T::lit(inverse_band(cfg.inverter_band_a(inv.zero_band_a))),
            comp: T::Mask::splat(inv.comp),
            comp_u_e_v: T::lit(comp_t_d * inv.f_sw_hz * inv.u_dc_v + comp_v_on),
            comp_inv_band: T::lit(inverse_band(cfg.inverter_band_a(inv.comp_band_a))),
            ripple: inv.ripple_band,
            inv_u_dc: T::lit(1.0 / inv.u_dc_v),
            ripple_scale_a: T::lit(inv.u_dc_v / (inv.f_sw_hz * cfg.machine.sigma() * cfg.machine.l_s_h)),
            delay: inv.delay_samples == 1,
            pending: Vec2::zero(),
        }
    }

    /// The command the modulator gets at this sample for the controller's `u_cmd`: `u_cmd` itself, or
    /// with a computation delay the previous sample's (`u_cmd` waits for the next).
    #[inline(always)]
    pub fn delayed(&mut self, u_cmd: Vec2<T>) -> Vec2<T> {
        if !self.delay {
            return u_cmd;
        }
        std::mem::replace(&mut self.pending, u_cmd)
    }

    /// The drive's estimate of the inverter's error at the measured current `i_meas`.
    #[inline(always)]
    pub fn estimated_error(&self, i_meas: Vec2<T>) -> Vec2<T> {
        signed_error(i_meas, self.comp_u_e_v, self.comp_inv_band)
    }

    /// The modulator's reference: the controller's voltage `u_cmd`, plus the compensation when on.
    #[inline(always)]
    pub fn modulator_reference(&self, u_cmd: Vec2<T>, i_meas: Vec2<T>) -> Vec2<T> {
        let on = self.averaged & self.comp;
        if !on.any() {
            return u_cmd;
        }
        Vec2::select(on, u_cmd.add(self.estimated_error(i_meas)), u_cmd)
    }

    /// The voltage the machine gets over the sample for the modulator's reference `u_mod`, with the
    /// phase currents `i_s` at the sample's start.
    #[inline(always)]
    pub fn output_voltage(&self, u_mod: Vec2<T>, i_s: Vec2<T>) -> Vec2<T> {
        if !self.averaged.any() {
            return u_mod;
        }
        let signed = if self.ripple {
            // a band below 1 µA is the sign itself
            let inv =
                ripple_bands(duties(u_mod, self.inv_u_dc), self.ripple_scale_a).map(|b| T::one() / b.max(T::lit(1e-6)));
            signed_error_banded(i_s, self.u_e_v, inv)
        } else {
            signed_error(i_s, self.u_e_v, self.inv_band)
        };
        let e = signed.add(i_s.scale(self.r_on_ohm));
        Vec2::select(self.averaged, u_mod.sub(e), u_mod)
    }

    /// The voltage a drive without voltage sensors reconstructs: the modulator's reference less its
    /// estimate of the error (the controller's own voltage when the compensation is on).
    #[inline(always)]
    pub fn reconstructed_voltage(&self, u_cmd: Vec2<T>, i_meas: Vec2<T>) -> Vec2<T> {
        let with_estimate = self.averaged & !self.comp;
        if !with_estimate.any() {
            return u_cmd;
        }
        Vec2::select(with_estimate, u_cmd.sub(self.estimated_error(i_meas)), u_cmd)
    }
}
