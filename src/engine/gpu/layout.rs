//! The host side of the shader's shared structs and constants, declared **once**. `Params` and
//! `State` ([`GpuParams`], [`GpuState`]) are the instance's twin (`model::instance`), made of its
//! components' own (`model::component`, each declared with its model); with [`GpuReplayRow`] and
//! [`GpuDispatch`] they are `#[repr(C)]` Pods of 4-byte scalars (so WGSL's storage layout equals
//! Rust's; a naga test compares every offset of every struct in [`structs`]) *and* the source of
//! their WGSL declarations, and `State`'s declaration gives the shader's working state `Live` (αβ
//! pairs as `vec2<f32>`) and `load_state`/`store_state`. The codes of the discrete choices and the
//! shared limits become the shader's constants. [`wgsl_prelude`] is that generated WGSL, put before
//! `shaders/*.wgsl` (`engine::gpu::shader`), which declare none of it. Built from (and read back
//! into) the f32 model, so the derived constants exist once.

use crate::model::twin::{StructInfo, WgslType, gpu_struct};
use crate::params::validate::{MAX_CHANGES, MAX_WINDOWS};

pub use crate::model::codes::*;
pub use crate::model::instance::{GpuParams, GpuState};

pub const NO_TRACE: u32 = u32::MAX;

/// The trace buffer's columns, declared once: (`TraceRow` field, the WGSL expression the generated
/// `write_trace_row` stores, over its arguments). The shader's column order, [`TRACE_COLS`] and the
/// host's reader ([`trace_row`]) follow from it; `TraceRow`'s own `time_s` and `t_r_s` come from the host.
pub const TRACE: &[(&str, &str)] = &[
    ("w_ref_rad_s", "w_ref"),
    ("w_m_rad_s", "x.w_m"),
    ("w_m_hat_rad_s", "w_m_hat"),
    ("w_m_hat_min_rad_s", "w_m_hat"),
    ("w_m_hat_max_rad_s", "w_m_hat"),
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
    ("i_t_ref_min_a", "L.i_t_ref"),
    ("i_t_ref_max_a", "L.i_t_ref"),
    ("u_alpha_v", "u.x"),
    ("u_beta_v", "u.y"),
];
/// The position of a [`TRACE`] column in a row.
fn trace_col(name: &str) -> u32 {
    TRACE.iter().position(|t| t.0 == name).expect("a TRACE column") as u32
}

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
        w_m_hat_min_rad_s: col("w_m_hat_min_rad_s"),
        w_m_hat_max_rad_s: col("w_m_hat_max_rad_s"),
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
        i_t_ref_min_a: col("i_t_ref_min_a"),
        i_t_ref_max_a: col("i_t_ref_max_a"),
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
        ("TRACE_W_HAT_MIN", trace_col("w_m_hat_min_rad_s")),
        ("TRACE_W_HAT_MAX", trace_col("w_m_hat_max_rad_s")),
        ("TRACE_I_T_MIN", trace_col("i_t_ref_min_a")),
        ("TRACE_I_T_MAX", trace_col("i_t_ref_max_a")),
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
        ("SQRT_3", 1.7320508075688772),
        ("HALF_SQRT_3", 0.8660254037844386),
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
