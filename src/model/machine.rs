//! The plant: squirrel-cage induction machine, T-equivalent circuit, stationary αβ frame (docs/method.md §1).
//!
//! States: stator current `i_s` (A), rotor flux `ψ_r` (Wb), mechanical speed `ω_m` (rad/s).
//! - `dψ_r/dt = (L_m/T_r)·i_s − ψ_r/T_r + p·ω_m·Jψ_r`
//! - `di_s/dt = (u_s − R_s·i_s − (L_m/L_r)·dψ_r/dt) / (σ L_s)`
//! - `T_e = 1.5·p·(L_m/L_r)·(ψ_rα i_sβ − ψ_rβ i_sα)`, `J dω_m/dt = T_e − T_L − B·ω_m`
//!
//! Integrated with classic RK4, voltage and load torque held over the step (ZOH). A holding brake,
//! while it holds, keeps ω_m (dω_m/dt = 0 whatever the torques).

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
}
}

impl<T: Real> PlantParams<T> {
    /// The plant of `cfg`: its machine, with R_r at the rotor's temperature.
    pub fn new(cfg: &Config) -> Self {
        let m = &cfg.machine;
        let t_r = cfg.t_r_actual_s();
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
        }
    }
}

component! {
/// The plant's state.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PlantState<T> state PlantSaved as "PlantSaved" live "PlantState" {
    pub i_s: Vec2<T> => state Vec2<f32> as vector,
    pub psi_r: Vec2<T> => state Vec2<f32> as vector,
    pub w_m: T => state f32 as scalar,
}
}

impl<T: Real> PlantState<T> {
    #[inline(always)]
    fn axpy(self, h: T, d: Self) -> Self {
        Self { i_s: self.i_s.add(d.i_s.scale(h)), psi_r: self.psi_r.add(d.psi_r.scale(h)), w_m: self.w_m + d.w_m * h }
    }
    pub fn is_finite(&self) -> T::Mask {
        self.i_s.is_finite() & self.psi_r.is_finite() & self.w_m.is_finite()
    }
}

/// Electromagnetic torque `T_e = 1.5·p·(L_m/L_r)·(ψ_r × i_s)` (N·m).
#[inline(always)]
pub fn torque<T: Real>(p: &PlantParams<T>, x: &PlantState<T>) -> T {
    p.torque_gain * x.psi_r.cross(x.i_s)
}

/// Rotor current `i_r = (ψ_r − L_m i_s)/L_r` (A).
#[inline(always)]
pub fn rotor_current<T: Real>(p: &PlantParams<T>, x: &PlantState<T>) -> Vec2<T> {
    x.psi_r.sub(x.i_s.scale(p.l_m_h)).scale(T::one() / p.l_r_h)
}

/// Stator flux `ψ_s = σL_s i_s + (L_m/L_r) ψ_r` (Wb).
#[inline(always)]
pub fn stator_flux<T: Real>(p: &PlantParams<T>, x: &PlantState<T>) -> Vec2<T> {
    x.i_s.scale(p.sigma_l_s_h).add(x.psi_r.scale(p.l_m_over_l_r))
}

/// Magnetic energy `W = 1.5·½·(ψ_s·i_s + ψ_r·i_r)` (J), amplitude-invariant scaling.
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
    PlantState { i_s: d_i_s, psi_r: d_psi_r, w_m: d_w_m }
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
    }
}
