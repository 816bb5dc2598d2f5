//! The derived parameters: what a study may vary that is not one configuration field (an offset on
//! both voltage sensors, T̂_r0/T_r, …), each declared once with its meaning, range and how an
//! instance's configuration takes it.

use crate::params::Config;

/// A parameter a study may vary that is not a configuration field, declared once: its meaning,
/// unit, axis label, allowed range and whether a draw may be relative.
pub struct Derived {
    pub name: &'static str,
    pub meaning: &'static str,
    pub unit: &'static str,
    /// The axis label of figures, with the unit.
    pub label: &'static str,
    pub min: f64,
    pub max: f64,
    /// Why `relative = true` is refused on it (None: a factor on the variant's value is meaningful).
    pub not_relative: Option<&'static str>,
    /// Sets it to `x` in an instance's configuration `cfg`; `relative`: `x` is a factor on the
    /// variant's value (`variant`, the configuration before axes and draws). Err: why this variant
    /// cannot take it.
    pub apply: fn(cfg: &mut Config, x: f64, variant: &Config, relative: bool) -> Result<(), &'static str>,
}

/// The derived parameters, in the order an instance applies them (`Plan::instance`): the offsets,
/// L_m, the actual T_r, then T̂_r0/T_r (which needs the actual T_r), then the load after the start.
pub const DERIVED: &[Derived] = &[
    Derived {
        name: "u_offset_v",
        meaning: "DC offset on both measured u_α and u_β (V)",
        unit: "V",
        label: "DC offset on u_α and u_β (V)",
        min: -100.0,
        max: 100.0,
        not_relative: Some(
            "u_offset_v sets both offsets to the drawn value and has no single base value; draw sensors.u_offset_alpha_v with relative = true instead",
        ),
        apply: |cfg, x, _, _| {
            cfg.sensors.u_offset_alpha_v = x;
            cfg.sensors.u_offset_beta_v = x;
            Ok(())
        },
    },
    Derived {
        name: "l_m_scale",
        meaning: "plant L_m × this, leakages kept (L_s, L_r move with L_m), as saturation does",
        unit: "1",
        label: "L_m scale (1)",
        min: 0.2,
        max: 5.0,
        not_relative: Some("l_m_scale is already a factor on the base L_m; draw it absolutely (relative = false)"),
        apply: |cfg, x, _, _| {
            let m = &mut cfg.machine;
            let (l_ls, l_lr) = (m.l_s_h - m.l_m_h, m.l_r_h - m.l_m_h);
            m.l_m_h *= x;
            m.l_s_h = l_ls + m.l_m_h;
            m.l_r_h = l_lr + m.l_m_h;
            // R_r is kept: the actual T_r = L_r/R_r moves with L_r
            Ok(())
        },
    },
    Derived {
        name: "t_r_actual_s",
        meaning: "actual rotor time constant (s); sets machine.r_r_ohm so that L_r/R_r = T_r at the rotor's temperature",
        unit: "s",
        label: "actual T_r (s)",
        min: 1e-3,
        max: 100.0,
        not_relative: None,
        apply: |cfg, x, variant, relative| {
            // relative: a factor on the variant's actual T_r, whatever else this instance varies
            let t_r = if relative { x * variant.t_r_actual_s() } else { x };
            cfg.set_t_r_actual_s(t_r);
            Ok(())
        },
    },
    Derived {
        name: "tr_ratio",
        meaning: "T̂_r0/T_r: the observer's initial rotor time constant over the actual one",
        unit: "1",
        label: "T_r mismatch T̂_r0/T_r (1)",
        min: 0.05,
        max: 20.0,
        not_relative: Some("tr_ratio is already a ratio to the actual T_r; draw it absolutely (relative = false)"),
        apply: |cfg, x, _, _| {
            cfg.nominal.t_r_hat0_s = x * cfg.t_r_actual_s();
            Ok(())
        },
    },
    Derived {
        name: "load_step_nm",
        meaning: "the torque of the first load change, scenario.load_changes[0].to (N·m): a load applied after the start, at the time the variant's first change gives",
        unit: "N·m",
        label: "load after the start (N·m)",
        min: -1e5,
        max: 1e5,
        not_relative: None,
        apply: |cfg, x, variant, relative| match (
            cfg.scenario.load_changes.first_mut(),
            variant.scenario.load_changes.first(),
        ) {
            (Some(c), Some(b)) => {
                c.to = if relative { x * b.to } else { x };
                Ok(())
            }
            _ => Err("load_step_nm sets the first load change's torque, and this variant has no \
                      scenario.load_changes: give one (its t_s and ramp_s) in the base or the variant"),
        },
    },
    Derived {
        name: "speed_step_rad_s",
        meaning: "the speed of the first speed change, scenario.speed_changes[0].to (rad/s, mechanical): the drive starts at the variant's initial speed in the target's direction (its sign), hands over there and then runs to the target",
        unit: "rad/s (mech)",
        label: "speed after the start (rad/s, mech)",
        min: -1e4,
        max: 1e4,
        not_relative: None,
        apply: |cfg, x, variant, relative| {
            let s = &mut cfg.scenario;
            match (s.speed_changes.first_mut(), variant.scenario.speed_changes.first()) {
                (Some(c), Some(b)) => {
                    c.to = if relative { x * b.to } else { x };
                    if c.to < 0.0 {
                        s.speed_initial_rad_s = -variant.scenario.speed_initial_rad_s.abs();
                    } else if c.to > 0.0 {
                        s.speed_initial_rad_s = variant.scenario.speed_initial_rad_s.abs();
                    }
                    Ok(())
                }
                _ => Err("speed_step_rad_s sets the first speed change's target, and this variant has no \
                          scenario.speed_changes: give one (its t_s and ramp_s) in the base or the variant"),
            }
        },
    },
];

/// Whether `param` names a derived parameter ([`DERIVED`]).
pub fn is_derived(param: &str) -> bool {
    derived(param).is_some()
}

/// The derived parameter called `name`.
pub fn derived(name: &str) -> Option<&'static Derived> {
    DERIVED.iter().find(|d| d.name == name)
}
