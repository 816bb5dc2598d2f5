//! The configuration of one instance: every parameter of docs/method.md with its unit in its name.
//!
//! Defaults are the seed machine (Table 1, corrected: inductances in H, pole pairs 2) and the project's
//! assumptions for what the paper leaves out (docs/method.md §1). Parameter paths (`machine.r_s_ohm`) are the
//! field paths of this struct; [`crate::params::spec`] lists them with units and ranges.

use serde::{Deserialize, Serialize};

/// Everything one instance needs.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Config {
    pub machine: Machine,
    pub nominal: Nominal,
    pub inverter: Inverter,
    pub sim: Sim,
    pub sensors: Sensors,
    pub controller: Controller,
    pub protection: Protection,
    pub observer: Observer,
    pub trid: TrId,
    pub scenario: Scenario,
    pub metrics: Metrics,
}

/// The plant: the true induction machine and its mechanics (docs/method.md §1).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Machine {
    pub r_s_ohm: f64,
    pub r_r_ohm: f64,
    pub l_s_h: f64,
    pub l_r_h: f64,
    pub l_m_h: f64,
    /// Pole **pairs** (the paper's "4" is the pole count).
    pub pole_pairs: f64,
    pub j_kgm2: f64,
    pub b_nms: f64,
    /// Rated speed, used for divergence bounds and reporting (1400 r/min).
    pub rated_speed_rad_s: f64,
    /// Rated torque (370 W at 1400 r/min).
    pub rated_torque_nm: f64,
    /// Rotor temperature (°C): the plant's R_r is `r_r_ohm` scaled from `nominal.rotor_temp_c` to this
    /// by [`Config::rotor_resistance_ohm`].
    pub rotor_temp_c: f64,
    /// Temperature coefficient of the cage's resistance referred to 20 °C (1/K; aluminium 0.00403,
    /// copper 0.00393).
    pub rotor_alpha_per_k: f64,
    /// Main-flux saturation (docs/method.md §1.1): off = the linear machine of the table; on = its
    /// Γ-equivalent with `L_M(ψ_s) = L_u/(1 + (β·|ψ_s|)^S)`, `L_M(sat_ref_flux_wb) = l_s_h`.
    pub saturation: bool,
    /// The curve's β (1/Wb): 1/β is the stator flux where L_M has fallen to half of L_u.
    pub sat_beta_per_wb: f64,
    /// The curve's exponent S (an integer).
    pub sat_exponent: u32,
    /// The stator flux (Wb) at which the table's inductances hold (its secant L_M equals `l_s_h`).
    pub sat_ref_flux_wb: f64,
}

/// The machine parameters the controller and observer believe (they may differ from the plant's).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Nominal {
    pub r_s_ohm: f64,
    pub l_s_h: f64,
    pub l_r_h: f64,
    pub l_m_h: f64,
    /// The initial (and, with identification off, the fixed) rotor-time-constant estimate T̂_r0.
    pub t_r_hat0_s: f64,
    /// Inertia the speed-loop gains are designed for.
    pub j_kgm2: f64,
    /// The rotor temperature at commissioning (°C): where `machine.r_r_ohm` (and so the default
    /// T̂_r0 = L_r/R_r) holds.
    pub rotor_temp_c: f64,
    /// The drive's own model of main-flux saturation (docs/method.md §1.1, §3.5): off = the table
    /// alone; on = the table plus the machine's magnetising curve (`machine.sat_*`, as a no-load test
    /// at commissioning measures it), from which the correlation T_r law takes the incremental
    /// inductance its injection sees at the drive's flux reference.
    pub saturation: bool,
    /// The drive's curve's β relative to the machine's (`machine.sat_beta_per_wb`): 1 = the no-load
    /// test measured the curve exactly.
    pub sat_beta_scale: f64,
}

/// How the inverter turns the controller's voltage into the machine's (docs/method.md §2.1).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum InverterModel {
    /// The commanded vector is applied exactly (limited to `|u_s| ≤ u_dc/√3`).
    Ideal,
    /// Averaged over a PWM period: each phase loses `(t_d·f_sw·U_dc + v_on)·s(i) + r_on·i`, `s` the
    /// current's sign, linear within the zero-current band.
    Averaged,
}

/// The two-level voltage-source inverter between the controller and the machine.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Inverter {
    pub u_dc_v: f64,
    pub model: InverterModel,
    /// PWM switching frequency (one period per sample at the default T_s).
    pub f_sw_hz: f64,
    /// Dead time t_d of each leg.
    pub dead_time_s: f64,
    /// Device on-state drop: a constant plus a slope (the same for switch and diode).
    pub v_on_v: f64,
    pub r_on_ohm: f64,
    /// Half-width of the zero-current band, where the current ripple crosses zero within a PWM period
    /// and the error goes linearly through zero; negative = automatic, half the worst-case ripple
    /// `U_dc/(8·σL_s·f_sw)`; 0 = the sign itself.
    pub zero_band_a: f64,
    /// The plant's zero-current band per carrier period instead: each phase's half peak-to-peak
    /// current ripple from the three legs' duties of that sample (docs/method.md §2.1); needs
    /// `zero_band_a = -1`.
    pub ripple_band: bool,
    /// Dead-time compensation: the modulator adds the drive's estimate of each phase's error, signed by
    /// the measured current.
    pub comp: bool,
    /// The dead time and on-state drop the drive believes (its compensation and its reconstructed
    /// voltage); negative = the actual values.
    pub comp_dead_time_s: f64,
    pub comp_v_on_v: f64,
    /// The zero-current band of the drive's estimate; negative = the automatic band.
    pub comp_band_a: f64,
    /// Computation delay in samples: 0 = the voltage computed from the currents sampled at k is
    /// applied over [k, k+1]; 1 = over [k+1, k+2], as in a DSP drive (docs/method.md §2.2).
    pub delay_samples: u32,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Sim {
    /// Run length.
    pub t_end_s: f64,
    /// Control and observer sample time T_s.
    pub t_s_s: f64,
    /// RK4 steps of the plant per sample (inputs held over the whole sample).
    pub plant_substeps: u32,
    /// Seed of the noise stream (with the instance id and the step it keys the generator).
    pub seed: u32,
    /// Instance id within a study (keys the noise stream).
    pub instance_id: u32,
}

/// Where the observer's voltage comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum VoltageSource {
    /// Voltage sensors on the inverter's output (with their offsets, gain error and noise).
    Measured,
    /// No voltage sensors: the modulator's reference less the drive's estimate of the inverter's error
    /// (the controller's voltage when its dead-time compensation is on).
    Reconstructed,
}

/// What the observer and controller measure (docs/method.md §2).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Sensors {
    pub voltage: VoltageSource,
    /// DC offset added to the measured u_α (the paper's 0.5 V "DC component").
    pub u_offset_alpha_v: f64,
    pub u_offset_beta_v: f64,
    /// Per-phase offsets, applied before the Clarke transform (a common part cancels).
    pub u_offset_a_v: f64,
    pub u_offset_b_v: f64,
    pub u_offset_c_v: f64,
    /// Relative gain error of the voltage measurement (0.01 = reads 1 % high).
    pub u_gain_error: f64,
    /// Standard deviation of Gaussian noise on each measured voltage component.
    pub u_noise_std_v: f64,
    pub i_offset_alpha_a: f64,
    pub i_offset_beta_a: f64,
    pub i_gain_error: f64,
    pub i_noise_std_a: f64,
    /// Per-phase current sensors: offset (A) and gain (1 = exact), before the Clarke transform (three
    /// sensors: a common part cancels).
    pub i_offset_a_a: f64,
    pub i_offset_b_a: f64,
    pub i_offset_c_a: f64,
    pub i_gain_a: f64,
    pub i_gain_b: f64,
    pub i_gain_c: f64,
}

/// Controller mode (docs/method.md §4).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ControlMode {
    /// Rotor-flux-oriented vector control closed on the estimated speed (the paper's mode).
    Sensorless,
    /// The same controller closed on the true speed, field angle from a current model fed the true
    /// speed; the observer runs alongside and cannot disturb the plant.
    ObserverOnly,
    /// Open-loop V/Hz from the speed reference.
    Vhz,
    /// Replays a prescribed αβ voltage sequence (CSV).
    Replay,
}

/// How a sensorless run starts (ignored in the other controller modes).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Startup {
    /// Closed on ω̂ from t = 0 (the paper).
    None,
    /// Idealised: closed on the plant's speed and oriented on a current model fed that speed (as in
    /// `observer_only`) until the hand-over; the observer runs from t = 0 unchanged.
    Sensored,
    /// I-f start: a current vector of fixed magnitude on an angle ramped in frequency; the observer's
    /// speed integral is held at the ramp's frequency until it is released, then handed over.
    If,
}

/// How a run begins (docs/method.md §4.2; not in the paper).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StartKind {
    /// The scenario from t = 0: reference and load as given, no flux yet (the paper).
    Immediate,
    /// What drives do: premagnetise at standstill (a holding brake keeps the rotor still meanwhile),
    /// ramp the speed reference, hold the observer's speed integral until the stator frequency is in
    /// its valid range; the scenario's times then count from the end of this sequence.
    Premagnetise,
}

/// Which flux gives the controller its field angle.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FieldAngle {
    CurrentModel,
    VoltageModel,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Controller {
    pub mode: ControlMode,
    pub field_angle: FieldAngle,
    /// With a computation delay: the voltage is rotated by 1.5·ω̂_s·T_s, the mean angle the field
    /// turns through before and while it is applied (the standard compensation).
    pub delay_comp: bool,
    /// Rotor-flux reference ψ_r* (assumed: the paper names none).
    pub psi_r_ref_wb: f64,
    /// Current-loop bandwidth; PI gains `K_p = ω_c σL_s`, `K_i = ω_c R_σ` (pole–zero cancellation).
    pub current_bw_hz: f64,
    /// Speed-loop natural frequency; PI gains place a double pole at `−ω_n` on `J ω̇ = k_t i_T`.
    pub speed_bw_hz: f64,
    /// Limit of the torque-producing current reference |i_sT*|.
    pub i_t_max_a: f64,
    /// Torque current is held at zero until the estimated flux reaches this fraction of ψ_r*.
    pub flux_ready_frac: f64,
    /// V/Hz: voltage amplitude per electrical hertz, and the boost at zero frequency.
    pub vhz_v_per_hz: f64,
    pub vhz_boost_v: f64,
    /// Replay: CSV with columns `t_s,u_alpha_v,u_beta_v`; the row in force at a sample is the last
    /// one whose `t_s` is not later than the sample time.
    pub replay_csv: String,
    /// Start-up aid of a sensorless run and its hand-over to the observer.
    pub startup: Startup,
    /// `sensored`: the earliest hand-over time.
    pub handover_t_s: f64,
    /// `sensored`: the hand-over also waits for |ω̂_e| ≥ this (electrical rad/s); negative = automatic:
    /// 1.5·ω_c of the neuron chain with the neuron integrator, 0 with the others.
    pub handover_min_w_e_rad_s: f64,
    /// `if`: the torque-producing current of the I-f vector, and the frequency ramp (electrical).
    pub if_i_t_a: f64,
    pub if_ramp_rad_s2: f64,
    /// `if`: the observer's speed integral is held at the I-f frequency while it is below this.
    pub if_release_w_e_rad_s: f64,
    /// `if`: the hand-over follows the release after this long.
    pub if_handover_delay_s: f64,
    /// How the run begins: the scenario from t = 0, or premagnetisation, brake and ramp first.
    pub start: StartKind,
    /// `premagnetise`: time at rated flux and zero speed; negative = automatic, 4·T̂_r0 (98 % flux).
    pub premag_s: f64,
    /// `premagnetise`: the speed reference's ramp to its initial value (mechanical rad/s²); negative =
    /// automatic, half the rated torque on the nominal inertia, `T_N/(2·J)`.
    pub speed_ramp_rad_s2: f64,
    /// `premagnetise`: a holding brake keeps the rotor at standstill until premagnetisation ends.
    pub brake: bool,
    /// Sensored and I-f starts hand over only once the estimate agrees within this share of the
    /// reference (%), with the same sign, for `handover_agree_s`.
    pub handover_agree_pct: f64,
    /// How long the agreement must last (0 = no check: hand over at the earliest time and threshold).
    pub handover_agree_s: f64,
    /// A start that has not handed over by this time ends the run (`no_handover` or `start_failed`);
    /// negative = automatic, 1 s after the earliest hand-over or the end of the start sequence.
    pub handover_timeout_s: f64,
}

/// The drive's protection: what stops a real drive long before the simulator's divergence bounds
/// (docs/method.md §6). A trip ends the run with outcome `tripped`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Protection {
    /// Over-current trip on |i_s| (A, peak); negative = automatic, 2.5 × the rated peak current
    /// √((ψ_r*/L_m)² + (T_N/k_t)²) but at least 1.2 × the controller's own current limit; 0 = off.
    pub i_trip_a: f64,
    /// Trip on the machine's rotor flux |ψ_r| (Wb), where a real machine saturates and the linear
    /// model stops holding; negative = automatic, 1.5·ψ_r*; 0 = off.
    pub psi_max_wb: f64,
}

/// Compensation of the neuron chain's gain and phase at the estimated synchronous frequency.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NeuronComp {
    /// The paper: no compensation.
    Off,
    /// `C(θ) = (e^{jθ} − a)/(e^{jθ} − 1)` per neuron, `θ = ω̂_f·T_s`, `a = 1 − 2·t1`.
    Exact,
    /// Its continuous-time approximation `C ≈ 1 − j·ω_c/ω̂_f`.
    Continuous,
}

/// Compensation of the LPF integrator's gain and phase (a compensated / programmable low-pass
/// integrator).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LpfComp {
    Off,
    /// `C(θ) = (T_s/g)·(e^{jθ} − d)/(e^{jθ} − 1)` with the discrete LPF's decay d and gain g.
    Exact,
}

/// The speed observer around which the drive runs (docs/method.md §3, §3.6).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ObserverKind {
    /// The seed paper's rotor-flux MRAS: voltage model (with its integrator) against current model.
    Mras,
    /// The reduced-order flux observer with speed adaptation (Verghese & Sanders 1988, Harnefors
    /// 2001, Hinkkanen, Harnefors & Luomi 2010), inverse-Γ model, inherently sensorless gain.
    ReducedOrder,
    /// The adaptive full-order flux observer (Kubota, Matsuse & Nakano 1993) with Kubota's gain:
    /// its poles `observer.fo_pole_ratio` times the machine's.
    FullOrderKubota,
    /// The adaptive full-order flux observer with the gain that keeps its speed adaptation's
    /// steady-state sign at every nonzero stator frequency (docs/method.md §3.7).
    FullOrderStabilised,
}

/// Voltage-model integrator (docs/method.md §3).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum IntegratorKind {
    Pure,
    Lpf,
    Neuron,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Observer {
    /// Which observer estimates the flux and the speed (the rest of the drive is the same).
    pub kind: ObserverKind,
    /// Reduced-order observer: the gain `k = (g_α·α + g_ω·|ω̂_m|)/(α − j·ω̂_m)`, α = 1/T̂_r.
    pub ro_gain_alpha: f64,
    pub ro_gain_speed: f64,
    /// Reduced-order observer: bandwidth α_o of its speed estimate (first-order, Hz).
    pub ro_speed_bw_hz: f64,
    /// Full-order observer, Kubota's gain: κ, its poles κ times the machine's.
    pub fo_pole_ratio: f64,
    /// Full-order observer, stabilised gain: ω_λ, the speed above which the gain stays (rad/s el);
    /// -1 = the slip at the controller's torque-current limit.
    pub fo_gain_speed_rad_s: f64,
    /// Full-order observer: the speed adaptation's double pole α_ω/2π (Hz).
    pub fo_speed_bw_hz: f64,
    /// Full-order observer: the first-order filter α_f/2π of the speed estimate the drive reads (Hz).
    pub fo_speed_filter_hz: f64,
    pub integrator: IntegratorKind,
    /// Corner of the `lpf` integrator `1/(s + ω_c)`.
    pub lpf_corner_hz: f64,
    /// Learning rate t1 of each neuron, eq (28).
    pub neuron_t1: f64,
    /// When > 0, the neurons' corner frequency; overrides `neuron_t1` (`t1 = (1 − e^{−ω_c T_s})/2`).
    pub neuron_corner_hz: f64,
    /// Double-pole location `a` of the linearised speed loop; gives K_p, K_i unless set explicitly.
    pub speed_pole_rad_s: f64,
    /// Explicit speed-adaptation gains (electrical rad/s per unit error); 0 = derive from the pole.
    pub speed_kp: f64,
    pub speed_ki: f64,
    /// Divide e_1 by |ψ̂||ψ| so the gains do not depend on the flux level.
    pub normalise: bool,
    /// With a compensated integrator, place the pole by the compensation-loop rule
    /// `a ≤ 13ω_c/(16n) + 1/(2T̂_r0)` (K_p·g ≤ 1/2 down to 1.5·ω_c; n compensated first-order stages),
    /// but not below the speed loop's natural frequency, instead of `speed_pole_rad_s`.
    pub speed_pole_auto: bool,
    /// Compensation of the neuron chain (neuron integrator only).
    pub neuron_comp: NeuronComp,
    /// Compensation of the LPF integrator (lpf integrator only).
    pub lpf_comp: LpfComp,
    /// The compensation fades in between ω_0 and 1.5·ω_0 of |ω̂_f| (electrical rad/s), where C is
    /// singular at standstill; 0 = the corner ω_c of the compensated integrator (the "corner fade",
    /// the default here and `paper-working`'s before the fade rule); negative = the fade rule
    /// (`speed_mras::fade_rule_w_rad_s`, `paper-working`'s) once the observer closes the loop, the
    /// corner fade while a start-up aid still closes it.
    pub comp_fade_w_rad_s: f64,
}

/// Rotor-time-constant identification variant.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TrIdMethod {
    /// T̂_r held at T̂_r0.
    Off,
    /// The paper's law (21) with the i_sM* injection reading.
    Paper,
    /// The paper's law (21), sinusoid added to the reference flux magnitude |ψ_r| (the literal reading).
    PaperLiteral,
    /// The classical parallel MRAS: speed and 1/T̂_r from the same current-model flux error.
    Coupled,
    /// Not in the paper: eq (8)'s magnitude against the voltage model's at the i_sM* injection,
    /// correlated with eq (8)'s sensitivity (MIT rule, filter-matched).
    Correlation,
}

impl TrIdMethod {
    /// Whether the law's excitation is the sinusoid on i_sM* (`trid.inj_amp_a`).
    pub fn injects(self) -> bool {
        matches!(self, TrIdMethod::Paper | TrIdMethod::Correlation)
    }
}

/// The flux axis of the correlation law.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CorrAxis {
    /// The voltage model's flux axis ψ_v/|ψ_v| (free of the speed MRAS's response to the injection).
    Voltage,
    /// The current model's flux axis ψ̂_i/|ψ̂_i| (carries the injection-frequency phase modulation that
    /// the speed MRAS copies from ψ_v: a bias; kept as a control).
    Current,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrId {
    pub method: TrIdMethod,
    /// Law (21) gains: `T̂_r = T̂_r0 + (K_p + K_i/s)(1/|ψ_r| − 1/|ψ̂_r|)`, ε in 1/Wb.
    pub paper_kp: f64,
    pub paper_ki: f64,
    /// Coupled law gains on the normalised dot product, in 1/s per unit and 1/s² per unit.
    pub coupled_kp: f64,
    pub coupled_ki: f64,
    /// Amplitude and frequency of the sinusoid added to i_sM* (`paper`); 0 A = off.
    pub inj_amp_a: f64,
    pub inj_freq_hz: f64,
    /// Amplitude of the sinusoid added to |ψ_r| (`paper_literal`), at `inj_freq_hz`.
    pub literal_amp_wb: f64,
    /// Identification frozen while either flux magnitude is below this.
    pub freeze_flux_wb: f64,
    /// Identification starts at this time (start-up excluded).
    pub start_s: f64,
    pub t_r_min_s: f64,
    pub t_r_max_s: f64,
    /// Correlation law: time constant τ_id of `dT̂_r/dt ≈ (T̂_r/τ_id)(1 − T̂_r/T_r)` (s).
    pub corr_tau_s: f64,
    /// Correlation law: pass the model through the voltage model's integrator path (off = a control).
    pub corr_match: bool,
    /// Correlation law: the flux axis.
    pub corr_axis: CorrAxis,
    /// Correlation law: held while |ω* − ω̂_m| exceeds this share of the rated speed (%).
    pub corr_gate_pct: f64,
}

/// One change of a piecewise profile: from `at_s` (written `t_s` in files) the value ramps linearly
/// to `to` over `ramp_s` (a step when `ramp_s = 0`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Change {
    #[serde(rename = "t_s")]
    pub at_s: f64,
    pub to: f64,
    #[serde(default)]
    pub ramp_s: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Scenario {
    /// Mechanical speed reference at t = 0 and its changes.
    pub speed_initial_rad_s: f64,
    pub speed_changes: Vec<Change>,
    /// Load torque at t = 0 and its changes.
    pub load_initial_nm: f64,
    pub load_changes: Vec<Change>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Metrics {
    /// Length of each steady-state window: the last `ss_window_s` before each change and before the end.
    pub ss_window_s: f64,
    /// RMS and max errors are taken after this time (start-up excluded).
    pub startup_s: f64,
    /// Divergence bounds: |ω| > factor × rated speed, |ψ| > factor × ψ_r*, |i_s| > bound.
    pub div_speed_factor: f64,
    pub div_flux_factor: f64,
    pub div_current_a: f64,
    /// A window is a limit cycle when the speed error's (or the estimate's) peak-to-peak exceeds this
    /// share of the rated speed (%).
    pub ripple_pct: f64,
    /// A window is at a wrong speed when |mean(ω_m − ω*)| exceeds this share of the rated speed (%):
    /// 5 %, the rated slip of the seed machine at ψ_r* (R_r·T_N/(1.5·p²·ψ_r*²) = 7.4 rad/s), what an
    /// open-loop V/Hz drive loses at rated load.
    pub wrong_speed_pct: f64,
    /// A window is unsettled when the machine's mean |ψ_r| is off ψ_r* by more than this share (%).
    pub flux_off_pct: f64,
    /// The last window is unsettled when T̂_r's mean moves by more than this share per window (%).
    pub tr_moving_pct: f64,
}

impl Default for Machine {
    fn default() -> Self {
        Self {
            r_s_ohm: 4.37,
            r_r_ohm: 3.56,
            l_s_h: 0.319,
            l_r_h: 0.319,
            l_m_h: 0.297,
            pole_pairs: 2.0,
            j_kgm2: 0.005,
            b_nms: 0.001,
            rated_speed_rad_s: 1400.0 * std::f64::consts::PI / 30.0,
            rated_torque_nm: 370.0 / (1400.0 * std::f64::consts::PI / 30.0),
            rotor_temp_c: 20.0,
            rotor_alpha_per_k: 0.00403,
            saturation: false,
            // the shape of a published 2.2-kW fit (S = 7, β·ψ_sN = 0.873 at its rated stator flux ψ_sN),
            // scaled to this machine's rated stator flux ψ_r*·L_s/L_m = 0.483 Wb (docs/method.md §1.1)
            sat_beta_per_wb: 1.81,
            sat_exponent: 7,
            sat_ref_flux_wb: 0.483,
        }
    }
}

impl Default for Nominal {
    fn default() -> Self {
        let m = Machine::default();
        Self {
            r_s_ohm: m.r_s_ohm,
            l_s_h: m.l_s_h,
            l_r_h: m.l_r_h,
            l_m_h: m.l_m_h,
            t_r_hat0_s: m.l_r_h / m.r_r_ohm,
            j_kgm2: m.j_kgm2,
            rotor_temp_c: m.rotor_temp_c,
            saturation: false,
            sat_beta_scale: 1.0,
        }
    }
}

impl Default for Inverter {
    fn default() -> Self {
        Self {
            u_dc_v: 311.0,
            model: InverterModel::Ideal,
            f_sw_hz: 10e3,
            dead_time_s: 2e-6,
            v_on_v: 1.0,
            r_on_ohm: 0.1,
            zero_band_a: -1.0,
            ripple_band: false,
            comp: false,
            comp_dead_time_s: -1.0,
            comp_v_on_v: -1.0,
            comp_band_a: -1.0,
            delay_samples: 0,
        }
    }
}

impl Default for Sim {
    fn default() -> Self {
        Self { t_end_s: 3.0, t_s_s: 100e-6, plant_substeps: 1, seed: 1, instance_id: 0 }
    }
}

impl Default for Sensors {
    fn default() -> Self {
        Self {
            voltage: VoltageSource::Measured,
            u_offset_alpha_v: 0.0,
            u_offset_beta_v: 0.0,
            u_offset_a_v: 0.0,
            u_offset_b_v: 0.0,
            u_offset_c_v: 0.0,
            u_gain_error: 0.0,
            u_noise_std_v: 0.0,
            i_offset_alpha_a: 0.0,
            i_offset_beta_a: 0.0,
            i_gain_error: 0.0,
            i_noise_std_a: 0.0,
            i_offset_a_a: 0.0,
            i_offset_b_a: 0.0,
            i_offset_c_a: 0.0,
            i_gain_a: 1.0,
            i_gain_b: 1.0,
            i_gain_c: 1.0,
        }
    }
}

impl Default for Controller {
    fn default() -> Self {
        Self {
            mode: ControlMode::Sensorless,
            field_angle: FieldAngle::CurrentModel,
            delay_comp: true,
            psi_r_ref_wb: 0.45,
            current_bw_hz: 200.0,
            speed_bw_hz: 5.0,
            i_t_max_a: 6.0,
            flux_ready_frac: 0.0,
            vhz_v_per_hz: 172.0 * (2.0f64 / 3.0).sqrt() / 50.0,
            vhz_boost_v: 5.0,
            replay_csv: String::new(),
            startup: Startup::None,
            handover_t_s: 0.3,
            handover_min_w_e_rad_s: -1.0,
            if_i_t_a: 2.0,
            if_ramp_rad_s2: 800.0,
            if_release_w_e_rad_s: 120.0,
            if_handover_delay_s: 0.1,
            start: StartKind::Immediate,
            premag_s: -1.0,
            speed_ramp_rad_s2: -1.0,
            brake: true,
            handover_agree_pct: 5.0,
            handover_agree_s: 0.05,
            handover_timeout_s: -1.0,
        }
    }
}

impl Default for Protection {
    fn default() -> Self {
        Self { i_trip_a: -1.0, psi_max_wb: -1.0 }
    }
}

impl Default for Observer {
    fn default() -> Self {
        Self {
            kind: ObserverKind::Mras,
            ro_gain_alpha: 0.5,
            ro_gain_speed: 0.2,
            ro_speed_bw_hz: 40.0,
            fo_pole_ratio: 1.5,
            fo_gain_speed_rad_s: -1.0,
            fo_speed_bw_hz: 10.0,
            fo_speed_filter_hz: 40.0,
            integrator: IntegratorKind::Neuron,
            lpf_corner_hz: 5.0,
            neuron_t1: 0.004,
            neuron_corner_hz: 0.0,
            speed_pole_rad_s: 200.0,
            speed_kp: 0.0,
            speed_ki: 0.0,
            normalise: true,
            speed_pole_auto: false,
            neuron_comp: NeuronComp::Off,
            lpf_comp: LpfComp::Off,
            comp_fade_w_rad_s: 0.0,
        }
    }
}

impl Default for TrId {
    fn default() -> Self {
        Self {
            method: TrIdMethod::Off,
            paper_kp: 0.01,
            paper_ki: 0.5,
            coupled_kp: 0.0,
            coupled_ki: 20.0,
            inj_amp_a: 0.0,
            inj_freq_hz: 20.0,
            literal_amp_wb: 0.0,
            freeze_flux_wb: 0.1,
            start_s: 0.5,
            t_r_min_s: 0.02,
            t_r_max_s: 0.5,
            corr_tau_s: 0.2,
            corr_match: true,
            corr_axis: CorrAxis::Voltage,
            corr_gate_pct: 1.0,
        }
    }
}

impl Default for Scenario {
    fn default() -> Self {
        Self {
            speed_initial_rad_s: 80.0,
            speed_changes: vec![Change { at_s: 1.0, to: 100.0, ramp_s: 0.0 }],
            load_initial_nm: 0.0,
            load_changes: vec![Change { at_s: 2.0, to: Machine::default().rated_torque_nm, ramp_s: 0.0 }],
        }
    }
}

impl Default for Metrics {
    fn default() -> Self {
        Self {
            ss_window_s: 0.3,
            startup_s: 0.5,
            div_speed_factor: 3.0,
            div_flux_factor: 3.0,
            div_current_a: 50.0,
            ripple_pct: 1.0,
            wrong_speed_pct: 5.0,
            flux_off_pct: 20.0,
            tr_moving_pct: 5.0,
        }
    }
}

impl Config {
    /// The plant's rotor resistance: `machine.r_r_ohm` (at `nominal.rotor_temp_c`) at the rotor's
    /// temperature, `R_r(θ) = R_r(θ_0)·(1 + α·(θ − 20))/(1 + α·(θ_0 − 20))`, α referred to 20 °C.
    pub fn rotor_resistance_ohm(&self) -> f64 {
        self.machine.r_r_ohm * self.rotor_temp_factor()
    }
    /// `R_r(θ)/R_r(θ_0)`: exactly 1 when the rotor is at its commissioning temperature.
    fn rotor_temp_factor(&self) -> f64 {
        let m = &self.machine;
        let at = |theta: f64| 1.0 + m.rotor_alpha_per_k * (theta - 20.0);
        at(m.rotor_temp_c) / at(self.nominal.rotor_temp_c)
    }
    /// The plant's rotor time constant `T_r = L_r/R_r` (at the rotor's temperature).
    pub fn t_r_actual_s(&self) -> f64 {
        self.machine.l_r_h / self.rotor_resistance_ohm()
    }
    /// `machine.r_r_ohm` such that the plant's T_r is `t_r` at the rotor's temperature.
    pub fn set_t_r_actual_s(&mut self, t_r: f64) {
        self.machine.r_r_ohm = self.machine.l_r_h / (t_r * self.rotor_temp_factor());
    }
    /// The per-phase voltage error at full current, `t_d·f_sw·U_dc + v_on` (V).
    pub fn inverter_error_v(&self) -> f64 {
        let i = &self.inverter;
        i.dead_time_s * i.f_sw_hz * i.u_dc_v + i.v_on_v
    }
    /// The half-width of the inverter's zero-current band (A): `zero_band_a`, or automatically half the
    /// worst-case PWM ripple `U_dc/(8·σL_s·f_sw)` of the plant.
    pub fn inverter_band_a(&self, band: f64) -> f64 {
        let i = &self.inverter;
        if band >= 0.0 { band } else { i.u_dc_v / (8.0 * self.machine.sigma() * self.machine.l_s_h * i.f_sw_hz) }
    }
}

impl Machine {
    /// Leakage coefficient `σ = 1 − L_m²/(L_s L_r)`.
    pub fn sigma(&self) -> f64 {
        1.0 - self.l_m_h * self.l_m_h / (self.l_s_h * self.l_r_h)
    }
}

impl Machine {
    /// The Γ model's unsaturated magnetising inductance `L_u = L_s·(1 + (β·ψ_ref)^S)` (H).
    pub fn unsaturated_inductance_h(&self) -> f64 {
        self.l_s_h * (1.0 + (self.sat_beta_per_wb * self.sat_ref_flux_wb).powi(self.sat_exponent as i32))
    }
    /// The saturated magnetising inductance `L_M(ψ_s) = L_u/(1 + (β·ψ_s)^S)` (H) at stator flux `psi_s_wb`.
    pub fn magnetising_inductance_h(&self, psi_s_wb: f64) -> f64 {
        self.unsaturated_inductance_h() / (1.0 + (self.sat_beta_per_wb * psi_s_wb).powi(self.sat_exponent as i32))
    }
    /// The curve's incremental inductance `L_inc = dψ_s/di_m = L_u/(1 + (S + 1)·(β·ψ_s)^S)` (H), from
    /// `i_m(ψ_s) = ψ_s·(1 + (β·ψ_s)^S)/L_u`.
    pub fn incremental_inductance_h(&self, psi_s_wb: f64) -> f64 {
        let x = (self.sat_beta_per_wb * psi_s_wb).powi(self.sat_exponent as i32);
        self.unsaturated_inductance_h() / (1.0 + (self.sat_exponent as f64 + 1.0) * x)
    }
    /// The Γ model's leakage `L_σ = γ²·L_r − L_s`, `γ = L_s/L_m` (H).
    pub fn gamma_leakage_h(&self) -> f64 {
        let gamma = self.l_s_h / self.l_m_h;
        gamma * gamma * self.l_r_h - self.l_s_h
    }
}

impl Nominal {
    pub fn sigma(&self) -> f64 {
        1.0 - self.l_m_h * self.l_m_h / (self.l_s_h * self.l_r_h)
    }
}

impl Sim {
    /// Number of samples in the run (the integer step counter's end; time is never accumulated).
    pub fn n_steps(&self) -> u64 {
        (self.t_end_s / self.t_s_s).round() as u64
    }
}
