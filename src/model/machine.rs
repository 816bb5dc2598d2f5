//! The plant: squirrel-cage induction machine, T-equivalent circuit, stationary αβ frame (docs/method.md §1).
//!
//! States: stator current `i_s` (A), rotor flux `ψ_r` (Wb), mechanical speed `ω_m` (rad/s).
//! - `dψ_r/dt = (L_m/T_r)·i_s − ψ_r/T_r + p·ω_m·Jψ_r`
//! - `di_s/dt = (u_s − R_s·i_s − (L_m/L_r)·dψ_r/dt) / (σ L_s)`
//! - `T_e = 1.5·p·(L_m/L_r)·(ψ_rα i_sβ − ψ_rβ i_sα)`, `J dω_m/dt = T_e − T_L − B·ω_m`
//!
//! Integrated with classic RK4, voltage and load torque held over the step (ZOH). A holding brake,
//! while it holds, keeps ω_m (dω_m/dt = 0 whatever the torques).
//!
//! With main-flux saturation (`machine.saturation = on`, docs/method.md §1.1) the same machine in its
//! Γ-equivalent form, whose magnetising inductance saturates with the stator flux:
//! - `ψ_s = L_M(|ψ_s|)·(i_s + i_R)`, `ψ_R = ψ_s + L_σ·i_R`, `L_M(ψ) = L_u/(1 + (β·ψ)^S)`
//! - `dψ_s/dt = u_s − R_s·i_s`, `dψ_R/dt = −R_R·i_R + p·ω_m·Jψ_R`, `T_e = 1.5·p·(ψ_s × i_s)`
//!
//! with the flux linkages as states (the currents follow from them explicitly: no algebraic loop).
//! From the linear table: `γ = L_s/L_m`, `L_σ = γ²L_r − L_s`, `R_R = γ²R_r`, and `L_u` such that
//! `L_M(ψ_ref) = L_s` (the table is the machine at its rated flux). The stored rotor flux stays in
//! the T model's scale, `ψ_r = ψ_R/γ`; the stored current is the one the fluxes give. With β = 0 the
//! two forms are the same machine (tests/plant.rs checks it to rounding).

use super::component::component;
use super::real::{Real, Vec2};
use crate::params::Config;

component! {
/// Plant constants, precomputed from [`Machine`].
#[derive(Clone, Copy, Debug)]
pub struct PlantParams<T> params PlantConsts as "PlantConsts" {
    pub r_s_ohm: T => param f32,
    pub l_m_h: T => param f32,
    pub l_r_h: T,
    pub l_m_over_l_r: T => param f32,
    pub sigma_l_s_h: T => param f32,
    pub pole_pairs: T => param f32,
    pub b_nms: T => param f32,
    /// Reciprocals and products the right-hand side uses four times per RK4 step.
    pub inv_t_r: T => param f32,
    pub l_m_over_t_r: T => param f32,
    pub inv_sigma_l_s: T => param f32,
    pub inv_j: T => param f32,
    /// `1.5·p·L_m/L_r`: torque per unit of ψ_r × i_s.
    pub torque_gain: T => param f32,
    /// Hold ω_m constant (a test bench with the rotor driven at a fixed speed).
    pub fixed_speed: bool,
    /// `machine.saturation = on`: the Γ model with a saturable magnetising inductance.
    pub saturated: bool => param u32,
    /// The Γ model's `γ = L_s/L_m` and its inverse, `1/L_σ`, `R_R` and `1/L_u`.
    pub gamma: T => param f32,
    pub inv_gamma: T => param f32,
    pub inv_l_sigma: T => param f32,
    pub r_rr_ohm: T => param f32,
    pub inv_l_unsat: T => param f32,
    /// The saturation curve's β (1/Wb) and exponent S.
    pub sat_beta: T => param f32,
    pub sat_exponent: u32 => param u32,
}
}

impl<T: Real> PlantParams<T> {
    /// The plant of `cfg`: its machine, with R_r at the rotor's temperature.
    pub fn new(cfg: &Config) -> Self {
        let m = &cfg.machine;
        let t_r = cfg.t_r_actual_s();
        let gamma = m.l_s_h / m.l_m_h;
        Self {
            r_s_ohm: T::lit(m.r_s_ohm),
            l_m_h: T::lit(m.l_m_h),
            l_r_h: T::lit(m.l_r_h),
            l_m_over_l_r: T::lit(m.l_m_h / m.l_r_h),
            sigma_l_s_h: T::lit(m.sigma() * m.l_s_h),
            pole_pairs: T::lit(m.pole_pairs),
            b_nms: T::lit(m.b_nms),
            inv_t_r: T::lit(1.0 / t_r),
            l_m_over_t_r: T::lit(m.l_m_h / t_r),
            inv_sigma_l_s: T::lit(1.0 / (m.sigma() * m.l_s_h)),
            inv_j: T::lit(1.0 / m.j_kgm2),
            torque_gain: T::lit(1.5 * m.pole_pairs * m.l_m_h / m.l_r_h),
            fixed_speed: false,
            saturated: m.saturation,
            gamma: T::lit(gamma),
            inv_gamma: T::lit(1.0 / gamma),
            inv_l_sigma: T::lit(1.0 / m.gamma_leakage_h()),
            r_rr_ohm: T::lit(gamma * gamma * cfg.rotor_resistance_ohm()),
            inv_l_unsat: T::lit(1.0 / m.unsaturated_inductance_h()),
            sat_beta: T::lit(m.sat_beta_per_wb),
            sat_exponent: m.sat_exponent,
        }
    }
}

/// `x^n` by repeated squaring (n the saturation curve's integer exponent, at most 15: four bits; the
/// shader's loop has the same fixed count).
#[inline(always)]
pub fn powi<T: Real>(x: T, n: u32) -> T {
    let (mut r, mut b) = (T::one(), x);
    for bit in 0..4 {
        if (n >> bit) & 1 == 1 {
            r = r * b;
        }
        b = b * b;
    }
    r
}

/// The Γ model's flux-linkage states of the saturated machine: `ψ_s`, `ψ_R = γ·ψ_r`, ω_m.
#[derive(Clone, Copy, Debug)]
struct GammaState<T> {
    psi_s: Vec2<T>,
    psi_rr: Vec2<T>,
    w_m: T,
}

impl<T: Real> GammaState<T> {
    #[inline(always)]
    fn axpy(self, h: T, d: Self) -> Self {
        Self {
            psi_s: self.psi_s.add(d.psi_s.scale(h)),
            psi_rr: self.psi_rr.add(d.psi_rr.scale(h)),
            w_m: self.w_m + d.w_m * h,
        }
    }
}

/// `1/L_M(|ψ_s|) = (1 + (β·|ψ_s|)^S)/L_u`.
#[inline(always)]
pub fn inverse_magnetising_inductance<T: Real>(p: &PlantParams<T>, psi_s: Vec2<T>) -> T {
    (T::one() + powi(p.sat_beta * psi_s.norm(), p.sat_exponent)) * p.inv_l_unsat
}

/// The Γ model's rotor current from its fluxes, `i_R = (ψ_R − ψ_s)/L_σ`.
#[inline(always)]
fn gamma_rotor_current<T: Real>(p: &PlantParams<T>, g: &GammaState<T>) -> Vec2<T> {
    g.psi_rr.sub(g.psi_s).scale(p.inv_l_sigma)
}

/// The Γ model's stator current from its fluxes, `i_s = ψ_s/L_M(|ψ_s|) − i_R`.
#[inline(always)]
fn gamma_stator_current<T: Real>(p: &PlantParams<T>, g: &GammaState<T>) -> Vec2<T> {
    g.psi_s.scale(inverse_magnetising_inductance(p, g.psi_s)).sub(gamma_rotor_current(p, g))
}

/// The right-hand side of the saturated machine's Γ model.
#[inline(always)]
fn gamma_derivatives<T: Real>(
    p: &PlantParams<T>,
    g: &GammaState<T>,
    u_s: Vec2<T>,
    t_load_nm: T,
    braked: T::Mask,
) -> GammaState<T> {
    let i_rr = gamma_rotor_current(p, g);
    let i_s = g.psi_s.scale(inverse_magnetising_inductance(p, g.psi_s)).sub(i_rr);
    let w_e = p.pole_pairs * g.w_m;
    let d_psi_s = u_s.sub(i_s.scale(p.r_s_ohm));
    let d_psi_rr = g.psi_rr.j().scale(w_e).sub(i_rr.scale(p.r_rr_ohm));
    let t_e = T::lit(1.5) * p.pole_pairs * g.psi_s.cross(i_s);
    let d_w_m = if p.fixed_speed { T::zero() } else { (t_e - t_load_nm - p.b_nms * g.w_m) * p.inv_j };
    let d_w_m = T::select(braked, T::zero(), d_w_m);
    GammaState { psi_s: d_psi_s, psi_rr: d_psi_rr, w_m: d_w_m }
}

/// One RK4 step of the saturated machine: its Γ fluxes advanced, the stored current and the
/// T-scaled rotor flux taken from them.
#[inline(always)]
fn saturated_rk4_step<T: Real>(
    p: &PlantParams<T>,
    x: &PlantState<T>,
    u_s: Vec2<T>,
    t_load_nm: T,
    h: T,
    braked: T::Mask,
) -> PlantState<T> {
    let g = GammaState { psi_s: x.psi_s, psi_rr: x.psi_r.scale(p.gamma), w_m: x.w_m };
    let half = h * T::lit(0.5);
    let k1 = gamma_derivatives(p, &g, u_s, t_load_nm, braked);
    let k2 = gamma_derivatives(p, &g.axpy(half, k1), u_s, t_load_nm, braked);
    let k3 = gamma_derivatives(p, &g.axpy(half, k2), u_s, t_load_nm, braked);
    let k4 = gamma_derivatives(p, &g.axpy(h, k3), u_s, t_load_nm, braked);
    let sixth = h / T::lit(6.0);
    let two = T::lit(2.0);
    let next = GammaState {
        psi_s: g.psi_s.add(k1.psi_s.add(k2.psi_s.scale(two)).add(k3.psi_s.scale(two)).add(k4.psi_s).scale(sixth)),
        psi_rr: g.psi_rr.add(k1.psi_rr.add(k2.psi_rr.scale(two)).add(k3.psi_rr.scale(two)).add(k4.psi_rr).scale(sixth)),
        w_m: g.w_m + (k1.w_m + two * k2.w_m + two * k3.w_m + k4.w_m) * sixth,
    };
    PlantState {
        i_s: gamma_stator_current(p, &next),
        psi_r: next.psi_rr.scale(p.inv_gamma),
        psi_s: next.psi_s,
        w_m: next.w_m,
        saturated: true,
    }
}

component! {
/// The plant's state.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PlantState<T> state PlantSaved as "PlantSaved" live "PlantState" {
    /// Unsaturated: a state. Saturated: the current the fluxes give (kept beside them).
    pub i_s: Vec2<T> => state Vec2<f32> as vector,
    pub psi_r: Vec2<T> => state Vec2<f32> as vector,
    /// Saturated: the stator flux ψ_s, a state of the Γ model (unused, zero, without saturation).
    pub psi_s: Vec2<T> => state Vec2<f32> as vector_if(saturated),
    pub w_m: T => state f32 as scalar,
    /// The plant saturates (its params' `saturated`): `psi_s` is then a state.
    pub saturated: bool,
}
}

impl<T: Real> PlantState<T> {
    #[inline(always)]
    fn axpy(self, h: T, d: Self) -> Self {
        Self {
            i_s: self.i_s.add(d.i_s.scale(h)),
            psi_r: self.psi_r.add(d.psi_r.scale(h)),
            w_m: self.w_m + d.w_m * h,
            ..self
        }
    }
    pub fn is_finite(&self) -> T::Mask {
        self.i_s.is_finite() & self.psi_r.is_finite() & self.w_m.is_finite()
    }
}

/// Electromagnetic torque `T_e = 1.5·p·(L_m/L_r)·(ψ_r × i_s)` (N·m); saturated `1.5·p·(ψ_s × i_s)`.
#[inline(always)]
pub fn torque<T: Real>(p: &PlantParams<T>, x: &PlantState<T>) -> T {
    if p.saturated {
        return T::lit(1.5) * p.pole_pairs * x.psi_s.cross(x.i_s);
    }
    p.torque_gain * x.psi_r.cross(x.i_s)
}

/// Rotor current `i_r = (ψ_r − L_m i_s)/L_r` (A).
#[inline(always)]
pub fn rotor_current<T: Real>(p: &PlantParams<T>, x: &PlantState<T>) -> Vec2<T> {
    x.psi_r.sub(x.i_s.scale(p.l_m_h)).scale(T::one() / p.l_r_h)
}

/// Stator flux `ψ_s = σL_s i_s + (L_m/L_r) ψ_r` (Wb); saturated, the state ψ_s.
#[inline(always)]
pub fn stator_flux<T: Real>(p: &PlantParams<T>, x: &PlantState<T>) -> Vec2<T> {
    if p.saturated {
        return x.psi_s;
    }
    x.i_s.scale(p.sigma_l_s_h).add(x.psi_r.scale(p.l_m_over_l_r))
}

/// Magnetic energy `W = 1.5·½·(ψ_s·i_s + ψ_r·i_r)` (J), amplitude-invariant scaling (the linear machine).
pub fn magnetic_energy<T: Real>(p: &PlantParams<T>, x: &PlantState<T>) -> T {
    T::lit(0.75) * (stator_flux(p, x).dot(x.i_s) + x.psi_r.dot(rotor_current(p, x)))
}

/// The right-hand side of the machine equations.
#[inline(always)]
pub fn plant_derivatives<T: Real>(
    p: &PlantParams<T>,
    x: &PlantState<T>,
    u_s: Vec2<T>,
    t_load_nm: T,
    braked: T::Mask,
) -> PlantState<T> {
    let w_e = p.pole_pairs * x.w_m;
    let d_psi_r = x.i_s.scale(p.l_m_over_t_r).sub(x.psi_r.scale(p.inv_t_r)).add(x.psi_r.j().scale(w_e));
    let d_i_s = u_s.sub(x.i_s.scale(p.r_s_ohm)).sub(d_psi_r.scale(p.l_m_over_l_r)).scale(p.inv_sigma_l_s);
    let d_w_m = if p.fixed_speed { T::zero() } else { (torque(p, x) - t_load_nm - p.b_nms * x.w_m) * p.inv_j };
    let d_w_m = T::select(braked, T::zero(), d_w_m);
    PlantState { i_s: d_i_s, psi_r: d_psi_r, w_m: d_w_m, ..*x }
}

/// One classic RK4 step of length `h`, `u_s` and `t_load_nm` held over it; `braked`: the brake holds ω_m.
#[inline(always)]
pub fn plant_rk4_step<T: Real>(
    p: &PlantParams<T>,
    x: &PlantState<T>,
    u_s: Vec2<T>,
    t_load_nm: T,
    h: T,
    braked: T::Mask,
) -> PlantState<T> {
    if p.saturated {
        return saturated_rk4_step(p, x, u_s, t_load_nm, h, braked);
    }
    let half = h * T::lit(0.5);
    let k1 = plant_derivatives(p, x, u_s, t_load_nm, braked);
    let k2 = plant_derivatives(p, &x.axpy(half, k1), u_s, t_load_nm, braked);
    let k3 = plant_derivatives(p, &x.axpy(half, k2), u_s, t_load_nm, braked);
    let k4 = plant_derivatives(p, &x.axpy(h, k3), u_s, t_load_nm, braked);
    let sixth = h / T::lit(6.0);
    PlantState {
        i_s: x.i_s.add(k1.i_s.add(k2.i_s.scale(T::lit(2.0))).add(k3.i_s.scale(T::lit(2.0))).add(k4.i_s).scale(sixth)),
        psi_r: x
            .psi_r
            .add(k1.psi_r.add(k2.psi_r.scale(T::lit(2.0))).add(k3.psi_r.scale(T::lit(2.0))).add(k4.psi_r).scale(sixth)),
        w_m: x.w_m + (k1.w_m + T::lit(2.0) * k2.w_m + T::lit(2.0) * k3.w_m + k4.w_m) * sixth,
        ..*x
    }
}
