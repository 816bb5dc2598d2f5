//! The catalogue of settable parameters: path, unit, meaning and allowed range.
//!
//! `mrasweep params` prints it; [`crate::params::validate`] checks every value against it. A test
//! checks that the catalogue and the fields of [`crate::params::Config`] are the same set.

/// What values a parameter takes.
#[derive(Clone, Copy, Debug)]
pub enum Kind {
    /// A number in `[min, max]`, or `(min, max]` when `min_open`; `integer` asks for a whole number.
    Num {
        min: f64,
        max: f64,
        min_open: bool,
        integer: bool,
    },
    /// One of the listed names.
    Enum(&'static [&'static str]),
    Bool,
    /// A file path (may be empty).
    Path,
    /// A list of profile changes `{ t_s, to, ramp_s }`, each field ranged as given.
    Changes {
        to_min: f64,
        to_max: f64,
    },
}

#[derive(Clone, Copy, Debug)]
pub struct Spec {
    pub path: &'static str,
    pub unit: &'static str,
    pub kind: Kind,
    pub help: &'static str,
}

impl Kind {
    pub fn describe(&self) -> String {
        match *self {
            Kind::Num { min, max, min_open, integer } => range_words(min, max, min_open, integer, ""),
            Kind::Enum(names) => names.join(" | "),
            Kind::Bool => "true | false".into(),
            Kind::Path => "file path or \"\"".into(),
            Kind::Changes { to_min, to_max } => {
                format!("list of {{t_s ≥ 0, to in [{to_min}, {to_max}], ramp_s ≥ 0}}, times increasing")
            }
        }
    }
}

impl Spec {
    /// The allowed values in words, a number's with its unit ("(0, 100000] rad/s").
    pub fn allowed(&self) -> String {
        match self.kind {
            Kind::Num { min, max, min_open, integer } => range_words(min, max, min_open, integer, self.unit),
            k => k.describe(),
        }
    }
}

/// A numeric range in words: "[0, 0.5] V", "(0, 100000] rad/s", "whole numbers in [1, 32]"; a
/// ratio's unit ("1") is not printed.
pub fn range_words(min: f64, max: f64, min_open: bool, integer: bool, unit: &str) -> String {
    let l = if min_open { "(" } else { "[" };
    let unit = if unit.is_empty() || unit == "1" || unit == "-" { String::new() } else { format!(" {unit}") };
    if integer { format!("whole numbers in {l}{min}, {max}]{unit}") } else { format!("{l}{min}, {max}]{unit}") }
}

const fn pos(max: f64) -> Kind {
    Kind::Num { min: 0.0, max, min_open: true, integer: false }
}
const fn nonneg(max: f64) -> Kind {
    Kind::Num { min: 0.0, max, min_open: false, integer: false }
}
const fn span(min: f64, max: f64) -> Kind {
    Kind::Num { min, max, min_open: false, integer: false }
}
const fn int(min: f64, max: f64) -> Kind {
    Kind::Num { min, max, min_open: false, integer: true }
}

const fn s(path: &'static str, unit: &'static str, kind: Kind, help: &'static str) -> Spec {
    Spec { path, unit, kind, help }
}

pub const CONTROL_MODES: &[&str] = &["sensorless", "observer_only", "vhz", "replay"];
pub const FIELD_ANGLES: &[&str] = &["current_model", "voltage_model"];
pub const OBSERVER_KINDS: &[&str] = &["mras", "reduced_order", "full_order_kubota", "full_order_stabilised"];
pub const INTEGRATORS: &[&str] = &["pure", "lpf", "neuron"];
pub const TRID_METHODS: &[&str] = &["off", "paper", "paper_literal", "coupled", "correlation"];
pub const CORR_AXES: &[&str] = &["voltage", "current"];
pub const STARTUPS: &[&str] = &["none", "sensored", "if"];
pub const START_KINDS: &[&str] = &["immediate", "premagnetise"];
pub const NEURON_COMPS: &[&str] = &["off", "exact", "continuous"];
pub const LPF_COMPS: &[&str] = &["off", "exact"];
pub const INVERTER_MODELS: &[&str] = &["ideal", "averaged"];
pub const VOLTAGE_SOURCES: &[&str] = &["measured", "reconstructed"];

/// Every settable parameter, in the order `mrasweep params` lists them.
pub const SPECS: &[Spec] = &[
    s("machine.r_s_ohm", "Ω", pos(1e3), "plant stator resistance R_s"),
    s("machine.r_r_ohm", "Ω", pos(1e3), "plant rotor resistance R_r (sets the actual T_r = L_r/R_r)"),
    s("machine.l_s_h", "H", pos(10.0), "plant stator inductance L_s (henries: the paper's 'mH' is an erratum)"),
    s("machine.l_r_h", "H", pos(10.0), "plant rotor inductance L_r"),
    s("machine.l_m_h", "H", pos(10.0), "plant mutual inductance L_m (< L_s and < L_r)"),
    s("machine.pole_pairs", "1", int(1.0, 32.0), "pole pairs p (the paper's '4' is the pole count)"),
    s("machine.j_kgm2", "kg·m²", pos(1e3), "inertia of motor and coupled load"),
    s("machine.b_nms", "N·m·s", nonneg(1e2), "viscous friction B"),
    s("machine.rated_speed_rad_s", "rad/s (mech)", pos(1e4), "rated speed (divergence bound, reports)"),
    s("machine.rated_torque_nm", "N·m", pos(1e5), "rated torque"),
    s(
        "machine.rotor_temp_c",
        "°C",
        span(-60.0, 250.0),
        "rotor temperature: R_r = r_r_ohm at nominal.rotor_temp_c, scaled by (1 + α(θ − 20))/(1 + α(θ_0 − 20))",
    ),
    s(
        "machine.rotor_alpha_per_k",
        "1/K",
        nonneg(0.01),
        "temperature coefficient of the cage's resistance at 20 °C (aluminium 0.00403, copper 0.00393)",
    ),
    s(
        "machine.saturation",
        "",
        Kind::Bool,
        "main-flux saturation: the Γ model with L_M(ψ_s) = L_u/(1 + (β·|ψ_s|)^S), the table's L_s at sat_ref_flux_wb",
    ),
    s("machine.sat_beta_per_wb", "1/Wb", nonneg(100.0), "saturation curve's β: L_M falls to L_u/2 at ψ_s = 1/β"),
    s("machine.sat_exponent", "1", int(1.0, 15.0), "saturation curve's exponent S"),
    s(
        "machine.sat_ref_flux_wb",
        "Wb",
        pos(10.0),
        "stator flux at which the table's inductances hold (L_M = machine.l_s_h there)",
    ),
    s("nominal.r_s_ohm", "Ω", pos(1e3), "R_s the observer and controller believe"),
    s("nominal.l_s_h", "H", pos(10.0), "L_s the observer and controller believe"),
    s("nominal.l_r_h", "H", pos(10.0), "L_r the observer and controller believe"),
    s("nominal.l_m_h", "H", pos(10.0), "L_m the observer and controller believe"),
    s("nominal.t_r_hat0_s", "s", pos(10.0), "initial rotor-time-constant estimate T̂_r0"),
    s("nominal.j_kgm2", "kg·m²", pos(1e3), "inertia the speed-loop gains are designed for"),
    s(
        "nominal.rotor_temp_c",
        "°C",
        span(-60.0, 250.0),
        "rotor temperature at commissioning, where machine.r_r_ohm (and the default T̂_r0) hold",
    ),
    s(
        "nominal.saturation",
        "",
        Kind::Bool,
        "the drive's own saturation model: the machine's curve (machine.sat_*) on the table; the correlation T_r law's injection then sees the incremental inductance at ψ_r*",
    ),
    s(
        "nominal.sat_beta_scale",
        "1",
        pos(10.0),
        "with nominal.saturation: the drive's curve's β relative to machine.sat_beta_per_wb (1 = measured exactly)",
    ),
    s("inverter.u_dc_v", "V", pos(1e5), "DC-link voltage; |u_s| ≤ u_dc/√3"),
    s(
        "inverter.model",
        "",
        Kind::Enum(INVERTER_MODELS),
        "ideal: the commanded voltage exactly; averaged: dead time and on-state drop averaged over a PWM period",
    ),
    s("inverter.f_sw_hz", "Hz", pos(1e6), "PWM switching frequency"),
    s("inverter.dead_time_s", "s", span(0.0, 1e-4), "dead time t_d of each leg"),
    s("inverter.v_on_v", "V", span(0.0, 50.0), "device on-state drop: constant part"),
    s("inverter.r_on_ohm", "Ω", span(0.0, 100.0), "device on-state drop: slope"),
    s(
        "inverter.zero_band_a",
        "A",
        span(-1.0, 100.0),
        "half-width of the zero-current band (error linear through zero); -1 = U_dc/(8·σL_s·f_sw); 0 = the sign",
    ),
    s(
        "inverter.ripple_band",
        "",
        Kind::Bool,
        "zero-current band per carrier period: each phase's half ripple from the three duties (zero_band_a = -1)",
    ),
    s("inverter.comp", "", Kind::Bool, "dead-time compensation: the modulator adds the drive's estimate of the error"),
    s("inverter.comp_dead_time_s", "s", span(-1.0, 1e-4), "dead time the drive believes; -1 = the actual"),
    s("inverter.comp_v_on_v", "V", span(-1.0, 50.0), "on-state drop (constant) the drive believes; -1 = the actual"),
    s("inverter.comp_band_a", "A", span(-1.0, 100.0), "zero-current band of the drive's estimate; -1 = automatic"),
    s("sim.t_end_s", "s", pos(3600.0), "run length"),
    s("sim.t_s_s", "s", span(1e-7, 1e-2), "control and observer sample time T_s"),
    s(
        "inverter.delay_samples",
        "1",
        int(0.0, 1.0),
        "computation delay: 0 = a voltage applied in the sample it is computed in, 1 = in the next (a DSP drive)",
    ),
    s("sim.plant_substeps", "1", int(1.0, 1000.0), "plant RK4 steps per sample"),
    s("sim.seed", "1", int(0.0, 4294967295.0), "noise seed"),
    s("sim.instance_id", "1", int(0.0, 4294967295.0), "instance id (keys the noise stream)"),
    s(
        "sensors.voltage",
        "",
        Kind::Enum(VOLTAGE_SOURCES),
        "the observer's voltage: measured on the inverter's output, or reconstructed from the modulator's reference (no voltage sensors)",
    ),
    s("sensors.u_offset_alpha_v", "V", span(-100.0, 100.0), "DC offset on measured u_α"),
    s("sensors.u_offset_beta_v", "V", span(-100.0, 100.0), "DC offset on measured u_β"),
    s("sensors.u_offset_a_v", "V", span(-100.0, 100.0), "DC offset on measured phase-a voltage"),
    s("sensors.u_offset_b_v", "V", span(-100.0, 100.0), "DC offset on measured phase-b voltage"),
    s("sensors.u_offset_c_v", "V", span(-100.0, 100.0), "DC offset on measured phase-c voltage"),
    s("sensors.u_gain_error", "1", span(-0.5, 0.5), "relative gain error of the voltage measurement"),
    s("sensors.u_noise_std_v", "V", nonneg(100.0), "Gaussian noise σ on each measured voltage component"),
    s("sensors.i_offset_alpha_a", "A", span(-100.0, 100.0), "DC offset on measured i_α"),
    s("sensors.i_offset_beta_a", "A", span(-100.0, 100.0), "DC offset on measured i_β"),
    s("sensors.i_gain_error", "1", span(-0.5, 0.5), "relative gain error of the current measurement"),
    s("sensors.i_noise_std_a", "A", nonneg(100.0), "Gaussian noise σ on each measured current component"),
    s("sensors.i_offset_a_a", "A", span(-100.0, 100.0), "DC offset of the phase-a current sensor"),
    s("sensors.i_offset_b_a", "A", span(-100.0, 100.0), "DC offset of the phase-b current sensor"),
    s("sensors.i_offset_c_a", "A", span(-100.0, 100.0), "DC offset of the phase-c current sensor"),
    s("sensors.i_gain_a", "1", span(0.5, 1.5), "gain of the phase-a current sensor (1 = exact)"),
    s("sensors.i_gain_b", "1", span(0.5, 1.5), "gain of the phase-b current sensor (1 = exact)"),
    s("sensors.i_gain_c", "1", span(0.5, 1.5), "gain of the phase-c current sensor (1 = exact)"),
    s("controller.mode", "", Kind::Enum(CONTROL_MODES), "what drives the plant"),
    s("controller.field_angle", "", Kind::Enum(FIELD_ANGLES), "flux that orients the controller"),
    s(
        "controller.delay_comp",
        "",
        Kind::Bool,
        "with inverter.delay_samples = 1: the voltage rotated by 1.5·ω̂_s·T_s (the standard compensation)",
    ),
    s("controller.psi_r_ref_wb", "Wb", pos(10.0), "rotor-flux reference ψ_r*"),
    s("controller.current_bw_hz", "Hz", pos(1e5), "current-loop bandwidth"),
    s("controller.speed_bw_hz", "Hz", pos(1e4), "speed-loop natural frequency"),
    s("controller.i_t_max_a", "A", pos(1e4), "limit of |i_sT*|"),
    s("controller.flux_ready_frac", "1", span(0.0, 1.0), "torque current held at 0 until |ψ̂| ≥ this × ψ_r*"),
    s("controller.vhz_v_per_hz", "V/Hz", nonneg(1e3), "V/Hz slope (αβ peak volts per electrical Hz)"),
    s("controller.vhz_boost_v", "V", nonneg(1e4), "V/Hz voltage at zero frequency"),
    s("controller.replay_csv", "", Kind::Path, "replay mode: CSV t_s,u_alpha_v,u_beta_v"),
    s("controller.startup", "", Kind::Enum(STARTUPS), "sensorless start-up aid and hand-over to the observer"),
    s("controller.handover_t_s", "s", nonneg(3600.0), "sensored start: earliest hand-over time"),
    s(
        "controller.handover_min_w_e_rad_s",
        "rad/s (el)",
        span(-1.0, 1e5),
        "sensored start: hand over once |ω̂_e| ≥ this; -1 = 1.5·ω_c of the neuron chain (neuron), 0 (others)",
    ),
    s("controller.if_i_t_a", "A", nonneg(1e4), "I-f start: torque-producing current of the I-f vector"),
    s("controller.if_ramp_rad_s2", "rad/s² (el)", pos(1e7), "I-f start: frequency ramp"),
    s(
        "controller.if_release_w_e_rad_s",
        "rad/s (el)",
        nonneg(1e5),
        "I-f start: ω̂ held at the I-f frequency below this",
    ),
    s("controller.if_handover_delay_s", "s", nonneg(3600.0), "I-f start: hand-over this long after the release"),
    s(
        "controller.start",
        "",
        Kind::Enum(START_KINDS),
        "how a run begins: the scenario at t = 0, or premagnetise, brake and ramp first (scenario times then count from its end)",
    ),
    s("controller.premag_s", "s", span(-1.0, 3600.0), "premagnetise: time at rated flux and standstill; -1 = 4·T̂_r0"),
    s(
        "controller.speed_ramp_rad_s2",
        "rad/s² (mech)",
        span(-1.0, 1e7),
        "premagnetise: ramp of the speed reference to its initial value; -1 = T_N/(2·J) (half the rated torque)",
    ),
    s("controller.brake", "", Kind::Bool, "premagnetise: a holding brake keeps the rotor still until it ends"),
    s(
        "controller.handover_agree_pct",
        "%",
        pos(1e3),
        "sensored/I-f start: hand over once |ω̂_e − ω_e| ≤ this share of the reference, same sign, for handover_agree_s",
    ),
    s(
        "controller.handover_agree_s",
        "s",
        nonneg(3600.0),
        "sensored/I-f start: how long the agreement must last (0 = no check)",
    ),
    s(
        "controller.handover_timeout_s",
        "s",
        span(-1.0, 3600.0),
        "sensored/I-f start: no hand-over by this time ends the run (no_handover, start_failed); -1 = 1 s after the earliest hand-over",
    ),
    s(
        "protection.i_trip_a",
        "A",
        span(-1.0, 1e5),
        "over-current trip on |i_s| (peak); -1 = max(2.5 × rated peak, 1.2 × the controller's current limit); 0 = off",
    ),
    s(
        "protection.psi_max_wb",
        "Wb",
        span(-1.0, 100.0),
        "trip on the machine's |ψ_r| (saturation); -1 = 1.5·ψ_r*; 0 = off",
    ),
    s(
        "observer.kind",
        "",
        Kind::Enum(OBSERVER_KINDS),
        "the speed observer: the paper's MRAS, the reduced-order flux observer (Hinkkanen 2010), or the adaptive full-order observer (Kubota 1993) with Kubota's or the stabilised gain; the integrator, compensation and T_r-law settings are the MRAS's",
    ),
    s(
        "observer.ro_gain_alpha",
        "1",
        nonneg(100.0),
        "reduced-order observer gain k = (g_α·α + g_ω·|ω̂_m|)/(α − jω̂_m): g_α",
    ),
    s("observer.ro_gain_speed", "1", nonneg(100.0), "reduced-order observer gain: g_ω"),
    s(
        "observer.ro_speed_bw_hz",
        "Hz",
        pos(1e4),
        "reduced-order observer: bandwidth α_o/2π of its first-order speed estimate",
    ),
    s(
        "observer.fo_pole_ratio",
        "1",
        span(1.0, 10.0),
        "full-order observer, Kubota's gain: its poles κ times the machine's (1 = no correction)",
    ),
    s(
        "observer.fo_gain_speed_rad_s",
        "rad/s (el)",
        span(-1.0, 1e5),
        "full-order observer, stabilised gain k_s = j·sat(ω̂)·R_s/α: the clamp ω_λ of sat; -1 = the slip at the torque-current limit",
    ),
    s(
        "observer.fo_speed_bw_hz",
        "Hz",
        pos(1e4),
        "full-order observer: double pole α_ω/2π of its speed adaptation (K_p = 2α_ω/g₀, K_i = α_ω²/g₀, g₀ = 1/(R_R + L_σα)); lowered where K_p·T_s/L_σ would exceed 1",
    ),
    s(
        "observer.fo_speed_filter_hz",
        "Hz",
        pos(1e4),
        "full-order observer: first-order filter α_f/2π of the speed estimate the drive reads (its model uses the unfiltered one)",
    ),
    s("observer.integrator", "", Kind::Enum(INTEGRATORS), "voltage-model integrator (MRAS)"),
    s("observer.lpf_corner_hz", "Hz", pos(1e4), "corner of the lpf integrator"),
    s(
        "observer.neuron_t1",
        "1",
        Kind::Num { min: 0.0, max: 0.5, min_open: true, integer: false },
        "neuron learning rate t1, eq (28)",
    ),
    s("observer.neuron_corner_hz", "Hz", nonneg(1e4), "neuron corner frequency; > 0 overrides neuron_t1"),
    s("observer.speed_pole_rad_s", "rad/s", pos(1e5), "double pole of the linearised speed-adaptation loop"),
    s("observer.speed_kp", "rad/s per unit", nonneg(1e9), "explicit speed-adaptation K_p (0 = from the pole)"),
    s("observer.speed_ki", "rad/s² per unit", nonneg(1e12), "explicit speed-adaptation K_i (0 = from the pole)"),
    s("observer.normalise", "", Kind::Bool, "normalise e_1 by |ψ̂||ψ|"),
    s(
        "observer.speed_pole_auto",
        "",
        Kind::Bool,
        "with a compensated integrator, the pole from the rule a ≤ 13ω_c/(16n) + 1/(2T̂_r0), at least 2π·speed_bw_hz",
    ),
    s("observer.neuron_comp", "", Kind::Enum(NEURON_COMPS), "gain/phase compensation of the neuron chain at ω̂_f"),
    s("observer.lpf_comp", "", Kind::Enum(LPF_COMPS), "gain/phase compensation of the lpf integrator at ω̂_f"),
    s(
        "observer.comp_fade_w_rad_s",
        "rad/s (el)",
        span(-1.0, 1e5),
        "compensation fades in over |ω̂_f| from ω_0 to 1.5·ω_0; 0 = the integrator's corner ω_c; -1 = the fade rule (1.5·ω_0 where K_p·g = 1)",
    ),
    s("trid.method", "", Kind::Enum(TRID_METHODS), "rotor-time-constant identification"),
    s("trid.paper_kp", "s·Wb", nonneg(1e3), "law (21) proportional gain"),
    s("trid.paper_ki", "Wb", nonneg(1e4), "law (21) integral gain (s·Wb per s)"),
    s("trid.coupled_kp", "1/s", nonneg(1e6), "coupled 1/T̂_r proportional gain (normalised error)"),
    s("trid.coupled_ki", "1/s²", nonneg(1e8), "coupled 1/T̂_r integral gain (normalised error)"),
    s("trid.inj_amp_a", "A", nonneg(100.0), "sinusoid added to i_sM* (paper method); 0 = off"),
    s("trid.inj_freq_hz", "Hz", pos(1e4), "injection frequency"),
    s("trid.literal_amp_wb", "Wb", nonneg(10.0), "sinusoid added to |ψ_r| (paper_literal)"),
    s("trid.freeze_flux_wb", "Wb", nonneg(10.0), "identification frozen below this flux"),
    s("trid.start_s", "s", nonneg(3600.0), "identification starts at this time"),
    s("trid.t_r_min_s", "s", pos(100.0), "lower bound of T̂_r"),
    s("trid.t_r_max_s", "s", pos(100.0), "upper bound of T̂_r"),
    s("trid.corr_tau_s", "s", span(1e-3, 100.0), "correlation law: identification time constant τ_id"),
    s("trid.corr_match", "", Kind::Bool, "correlation law: model through the voltage model's integrator path"),
    s("trid.corr_axis", "", Kind::Enum(CORR_AXES), "correlation law: flux axis (voltage or current model)"),
    s(
        "trid.corr_gate_pct",
        "%",
        pos(100.0),
        "correlation law: held while |ω* − ω̂_m| exceeds this share of rated speed",
    ),
    s("scenario.speed_initial_rad_s", "rad/s (mech)", span(-1e4, 1e4), "speed reference at t = 0"),
    s("scenario.speed_changes", "s, rad/s, s", Kind::Changes { to_min: -1e4, to_max: 1e4 }, "speed reference changes"),
    s("scenario.load_initial_nm", "N·m", span(-1e5, 1e5), "load torque at t = 0"),
    s("scenario.load_changes", "s, N·m, s", Kind::Changes { to_min: -1e5, to_max: 1e5 }, "load torque changes"),
    s("metrics.ss_window_s", "s", pos(3600.0), "steady-state window before each change and the end"),
    s("metrics.startup_s", "s", nonneg(3600.0), "RMS/max errors taken after this time"),
    s(
        "metrics.div_speed_factor",
        "1",
        Kind::Num { min: 1.0, max: 1e3, min_open: true, integer: false },
        "diverged when |ω| > this × rated",
    ),
    s(
        "metrics.div_flux_factor",
        "1",
        Kind::Num { min: 1.0, max: 1e3, min_open: true, integer: false },
        "diverged when |ψ| > this × ψ_r*",
    ),
    s("metrics.div_current_a", "A", pos(1e5), "diverged when |i_s| > this"),
    s(
        "metrics.ripple_pct",
        "%",
        pos(100.0),
        "limit cycle when a window's speed-error (or estimate) peak-to-peak exceeds this share of rated speed",
    ),
    s(
        "metrics.wrong_speed_pct",
        "%",
        pos(100.0),
        "wrong_speed when a window's |mean(ω_m − ω*)| exceeds this share of rated speed (5: the rated slip)",
    ),
    s("metrics.flux_off_pct", "%", pos(100.0), "unsettled when a window's mean |ψ_r| is off ψ_r* by more than this"),
    s(
        "metrics.tr_moving_pct",
        "%",
        pos(100.0),
        "unsettled when T̂_r's mean moves by more than this per window at the end",
    ),
];

pub fn find(path: &str) -> Option<&'static Spec> {
    SPECS.iter().find(|s| s.path == path)
}
