//! The correlation T_r law (`trid.method = "correlation"`; not in the paper: docs/method.md §3.5).
//!
//! The paper's idea — compare the voltage model's flux magnitude with eq (8)'s — made observable with
//! the MIT rule. Law (21) cannot see T_r in steady state: there `|ψ̂_r| = L_m·i_sM = |ψ_r|` for any
//! T̂_r. With a sinusoid on i_sM* the two magnitudes differ at the injection frequency by an amount
//! proportional to the mismatch, and the sensitivity `s = ∂|ψ̂_r|/∂T̂_r` says in which direction.
//! Per sample, with `f` the unit flux axis (the voltage model's, `trid.corr_axis`):
//!
//! 1. eq (8) and its exact sensitivity under the same zero-order hold, `d = e^{−T_s/T̂_r}`:
//!    `s ← d·s + d·(T_s/T̂_r²)(p − L_m i_sM)`, then `p ← d·p + (1 − d)·L_m i_sM`.
//! 2. Filter matching: the model's stator flux `(L_m/L_r)·p·f + σL_s·i_s` and `(L_m/L_r)·s·f` pass
//!    through the voltage model's own integrator path relative to the pure integrator — the two
//!    neurons (or the LPF's `(g/T_s)(z − 1)/(z − d)`) and the compensation `C_b(ω̂_f)ⁿ` — giving ψ̂_vm
//!    and `S_f`. Both sides then carry the same side-band distortion of the injection.
//! 3. `e = (ψ_v − ψ̂_vm)·f`, `g = S_f·f`, each through the same band-pass at the injection frequency
//!    (Q = 1, 0 dB at the centre; a trapezoidal state-variable filter, well conditioned in f32).
//! 4. `m ← m + (T_s·f_inj)(g² − m)`;
//!    `T̂_r ← clamp(T̂_r + T_s·e·g/(τ_id·(m + δ)), t_r_min, t_r_max)`, δ = 1e-6 (Wb/s)².
//!    Averaged, `dT̂_r/dt ≈ (T̂_r/τ_id)(1 − T̂_r/T_r)` for `ω_inj T_r ≫ 1`: one time constant τ_id.
//!    Gain rule: `τ_id = 2/f_inj` (0.2 s at 10 Hz), twice the normalisation's averaging time 1/f_inj,
//!    so that m and the band-passes are settled on the time scale T̂_r moves on (the averaging the rule
//!    rests on). Measured stable down to 0.06 s (a margin of about 3), noisier below 0.15 s.
//! 5. Gate: T̂_r moves only after `trid.start_s`, with both fluxes above the freeze threshold, while
//!    the band-passed sensitivity carries at least the power the injection gives it (`m ≥ m_inj/R`,
//!    [`GATE_POWER_RATIO`], `m_inj` from eq (8) at the commanded amplitude: with the injection off
//!    nothing moves), and while the drive is in steady state: the speed loop's tracking error
//!    `|ω* − ω̂_m|` below `trid.corr_gate_pct` % of the rated speed (the gate rule, docs/method.md
//!    §3.5: above half the largest limit cycle a detuned T̂_r0 causes, below the speed PI's linear
//!    range [`speed_loop_linear_range_rad_s`]: 10 % at `paper-working`), and for one injection period after
//!    it was last above (the band-pass's transient, τ = 1/(π f_inj), decays to 5 % in that time).
//!    While held, m is set to m_inj: a transient's power would otherwise linger in m for several
//!    periods and slow the law after every step. A speed or load transient excites the band-pass far
//!    more than the injection does and would otherwise kick T̂_r by tens of per cent. The filters run on while the law holds.

use super::component::component;
use super::integrator::blocking_chain;
use super::real::{Real, Vec2};
use super::voltage_model::VoltageModel;
use crate::params::{Config, CorrAxis};
use std::f64::consts::PI;

/// δ of the normalisation `m + δ` ((Wb/s)²).
pub const NORM_FLOOR: f64 = 1e-6;
/// The gate asks for `m ≥ m_inj/R` (power; R = 4 is half the amplitude), `m_inj` the mean g² eq (8)
/// predicts for the injection alone.
pub const GATE_POWER_RATIO: f64 = 4.0;
/// The tracking-error gate (mechanical rad/s): `trid.corr_gate_pct` % of the rated speed.
pub fn gate_w_rad_s(cfg: &Config) -> f64 {
    0.01 * cfg.trid.corr_gate_pct * cfg.machine.rated_speed_rad_s
}

/// The speed PI's linear range `i_T,max/K_p,ω` (mechanical rad/s): the tracking error at which its
/// proportional answer alone reaches the current limit, the upper side of the gate rule.
pub fn speed_loop_linear_range_rad_s(cfg: &Config) -> f64 {
    cfg.controller.i_t_max_a / super::controller::speed_pi_gains(cfg).0
}

/// The injection window's margins: `1.25·a ≤ ω_inj ≤ ω_e,min − 1.2·ω_c`.
pub const WINDOW_ABOVE_POLE: f64 = 1.25;
pub const WINDOW_BELOW_CORNER: f64 = 1.2;

component! {
/// The band-pass: the trapezoidal (topology-preserving) state-variable filter, Simper 2013, at
/// `H(s) = (s/(Q ω_0)) / (s²/ω_0² + s/(Q ω_0) + 1)`, prewarped to `ω_0`: 0 dB and 0° at the centre.
#[derive(Clone, Copy, Debug, Default)]
pub struct BandPass<T> state BandPassState as "BandPassState" live "BandPassLive" {
    pub ic1: T => state f32,
    pub ic2: T => state f32,
}
}

/// The band-pass coefficients (a1, a2, a3, k) for centre `f0_hz`, quality `q`, sample period `t_s_s`.
pub fn band_pass_coefficients(f0_hz: f64, q: f64, t_s_s: f64) -> [f64; 4] {
    let g = (PI * f0_hz * t_s_s).tan();
    let k = 1.0 / q;
    let a1 = 1.0 / (1.0 + g * (g + k));
    [a1, g * a1, g * g * a1, k]
}

impl<T: Real> BandPass<T> {
    #[inline(always)]
    pub fn band_pass_step(&mut self, c: &[T; 4], v0: T) -> T {
        let v3 = v0 - self.ic2;
        let v1 = c[0] * self.ic1 + c[1] * v3;
        let v2 = self.ic2 + c[1] * self.ic1 + c[2] * v3;
        self.ic1 = T::lit(2.0) * v1 - self.ic1;
        self.ic2 = T::lit(2.0) * v2 - self.ic2;
        c[3] * v1
    }
}

component! {
/// The voltage model's integrator path relative to the pure integrator, applied to a flux signal:
/// `stages` first-order stages `(z − 1)/(z − (1 − rate))` (two neurons; one for the LPF), times `gain`.
#[derive(Clone, Copy, Debug, Default)]
pub struct MatchedPath<T> state MatchedState as "MatchedState" live "MatchedLive" {
    pub y: [Vec2<T>; 2] => state [Vec2<f32>; 2],
}
}

impl<T: Real> MatchedPath<T> {
    #[inline(always)]
    pub fn matched_step(&mut self, stages: u32, rate: T, gain: T, x: Vec2<T>) -> Vec2<T> {
        let mut z = x;
        for y in self.y.iter_mut().take(stages as usize) {
            z = z.sub(*y);
            *y = y.add(z.scale(rate));
        }
        z.scale(gain)
    }
}

/// The injection window `[lo, hi]` (Hz) for a configuration: above the speed-adaptation pole `a`
/// and, for a compensated or DC-blocking integrator, with the lower side band `ω_e,min − ω_inj` above
/// the corner ω_c. `w_e_min` is the lowest electrical speed after the hand-over (rad/s).
pub fn injection_window_hz(pole_rad_s: f64, w_e_min_rad_s: f64, corner_rad_s: Option<f64>) -> (f64, f64) {
    let lo = WINDOW_ABOVE_POLE * pole_rad_s / (2.0 * PI);
    let hi = match corner_rad_s {
        Some(w_c) => (w_e_min_rad_s - WINDOW_BELOW_CORNER * w_c) / (2.0 * PI),
        None => w_e_min_rad_s / (2.0 * PI),
    };
    (lo, hi)
}

/// The injection window of a correlation-law configuration, as `sim` prints it (a warning outside it);
/// `None` for the other laws.
pub fn injection_window_note(cfg: &Config) -> Option<String> {
    injection_window_check(cfg).map(|(_, s)| s)
}

/// Why the injection cannot work (each a warning of its own, `warnings::Kind`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum InjectionFault {
    NoInjection,
    WindowEmpty,
    OutsideWindow,
}

/// The injection window's note and, where the injection cannot work, why.
pub fn injection_window_check(cfg: &Config) -> Option<(Option<InjectionFault>, String)> {
    if cfg.trid.method != crate::params::TrIdMethod::Correlation {
        return None;
    }
    let pole = super::speed_mras::speed_pole(cfg);
    let t0 = super::startup::earliest_handover_s(cfg).unwrap_or(0.0);
    let w_e_min = super::startup::lowest_w_e_after(cfg, t0);
    let (lo, hi) = injection_window_hz(pole, w_e_min, super::integrator::corner_rad_s(cfg));
    let f = cfg.trid.inj_freq_hz;
    let mut s = format!(
        "correlation T_r law: injection {} A at {f} Hz, window {lo:.1}–{hi:.1} Hz (above 1.25·a, a = {pole:.0} rad/s; lower side band above 1.2·ω_c at {w_e_min:.0} rad/s el), τ_id = {} s, held while |ω* − ω̂_m| > {:.1} rad/s",
        cfg.trid.inj_amp_a,
        cfg.trid.corr_tau_s,
        gate_w_rad_s(cfg)
    );
    if cfg.nominal.saturation {
        let ratio = sensitivity_per_amp(cfg, false) / sensitivity_per_amp(cfg, true);
        s += &format!(
            "; with the drive's curve the law's sensitivity at T̂_r0 is {:.2} × the table's: {:.3} A gives the table's at {} A",
            1.0 / ratio,
            ratio * cfg.trid.inj_amp_a,
            cfg.trid.inj_amp_a
        );
    }
    let kind = if cfg.trid.inj_amp_a <= 0.0 {
        s += " — WARNING: no injection, the law holds T̂_r";
        Some(InjectionFault::NoInjection)
    } else if lo > hi {
        s += " — WARNING: the window is empty for this configuration";
        Some(InjectionFault::WindowEmpty)
    } else if f < lo || f > hi {
        s += " — WARNING: the injection lies outside the window (expect a bias or a slow, noisy estimate)";
        Some(InjectionFault::OutsideWindow)
    } else {
        None
    };
    Some((kind, s))
}

/// The stator flux's response along the flux axis to the injected `i_sM` at `ω` (Wb/A), on the
/// rotor-flux scale the law compares (docs/method.md §3.5, "The law's inductance bias"):
/// `a/(1 + jωT) + σL_s`, `a = L_m²/L_r` the referred magnetising inductance.
fn injected_response(a: f64, sigma_l_s: f64, w_t: f64) -> (f64, f64) {
    // a/(1 + j·wT) = a(1 − j·wT)/(1 + wT²)
    let d = 1.0 + w_t * w_t;
    (a / d + sigma_l_s, -a * w_t / d)
}

/// Where the correlation law stops when the observer's inductances are not the plant's: the ratio
/// T̂_r/T_r at which the injected error `E = Z(jω_inj) − Ẑ(jω_inj)` of the linear model (plant
/// `Z = a/(1 + jωT_r) + σL_s`, observer `Ẑ = â/(1 + jωT̂_r) + σ̂L̂_s`, `a = L_m²/L_r`) is orthogonal
/// to the sensitivity `∂Ẑ/∂T̂_r`, the MIT rule's fixed point `Re[E·conj(∂Ẑ/∂T̂_r)] = 0`, by
/// bisection on T̂_r/T_r ∈ [0.2, 5]. Ideal otherwise (pure integration, the fluxes aligned, no load):
/// the law's own bias and the R_s error are not in it. `None` when no fixed point lies in the range.
pub fn inductance_bias_ratio(cfg: &Config) -> Option<f64> {
    let [(a, sl), (a_hat, sl_hat)] = referred_inductances(cfg);
    let x = 2.0 * PI * cfg.trid.inj_freq_hz * cfg.t_r_actual_s();
    let (zr, zi) = injected_response(a, sl, x);
    // Re[E·conj(S)] with S ∝ −j/(1 + jy)² (the sensitivity's positive factor a_hat·ω dropped)
    let fixed = |r: f64| {
        let y = x * r;
        let (mr, mi) = injected_response(a_hat, sl_hat, y);
        let (er, ei) = (zr - mr, zi - mi);
        // −j/(1 + jy)² = −j(1 − jy)²/(1 + y²)² = (−2y − j(1 − y²))/(1 + y²)²
        let d = (1.0 + y * y) * (1.0 + y * y);
        let (sr, si) = (-2.0 * y / d, -(1.0 - y * y) / d);
        er * sr + ei * si
    };
    let (mut lo, mut hi) = (0.2, 5.0);
    let f_lo = fixed(lo);
    if f_lo.signum() == fixed(hi).signum() {
        return None;
    }
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if fixed(mid).signum() == f_lo.signum() {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Some(0.5 * (lo + hi))
}

/// [`inductance_bias_ratio`] to first order in the inductance errors, independent of ω_inj·T_r:
/// `T̂_r/T_r − 1 ≈ (â − a)/a − 2·(σL_s − σ̂L̂_s)/a`, `a = L_m²/L_r` (docs/method.md §3.5).
pub fn inductance_bias_first_order(cfg: &Config) -> f64 {
    let [(a, sl), (a_hat, sl_hat)] = referred_inductances(cfg);
    1.0 + (a_hat - a) / a - 2.0 * (sl - sl_hat) / a
}

/// What the law's model says the injected `i_sM` does to the stator flux along the axis, on the
/// rotor-flux scale (`k = L̂_r/L̂_m`): `k·[a·i_0 + σL_s·i_0] + k·[a_inc/(1 + s·κT̂_r) + σ_inc]·(i_sM − i_0)`.
/// Without the drive's curve (`nominal.saturation = false`) it is eq (8) as it stands, `a_inc = a`,
/// `σ_inc = σL_s`, `κ = 1`, the operating point at 0. With it (docs/method.md §3.5, "The drive's
/// saturation model"), the small-signal Γ circuit along the flux at the drive's operating point —
/// the no-load stator flux of ψ_r*, `ψ_op = (L̂_s/L̂_m)·ψ_r*` — with the curve's incremental
/// inductance `L_inc = dψ_s/di_m` in place of the secant `L_M`, the leakage `L_σ` and `R_R` kept:
/// `a_inc = L_inc²/(L_inc + L_σ)`, `σ_inc = L_inc·L_σ/(L_inc + L_σ)`, and its time constant
/// `(L_inc + L_σ)/R_R = κ·T̂_r`, `κ = (L_inc + L_σ)/(L_M + L_σ)`, since the law's T̂_r is the secant
/// one the rest of the drive uses (`T_r = (L_M + L_σ)/R_R`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct InjectionModel {
    /// `k·a_inc` (H): eq (8)'s input gain on `i_sM − i_0`.
    pub g_in: f64,
    /// `T_inc/T̂_r`.
    pub kappa: f64,
    /// The operating point's `i_sM` (A): `ψ_r*/L̂_m`.
    pub i_0: f64,
    /// The operating point's rotor-scale flux (Wb): `L̂_m·i_0 = ψ_r*`.
    pub p_0: f64,
    /// `k·(σ_inc − σ̂L̂_s)` (H): the leakage's change along the axis.
    pub d_sigma: f64,
}

impl InjectionModel {
    pub fn of(cfg: &Config) -> Self {
        let n = &cfg.nominal;
        if !n.saturation {
            return Self { g_in: n.l_m_h, kappa: 1.0, i_0: 0.0, p_0: 0.0, d_sigma: 0.0 };
        }
        let c = drive_curve(cfg);
        let psi_r = cfg.controller.psi_r_ref_wb;
        let psi_op = n.l_s_h / n.l_m_h * psi_r;
        let (l_sec, l_inc, l_sigma) =
            (c.magnetising_inductance_h(psi_op), c.incremental_inductance_h(psi_op), c.gamma_leakage_h());
        let k = n.l_r_h / n.l_m_h;
        let a_inc = l_inc * l_inc / (l_inc + l_sigma);
        let sigma_inc = l_inc * l_sigma / (l_inc + l_sigma);
        let i_0 = psi_r / n.l_m_h;
        Self {
            g_in: k * a_inc,
            kappa: (l_inc + l_sigma) / (l_sec + l_sigma),
            i_0,
            p_0: n.l_m_h * i_0,
            d_sigma: k * (sigma_inc - n.sigma() * n.l_s_h),
        }
    }
}

/// The amplitude of the sensitivity `∂|ψ̂_r|/∂T̂_r` the injection gives per ampere at T̂_r0, the
/// law's signal (Wb/s per A): `κ·g_in·ω/(1 + (ω·κ·T̂_r0)²)` for the injection's model with the
/// drive's curve (`curve`) or with the table alone. Their ratio is the **injection rule** with the
/// curve: the amplitude that gives the law the signal the table's model has at the commissioned
/// amplitude (docs/method.md §3.5).
pub fn sensitivity_per_amp(cfg: &Config, curve: bool) -> f64 {
    let mut c = cfg.clone();
    c.nominal.saturation = curve;
    let im = InjectionModel::of(&c);
    let w = 2.0 * PI * cfg.trid.inj_freq_hz;
    let wt = w * im.kappa * cfg.nominal.t_r_hat0_s;
    im.kappa * im.g_in * w / (1.0 + wt * wt)
}

/// The drive's magnetising curve: the machine's shape (`machine.sat_*`, its β scaled by
/// `nominal.sat_beta_scale`) through the drive's table (its secant inductances at `sat_ref_flux_wb`),
/// as a no-load test at commissioning measures it.
pub fn drive_curve(cfg: &Config) -> crate::params::Machine {
    let (n, m) = (&cfg.nominal, &cfg.machine);
    let sat_beta_per_wb = m.sat_beta_per_wb * n.sat_beta_scale;
    crate::params::Machine { l_s_h: n.l_s_h, l_r_h: n.l_r_h, l_m_h: n.l_m_h, sat_beta_per_wb, ..m.clone() }
}

/// The plant's and the observer's `(a, σL_s)`, `a = L_m²/L_r` the referred magnetising inductance.
fn referred_inductances(cfg: &Config) -> [(f64, f64); 2] {
    let (m, n) = (&cfg.machine, &cfg.nominal);
    [(m.l_m_h * m.l_m_h / m.l_r_h, m.sigma() * m.l_s_h), (n.l_m_h * n.l_m_h / n.l_r_h, n.sigma() * n.l_s_h)]
}

component! {
#[derive(Clone, Copy, Debug)]
pub struct Correlation<T> params CorrParams as "CorrParams" state CorrState as "CorrState" live "CorrLive" {
    /// `1/τ_id` (1/s).
    pub inv_tau: T => param f32,
    /// The matched path: stages, rate, gain (all 0/1 when `trid.corr_match` is off).
    pub stages: u32 => param u32,
    pub rate: T => param f32,
    pub gain: T => param f32,
    /// The flux axis: the voltage model's (true) or the current model's.
    pub axis_voltage: bool => param u32,
    /// Band-pass coefficients (a1, a2, a3, k).
    pub bp: [T; 4] => param [f32; 4],
    /// `T_s·f_inj`, the normalisation's rate.
    pub m_rate: T => param f32,
    /// The injection's model ([`InjectionModel`]): the gain of eq (8)'s input, `κ = T_inc/T̂_r`, the
    /// operating point's `i_sM` and rotor-scale flux, the leakage's change along the axis.
    pub g_in: T => param f32,
    pub kappa: T => param f32,
    pub i_0: T => param f32,
    pub p_0: T => param f32,
    pub d_sigma: T => param f32,
    /// For the gate: `ω_inj` and `κ·g_in·I_inj·ω_inj` (`L_m·I_inj·ω_inj` without the curve).
    pub w_inj: T => param f32,
    pub gate_num: T => param f32,
    /// Tracking-error gate: the bound (mechanical rad/s) and the hold-off (one injection period, s).
    pub gate_w_rad_s: T => param f32,
    pub hold_s: T => param f32,
    /// Hold-off left (s).
    pub hold_left_s: T => state f32,
    /// eq (8) |ψ̂_r| and its sensitivity ∂|ψ̂_r|/∂T̂_r (Wb, Wb/s).
    pub p: T => state f32,
    pub s: T => state f32,
    pub flux_path: MatchedPath<T> => state MatchedState,
    pub sens_path: MatchedPath<T> => state MatchedState,
    pub e_bp: BandPass<T> => state BandPassState,
    pub g_bp: BandPass<T> => state BandPassState,
    /// Mean of the band-passed g² ((Wb/s)²).
    pub m: T => state f32,
}
}

impl<T: Real> Correlation<T> {
    pub fn new(cfg: &Config) -> Self {
        let t = &cfg.trid;
        let n = &cfg.nominal;
        let o = &cfg.observer;
        let t_s = cfg.sim.t_s_s;
        let (stages, rate, gain) = if t.corr_match { blocking_chain(o, t_s) } else { (0, 0.0, 1.0) };
        let w_inj = 2.0 * PI * t.inj_freq_hz;
        let im = InjectionModel::of(cfg);
        // without the drive's curve the product is the one of before, bit for bit
        let gate_num =
            if n.saturation { im.kappa * im.g_in * t.inj_amp_a * w_inj } else { n.l_m_h * t.inj_amp_a * w_inj };
        Self {
            inv_tau: T::lit(1.0 / t.corr_tau_s),
            stages,
            rate: T::lit(rate),
            gain: T::lit(gain),
            axis_voltage: t.corr_axis == CorrAxis::Voltage,
            bp: band_pass_coefficients(t.inj_freq_hz, 1.0, t_s).map(T::lit),
            m_rate: T::lit(t_s * t.inj_freq_hz),
            g_in: T::lit(im.g_in),
            kappa: T::lit(im.kappa),
            i_0: T::lit(im.i_0),
            p_0: T::lit(im.p_0),
            d_sigma: T::lit(im.d_sigma),
            w_inj: T::lit(w_inj),
            gate_num: T::lit(gate_num),
            gate_w_rad_s: T::lit(gate_w_rad_s(cfg)),
            hold_s: T::lit(1.0 / t.inj_freq_hz),
            hold_left_s: T::zero(),
            p: T::zero(),
            s: T::zero(),
            flux_path: MatchedPath::default(),
            sens_path: MatchedPath::default(),
            e_bp: BandPass::default(),
            g_bp: BandPass::default(),
            m: T::zero(),
        }
    }

    /// One step: returns the increment of T̂_r (before clamping) and the mask of lanes that adapt.
    /// `psi_v` is the voltage model's rotor flux, `psi_i` the current model's, `i_mean` the sample's
    /// trapezoidal mean current (eq (8)'s input, as the current model's), `i_s` the current at k,
    /// `vm` the voltage model (its compensation and constants), `w_f` the compensation's ω̂_f, `w_err` the speed loop's tracking error ω* − ω̂_m (mechanical);
    /// `enabled` the start/flux part of the gate.
    #[allow(clippy::too_many_arguments)] // the WGSL twin takes the same flat argument list
    #[inline(always)]
    pub fn correlation_step(
        &mut self,
        vm: &VoltageModel<T>,
        psi_v: Vec2<T>,
        psi_i: Vec2<T>,
        i_mean: Vec2<T>,
        i_s: Vec2<T>,
        w_f: T,
        open: T::Mask,
        w_err: T,
        t_r_hat: T,
        t_s: T,
        enabled: T::Mask,
    ) -> (T, T::Mask) {
        let axis = super::real::unit_or_alpha(if self.axis_voltage { psi_v } else { psi_i });
        // 1. eq (8) and its sensitivity, the same zero-order hold, on the injection's model: without
        //    the drive's curve g_in = L̂_m, κ = 1, i_0 = p_0 = d_sigma = 0 (each operation exact)
        let i_sm = i_mean.dot(axis) - self.i_0;
        let u = self.g_in * i_sm;
        let t_inc = self.kappa * t_r_hat;
        let d = super::real::exp_small(-t_s / t_inc);
        self.s = d * self.s + d * (t_s / (t_inc * t_inc)) * (self.p - u);
        self.p = d * self.p + (T::one() - d) * u;
        // 2. the matched path: model stator flux and the sensitivity vector, as the voltage model sees them
        //    (both are linear: scaled by L_r/L_m, the rotor-flux side needs no rescaling after them);
        //    the voltage model subtracts its own leakage flux, the model carries the injection's
        let leak = i_s.scale(vm.l_r_over_l_m * vm.sigma_l_s_h);
        let leak_model = leak.add(axis.scale(self.d_sigma * (i_s.dot(axis) - self.i_0)));
        let model = axis.scale(self.p + self.p_0).add(leak_model);
        let flux = self.flux_path.matched_step(self.stages, self.rate, self.gain, model);
        let sens = self.sens_path.matched_step(self.stages, self.rate, self.gain, axis.scale(self.s * self.kappa));
        let psi_vm = vm.comp.compensate(flux, w_f, open).sub(leak);
        let sens_f = vm.comp.compensate(sens, w_f, open);
        // 3. error and sensitivity along the axis, band-passed
        let e = self.e_bp.band_pass_step(&self.bp, psi_v.sub(psi_vm).dot(axis));
        let g = self.g_bp.band_pass_step(&self.bp, sens_f.dot(axis));
        // 4. normalisation; while the steady-state gate holds, the power eq (8) predicts for the injection
        let wt = self.w_inj * t_inc;
        let amp = self.gate_num / (T::one() + wt * wt);
        let m_inj = T::lit(0.5) * amp * amp;
        let steady = self.gate_w_rad_s.ge(w_err.abs());
        self.hold_left_s = T::select(steady, (self.hold_left_s - t_s).max(T::zero()), self.hold_s);
        let held = self.hold_left_s.gt(T::zero());
        self.m = T::select(held, m_inj, self.m + self.m_rate * (g * g - self.m));
        // 5. the MIT-rule increment, and the gate: excitation present, steady state
        let step = t_s * self.inv_tau * e * g / (self.m + T::lit(NORM_FLOOR));
        let excited = self.m.gt(m_inj * T::lit(1.0 / GATE_POWER_RATIO)) & self.gate_num.gt(T::zero());
        (step, enabled & excited & !held)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The plant's L_m scaled by `k` with its leakages kept (saturation), the observer's values kept.
    fn saturated(k: f64, f_inj_hz: f64) -> Config {
        let mut c = Config::default();
        let m = &mut c.machine;
        let (l_ls, l_lr) = (m.l_s_h - m.l_m_h, m.l_r_h - m.l_m_h);
        m.l_m_h *= k;
        m.l_s_h = l_ls + m.l_m_h;
        m.l_r_h = l_lr + m.l_m_h;
        c.trid.inj_freq_hz = f_inj_hz;
        c
    }

    #[test]
    fn without_the_drives_curve_the_injection_model_is_eq_8_as_it_stands() {
        let c = Config::default();
        let im = InjectionModel::of(&c);
        assert_eq!(im, InjectionModel { g_in: c.nominal.l_m_h, kappa: 1.0, i_0: 0.0, p_0: 0.0, d_sigma: 0.0 });
    }

    /// On a curve that does not bend (β = 0) the small-signal Γ circuit is the table's T circuit: the
    /// Γ ↔ T conversions of [`InjectionModel::of`] give eq (8) back.
    #[test]
    fn on_a_straight_curve_the_drives_small_signal_model_is_the_tables() {
        let mut c = Config::default();
        c.nominal.saturation = true;
        c.machine.sat_beta_per_wb = 0.0;
        let im = InjectionModel::of(&c);
        let n = &c.nominal;
        assert!((im.g_in / n.l_m_h - 1.0).abs() < 1e-12, "{}", im.g_in);
        assert!((im.kappa - 1.0).abs() < 1e-12 && im.d_sigma.abs() < 1e-12, "{im:?}");
        assert!((im.p_0 - c.controller.psi_r_ref_wb).abs() < 1e-12);
    }

    /// The curve's incremental inductance is the slope of its no-load curve `i_m(ψ) = ψ/L_M(ψ)`,
    /// by central differences, below, at and beyond the knee.
    #[test]
    fn the_incremental_inductance_is_the_slope_of_the_magnetising_curve() {
        let m = crate::params::Machine::default();
        let i_m = |psi: f64| psi / m.magnetising_inductance_h(psi);
        for psi in [0.1, 0.3, 0.483, 0.6] {
            let h = 1e-6;
            let slope = 2.0 * h / (i_m(psi + h) - i_m(psi - h));
            let l_inc = m.incremental_inductance_h(psi);
            assert!((l_inc / slope - 1.0).abs() < 1e-7, "ψ {psi}: {l_inc} against {slope}");
        }
        // at the table's flux: a third of the secant (docs/method.md §1.1's table, 0.108 H)
        assert!((m.incremental_inductance_h(0.483) - 0.108).abs() < 5e-4);
    }

    /// The sensitivity's amplitude is the one eq (8)'s recursion gives: the recursion (the law's
    /// step 1, exact for a held input) on a sinusoid at the injection frequency, its sensitivity's
    /// amplitude after the transient, against the closed form, with and without the curve.
    #[test]
    fn the_sensitivity_per_amp_is_the_recursions() {
        for curve in [false, true] {
            let mut c = Config::default();
            c.nominal.saturation = curve;
            let im = InjectionModel::of(&c);
            let (t_s, w) = (1e-5, 2.0 * PI * c.trid.inj_freq_hz);
            let t_inc = im.kappa * c.nominal.t_r_hat0_s;
            let d = (-t_s / t_inc).exp();
            let (mut p, mut sens, mut peak) = (0.0_f64, 0.0_f64, 0.0_f64);
            for n in 0..200_000 {
                let u = im.g_in * (w * n as f64 * t_s).sin();
                sens = d * sens + d * (t_s / (t_inc * t_inc)) * (p - u);
                p = d * p + (1.0 - d) * u;
                if n > 100_000 {
                    peak = peak.max((sens * im.kappa).abs());
                }
            }
            let closed = sensitivity_per_amp(&c, curve);
            assert!((peak / closed - 1.0).abs() < 2e-3, "curve {curve}: {peak} against {closed}");
        }
        // the injection rule at the shipped curve and 10 Hz (the Monte Carlo's injection): ≈ 1.8 × the
        // amplitude (1.82 by hand from the curve's closed forms; at the default 20 Hz 1.65)
        let mut c = Config::default();
        c.nominal.saturation = true;
        c.trid.inj_freq_hz = 10.0;
        let ratio = sensitivity_per_amp(&c, false) / sensitivity_per_amp(&c, true);
        assert!((ratio - 1.8).abs() < 0.05, "{ratio}");
    }

    #[test]
    fn exact_inductances_leave_no_bias() {
        let c = saturated(1.0, 10.0);
        assert!((inductance_bias_ratio(&c).unwrap() - 1.0).abs() < 1e-9);
        assert!((inductance_bias_first_order(&c) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn the_first_order_bias_is_the_fixed_points_slope_whatever_the_injection_frequency() {
        // ε = ±1 %: the exact fixed point and the first-order form differ by O(ε²)
        for k in [0.99, 1.01] {
            for f in [5.0, 10.0, 20.0] {
                let c = saturated(k, f);
                let (exact, first) = (inductance_bias_ratio(&c).unwrap(), inductance_bias_first_order(&c));
                assert!((exact - first).abs() < 5e-4, "k {k}, f {f} Hz: {exact} against {first}");
            }
        }
        // the observer's L_m alone 1 % high: â − a = +2 %, σL_s − σ̂L̂_s = +2 % of a → −2 %
        let mut c = Config::default();
        c.nominal.l_m_h *= 1.01;
        assert!((inductance_bias_first_order(&c) - (1.0 - 0.02)).abs() < 2e-4, "{}", inductance_bias_first_order(&c));
        assert!((inductance_bias_ratio(&c).unwrap() - 0.98).abs() < 1e-3);
    }
}
