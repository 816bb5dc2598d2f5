//! Range and consistency checks: a configuration that passes runs; one that fails names its field.

use super::config::{
    Change, Config, ControlMode, FieldAngle, LpfComp, NeuronComp, ObserverKind, TrIdMethod, VoltageSource,
};
use super::error::ConfigError;
use super::fields::{NumField, num_field};
use super::spec::{Kind, SPECS, Spec};
use nalgebra::Matrix4;

/// Largest profile changes per profile and steady-state windows per instance (fixed-size arrays, as
/// the GPU twin needs them).
pub const MAX_CHANGES: usize = 6;
pub const MAX_WINDOWS: usize = 8;

/// RK4's stability region reaches |hλ| ≈ 2.8 on both axes; we keep a margin.
pub const RK4_STABLE_H_LAMBDA: f64 = 2.5;

/// Each catalogue entry with the typed field of a numeric one, looked up once.
fn catalogue_fields() -> &'static [(&'static Spec, Option<NumField>)] {
    static FIELDS: std::sync::OnceLock<Vec<(&'static Spec, Option<NumField>)>> = std::sync::OnceLock::new();
    FIELDS.get_or_init(|| {
        SPECS.iter().map(|s| (s, matches!(s.kind, Kind::Num { .. }).then(|| num_field(s.path)).flatten())).collect()
    })
}

fn check_num(spec: &Spec, x: f64) -> Result<(), ConfigError> {
    if let Kind::Num { min, max, min_open, integer } = spec.kind {
        let below = if min_open { x <= min } else { x < min };
        if !x.is_finite() || below || x > max {
            return Err(ConfigError::OutOfRange {
                path: spec.path.into(),
                value: x.to_string(),
                allowed: spec.allowed(),
            });
        }
        if integer && x.fract() != 0.0 {
            return Err(ConfigError::Inconsistent {
                path: spec.path.into(),
                value: x.to_string(),
                why: format!("must be a whole number ({})", spec.allowed()),
            });
        }
    }
    Ok(())
}

fn check_changes(path: &str, changes: &[Change], to_min: f64, to_max: f64, t_end: f64) -> Result<(), ConfigError> {
    if changes.len() > MAX_CHANGES {
        return Err(ConfigError::Inconsistent {
            path: path.into(),
            value: format!("{} changes", changes.len()),
            why: format!("at most {MAX_CHANGES} changes per profile"),
        });
    }
    let mut t_prev = 0.0;
    for (i, c) in changes.iter().enumerate() {
        let p = format!("{path}[{i}]");
        let range = format!("[{to_min}, {to_max}]");
        if !c.to.is_finite() || c.to < to_min || c.to > to_max {
            return Err(ConfigError::OutOfRange { path: format!("{p}.to"), value: c.to.to_string(), allowed: range });
        }
        if !c.ramp_s.is_finite() || c.ramp_s < 0.0 {
            return Err(ConfigError::OutOfRange {
                path: format!("{p}.ramp_s"),
                value: c.ramp_s.to_string(),
                allowed: "[0, t_end_s]".into(),
            });
        }
        if !c.at_s.is_finite() || c.at_s < t_prev || c.at_s + c.ramp_s >= t_end {
            return Err(ConfigError::Inconsistent {
                path: format!("{p}.t_s"),
                value: c.at_s.to_string(),
                why: format!(
                    "changes must start at or after the previous one ends ({t_prev} s) and end before sim.t_end_s = {t_end} s"
                ),
            });
        }
        t_prev = c.at_s + c.ramp_s;
    }
    Ok(())
}

/// Spectral radius of the plant's electrical system (states i_s, ψ_r) at electrical speed `w_e`.
/// The last answer is kept per thread: a study's instances mostly share the machine, and the
/// eigenvalues are most of what validating one costs.
pub fn plant_spectral_radius(cfg: &Config, w_e: f64) -> f64 {
    let m = &cfg.machine;
    let key = [m.r_s_ohm, cfg.rotor_resistance_ohm(), m.l_s_h, m.l_r_h, m.l_m_h, w_e].map(f64::to_bits);
    thread_local! {
        static LAST: std::cell::Cell<Option<([u64; 6], f64)>> = const { std::cell::Cell::new(None) };
    }
    if let Some((k, r)) = LAST.get()
        && k == key
    {
        return r;
    }
    let r = spectral_radius_uncached(cfg, w_e);
    LAST.set(Some((key, r)));
    r
}

fn spectral_radius_uncached(cfg: &Config, w_e: f64) -> f64 {
    let m = &cfg.machine;
    let t_r = cfg.t_r_actual_s();
    let sls = m.sigma() * m.l_s_h;
    let k = m.l_m_h / m.l_r_h;
    // dψ/dt = (L_m/T_r) i − ψ/T_r + w J ψ ;  di/dt = (−R_s i − k dψ/dt)/(σL_s)   [u = 0]
    let a_pi = m.l_m_h / t_r;
    let a = Matrix4::new(
        (-m.r_s_ohm - k * a_pi) / sls,
        0.0,
        k / (t_r * sls),
        k * w_e / sls,
        0.0,
        (-m.r_s_ohm - k * a_pi) / sls,
        -k * w_e / sls,
        k / (t_r * sls),
        a_pi,
        0.0,
        -1.0 / t_r,
        -w_e,
        0.0,
        a_pi,
        w_e,
        -1.0 / t_r,
    );
    a.complex_eigenvalues().iter().map(|l| l.norm()).fold(0.0, f64::max)
}

/// Checks every parameter against its range, then the relations between parameters.
pub fn validate(cfg: &Config) -> Result<(), ConfigError> {
    check_ranges(cfg)?;
    check_inductances(cfg)?;
    check_sampling(cfg)?;
    check_tr_bounds(cfg)?;
    check_automatic(cfg)?;
    check_drive(cfg)?;
    check_observer(cfg)?;
    check_windows(cfg)
}

/// The MRAS's settings another observer has no part for, with the value that means "none": any
/// other is refused ([`check_observer`]); the verification batch sets these on such rows.
pub const MRAS_ONLY: &[(&str, &str)] = &[
    ("trid.method", "off"),
    ("observer.neuron_comp", "off"),
    ("observer.lpf_comp", "off"),
    ("controller.field_angle", "current_model"),
];

/// A choice as a study file or `--set` spells it.
fn name<T: serde::Serialize>(v: &T) -> String {
    serde_json::to_value(v).ok().and_then(|v| v.as_str().map(String::from)).unwrap_or_default()
}

/// Settings of the MRAS that another observer has no part for: refused, naming both fields.
fn check_observer(cfg: &Config) -> Result<(), ConfigError> {
    let o = &cfg.observer;
    if o.kind == ObserverKind::Mras {
        return Ok(());
    }
    let kind = format!("observer.kind = {}", name(&o.kind));
    let refuse = |path: &str, value: &str, what: &str| ConfigError::Inconsistent {
        path: path.into(),
        value: value.into(),
        why: format!("does not apply to {kind}, which has {what}"),
    };
    if cfg.trid.method != TrIdMethod::Off {
        return Err(refuse("trid.method", &name(&cfg.trid.method), "no T_r law (set trid.method = off)"));
    }
    if o.neuron_comp != NeuronComp::Off {
        return Err(refuse(
            "observer.neuron_comp",
            &name(&o.neuron_comp),
            "no integrator chain to compensate (set off)",
        ));
    }
    if o.lpf_comp != LpfComp::Off {
        return Err(refuse("observer.lpf_comp", &name(&o.lpf_comp), "no integrator chain to compensate (set off)"));
    }
    if cfg.controller.field_angle == FieldAngle::VoltageModel {
        return Err(refuse("controller.field_angle", "voltage_model", "one flux estimate (set current_model)"));
    }
    Ok(())
}

/// A value inconsistent with another parameter.
pub(crate) fn inc(path: &str, value: f64, why: String) -> ConfigError {
    ConfigError::Inconsistent { path: path.into(), value: value.to_string(), why }
}

/// Every numeric parameter and every change list against its range in the catalogue.
fn check_ranges(cfg: &Config) -> Result<(), ConfigError> {
    for (spec, num) in catalogue_fields() {
        match spec.kind {
            Kind::Num { .. } => {
                let x = num.map_or(f64::NAN, |f| (f.get)(cfg));
                check_num(spec, x)?;
            }
            Kind::Enum(_) | Kind::Bool | Kind::Path => {}
            Kind::Changes { to_min, to_max } => {
                let changes = if spec.path.starts_with("scenario.speed") {
                    &cfg.scenario.speed_changes
                } else {
                    &cfg.scenario.load_changes
                };
                check_changes(spec.path, changes, to_min, to_max, cfg.sim.t_end_s)?;
            }
        }
    }
    Ok(())
}

/// The leakage must stay positive: L_m below L_s and L_r, for the machine and the nominal model.
fn check_inductances(cfg: &Config) -> Result<(), ConfigError> {
    let m = &cfg.machine;
    if m.l_m_h >= m.l_s_h {
        return Err(inc(
            "machine.l_m_h",
            m.l_m_h,
            format!("must be below machine.l_s_h = {} (σ would be ≤ 0)", m.l_s_h),
        ));
    }
    if m.l_m_h >= m.l_r_h {
        return Err(inc(
            "machine.l_m_h",
            m.l_m_h,
            format!("must be below machine.l_r_h = {} (σ would be ≤ 0)", m.l_r_h),
        ));
    }
    let n = &cfg.nominal;
    if n.l_m_h >= n.l_s_h || n.l_m_h >= n.l_r_h {
        return Err(inc(
            "nominal.l_m_h",
            n.l_m_h,
            format!("must be below nominal.l_s_h = {} and nominal.l_r_h = {}", n.l_s_h, n.l_r_h),
        ));
    }
    Ok(())
}

/// The sample time against the run, the plant's RK4 stability, the current loop's bandwidth and the
/// Nyquist frequency.
fn check_sampling(cfg: &Config) -> Result<(), ConfigError> {
    let m = &cfg.machine;
    let sim = &cfg.sim;
    if sim.t_s_s * 10.0 > sim.t_end_s {
        return Err(inc(
            "sim.t_s_s",
            sim.t_s_s,
            format!("the run (sim.t_end_s = {}) must hold at least 10 samples", sim.t_end_s),
        ));
    }
    // RK4 stability of the plant at the fastest speed the run can reach before it is flagged.
    let w_e_max = m.pole_pairs * cfg.metrics.div_speed_factor * m.rated_speed_rad_s;
    let h = sim.t_s_s / sim.plant_substeps as f64;
    let h_lambda = h * plant_spectral_radius(cfg, w_e_max);
    if h_lambda > RK4_STABLE_H_LAMBDA {
        let t_s_max = sim.t_s_s * RK4_STABLE_H_LAMBDA / h_lambda;
        return Err(inc(
            "sim.t_s_s",
            sim.t_s_s,
            format!(
                "the plant's RK4 step h = {h:.3e} s gives h·|λ_max| = {h_lambda:.2} > {RK4_STABLE_H_LAMBDA} (unstable) at the \
                 fastest speed a run reaches before it counts as diverged, metrics.div_speed_factor = {} × rated = {:.0} rad/s \
                 (el); use sim.t_s_s ≤ {t_s_max:.3e} s, more sim.plant_substeps or a lower metrics.div_speed_factor",
                cfg.metrics.div_speed_factor, w_e_max
            ),
        ));
    }
    let w_c = 2.0 * std::f64::consts::PI * cfg.controller.current_bw_hz;
    if w_c * sim.t_s_s > 0.5 {
        return Err(inc(
            "controller.current_bw_hz",
            cfg.controller.current_bw_hz,
            format!("too fast for sim.t_s_s = {} s (need 2π·f·T_s ≤ 0.5)", sim.t_s_s),
        ));
    }
    let nyquist = 0.5 / sim.t_s_s;
    for (path, f) in [
        ("observer.lpf_corner_hz", cfg.observer.lpf_corner_hz),
        ("observer.neuron_corner_hz", cfg.observer.neuron_corner_hz),
        ("trid.inj_freq_hz", cfg.trid.inj_freq_hz),
    ] {
        if f >= nyquist {
            return Err(inc(path, f, format!("must be below the Nyquist frequency {nyquist} Hz of sim.t_s_s")));
        }
    }
    Ok(())
}

/// T̂_r's clamps, and T̂_r0 within them when a T_r law runs.
fn check_tr_bounds(cfg: &Config) -> Result<(), ConfigError> {
    let n = &cfg.nominal;
    let t = &cfg.trid;
    if t.t_r_min_s >= t.t_r_max_s {
        return Err(inc("trid.t_r_min_s", t.t_r_min_s, format!("must be below trid.t_r_max_s = {}", t.t_r_max_s)));
    }
    if t.method != TrIdMethod::Off && (n.t_r_hat0_s < t.t_r_min_s || n.t_r_hat0_s > t.t_r_max_s) {
        return Err(inc(
            "nominal.t_r_hat0_s",
            n.t_r_hat0_s,
            format!("must lie within [trid.t_r_min_s, trid.t_r_max_s] = [{}, {}]", t.t_r_min_s, t.t_r_max_s),
        ));
    }
    Ok(())
}

/// The settings whose -1 means "automatic": -1 or a value in their range.
fn check_automatic(cfg: &Config) -> Result<(), ConfigError> {
    let c = &cfg.controller;
    let p = &cfg.protection;
    for (path, x, auto, zero_ok) in [
        (
            "controller.handover_min_w_e_rad_s",
            c.handover_min_w_e_rad_s,
            "1.5·ω_c of the neuron chain, 0 for the other integrators",
            true,
        ),
        ("controller.premag_s", c.premag_s, "4·T̂_r0", false),
        (
            "controller.speed_ramp_rad_s2",
            c.speed_ramp_rad_s2,
            "T_N/(2·J), half the rated torque on the nominal inertia",
            false,
        ),
        ("controller.handover_timeout_s", c.handover_timeout_s, "1 s after the earliest hand-over", true),
        ("protection.i_trip_a", p.i_trip_a, "max(2.5 × rated peak current, 1.2 × the current limit); 0 = off", true),
        ("protection.psi_max_wb", p.psi_max_wb, "1.5·ψ_r*; 0 = off", true),
        ("inverter.zero_band_a", cfg.inverter.zero_band_a, "U_dc/(8·σL_s·f_sw); 0 = the sign", true),
        ("inverter.comp_dead_time_s", cfg.inverter.comp_dead_time_s, "the actual dead time", true),
        ("inverter.comp_v_on_v", cfg.inverter.comp_v_on_v, "the actual on-state drop", true),
        ("inverter.comp_band_a", cfg.inverter.comp_band_a, "the automatic band; 0 = the sign", true),
    ] {
        if (x < 0.0 && x != -1.0) || (x == 0.0 && !zero_ok) {
            let lowest = if zero_ok { "≥ 0" } else { "> 0" };
            return Err(inc(path, x, format!("must be -1 (automatic: {auto}) or {lowest}")));
        }
    }
    Ok(())
}

/// The inverter's dead times within its PWM period, no voltage-sensor errors without voltage
/// sensors, a replay file for a replay.
fn check_drive(cfg: &Config) -> Result<(), ConfigError> {
    let inv = &cfg.inverter;
    if inv.ripple_band && inv.zero_band_a != -1.0 {
        return Err(inc(
            "inverter.zero_band_a",
            inv.zero_band_a,
            "inverter.ripple_band = true computes the band from the duties: inverter.zero_band_a must be -1".into(),
        ));
    }
    for (path, t_d) in [("inverter.dead_time_s", inv.dead_time_s), ("inverter.comp_dead_time_s", inv.comp_dead_time_s)]
    {
        if t_d * inv.f_sw_hz >= 0.5 {
            return Err(inc(
                path,
                t_d,
                format!("must be below half the PWM period of inverter.f_sw_hz = {} Hz", inv.f_sw_hz),
            ));
        }
    }
    if cfg.sensors.voltage == VoltageSource::Reconstructed {
        let s = &cfg.sensors;
        for (path, x) in [
            ("sensors.u_offset_alpha_v", s.u_offset_alpha_v),
            ("sensors.u_offset_beta_v", s.u_offset_beta_v),
            ("sensors.u_offset_a_v", s.u_offset_a_v),
            ("sensors.u_offset_b_v", s.u_offset_b_v),
            ("sensors.u_offset_c_v", s.u_offset_c_v),
            ("sensors.u_gain_error", s.u_gain_error),
            ("sensors.u_noise_std_v", s.u_noise_std_v),
        ] {
            if x != 0.0 {
                return Err(inc(
                    path,
                    x,
                    "sensors.voltage = reconstructed has no voltage sensors: their errors must be 0 (the reconstruction's own \
                     error comes from the inverter model)"
                        .into(),
                ));
            }
        }
    }
    if cfg.controller.mode == ControlMode::Replay && cfg.controller.replay_csv.is_empty() {
        return Err(ConfigError::Inconsistent {
            path: "controller.replay_csv".into(),
            value: "\"\"".into(),
            why: "controller.mode = replay needs a CSV file".into(),
        });
    }
    Ok(())
}

/// The steady-state windows: after the start-up, each within its change interval, at most
/// [`MAX_WINDOWS`].
fn check_windows(cfg: &Config) -> Result<(), ConfigError> {
    let sim = &cfg.sim;
    let me = &cfg.metrics;
    if me.startup_s >= sim.t_end_s {
        return Err(inc(
            "metrics.startup_s",
            me.startup_s,
            format!("must be before the end of the run, sim.t_end_s = {}", sim.t_end_s),
        ));
    }
    if me.ss_window_s < 10.0 * sim.t_s_s {
        return Err(inc(
            "metrics.ss_window_s",
            me.ss_window_s,
            format!("must hold at least 10 samples of sim.t_s_s = {} s", sim.t_s_s),
        ));
    }
    let mut edges = change_times(cfg);
    edges.insert(0, 0.0);
    for w in edges.windows(2) {
        if w[1] - me.ss_window_s < w[0] - 1e-12 {
            return Err(inc(
                "metrics.ss_window_s",
                me.ss_window_s,
                format!(
                    "the window before the change at {} s would start at {} s, before the previous change at {} s",
                    w[1],
                    w[1] - me.ss_window_s,
                    w[0]
                ),
            ));
        }
    }
    if edges.len() - 1 > MAX_WINDOWS {
        return Err(inc("scenario", (edges.len() - 1) as f64, format!("at most {MAX_WINDOWS} steady-state windows")));
    }
    Ok(())
}

/// The ends of the steady-state windows: every distinct change time (speed or load) and the end.
pub fn change_times(cfg: &Config) -> Vec<f64> {
    let mut t: Vec<f64> = cfg.scenario.speed_changes.iter().chain(&cfg.scenario.load_changes).map(|c| c.at_s).collect();
    t.push(cfg.sim.t_end_s);
    t.sort_by(f64::total_cmp);
    t.dedup_by(|a, b| (*a - *b).abs() < 1e-12);
    t
}
