//! Adjustable model: the current model, eq (2), discretised exactly for inputs held over T_s.
//!
//! `dψ̂_r/dt = −ψ̂_r/T̂_r + p·ω̂_m·Jψ̂_r + (L_m/T̂_r)·i_s`. In complex form with `a = −1/T̂_r + j·ω̂_e`:
//! `ψ_{k+1} = e^{aT_s}·ψ_k + T_s·φ₁(aT_s)·(L_m/T̂_r)·i`, `φ₁(x) = (e^x − 1)/x`.
//! φ₁ is summed as a series for small |x| so that f32 (and WGSL) keep full precision.

use super::component::component;
use super::real::{Mask, Real, Vec2};

/// `φ₁(x) = (eˣ − 1)/x` for complex `x` (series for |x| < 0.25: error below 1e-9 relative).
/// Above that, the closed form; `1 + x·φ₁(x)` is then `eˣ` to rounding either way.
#[inline(always)]
pub fn phi1<T: Real>(x: Vec2<T>) -> Vec2<T> {
    let small = x.norm2().lt(T::lit(0.0625));
    // 1 + x/2! + x²/3! + … + x⁷/8!, Horner form, written out term by term: as a loop over n the
    // compiler kept n a run-time value in the block engine (its body too large to unroll), which
    // cost a seventh of a block step (docs/findings.md, throughput)
    #[inline(always)]
    fn term<T: Real>(s: Vec2<T>, x: Vec2<T>, n: f64) -> Vec2<T> {
        Vec2::new(T::one(), T::zero()).add(s.cmul(x).scale(T::one() / T::lit(n)))
    }
    let mut series = Vec2::new(T::one(), T::zero());
    series = term(series, x, 8.0);
    series = term(series, x, 7.0);
    series = term(series, x, 6.0);
    series = term(series, x, 5.0);
    series = term(series, x, 4.0);
    series = term(series, x, 3.0);
    series = term(series, x, 2.0);
    if small.all() {
        return series;
    }
    let e = x.a.exp();
    let em1 = Vec2::new(e * x.b.cos() - T::one(), e * x.b.sin());
    // em1 / x
    let d = x.norm2();
    let closed = Vec2::new((em1.a * x.a + em1.b * x.b) / d, (em1.b * x.a - em1.a * x.b) / d);
    Vec2::select(small, series, closed)
}

component! {
#[derive(Clone, Copy, Debug, Default)]
pub struct CurrentModel<T> params CmParams as "CmParams" state CmState as "CmState" live "CmLive" {
    pub l_m_h: T => param f32,
    /// Rotor flux of the current model ψ̂_r (Wb).
    pub psi_r: Vec2<T> => state Vec2<f32> as vector,
}
}

impl<T: Real> CurrentModel<T> {
    pub fn new(l_m_h: f64) -> Self {
        Self { l_m_h: T::lit(l_m_h), psi_r: Vec2::zero() }
    }

    /// Advances by `t_s` with current `i`, electrical speed estimate `w_e_hat` (rad/s) and `t_r_hat` held.
    /// `e^{x} = 1 + x·φ₁(x)` reuses φ₁: no exp, sin or cos on the per-sample path.
    #[inline(always)]
    pub fn current_model_step(&mut self, i: Vec2<T>, w_e_hat: T, t_r_hat: T, t_s: T) -> Vec2<T> {
        let x = Vec2::new(-t_s / t_r_hat, w_e_hat * t_s);
        let p = phi1(x);
        let e_at = Vec2::new(T::one(), T::zero()).add(x.cmul(p));
        let drive = p.cmul(i).scale(t_s * self.l_m_h / t_r_hat);
        self.psi_r = e_at.cmul(self.psi_r).add(drive);
        self.psi_r
    }
}
