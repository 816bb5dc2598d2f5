//! Rotor-time-constant identification (docs/method.md §3, eq (5)–(21)) and the coupled baseline.
//!
//! - `paper`: reference `|ψ_r|` from the voltage model, eq (6); adjustable `|ψ̂_r| = L_m i_sM/(T̂_r s + 1)`,
//!   eq (8), discretised exactly, `i_sM` the measured current on the field axis; law (21)
//!   `T̂_r = T̂_r0 + (K_p + K_i/s)·(1/|ψ_r| − 1/|ψ̂_r|)`. The excitation is a sinusoid added to i_sM*
//!   (in the controller).
//! - `paper_literal`: the same law with the sinusoid added to the reference magnitude |ψ_r| itself.
//! - `coupled` (Table 2's "traditional method"): `1/T̂_r` adapted from the same current-model flux error
//!   that drives the speed. With `e = ψ_v − ψ̂_i` the error dynamics carry `−(1/T_r − 1/T̂_r)(ψ̂_i − L_m i_s)`;
//!   the Lyapunov function `|e|²/2 + (1/T_r − 1/T̂_r)²/(2γ)` then gives
//!   `d(1/T̂_r)/dt = −γ·(ψ_v − ψ̂_i)·(ψ̂_i − L_m i_s)`, used as a PI on the dot product normalised by |ψ̂_i|².
//!
//! - `correlation` (not in the paper): eq (8)'s magnitude against the voltage model's at an i_sM*
//!   injection, correlated with eq (8)'s sensitivity to T̂_r ([`super::tr_correlation`]).
//!
//! Every law is frozen while either flux magnitude is below `freeze_flux_wb` or before `start_s`, and
//! T̂_r is bounded to `[t_r_min_s, t_r_max_s]` (the integral is clamped with it: no wind-up).

use super::component::component;
use super::real::{Mask, Real, Vec2, exp_small};
use super::tr_correlation::{CorrParams, CorrState, Correlation};
use super::voltage_model::VoltageModel;
use crate::params::{Config, TrIdMethod};

component! {
#[derive(Clone, Copy, Debug)]
pub struct TrId<T> params TrIdParams as "TrIdParams" state TrIdState as "TrIdState" live "TrIdLive" {
    pub method: TrIdMethod => param u32,
    pub kp: T => param f32,
    pub ki: T => param f32,
    pub l_m_h: T => param f32,
    pub t_r_hat0_s: T => param f32,
    pub t_r_min_s: T => param f32,
    pub t_r_max_s: T => param f32,
    pub freeze_flux_wb: T => param f32,
    pub start_step: u32 => param u32,
    pub literal_amp_wb: T => param f32,
    pub integral: T => state f32 as scalar,
    /// Current estimate T̂_r (s).
    pub t_r_hat_s: T => state f32 as scalar,
    /// Field-frame magnitude model |ψ̂_r|, eq (8) (Wb).
    pub psi_mag_hat_wb: T => state f32 as scalar,
    /// The correlation law's constants and filters.
    pub corr: Correlation<T> => split [CorrParams, CorrState],
}
}

impl<T: Real> TrId<T> {
    pub fn new(cfg: &Config) -> Self {
        let t = &cfg.trid;
        let (kp, ki) = match t.method {
            TrIdMethod::Coupled => (t.coupled_kp, t.coupled_ki),
            _ => (t.paper_kp, t.paper_ki),
        };
        Self {
            method: t.method,
            kp: T::lit(kp),
            ki: T::lit(ki),
            l_m_h: T::lit(cfg.nominal.l_m_h),
            t_r_hat0_s: T::lit(cfg.nominal.t_r_hat0_s),
            t_r_min_s: T::lit(t.t_r_min_s),
            t_r_max_s: T::lit(t.t_r_max_s),
            freeze_flux_wb: T::lit(t.freeze_flux_wb),
            // scenario time: from the end of the start sequence
            start_step: ((super::start_sequence::offset_s(cfg) + t.start_s) / cfg.sim.t_s_s).round() as u32,
            literal_amp_wb: T::lit(t.literal_amp_wb),
            integral: T::zero(),
            t_r_hat_s: T::lit(cfg.nominal.t_r_hat0_s),
            psi_mag_hat_wb: T::zero(),
            corr: Correlation::new(cfg),
        }
    }

    /// One identification step at sample `k`. `field` is the unit phasor of the field axis, `inj` the
    /// injection phasor's sine at this sample; `i_mean` the sample's trapezoidal mean current, `vm`
    /// the voltage model and `w_f` the ω̂_f its compensation was evaluated at (`open` where an aid closes the loop), `w_err` the speed
    /// loop's tracking error ω* − ω̂_m (correlation law). Returns the instances whose T̂_r adapted.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)] // the WGSL twin takes the same flat argument list
    pub fn tr_id_step(
        &mut self,
        k: u32,
        psi_v: Vec2<T>,
        psi_i: Vec2<T>,
        i_mean: Vec2<T>,
        i_s: Vec2<T>,
        field: Vec2<T>,
        inj_sin: T,
        vm: &VoltageModel<T>,
        w_f: T,
        open: T::Mask,
        w_err: T,
        t_s: T,
    ) -> T::Mask {
        let learning = k >= self.start_step;
        let none = T::Mask::splat(false);
        match self.method {
            TrIdMethod::Off => none,
            TrIdMethod::Paper | TrIdMethod::PaperLiteral => {
                // eq (8), exact for i_sM held over the sample
                let i_sm = i_s.dot(field);
                let decay = exp_small(-t_s / self.t_r_hat_s);
                self.psi_mag_hat_wb = decay * self.psi_mag_hat_wb + (T::one() - decay) * self.l_m_h * i_sm;
                let mut psi_ref = psi_v.norm();
                if self.method == TrIdMethod::PaperLiteral {
                    psi_ref = psi_ref + self.literal_amp_wb * inj_sin;
                }
                let adapt = psi_ref.gt(self.freeze_flux_wb) & self.psi_mag_hat_wb.gt(self.freeze_flux_wb);
                if !learning {
                    return none;
                }
                if adapt.any() {
                    let eps = T::one() / psi_ref - T::one() / self.psi_mag_hat_wb;
                    // bound T̂_r and the integral with it (anti-windup)
                    let integral = (self.integral + self.ki * eps * t_s)
                        .max(self.t_r_min_s - self.t_r_hat0_s)
                        .min(self.t_r_max_s - self.t_r_hat0_s);
                    let t_r_hat = (self.t_r_hat0_s + self.kp * eps + integral).max(self.t_r_min_s).min(self.t_r_max_s);
                    self.integral = T::select(adapt, integral, self.integral);
                    self.t_r_hat_s = T::select(adapt, t_r_hat, self.t_r_hat_s);
                }
                adapt
            }
            TrIdMethod::Correlation => {
                let floor = self.freeze_flux_wb * self.freeze_flux_wb;
                let enabled = T::Mask::splat(learning) & psi_v.norm2().gt(floor) & psi_i.norm2().gt(floor);
                let (step, adapt) = self.corr.correlation_step(
                    vm,
                    psi_v,
                    psi_i,
                    i_mean,
                    i_s,
                    w_f,
                    open,
                    w_err,
                    self.t_r_hat_s,
                    t_s,
                    enabled,
                );
                let t_r_hat = (self.t_r_hat_s + step).max(self.t_r_min_s).min(self.t_r_max_s);
                self.t_r_hat_s = T::select(adapt, t_r_hat, self.t_r_hat_s);
                adapt
            }
            TrIdMethod::Coupled => {
                let psi_i2 = psi_i.norm2();
                let floor = self.freeze_flux_wb * self.freeze_flux_wb;
                let adapt = psi_i2.gt(floor) & psi_v.norm2().gt(floor);
                if !learning {
                    return none;
                }
                if adapt.any() {
                    let err = psi_v.sub(psi_i).dot(psi_i.sub(i_s.scale(self.l_m_h))) / psi_i2;
                    let rho0 = T::one() / self.t_r_hat0_s;
                    let rho_min = T::one() / self.t_r_max_s;
                    let rho_max = T::one() / self.t_r_min_s;
                    let integral = (self.integral - self.ki * err * t_s).max(rho_min - rho0).min(rho_max - rho0);
                    let rho = (rho0 - self.kp * err + integral).max(rho_min).min(rho_max);
                    self.integral = T::select(adapt, integral, self.integral);
                    self.t_r_hat_s = T::select(adapt, T::one() / rho, self.t_r_hat_s);
                }
                adapt
            }
        }
    }
}
