//! Reference model: the voltage model, eq (1).
//!
//! `ψ_s = ∫(u_s − R_s i_s) dt`, `ψ_r = (L_r/L_m)(ψ_s − σ L_s i_s)`.
//! At sample k it integrates over sample k−1 with the voltage applied over that sample (known to an
//! average-value inverter) and the trapezoidal mean of the currents measured at k−1 and k.
//! With a compensated integrator the stator flux is the integrator's output times `C_b(ω̂_f)ⁿ`
//! ([`super::compensation`]).

use super::compensation::{CompParams, Compensation};
use super::component::component;
use super::integrator::{IntegParams, IntegState, Integrator};
use super::real::{Real, Vec2};
use crate::params::Config;

component! {
#[derive(Clone, Copy, Debug)]
pub struct VoltageModel<T> params VmParams as "VmParams" state VmState as "VmState" live "VmLive" {
    pub r_s_ohm: T => param f32,
    pub sigma_l_s_h: T => param f32,
    pub l_r_over_l_m: T => param f32,
    pub integrator: Integrator<T> => split [IntegParams, IntegState] as nested,
    pub comp: Compensation<T> => param CompParams,
    /// Stator flux from the integrator, compensated where that is on (Wb).
    pub psi_s: Vec2<T>,
    /// Rotor flux of the voltage model (Wb).
    pub psi_r: Vec2<T>,
}
}

impl<T: Real> VoltageModel<T> {
    pub fn new(cfg: &Config) -> Self {
        let n = &cfg.nominal;
        Self {
            r_s_ohm: T::lit(n.r_s_ohm),
            sigma_l_s_h: T::lit(n.sigma() * n.l_s_h),
            l_r_over_l_m: T::lit(n.l_r_h / n.l_m_h),
            integrator: Integrator::new(&cfg.observer, cfg.sim.t_s_s),
            comp: Compensation::new(cfg),
            psi_s: Vec2::zero(),
            psi_r: Vec2::zero(),
        }
    }

    /// Advances over one sample: `u_prev` applied over it, currents `i_prev` at its start, `i` at its end;
    /// `w_f` is the synchronous-frequency estimate ω̂_f the compensation is evaluated at, `open` where a
    /// start-up aid still closes the loop.
    #[inline(always)]
    pub fn voltage_model_step(
        &mut self,
        u_prev: Vec2<T>,
        i_prev: Vec2<T>,
        i: Vec2<T>,
        w_f: T,
        open: T::Mask,
    ) -> Vec2<T> {
        let i_mean = i_prev.add(i).scale(T::lit(0.5));
        let emf = u_prev.sub(i_mean.scale(self.r_s_ohm));
        self.psi_s = self.comp.compensate(self.integrator.integrate(emf), w_f, open);
        self.psi_r = self.psi_s.sub(i.scale(self.sigma_l_s_h)).scale(self.l_r_over_l_m);
        self.psi_r
    }
}
