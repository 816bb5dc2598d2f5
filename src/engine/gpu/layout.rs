//! The host side of the shader's shared structs and constants, declared **once**. `Params` and
//! `State` are made of the components' own twins (`model::twin`: each declared next to its model
//! code, e.g. `model::tr_correlation::CorrParams`), plus the instance's own fields; each struct is a
//! `#[repr(C)]` Pod of 4-byte scalars (so WGSL's storage layout equals Rust's; a naga test compares
//! every offset of every struct in [`structs`]) *and* the source of its WGSL declaration, and
//! `State`'s declaration gives the shader's working state `Live` (αβ pairs as `vec2<f32>`) and
//! `load_state`/`store_state`. The codes of the discrete choices and the shared limits become the
//! shader's constants. [`wgsl_prelude`] is that generated WGSL, put before `shaders/*.wgsl`
//! (`engine::gpu::shader`), which declare none of it. Built from (and read back into) the f32
//! model, so the derived constants exist once.

use crate::model::Instance;
use crate::model::Vec2;
use crate::model::compensation::CompParams;
use crate::model::controller::{CtlParams, CtlState};
use crate::model::current_model::{CmParams, CmState};
use crate::model::integrator::{IntegParams, IntegState};
use crate::model::machine::{PlantConsts, PlantSaved};
use crate::model::metrics::{MetricParams, MetricState};
use crate::model::profile::ProfileParams;
use crate::model::sensors::SensorParams;
use crate::model::speed_mras::{MrasParams, MrasState};
use crate::model::start_sequence::{StartParams, StartState};
use crate::model::startup::{StartupParams, StartupState};
use crate::model::tr_correlation::{CorrParams, CorrState};
use crate::model::tr_id::{TrIdParams, TrIdState};
use crate::model::twin::{StructInfo, Twin, WgslType, gpu_struct};
use crate::model::voltage_model::VmParams;
use crate::params::validate::{MAX_CHANGES, MAX_WINDOWS};

pub use crate::model::codes::*;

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
    ("t_r_hat_s", "S.trid.t_r_hat_s"),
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
    for st in structs() {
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

/// Every shared struct, nested ones first, each once: what the prelude declares and the layout test
/// checks against naga's layout. Collected from the four bound structs through their fields.
pub fn structs() -> Vec<StructInfo> {
    let mut out = Vec::new();
    GpuParams::structs(&mut out);
    GpuState::structs(&mut out);
    GpuReplayRow::structs(&mut out);
    GpuDispatch::structs(&mut out);
    out
}

gpu_struct! {
    /// Twin of WGSL `Params`: per-instance constants, a struct per component (each declared with its
    /// model) and the instance's own.
    pub struct GpuParams as "Params" {
    pub plant: PlantConsts,
    pub sensors: SensorParams,
    pub vm: VmParams,
    pub integ: IntegParams,
    pub comp: CompParams,
    pub cm: CmParams,
    pub mras: MrasParams,
    pub trid: TrIdParams,
    pub corr: CorrParams,
    pub ctl: CtlParams,
    pub startup: StartupParams,
    pub start: StartParams,
    pub speed_ref: ProfileParams,
    pub load: ProfileParams,
    pub metrics: MetricParams,
    pub h_plant: f32,
    pub substeps: u32,
    pub n_steps: u32,
    pub t_s: f32,
    pub inj_phase_inc: u32,
    pub mode: u32,
    pub field_angle: u32,
    pub trace_slot: u32,}
}

gpu_struct! {
    /// Twin of WGSL `State`: per-instance state between dispatches, a struct per component and the
    /// instance's own (the sample count, the held measurements, the replay position).
    pub struct GpuState as "State" live "Live" {
    pub k: u32,
    pub done: u32,
    pub x: PlantSaved,
    pub integ: IntegState,
    pub cm: CmState,
    pub cm_ctl: CmState,
    pub mras: MrasState,
    pub trid: TrIdState,
    pub corr: CorrState,
    pub ctl: CtlState,
    pub startup: StartupState,
    pub start: StartState,
    pub metrics: MetricState,
    pub u_meas_prev: Vec2<f32>,
    pub i_meas_prev: Vec2<f32>,
    pub replay_idx: u32,}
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

impl GpuParams {
    /// The constants of an f32 instance, as the shader reads them.
    pub fn from_instance(m: &Instance<f32>, trace_slot: u32) -> Self {
        Self {
            plant: m.plant.params(),
            sensors: m.sensors.params(),
            vm: m.vm.params(),
            integ: m.vm.integrator.params(),
            comp: m.vm.comp.params(),
            cm: m.cm.params(),
            mras: m.mras.params(),
            trid: m.trid.params(),
            corr: m.trid.corr.params(),
            ctl: m.ctl.params(),
            startup: m.startup.params(),
            start: m.start.params(),
            speed_ref: m.speed_ref.params(),
            load: m.load.params(),
            metrics: m.metrics.params(),
            h_plant: m.h_plant,
            substeps: m.substeps,
            n_steps: m.n_steps,
            t_s: m.t_s,
            inj_phase_inc: m.inj_phase_inc,
            mode: mode_code(m.mode),
            field_angle: field_angle_code(m.field_angle),
            trace_slot,
        }
    }
}

impl GpuState {
    /// The state of an f32 instance (its initial state, before the first dispatch).
    pub fn from_instance(m: &Instance<f32>) -> Self {
        Self {
            k: m.k,
            done: m.done as u32,
            x: m.x.state(),
            integ: m.vm.integrator.state(),
            cm: m.cm.state(),
            cm_ctl: m.cm_ctl.state(),
            mras: m.mras.state(),
            trid: m.trid.state(),
            corr: m.trid.corr.state(),
            ctl: m.ctl.state(),
            startup: m.startup.state(),
            start: m.start.state(),
            metrics: m.metrics.state(),
            u_meas_prev: m.u_meas_prev,
            i_meas_prev: m.i_meas_prev,
            replay_idx: m.replay_idx as u32,
        }
    }

    /// Puts the state back into the instance after a dispatch (the outcome reads its metrics, T̂_r,
    /// hand-over step and sample count).
    pub fn write_back(&self, m: &mut Instance<f32>) {
        m.x.set_state(&self.x);
        m.vm.integrator.set_state(&self.integ);
        m.cm.set_state(&self.cm);
        m.cm_ctl.set_state(&self.cm_ctl);
        m.mras.set_state(&self.mras);
        m.trid.set_state(&self.trid);
        m.trid.corr.set_state(&self.corr);
        m.ctl.set_state(&self.ctl);
        m.startup.set_state(&self.startup);
        m.start.set_state(&self.start);
        m.metrics.set_state(&self.metrics);
        m.metrics.t_r_hat_at_stop = self.trid.t_r_hat_s;
        m.u_meas_prev = self.u_meas_prev;
        m.i_meas_prev = self.i_meas_prev;
        m.replay_idx = self.replay_idx as usize;
        m.k = self.k;
        m.done = self.done != 0;
    }
}
