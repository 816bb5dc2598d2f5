// Twin of src/engine/gpu/layout.rs: the structs shared with the host. Only 4-byte scalars (and
// arrays of them), so WGSL's storage layout equals #[repr(C)]; a naga test checks every offset.

// Per-instance constants (read-only).
struct Params {
    // plant
    r_s_ohm: f32,
    l_m_h: f32,
    l_m_over_l_r: f32,
    sigma_l_s_h: f32,
    pole_pairs: f32,
    b_nms: f32,
    inv_t_r: f32,
    l_m_over_t_r: f32,
    inv_sigma_l_s: f32,
    inv_j: f32,
    torque_gain: f32,
    h_plant: f32,
    substeps: u32,
    n_steps: u32,
    t_s: f32,
    // sensors
    u_gain: f32,
    u_offset_alpha_v: f32,
    u_offset_beta_v: f32,
    u_noise_std_v: f32,
    i_gain: f32,
    i_offset_alpha_a: f32,
    i_offset_beta_a: f32,
    i_noise_std_a: f32,
    seed: u32,
    instance_id: u32,
    // voltage model and integrator
    vm_r_s_ohm: f32,
    vm_sigma_l_s_h: f32,
    vm_l_r_over_l_m: f32,
    integrator_kind: u32,
    lpf_decay: f32,
    lpf_gain: f32,
    neuron_rate: f32,
    // current model and speed adaptation
    cm_l_m_h: f32,
    mras_kp: f32,
    mras_ki: f32,
    mras_normalise: u32,
    // T_r identification
    tr_method: u32,
    tr_kp: f32,
    tr_ki: f32,
    tr_l_m_h: f32,
    tr_t_r_hat0_s: f32,
    tr_t_r_min_s: f32,
    tr_t_r_max_s: f32,
    tr_freeze_flux_wb: f32,
    tr_start_step: u32,
    tr_literal_amp_wb: f32,
    inj_phase_inc: u32,
    // controller
    mode: u32,
    field_angle: u32,
    speed_kp: f32,
    speed_ki: f32,
    speed_limit: f32,
    cur_kp: f32,
    cur_ki: f32,
    i_m_ref_a: f32,
    inj_amp_a: f32,
    psi_ref_wb: f32,
    flux_ready_wb: f32,
    ctl_sigma_l_s_h: f32,
    ctl_l_m_h: f32,
    ctl_l_m_over_l_r: f32,
    ctl_pole_pairs: f32,
    u_max_v: f32,
    vhz_v_per_hz: f32,
    vhz_boost_v: f32,
    // scenario
    speed_ref: Profile,
    load: Profile,
    // metrics
    n_windows: u32,
    win_start: array<u32, 8>,
    win_end: array<u32, 8>,
    startup_step: u32,
    bound_speed: f32,
    bound_flux: f32,
    bound_current: f32,
    inv_bound_speed: f32,
    inv_bound_flux: f32,
    inv_bound_current: f32,
    // index into the trace buffer, or NO_TRACE
    trace_slot: u32,
}

const NO_TRACE: u32 = 0xFFFFFFFFu;

// Per-instance state (read-write), stored between dispatches.
struct State {
    k: u32,
    done: u32,
    diverged: u32,
    diverged_step: u32,
    i_s_alpha: f32,
    i_s_beta: f32,
    psi_r_alpha: f32,
    psi_r_beta: f32,
    w_m: f32,
    integ_x_alpha: f32,
    integ_x_beta: f32,
    n1_y_alpha: f32,
    n1_y_beta: f32,
    n2_y_alpha: f32,
    n2_y_beta: f32,
    cm_psi_alpha: f32,
    cm_psi_beta: f32,
    cm_ctl_psi_alpha: f32,
    cm_ctl_psi_beta: f32,
    mras_integral: f32,
    w_e_hat: f32,
    tr_integral: f32,
    t_r_hat_s: f32,
    psi_mag_hat_wb: f32,
    speed_integral: f32,
    m_integral: f32,
    t_integral: f32,
    vhz_angle: f32,
    u_meas_prev_alpha: f32,
    u_meas_prev_beta: f32,
    i_meas_prev_alpha: f32,
    i_meas_prev_beta: f32,
    replay_idx: u32,
    n_after: u32,
    speed_err_sq: f32,
    est_err_sq: f32,
    flux_err_sq: f32,
    speed_err_max: f32,
    est_err_max: f32,
    peak_ratio: f32,
    win_cur: u32,
    cur_start: u32,
    cur_end: u32,
    cur_speed_err: f32,
    cur_est_err: f32,
    cur_ref_abs: f32,
    cur_flux_err: f32,
    cur_n: u32,
    win_speed_err: array<f32, 8>,
    win_est_err: array<f32, 8>,
    win_ref_abs: array<f32, 8>,
    win_flux_err: array<f32, 8>,
    win_n: array<u32, 8>,
}

// One row of a replayed voltage sequence.
struct ReplayRow {
    k0: u32,
    u_alpha_v: f32,
    u_beta_v: f32,
    pad: u32,
}

// What every invocation of a dispatch shares.
struct Dispatch {
    n_instances: u32,
    chunk_steps: u32,
    trace_every: u32,
    trace_rows: u32,
    replay_len: u32,
    pad0: u32,
    pad1: u32,
    pad2: u32,
}

const TRACE_COLS: u32 = 25u;

@group(0) @binding(0) var<storage, read> params: array<Params>;
@group(0) @binding(1) var<storage, read_write> states: array<State>;
@group(0) @binding(2) var<storage, read_write> trace: array<f32>;
@group(0) @binding(3) var<storage, read> replay: array<ReplayRow>;
@group(0) @binding(4) var<uniform> D: Dispatch;
