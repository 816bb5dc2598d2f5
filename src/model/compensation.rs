//! Compensation of the voltage model's DC-blocking integrators at the estimated synchronous
//! frequency (not in the paper: the working point, docs/method.md §3.2).
//!
//! A neuron (output `z = d − y`, then `y ← y + 2·t1·z`) is `H(z) = (z − 1)/(z − a)`, `a = 1 − 2·t1`.
//! In the chain neuron → integrator → neuron both act on the stator-frequency signal in steady state,
//! leading the flux by ≈ 2·atan(ω_c/ω_e) and shrinking it. Multiplying the chain's output (complex αβ)
//! by `C(θ)²`, `C(θ) = 1/H(e^{jθ}) = (e^{jθ} − a)/(e^{jθ} − 1)`, `θ = ω̂_f·T_s`, makes its steady-state
//! response at ω̂_f that of the pure integrator. With `h = θ/2` that is
//! `C = (1 + a)/2 − j·(1 − a)/(2·tan h)` (no cancellation near θ = 0, where `e^{jθ} − 1` would lose
//! every digit in f32). The continuous form is `C ≈ 1 − j·ω_c/ω̂_f`.
//!
//! The LPF integrator `x ← d·x + g·e` is `g·z/(z − d)` against the pure integrator's `T_s·z/(z − 1)`:
//! one factor `C = (T_s/g)·(e^{jθ} − d)/(e^{jθ} − 1)` (the compensated / programmable low-pass
//! integrators of Hu & Wu 1998, Holtz & Quan 2002).
//!
//! C is singular at θ = 0: the compensation fades in, `b = clamp((|ω̂_f| − ω_0)/(0.5·ω_0), 0, 1)`,
//! `C_b = 1 + b·(C − 1)`. The neurons (and the LPF) keep running on the uncompensated signals; the
//! compensated flux is never fed back into them.
//!
//! ω̂_f is the current-model flux's rotation rate from the previous sample's values:
//! `ω̂_f = ω̂_e + (L_m/T̂_r)·(ψ̂_i × i_s)/|ψ̂_i|²` (the slip the controller uses).

use super::component::component;
pub use super::integrator::compensated_stages;
use super::integrator::{lpf_coefficients, neuron_corner_rad_s, neuron_t1};
use super::real::{Mask, Real, Vec2};
pub use super::speed_mras::fade_w_rad_s;
use crate::params::{Config, IntegratorKind, LpfComp, NeuronComp};

/// Which compensation runs (the integrator's and its switch together).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum CompKind {
    Off = 0,
    Exact = 1,
    Continuous = 2,
}

fn comp_kind(cfg: &Config) -> CompKind {
    let o = &cfg.observer;
    match (o.integrator, o.neuron_comp, o.lpf_comp) {
        (IntegratorKind::Neuron, NeuronComp::Exact, _) => CompKind::Exact,
        (IntegratorKind::Neuron, NeuronComp::Continuous, _) => CompKind::Continuous,
        (IntegratorKind::Lpf, _, LpfComp::Exact) => CompKind::Exact,
        _ => CompKind::Off,
    }
}

component! {
#[derive(Clone, Copy, Debug)]
pub struct Compensation<T> params CompParams as "CompParams" {
    pub kind: CompKind => param u32,
    /// C is applied twice (the neuron chain) or once (the LPF).
    pub squared: bool => param u32,
    /// Exact form `C = re − j·im·cot(h)`: `re = g(1 + d)/2`, `im = g(1 − d)/2`.
    pub re: T => param f32,
    pub im: T => param f32,
    /// Continuous form `C = 1 − j·w_c/ω̂_f`.
    pub w_c: T => param f32,
    /// Fade-in: ω_0 and 1/(0.5·ω_0) once the observer closes the loop, and while a start-up aid still
    /// closes it (`_open`: the corner fade where the fade rule is chosen, docs/method.md §11.5).
    pub w_fade: T => param f32,
    pub inv_fade_width: T => param f32,
    pub w_fade_open: T => param f32,
    pub inv_fade_width_open: T => param f32,
    /// `T_s/2`, and the smallest |h| evaluated (`ω_0·T_s/2`: below it b = 0 and C is not used).
    pub half_t_s: T => param f32,
    pub h_floor: T => param f32,
    pub h_floor_open: T => param f32,
    /// For ω̂_f: `L_m` and the floor of |ψ̂_i|² ((0.1·ψ_r*)², as the controller's slip).
    pub l_m_h: T => param f32,
    pub psi_floor2: T => param f32,
}
}

impl<T: Real> Compensation<T> {
    pub fn new(cfg: &Config) -> Self {
        let kind = comp_kind(cfg);
        let t_s = cfg.sim.t_s_s;
        let o = &cfg.observer;
        let (squared, d, g, w_c) = match o.integrator {
            IntegratorKind::Neuron => {
                let t1 = neuron_t1(o, t_s);
                (true, 1.0 - 2.0 * t1, 1.0, neuron_corner_rad_s(t1, t_s))
            }
            _ => {
                let (w_c, d, gain) = lpf_coefficients(o, t_s);
                (false, d, t_s / gain, w_c)
            }
        };
        let w_fade = fade_w_rad_s(cfg, w_c);
        // the fade rule answers an instability of the closed loop: while an aid closes it the
        // compensation fades in at the corner, as the rule's alternative does
        let w_fade_open = if cfg.observer.comp_fade_w_rad_s < 0.0 { w_c } else { w_fade };
        let psi_floor = 0.1 * cfg.controller.psi_r_ref_wb;
        Self {
            kind,
            squared,
            re: T::lit(g * (1.0 + d) / 2.0),
            im: T::lit(g * (1.0 - d) / 2.0),
            w_c: T::lit(w_c),
            w_fade: T::lit(w_fade),
            inv_fade_width: T::lit(1.0 / (0.5 * w_fade)),
            w_fade_open: T::lit(w_fade_open),
            inv_fade_width_open: T::lit(1.0 / (0.5 * w_fade_open)),
            half_t_s: T::lit(t_s / 2.0),
            h_floor: T::lit(w_fade * t_s / 2.0),
            h_floor_open: T::lit(w_fade_open * t_s / 2.0),
            l_m_h: T::lit(cfg.nominal.l_m_h),
            psi_floor2: T::lit(psi_floor * psi_floor),
        }
    }

    /// ω̂_f: the rotation rate of the current-model flux `psi_i` under current `i_s`, with ω̂_e and
    /// T̂_r (all of the previous sample).
    #[inline(always)]
    pub fn flux_frequency(&self, w_e_hat: T, t_r_hat_s: T, psi_i: Vec2<T>, i_s: Vec2<T>) -> T {
        w_e_hat + self.l_m_h * psi_i.cross(i_s) / (t_r_hat_s * psi_i.norm2().max(self.psi_floor2))
    }

    /// The compensated stator flux `C_b(ω̂_f)ⁿ · raw`; `open`: a start-up aid, not the observer, closes
    /// the loop (the open-loop fade).
    #[inline(always)]
    pub fn compensate(&self, raw: Vec2<T>, w_f: T, open: T::Mask) -> Vec2<T> {
        let w_fade = T::select(open, self.w_fade_open, self.w_fade);
        let inv_fade_width = T::select(open, self.inv_fade_width_open, self.inv_fade_width);
        let h_floor = T::select(open, self.h_floor_open, self.h_floor);
        let c = match self.kind {
            CompKind::Off => return raw,
            CompKind::Exact => {
                let h = w_f * self.half_t_s;
                let h = T::select(h.ge(T::zero()), h.max(h_floor), h.min(-h_floor));
                Vec2::new(self.re, -self.im * cot(h))
            }
            CompKind::Continuous => {
                let w = T::select(w_f.ge(T::zero()), w_f.max(w_fade), w_f.min(-w_fade));
                Vec2::new(T::one(), -self.w_c / w)
            }
        };
        let b = ((w_f.abs() - w_fade) * inv_fade_width).max(T::zero()).min(T::one());
        let one = Vec2::new(T::one(), T::zero());
        let c_b = one.add(c.sub(one).scale(b));
        let c_n = if self.squared { c_b.cmul(c_b) } else { c_b };
        c_n.cmul(raw)
    }
}

/// `cot h` for `h ≠ 0`: the Laurent series `1/h − h/3 − h³/45 − 2h⁵/945 − h⁷/4725` for |h| < 0.25
/// (truncation below 1e-10 relative), `cos h / sin h` beyond.
#[inline(always)]
pub fn cot<T: Real>(h: T) -> T {
    let small = h.abs().lt(T::lit(0.25));
    let h2 = h * h;
    let tail = T::lit(1.0 / 3.0) + h2 * (T::lit(1.0 / 45.0) + h2 * (T::lit(2.0 / 945.0) + h2 * T::lit(1.0 / 4725.0)));
    let series = T::one() / h - h * tail;
    if small.all() {
        return series;
    }
    T::select(small, series, h.cos() / h.sin())
}
