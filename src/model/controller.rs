//! The controller (docs/method.md §4): rotor-flux-oriented vector control, V/Hz, or voltage replay.
//!
//! Vector control: speed PI (clamping anti-windup) → `i_sT*` limited to `±i_t_max_a`;
//! `i_sM* = ψ_r*/L_m` (+ the T_r-identification injection); M/T current PIs with decoupling
//! feed-forward → voltage limited to `|u_s| ≤ u_dc/√3` (integrators frozen while limited).
//!
//! Gains (nominal parameters):
//! - current PIs: `K_p = ω_c σL_s`, `K_i = ω_c R_σ`, `R_σ = R_s + (L_m/L_r)²·L_r/T̂_r0`: the PI zero
//!   cancels the `σL_s s + R_σ` plant, leaving a first-order loop of bandwidth ω_c;
//! - speed PI: on `J ω̇_m = k_t i_sT`, `k_t = 1.5 p (L_m/L_r) ψ_r*`, `K_p = 2ω_n J/k_t`, `K_i = ω_n² J/k_t`
//!   (double pole at `−ω_n`).
//!
//! Under an I-f start ([`super::startup`]) the same current loops run on the I-f angle: field θ,
//! `i_sT*` fixed, decoupling at ω_if, speed PI held.

use super::component::component;
use super::real::{Real, Vec2, wrap_angle};
use crate::params::{Config, ControlMode, Startup};

component! {
/// A PI controller with an output limit and clamping anti-windup.
#[derive(Clone, Copy, Debug, Default)]
pub struct Pi<T> params PiParams as "PiParams" state PiState as "PiState" live "PiLive" {
    pub kp: T => param f32,
    pub ki: T => param f32,
    pub integral: T => state f32 as scalar,
    pub limit: T => param f32,
}
}

impl<T: Real> Pi<T> {
    /// Output for error `e`; the integral is not advanced while the output saturates in `e`'s direction.
    /// Where `run` is false the controller holds its integral and outputs zero.
    #[inline(always)]
    pub fn pi_step(&mut self, e: T, t_s: T, run: T::Mask) -> T {
        let trial = self.integral + self.ki * e * t_s;
        let out = self.kp * e + trial;
        let saturating = (out.gt(self.limit) & e.gt(T::zero())) | (out.lt(-self.limit) & e.lt(T::zero()));
        self.integral = T::select(run & !saturating, trial, self.integral);
        T::select(run, (self.kp * e + self.integral).max(-self.limit).min(self.limit), T::zero())
    }
}

/// What the controller is told at each sample.
#[derive(Clone, Copy, Debug)]
pub struct ControlInput<T: Real> {
    pub w_ref_rad_s: T,
    /// Speed the loop is closed on (estimated or true, mechanical rad/s).
    pub w_fb_rad_s: T,
    pub i_s: Vec2<T>,
    /// Field flux the controller orients on (Wb).
    pub psi_field: Vec2<T>,
    pub t_r_hat_s: T,
    /// Sine of the injection phase at this sample.
    pub inj_sin: T,
    /// The speed loop idles (i_sT* = 0, integral held): premagnetisation.
    pub speed_hold: T::Mask,
    /// I-f start: the instances on it, their field phasor, frequency (electrical) and i_sT*.
    pub if_on: T::Mask,
    pub if_field: Vec2<T>,
    pub if_w_e: T,
    pub if_i_t_a: T,
}

component! {
#[derive(Clone, Copy, Debug)]
pub struct Controller<T> params CtlParams as "CtlParams" state CtlState as "CtlState" live "CtlLive" {
    pub mode: ControlMode,
    /// Whether the I-f inputs are read at all (only with an I-f start).
    pub if_start: bool,
    /// The computation delay's compensation (`controller.delay_comp` with one sample of delay): the
    /// voltage is rotated by ω_field·`lead_s`, `lead_s` = 1.5·T_s (docs/method.md §2.2).
    pub lead: bool => param u32,
    pub lead_s: T => param f32,
    pub speed_pi: Pi<T> => split [PiParams, PiState] as nested,
    pub m_pi: Pi<T> => split [PiParams, PiState] as nested,
    pub t_pi: Pi<T> => split [PiParams, PiState] as nested,
    pub i_m_ref_a: T => param f32,
    pub inj_amp_a: T => param f32,
    pub psi_ref_wb: T => param f32,
    pub flux_ready_wb: T => param f32,
    pub sigma_l_s_h: T => param f32,
    pub l_m_h: T => param f32,
    pub l_m_over_l_r: T => param f32,
    pub pole_pairs: T => param f32,
    pub u_max_v: T => param f32,
    pub vhz_v_per_hz: T => param f32,
    pub vhz_boost_v: T => param f32,
    /// V/Hz voltage angle, kept in [−π, π].
    pub vhz_angle: T => state f32,
    /// The M/T references of the last sample (for traces; i_sT* also for the metrics' sample-rate
    /// component), and whether its speed PI sat at its limit and its voltage was limited (1 or 0:
    /// the metrics count them).
    pub i_m_ref_last: T,
    pub i_t_ref_last: T => state f32,
    pub i_limited_last: T => state f32,
    pub u_limited_last: T => state f32,
    /// The unit phasor of the field axis used at the last sample.
    pub field: Vec2<T>,
}
}

/// The speed PI's gains `(K_p, K_i)` (A per rad/s, A per rad): on `J ω̇_m = k_t i_sT` with
/// `k_t = 1.5 p (L_m/L_r) ψ_r*`, `K_p = 2ω_n J/k_t`, `K_i = ω_n² J/k_t` (nominal values).
pub fn speed_pi_gains(cfg: &Config) -> (f64, f64) {
    let n = &cfg.nominal;
    let k_t = 1.5 * cfg.machine.pole_pairs * (n.l_m_h / n.l_r_h) * cfg.controller.psi_r_ref_wb;
    let w_n = 2.0 * std::f64::consts::PI * cfg.controller.speed_bw_hz;
    (2.0 * w_n * n.j_kgm2 / k_t, w_n * w_n * n.j_kgm2 / k_t)
}

impl<T: Real> Controller<T> {
    pub fn new(cfg: &Config) -> Self {
        let n = &cfg.nominal;
        let c = &cfg.controller;
        let w_c = 2.0 * std::f64::consts::PI * c.current_bw_hz;
        let sigma_l_s = n.sigma() * n.l_s_h;
        let k_r = n.l_m_h / n.l_r_h;
        let r_sigma = n.r_s_ohm + k_r * k_r * n.l_r_h / n.t_r_hat0_s;
        let u_max = cfg.inverter.u_dc_v / 3f64.sqrt();
        let (speed_kp, speed_ki) = speed_pi_gains(cfg);
        let current_pi =
            Pi { kp: T::lit(w_c * sigma_l_s), ki: T::lit(w_c * r_sigma), integral: T::zero(), limit: T::lit(u_max) };
        Self {
            mode: c.mode,
            if_start: crate::model::startup::startup_kind(cfg) == Startup::If,
            lead: c.delay_comp && cfg.inverter.delay_samples == 1,
            lead_s: T::lit(1.5 * cfg.sim.t_s_s),
            speed_pi: Pi {
                kp: T::lit(speed_kp),
                ki: T::lit(speed_ki),
                integral: T::zero(),
                limit: T::lit(c.i_t_max_a),
            },
            m_pi: current_pi,
            t_pi: current_pi,
            i_m_ref_a: T::lit(c.psi_r_ref_wb / n.l_m_h),
            inj_amp_a: T::lit(if cfg.trid.method.injects() { cfg.trid.inj_amp_a } else { 0.0 }),
            psi_ref_wb: T::lit(c.psi_r_ref_wb),
            flux_ready_wb: T::lit(c.flux_ready_frac * c.psi_r_ref_wb),
            sigma_l_s_h: T::lit(sigma_l_s),
            l_m_h: T::lit(n.l_m_h),
            l_m_over_l_r: T::lit(k_r),
            pole_pairs: T::lit(cfg.machine.pole_pairs),
            u_max_v: T::lit(u_max),
            vhz_v_per_hz: T::lit(c.vhz_v_per_hz),
            vhz_boost_v: T::lit(c.vhz_boost_v),
            vhz_angle: T::zero(),
            i_m_ref_last: T::zero(),
            i_t_ref_last: T::zero(),
            i_limited_last: T::zero(),
            u_limited_last: T::zero(),
            field: Vec2::new(T::one(), T::zero()),
        }
    }

    /// Scales `u` into the inverter's hexagon-inscribed circle; returns (u, limited?).
    #[inline(always)]
    pub fn limit_voltage(&self, u: Vec2<T>) -> (Vec2<T>, T::Mask) {
        let m = u.norm();
        let limited = m.gt(self.u_max_v);
        (Vec2::select(limited, u.scale(self.u_max_v / m), u), limited)
    }

    /// Rotor-flux-oriented vector control; returns the αβ voltage for this sample.
    #[inline(always)]
    pub fn vector_control(&mut self, inp: &ControlInput<T>, t_s: T) -> Vec2<T> {
        let psi_mag = inp.psi_field.norm();
        // No flux yet: orient on the α axis (the current model then builds its flux there).
        self.field = Vec2::select(
            psi_mag.gt(T::lit(1e-6)),
            inp.psi_field.scale(T::one() / psi_mag),
            Vec2::new(T::one(), T::zero()),
        );
        let mut speed_run = psi_mag.ge(self.flux_ready_wb) & !inp.speed_hold;
        if self.if_start {
            self.field = Vec2::select(inp.if_on, inp.if_field, self.field);
            speed_run = speed_run & !inp.if_on;
        }
        let i_mt = inp.i_s.to_frame(self.field);
        let i_m_ref = self.i_m_ref_a + self.inj_amp_a * inp.inj_sin;
        // the speed loop waits (i_sT* = 0) until the flux is built
        let mut i_t_ref = self.speed_pi.pi_step(inp.w_ref_rad_s - inp.w_fb_rad_s, t_s, speed_run);
        // Field speed = rotor electrical speed + slip (L_m/T̂_r)·i_T/|ψ̂| (floored flux at start-up).
        let slip = self.l_m_h * i_mt.b / (inp.t_r_hat_s * psi_mag.max(T::lit(0.1) * self.psi_ref_wb));
        let mut w_field = self.pole_pairs * inp.w_fb_rad_s + slip;
        if self.if_start {
            i_t_ref = T::select(inp.if_on, inp.if_i_t_a, i_t_ref);
            w_field = T::select(inp.if_on, inp.if_w_e, w_field);
        }
        // Proposed integrals; committed only if the voltage is not limited.
        let (m_int, t_int) = (self.m_pi.integral, self.t_pi.integral);
        let e_m = i_m_ref - i_mt.a;
        let e_t = i_t_ref - i_mt.b;
        let m_trial = m_int + self.m_pi.ki * e_m * t_s;
        let t_trial = t_int + self.t_pi.ki * e_t * t_s;
        let u_m = self.m_pi.kp * e_m + m_trial - w_field * self.sigma_l_s_h * i_mt.b;
        let u_t = self.t_pi.kp * e_t + t_trial + w_field * (self.sigma_l_s_h * i_mt.a + self.l_m_over_l_r * psi_mag);
        // with a computation delay, the frame the voltage will be applied in (on average)
        let frame = if self.lead {
            let th = w_field * self.lead_s;
            Vec2::new(th.cos(), th.sin()).from_frame(self.field)
        } else {
            self.field
        };
        let (u, limited) = self.limit_voltage(Vec2::new(u_m, u_t).from_frame(frame));
        self.m_pi.integral = T::select(limited, m_int, m_trial);
        self.t_pi.integral = T::select(limited, t_int, t_trial);
        self.i_m_ref_last = i_m_ref;
        self.i_t_ref_last = i_t_ref;
        self.i_limited_last = T::select(i_t_ref.abs().ge(self.speed_pi.limit), T::one(), T::zero());
        self.u_limited_last = T::select(limited, T::one(), T::zero());
        u
    }

    /// The bumpless hand-over of an I-f start for the instances in `now`: the speed-PI integral becomes
    /// the measured i_T in the new field frame (within the PI's limit), the current-PI integral vector
    /// is rotated from the I-f frame `from` into that frame `to`.
    #[inline(always)]
    pub fn if_handover(&mut self, now: T::Mask, i_s: Vec2<T>, from: Vec2<T>, to: Vec2<T>) {
        let i_t = i_s.to_frame(to).b.max(-self.speed_pi.limit).min(self.speed_pi.limit);
        self.speed_pi.integral = T::select(now, i_t, self.speed_pi.integral);
        let v = Vec2::new(self.m_pi.integral, self.t_pi.integral).from_frame(from).to_frame(to);
        self.m_pi.integral = T::select(now, v.a, self.m_pi.integral);
        self.t_pi.integral = T::select(now, v.b, self.t_pi.integral);
    }

    /// Open-loop V/Hz: electrical frequency `p·ω*`, amplitude `boost + slope·|f|`.
    #[inline(always)]
    pub fn vhz_control(&mut self, w_ref_rad_s: T, t_s: T) -> Vec2<T> {
        let w_e = self.pole_pairs * w_ref_rad_s;
        let f_hz = w_e.abs() / (T::PI() + T::PI());
        let amp = self.vhz_boost_v + self.vhz_v_per_hz * f_hz;
        let u = Vec2::new(amp * self.vhz_angle.cos(), amp * self.vhz_angle.sin());
        self.vhz_angle = wrap_angle(self.vhz_angle + w_e * t_s);
        self.limit_voltage(u).0
    }
}
