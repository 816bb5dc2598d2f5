//! The host side of the shader's shared structs and constants, declared **once**. `Params` and
//! `State` are made of the components' own twins (`model::twin`: each declared next to its model
//! code, e.g. `model::tr_correlation::CorrParams`), plus the instance's own fields; each struct is a
//! `#[repr(C)]` Pod of 4-byte scalars (so WGSL's storage layout equals Rust's; a naga test compares
//! every offset of every struct in [`STRUCTS`]) *and* the source of its WGSL declaration, and
//! `State`'s declaration gives the shader's working state `Live` (αβ pairs as `vec2<f32>`) and
//! `load_state`/`store_state`. The codes of the discrete choices and the shared limits become the
//! shader's constants. [`wgsl_prelude`] is that generated WGSL, put before `shaders/*.wgsl`
//! (`engine::gpu::shader`), which declare none of it. Built from (and read back into) the f32
//! model, so the derived constants exist once.

use crate::model::Instance;
use crate::model::classify::Stop;
use crate::model::compensation::CompKind;
use crate::model::profile::Profile;
use crate::params::validate::{MAX_CHANGES, MAX_WINDOWS};
use crate::params::{ControlMode, FieldAngle, IntegratorKind, Startup, TrIdMethod};
use crate::model::Vec2;
use crate::model::machine::PlantSaved;
use crate::model::tr_correlation::{CorrParams, CorrState};
use crate::model::twin::{StructInfo, Twin, WgslType, gpu_struct};
use bytemuck::Zeroable;

/// Declares the numeric code of each discrete choice once: the Rust function that encodes it (an
/// exhaustive `match`: a new variant without a code does not compile) and the WGSL constant the
/// shader compares against ([`CODES`]).
macro_rules! codes {
    ($($(#[$m:meta])* fn $fname:ident($ty:ident) { $($v:ident => $c:ident = $code:expr,)* })*) => {
        $($(#[$m])* pub fn $fname(v: $ty) -> u32 {
            match v { $($ty::$v => $code,)* }
        })*
        /// (WGSL constant, code) of every discrete choice.
        pub const CODES: &[(&str, u32)] = &[$($((stringify!($c), $code),)*)*];
    };
}

codes! {
    /// `observer.integrator`
    fn integrator_code(IntegratorKind) {
        Pure => INTEGRATOR_PURE = 0,
        Lpf => INTEGRATOR_LPF = 1,
        Neuron => INTEGRATOR_NEURON = 2,
    }
    /// `trid.method`
    fn trid_code(TrIdMethod) {
        Off => TRID_OFF = 0,
        Paper => TRID_PAPER = 1,
        PaperLiteral => TRID_PAPER_LITERAL = 2,
        Coupled => TRID_COUPLED = 3,
        Correlation => TRID_CORRELATION = 4,
    }
    /// `controller.startup`
    fn startup_code(Startup) {
        None => STARTUP_NONE = 0,
        Sensored => STARTUP_SENSORED = 1,
        If => STARTUP_IF = 2,
    }
    /// `controller.mode`
    fn mode_code(ControlMode) {
        Sensorless => MODE_SENSORLESS = 0,
        ObserverOnly => MODE_OBSERVER_ONLY = 1,
        Vhz => MODE_VHZ = 2,
        Replay => MODE_REPLAY = 3,
    }
    /// `controller.field_angle`
    fn field_angle_code(FieldAngle) {
        CurrentModel => FIELD_CURRENT_MODEL = 0,
        VoltageModel => FIELD_VOLTAGE_MODEL = 1,
    }
    /// The compensation of the integrator (the model's own discriminants)
    fn comp_code(CompKind) {
        Off => COMP_OFF = CompKind::Off as u32,
        Exact => COMP_EXACT = CompKind::Exact as u32,
        Continuous => COMP_CONTINUOUS = CompKind::Continuous as u32,
    }
    /// Why an instance stopped (the model's own discriminants)
    fn stop_code(Stop) {
        None => STOP_NONE = Stop::None as u32,
        NonFinite => STOP_NON_FINITE = Stop::NonFinite as u32,
        Speed => STOP_SPEED = Stop::Speed as u32,
        Flux => STOP_FLUX = Stop::Flux as u32,
        Current => STOP_CURRENT = Stop::Current as u32,
        OverCurrent => STOP_OVER_CURRENT = Stop::OverCurrent as u32,
        OverFlux => STOP_OVER_FLUX = Stop::OverFlux as u32,
        NoHandover => STOP_NO_HANDOVER = Stop::NoHandover as u32,
        StartFailed => STOP_START_FAILED = Stop::StartFailed as u32,
    }
}

pub const NO_TRACE: u32 = u32::MAX;

/// The trace buffer's columns, declared once: (`TraceRow` field, the WGSL expression the generated
/// `write_trace_row` stores, over its arguments). The shader's column order, [`TRACE_COLS`] and the
/// host's reader ([`trace_row`]) follow from it; `TraceRow`'s own `time_s` and `t_r_s` come from the host.
pub const TRACE: &[(&str, &str)] = &[
    ("w_ref_rad_s", "w_ref"),
    ("w_m_rad_s", "x.w_m"),
    ("w_m_hat_rad_s", "w_m_hat"),
    ("t_load_nm", "t_load"),
    ("t_e_nm", "torque(x)"),
    ("t_r_hat_s", "S.t_r_hat_s"),
    ("psi_r_mag_wb", "length(x.psi_r)"),
    ("psi_v_mag_wb", "length(psi_v)"),
    ("psi_i_mag_wb", "length(psi_i)"),
    ("psi_r_alpha_wb", "x.psi_r.x"),
    ("psi_r_beta_wb", "x.psi_r.y"),
    ("psi_v_alpha_wb", "psi_v.x"),
    ("psi_v_beta_wb", "psi_v.y"),
    ("psi_i_alpha_wb", "psi_i.x"),
    ("psi_i_beta_wb", "psi_i.y"),
    ("psi_s_alpha_wb", "psi_s.x"),
    ("psi_s_beta_wb", "psi_s.y"),
    ("psi_s_vm_alpha_wb", "L.psi_s.x"),
    ("psi_s_vm_beta_wb", "L.psi_s.y"),
    ("i_alpha_a", "x.i_s.x"),
    ("i_beta_a", "x.i_s.y"),
    ("i_m_ref_a", "L.i_m_ref"),
    ("i_t_ref_a", "L.i_t_ref"),
    ("u_alpha_v", "u.x"),
    ("u_beta_v", "u.y"),
];
/// Columns of one trace row in the shader's trace buffer.
pub const TRACE_COLS: usize = TRACE.len();

/// The arguments of the generated `write_trace_row` (what [`TRACE`]'s expressions may use, besides
/// the private `S`, `L` and the shader's functions).
const TRACE_ARGS: &str = "base: u32, x: PlantState, w_ref: f32, w_m_hat: f32, t_load: f32, psi_v: vec2<f32>, psi_i: vec2<f32>, psi_s: vec2<f32>, u: vec2<f32>";

/// One trace row read from the shader's columns `c` ([`TRACE`] order), at time `time_s` (scenario time
/// from `t0_s`) with the plant's rotor time constant `t_r_s`.
pub fn trace_row(c: &[f32], time_s: f64, t0_s: f64, t_r_s: f64) -> crate::model::TraceRow {
    let col = |name: &str| c[TRACE.iter().position(|t| t.0 == name).expect("a TRACE column")] as f64;
    crate::model::TraceRow {
        time_s,
        t_scenario_s: time_s - t0_s,
        w_ref_rad_s: col("w_ref_rad_s"),
        w_m_rad_s: col("w_m_rad_s"),
        w_m_hat_rad_s: col("w_m_hat_rad_s"),
        t_load_nm: col("t_load_nm"),
        t_e_nm: col("t_e_nm"),
        t_r_s,
        t_r_hat_s: col("t_r_hat_s"),
        psi_r_mag_wb: col("psi_r_mag_wb"),
        psi_v_mag_wb: col("psi_v_mag_wb"),
        psi_i_mag_wb: col("psi_i_mag_wb"),
        psi_r_alpha_wb: col("psi_r_alpha_wb"),
        psi_r_beta_wb: col("psi_r_beta_wb"),
        psi_v_alpha_wb: col("psi_v_alpha_wb"),
        psi_v_beta_wb: col("psi_v_beta_wb"),
        psi_i_alpha_wb: col("psi_i_alpha_wb"),
        psi_i_beta_wb: col("psi_i_beta_wb"),
        psi_s_alpha_wb: col("psi_s_alpha_wb"),
        psi_s_beta_wb: col("psi_s_beta_wb"),
        psi_s_vm_alpha_wb: col("psi_s_vm_alpha_wb"),
        psi_s_vm_beta_wb: col("psi_s_vm_beta_wb"),
        i_alpha_a: col("i_alpha_a"),
        i_beta_a: col("i_beta_a"),
        i_m_ref_a: col("i_m_ref_a"),
        i_t_ref_a: col("i_t_ref_a"),
        u_alpha_v: col("u_alpha_v"),
        u_beta_v: col("u_beta_v"),
    }
}

/// The override value that makes the shader read a choice per instance from its Params (a kernel
/// variant's field, `variant::Variant`, that is not specialised).
pub const DYNAMIC: u32 = u32::MAX;

/// The shader's other integer constants: limits, sentinels and noise streams, from their Rust homes.
pub fn u32_constants() -> Vec<(&'static str, u32)> {
    vec![
        ("MAX_WINDOWS", MAX_WINDOWS as u32),
        ("MAX_CHANGES", MAX_CHANGES as u32),
        ("NO_TRACE", NO_TRACE),
        ("TRACE_COLS", TRACE_COLS as u32),
        ("DYNAMIC", DYNAMIC),
        ("NEVER", crate::model::startup::NEVER),
        ("STREAM_VOLTAGE", crate::model::sensors::STREAM_VOLTAGE),
        ("STREAM_CURRENT", crate::model::sensors::STREAM_CURRENT),
    ]
}

/// The shader's real constants, from the model (and the mathematical ones).
pub fn f32_constants() -> Vec<(&'static str, f64)> {
    vec![
        ("PI", std::f64::consts::PI),
        ("SQRT_2", std::f64::consts::SQRT_2),
        ("FRAC_1_SQRT_2", std::f64::consts::FRAC_1_SQRT_2),
        ("LN_2", std::f64::consts::LN_2),
        ("NORM_FLOOR_WB2", crate::model::speed_mras::NORM_FLOOR_WB2),
        ("NORM_FLOOR", crate::model::tr_correlation::NORM_FLOOR),
        ("GATE_POWER_RATIO", crate::model::tr_correlation::GATE_POWER_RATIO),
        ("OFF_BOUND", crate::model::metrics::OFF_BOUND),
    ]
}

/// The generated WGSL: the shared structs, every constant, `write_trace_row`, and
/// `load_state`/`store_state`.
pub fn wgsl_prelude() -> String {
    let mut s = String::from("// Generated from src/engine/gpu/layout.rs (do not edit; `engine::gpu::shader`).\n\n");
    for (name, v) in CODES.iter().copied().chain(u32_constants()) {
        s += &format!("const {name}: u32 = {v}u;\n");
    }
    for (name, v) in f32_constants() {
        s += &format!("const {name}: f32 = {:e};\n", v as f32);
    }
    s += "\n";
    for st in STRUCTS {
        s += &(st.decl)();
        s += "\n";
        if let Some(live) = st.live_decl {
            s += &live();
            s += "\n";
        }
    }
    s += &format!("fn write_trace_row({TRACE_ARGS}) {{\n");
    for (n, (_, expr)) in TRACE.iter().enumerate() {
        s += &format!("    trace[base + {n}u] = {expr};\n");
    }
    s += "}\n\n";
    s += "fn load_state(i: u32) {\n    let s = states[i];\n";
    s += &GpuState::wgsl_copy("S", "s", true);
    s += "}\n\nfn store_state(i: u32) {\n    var s: State;\n";
    s += &GpuState::wgsl_copy("s", "S", false);
    s + "    states[i] = s;\n}\n"
}

/// Every shared struct (the prelude declares each, the layout test checks each against naga's).
pub const STRUCTS: &[StructInfo] = &[
    GpuProfile::INFO,
    GpuParams::INFO,
    GpuState::INFO,
    GpuReplayRow::INFO,
    GpuDispatch::INFO,
    PlantSaved::INFO,
    CorrParams::INFO,
    CorrState::INFO,
];

gpu_struct! {
    /// Twin of WGSL `Profile`.
    pub struct GpuProfile as "Profile" {
    pub initial: f32,
    pub count: u32,
    pub start_step: [u32; MAX_CHANGES],
    pub ramp_steps: [u32; MAX_CHANGES],
    pub from_value: [f32; MAX_CHANGES],
    pub to_value: [f32; MAX_CHANGES],}
}

gpu_struct! {
    /// Twin of WGSL `Params`: per-instance constants.
    pub struct GpuParams as "Params" {
    pub r_s_ohm: f32,
    pub l_m_h: f32,
    pub l_m_over_l_r: f32,
    pub sigma_l_s_h: f32,
    pub pole_pairs: f32,
    pub b_nms: f32,
    pub inv_t_r: f32,
    pub l_m_over_t_r: f32,
    pub inv_sigma_l_s: f32,
    pub inv_j: f32,
    pub torque_gain: f32,
    pub h_plant: f32,
    pub substeps: u32,
    pub n_steps: u32,
    pub t_s: f32,
    pub u_gain: f32,
    pub u_offset_alpha_v: f32,
    pub u_offset_beta_v: f32,
    pub u_noise_std_v: f32,
    pub i_gain: f32,
    pub i_offset_alpha_a: f32,
    pub i_offset_beta_a: f32,
    pub i_noise_std_a: f32,
    pub seed: u32,
    pub instance_id: u32,
    pub vm_r_s_ohm: f32,
    pub vm_sigma_l_s_h: f32,
    pub vm_l_r_over_l_m: f32,
    pub integrator_kind: u32,
    pub lpf_decay: f32,
    pub lpf_gain: f32,
    pub neuron_rate: f32,
    pub comp_kind: u32,
    pub comp_squared: u32,
    pub comp_re: f32,
    pub comp_im: f32,
    pub comp_w_c: f32,
    pub comp_w_fade: f32,
    pub comp_inv_fade_width: f32,
    pub comp_half_t_s: f32,
    pub comp_h_floor: f32,
    pub comp_l_m_h: f32,
    pub comp_psi_floor2: f32,
    pub cm_l_m_h: f32,
    pub mras_kp: f32,
    pub mras_ki: f32,
    pub mras_normalise: u32,
    pub tr_method: u32,
    pub tr_kp: f32,
    pub tr_ki: f32,
    pub tr_l_m_h: f32,
    pub tr_t_r_hat0_s: f32,
    pub tr_t_r_min_s: f32,
    pub tr_t_r_max_s: f32,
    pub tr_freeze_flux_wb: f32,
    pub tr_start_step: u32,
    pub tr_literal_amp_wb: f32,
    pub corr: CorrParams,
    pub inj_phase_inc: u32,
    pub mode: u32,
    pub field_angle: u32,
    pub speed_kp: f32,
    pub speed_ki: f32,
    pub speed_limit: f32,
    pub current_kp: f32,
    pub current_ki: f32,
    pub i_m_ref_a: f32,
    pub inj_amp_a: f32,
    pub psi_ref_wb: f32,
    pub flux_ready_wb: f32,
    pub ctl_sigma_l_s_h: f32,
    pub ctl_l_m_h: f32,
    pub ctl_l_m_over_l_r: f32,
    pub ctl_pole_pairs: f32,
    pub u_max_v: f32,
    pub vhz_v_per_hz: f32,
    pub vhz_boost_v: f32,
    pub startup: u32,
    pub handover_step_min: u32,
    pub handover_min_w_e: f32,
    pub if_i_t_a: f32,
    pub if_ramp_per_step: f32,
    pub if_release_w_e: f32,
    pub if_delay_steps: u32,
    pub hold_start: u32,
    pub valid_w_e: f32,
    pub agree_frac: f32,
    pub agree_floor_rad_s: f32,
    pub agree_steps: f32,
    pub timeout_step: u32,
    pub start_active: u32,
    pub brake: u32,
    pub t0_step: u32,
    pub premag_step: u32,
    pub ramp_per_step: f32,
    pub speed_ref: GpuProfile,
    pub load: GpuProfile,
    pub n_windows: u32,
    pub win_start: [u32; MAX_WINDOWS],
    pub win_end: [u32; MAX_WINDOWS],
    pub startup_step: u32,
    pub bound_speed: f32,
    pub bound_flux: f32,
    pub bound_current: f32,
    pub inv_bound_speed: f32,
    pub inv_bound_flux: f32,
    pub inv_bound_current: f32,
    pub i_trip: f32,
    pub psi_max: f32,
    pub hp_rate: f32,
    pub hysteresis: f32,
    pub trace_slot: u32,}
}

gpu_struct! {
    /// Twin of WGSL `State`: per-instance state between dispatches.
    pub struct GpuState as "State" live "Live" {
    pub k: u32,
    pub done: u32,
    pub diverged: u32,
    pub diverged_step: u32,
    pub x: PlantSaved,
    pub integ_x: Vec2<f32>,
    pub n1_y: Vec2<f32>,
    pub n2_y: Vec2<f32>,
    pub cm_psi: Vec2<f32>,
    pub cm_ctl_psi: Vec2<f32>,
    pub mras_integral: f32,
    pub w_e_hat: f32,
    pub tr_integral: f32,
    pub t_r_hat_s: f32,
    pub psi_mag_hat_wb: f32,
    pub corr: CorrState,
    pub speed_integral: f32,
    pub m_integral: f32,
    pub t_integral: f32,
    pub vhz_angle: f32,
    pub u_meas_prev: Vec2<f32>,
    pub i_meas_prev: Vec2<f32>,
    pub replay_idx: u32,
    pub n_after: u32,
    pub speed_err_sq: f32,
    pub est_err_sq: f32,
    pub flux_err_sq: f32,
    pub speed_err_max: f32,
    pub est_err_max: f32,
    pub peak_ratio: f32,
    pub win_open: u32,
    pub open_start: u32,
    pub open_end: u32,
    pub open_speed_err: f32,
    pub open_est_err: f32,
    pub open_ref_abs: f32,
    pub open_flux_err: f32,
    pub open_n: u32,
    pub win_speed_err: [f32; MAX_WINDOWS],
    pub win_est_err: [f32; MAX_WINDOWS],
    pub win_ref_abs: [f32; MAX_WINDOWS],
    pub win_flux_err: [f32; MAX_WINDOWS],
    pub win_n: [u32; MAX_WINDOWS],
    pub win_err_sum: [f32; MAX_WINDOWS],
    pub win_r_min: [f32; MAX_WINDOWS],
    pub win_r_max: [f32; MAX_WINDOWS],
    pub last_est_max_early: f32,
    pub last_est_max_late: f32,
    pub last_w_sum: f32,
    pub last_ref_sum: f32,
    pub last_cross_n: f32,
    pub last_cross_first: f32,
    pub last_cross_last: f32,
    pub open_mid: u32,
    pub open_err_sum: f32,
    pub open_r_min: f32,
    pub open_r_max: f32,
    pub open_est_max_early: f32,
    pub open_est_max_late: f32,
    pub open_w_sum: f32,
    pub open_ref_sum: f32,
    pub open_cross_n: f32,
    pub open_cross_first: f32,
    pub open_cross_last: f32,
    pub hp_lp: f32,
    pub schmitt: f32,
    pub tr_active_n: f32,
    pub handover_step: u32,
    pub release_step: u32,
    pub check_step: u32,
    pub agree_n: f32,
    pub ramp_w: f32,
    pub if_w_e: f32,
    pub if_angle: f32,}
}

gpu_struct! {
    /// Twin of WGSL `ReplayRow`.
    pub struct GpuReplayRow as "ReplayRow" {
    pub k0: u32,
    pub u_alpha_v: f32,
    pub u_beta_v: f32,
    pub pad: u32,}
}

gpu_struct! {
    /// Twin of WGSL `Dispatch` (uniform: 32 bytes).
    pub struct GpuDispatch as "Dispatch" {
    pub n_instances: u32,
    pub chunk_steps: u32,
    pub trace_every: u32,
    pub trace_rows: u32,
    pub replay_len: u32,
    pub pad0: u32,
    pub pad1: u32,
    pub pad2: u32,}
}

fn profile(p: &Profile<f32>) -> GpuProfile {
    GpuProfile {
        initial: p.initial,
        count: p.count as u32,
        start_step: p.start_step,
        ramp_steps: p.ramp_steps,
        from_value: p.from_value,
        to_value: p.to_value,
    }
}

impl GpuParams {
    /// The constants of an f32 instance, as the shader reads them.
    pub fn from_instance(m: &Instance<f32>, trace_slot: u32) -> Self {
        let (p, s, vm, it, tr, c, me) = (&m.plant, &m.sensors, &m.vm, &m.vm.integrator, &m.trid, &m.ctl, &m.metrics);
        let (cp, st) = (&m.vm.comp, &m.startup);
        Self {
            r_s_ohm: p.r_s_ohm,
            l_m_h: p.l_m_h,
            l_m_over_l_r: p.l_m_over_l_r,
            sigma_l_s_h: p.sigma_l_s_h,
            pole_pairs: p.pole_pairs,
            b_nms: p.b_nms,
            inv_t_r: p.inv_t_r,
            l_m_over_t_r: p.l_m_over_t_r,
            inv_sigma_l_s: p.inv_sigma_l_s,
            inv_j: p.inv_j,
            torque_gain: p.torque_gain,
            h_plant: m.h_plant,
            substeps: m.substeps,
            n_steps: m.n_steps,
            t_s: m.t_s,
            u_gain: s.u_gain,
            u_offset_alpha_v: s.u_offset_v.a,
            u_offset_beta_v: s.u_offset_v.b,
            u_noise_std_v: s.u_noise_std_v,
            i_gain: s.i_gain,
            i_offset_alpha_a: s.i_offset_a.a,
            i_offset_beta_a: s.i_offset_a.b,
            i_noise_std_a: s.i_noise_std_a,
            seed: s.seed,
            instance_id: s.instance_id,
            vm_r_s_ohm: vm.r_s_ohm,
            vm_sigma_l_s_h: vm.sigma_l_s_h,
            vm_l_r_over_l_m: vm.l_r_over_l_m,
            integrator_kind: integrator_code(it.kind),
            lpf_decay: it.lpf_decay,
            lpf_gain: it.lpf_gain,
            neuron_rate: it.n1.rate,
            comp_kind: comp_code(cp.kind),
            comp_squared: cp.squared as u32,
            comp_re: cp.re,
            comp_im: cp.im,
            comp_w_c: cp.w_c,
            comp_w_fade: cp.w_fade,
            comp_inv_fade_width: cp.inv_fade_width,
            comp_half_t_s: cp.half_t_s,
            comp_h_floor: cp.h_floor,
            comp_l_m_h: cp.l_m_h,
            comp_psi_floor2: cp.psi_floor2,
            cm_l_m_h: m.cm.l_m_h,
            mras_kp: m.mras.kp,
            mras_ki: m.mras.ki,
            mras_normalise: m.mras.normalise as u32,
            tr_method: trid_code(tr.method),
            tr_kp: tr.kp,
            tr_ki: tr.ki,
            tr_l_m_h: tr.l_m_h,
            tr_t_r_hat0_s: tr.t_r_hat0_s,
            tr_t_r_min_s: tr.t_r_min_s,
            tr_t_r_max_s: tr.t_r_max_s,
            tr_freeze_flux_wb: tr.freeze_flux_wb,
            tr_start_step: tr.start_step,
            tr_literal_amp_wb: tr.literal_amp_wb,
            corr: tr.corr.params(),
            inj_phase_inc: m.inj_phase_inc,
            mode: mode_code(m.mode),
            field_angle: field_angle_code(m.field_angle),
            speed_kp: c.speed_pi.kp,
            speed_ki: c.speed_pi.ki,
            speed_limit: c.speed_pi.limit,
            current_kp: c.m_pi.kp,
            current_ki: c.m_pi.ki,
            i_m_ref_a: c.i_m_ref_a,
            inj_amp_a: c.inj_amp_a,
            psi_ref_wb: c.psi_ref_wb,
            flux_ready_wb: c.flux_ready_wb,
            ctl_sigma_l_s_h: c.sigma_l_s_h,
            ctl_l_m_h: c.l_m_h,
            ctl_l_m_over_l_r: c.l_m_over_l_r,
            ctl_pole_pairs: c.pole_pairs,
            u_max_v: c.u_max_v,
            vhz_v_per_hz: c.vhz_v_per_hz,
            vhz_boost_v: c.vhz_boost_v,
            startup: startup_code(st.kind),
            handover_step_min: st.handover_step_min,
            handover_min_w_e: st.handover_min_w_e,
            if_i_t_a: st.if_i_t_a,
            if_ramp_per_step: st.if_ramp_per_step,
            if_release_w_e: st.if_release_w_e,
            if_delay_steps: st.if_delay_steps,
            hold_start: st.hold_start as u32,
            valid_w_e: st.valid_w_e,
            agree_frac: st.agree_frac,
            agree_floor_rad_s: st.agree_floor_rad_s,
            agree_steps: st.agree_steps,
            timeout_step: st.timeout_step,
            start_active: m.start.active as u32,
            brake: m.start.brake as u32,
            t0_step: m.start.t0_step,
            premag_step: m.start.premag_step,
            ramp_per_step: m.start.ramp_per_step,
            speed_ref: profile(&m.speed_ref),
            load: profile(&m.load),
            n_windows: me.n_windows as u32,
            win_start: me.win_start,
            win_end: me.win_end,
            startup_step: me.startup_step,
            bound_speed: me.bound_speed,
            bound_flux: me.bound_flux,
            bound_current: me.bound_current,
            inv_bound_speed: me.inv_bound_speed,
            inv_bound_flux: me.inv_bound_flux,
            inv_bound_current: me.inv_bound_current,
            i_trip: me.i_trip,
            psi_max: me.psi_max,
            hp_rate: me.hp_rate,
            hysteresis: me.hysteresis,
            trace_slot,
        }
    }
}

impl GpuState {
    /// The initial state of an f32 instance.
    pub fn from_instance(m: &Instance<f32>) -> Self {
        let mut s = Self::zeroed();
        s.t_r_hat_s = m.trid.t_r_hat_s;
        s.i_meas_prev = m.i_meas_prev;
        s.x.w_m = m.x.w_m;
        s.corr = m.trid.corr.state();
        let me = &m.metrics;
        s.win_open = me.win_open;
        s.open_start = me.open_start;
        s.open_end = me.open_end;
        s.open_mid = me.open_mid;
        s.win_r_min = me.win_r_min;
        s.win_r_max = me.win_r_max;
        s.open_r_min = me.open_r_min;
        s.open_r_max = me.open_r_max;
        s.handover_step = m.startup.handover_step;
        s.release_step = m.startup.release_step;
        s.check_step = m.startup.check_step;
        s
    }

    /// Copies what the outcome needs back into the instance (metrics, T̂_r, step count).
    pub fn write_back(&self, m: &mut Instance<f32>) {
        let me = &mut m.metrics;
        me.win_speed_err = self.win_speed_err;
        me.win_est_err = self.win_est_err;
        me.win_ref_abs = self.win_ref_abs;
        me.win_flux_err = self.win_flux_err;
        me.win_n = self.win_n;
        me.n_after = self.n_after;
        me.speed_err_sq = self.speed_err_sq;
        me.est_err_sq = self.est_err_sq;
        me.flux_err_sq = self.flux_err_sq;
        me.speed_err_max = self.speed_err_max;
        me.est_err_max = self.est_err_max;
        me.peak_ratio = self.peak_ratio;
        me.win_err_sum = self.win_err_sum;
        me.win_r_min = self.win_r_min;
        me.win_r_max = self.win_r_max;
        me.last_est_max_early = self.last_est_max_early;
        me.last_est_max_late = self.last_est_max_late;
        me.last_w_sum = self.last_w_sum;
        me.last_ref_sum = self.last_ref_sum;
        me.last_cross_n = self.last_cross_n;
        me.last_cross_first = self.last_cross_first;
        me.last_cross_last = self.last_cross_last;
        me.tr_active_n = self.tr_active_n;
        me.diverged = self.diverged;
        me.t_r_hat_at_stop = self.t_r_hat_s;
        me.diverged_step = self.diverged_step;
        m.trid.t_r_hat_s = self.t_r_hat_s;
        m.trid.corr.set_state(&self.corr);
        m.startup.handover_step = self.handover_step;
        m.startup.check_step = self.check_step;
        m.k = self.k;
        m.done = self.done != 0;
    }
}
