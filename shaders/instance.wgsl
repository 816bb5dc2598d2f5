// Twin of src/model/instance.rs: one instance per invocation, a chunk of samples per dispatch,
// state in private memory (registers) for the chunk.

// The working state `Live` (State with its αβ pairs as vec2, generated from src/engine/gpu/layout.rs
// and the components' declarations) and load_state/store_state come with the prelude.

// Values of the current sample kept only within it (and for the trace).
struct Locals {
    psi_s: vec2<f32>,
    i_m_ref: f32,
    i_t_ref: f32,
    mras_e1: f32,
    ro_w_s: f32,
    fo_w_s: f32,
}

var<private> P: Params;
var<private> S: Live;
var<private> L: Locals;
var<private> SPEED_REF: Profile;
var<private> LOAD: Profile;

// The kernel variant (src/engine/gpu/variant.rs): the discrete choices every instance of a batch
// shares are pipeline constants, so the compiler removes the code of the choices not taken. A CPU
// adapter such as lavapipe runs both sides of every branch its lanes disagree on or cannot prove
// uniform, so an untaken branch costs as much as a taken one there; a GPU diverges less.
// DYNAMIC (the default) reads the choice per instance from Params instead: the one generic
// pipeline that small groups share, so they do not pay a compilation each.
// The overrides and their accessors (mode(), tr_method(), …, trid_injects()) are generated with the
// prelude from src/engine/gpu/variant.rs.

// sin of the integer phase k·inc (2^-32 turns)
fn phase_sin(k: u32, inc: u32) -> f32 {
    if (inc == 0u) {
        return 0.0;
    }
    return unit_phasor(k * inc).y;
}

fn unit_or_alpha(v: vec2<f32>) -> vec2<f32> {
    let m = length(v);
    if (m > 1e-6) {
        return v * (1.0 / m);
    }
    return vec2<f32>(1.0, 0.0);
}

// A row every trace_every samples; the samples between widen its extremes of ω̂_m and i_sT*.
fn write_trace(k: u32, x: PlantState, w_ref: f32, w_m_hat: f32, t_load: f32, psi_v: vec2<f32>, psi_i: vec2<f32>, u: vec2<f32>) {
    if (P.trace_slot == NO_TRACE) {
        return;
    }
    let row = k / D.trace_every;
    if (row >= D.trace_rows) {
        return;
    }
    let base = (P.trace_slot * D.trace_rows + row) * TRACE_COLS;
    if (k % D.trace_every != 0u) {
        trace[base + TRACE_W_HAT_MIN] = min(trace[base + TRACE_W_HAT_MIN], w_m_hat);
        trace[base + TRACE_W_HAT_MAX] = max(trace[base + TRACE_W_HAT_MAX], w_m_hat);
        trace[base + TRACE_I_T_MIN] = min(trace[base + TRACE_I_T_MIN], L.i_t_ref);
        trace[base + TRACE_I_T_MAX] = max(trace[base + TRACE_I_T_MAX], L.i_t_ref);
        return;
    }
    let psi_s = stator_flux(x);
    write_trace_row(base, x, w_ref, w_m_hat, t_load, psi_v, psi_i, psi_s, u);
}

// What the observer gives the rest of a sample (Observation in src/model/instance.rs).
struct Observation {
    psi_v: vec2<f32>,
    psi_i: vec2<f32>,
    i_mean: vec2<f32>,
    w_sync: f32,
    tr_active: bool,
}

// The scenario at sample k: the speed reference (the start's, before t0) and the load torque.
fn scenario_step(k: u32) -> vec2<f32> {
    var w_ref = 0.0;
    if (P.start.premagnetise != 0u && k < P.start.t0_step) {
        w_ref = start_reference(k, SPEED_REF.initial);
    } else {
        w_ref = profile_value(&SPEED_REF, k);
    }
    return vec2<f32>(w_ref, profile_value(&LOAD, k));
}

// The observer's speed estimate ω̂_e (Instance::w_e_hat).
fn w_e_hat() -> f32 {
    if (observer_kind() == OBSERVER_REDUCED_ORDER) {
        return S.ro.w_e_hat;
    }
    if (observer_kind() == OBSERVER_FULL_ORDER_KUBOTA || observer_kind() == OBSERVER_FULL_ORDER_STABILISED) {
        return S.fo.w_e_filt;
    }
    return S.mras.w_e_hat;
}

// 2. An observer with one flux — the reduced-order or the full-order one — over sample k−1 → k
// (Instance::one_flux_observer_step), held by the start-up aid while it holds; its one flux is both
// of the observation's.
fn one_flux_observer_step(k: u32, i_meas: vec2<f32>) -> Observation {
    let i_mean = (S.i_meas_prev + i_meas) * 0.5;
    var psi: vec2<f32>;
    var w_sync: f32;
    if (observer_kind() == OBSERVER_REDUCED_ORDER) {
        psi = reduced_order_step(S.u_meas_prev, S.i_meas_prev, i_meas, P.t_s);
        w_sync = L.ro_w_s;
    } else {
        psi = full_order_step(S.u_meas_prev, S.i_meas_prev, i_meas, P.t_s);
        w_sync = L.fo_w_s;
    }
    if (startup_kind() == STARTUP_IF) {
        if (observer_held()) {
            one_flux_hold(S.startup.if_w_e);
        }
    } else if (P.startup.hold_start != 0u) {
        observer_release(k, w_sync);
        if (observer_held()) {
            one_flux_hold(select(0.0, P.plant.pole_pairs * S.x.w_m, startup_kind() == STARTUP_SENSORED));
        }
    }
    return Observation(psi, psi, i_mean, w_sync, false);
}

// holds a one-flux observer's speed estimate at w_e (Instance::one_flux_hold)
fn one_flux_hold(w_e: f32) {
    if (observer_kind() == OBSERVER_REDUCED_ORDER) {
        reduced_order_hold(w_e);
    } else {
        full_order_hold(w_e);
    }
}

// 2. The observer over sample k−1 → k: the voltage model (compensated at ω̂_f of k−1), the current
// model, the speed MRAS (held by the start-up aid while it holds), the T_r law. A second observer
// is a second arm here (and in w_e_hat), with its own model file and WGSL twin.
fn observer_step(k: u32, i_meas: vec2<f32>, inj_sin: f32, w_ref: f32) -> Observation {
    if (observer_kind() != OBSERVER_MRAS) {
        return one_flux_observer_step(k, i_meas);
    }
    let t_s = P.t_s;
    let w_e_hat_prev = S.mras.w_e_hat;
    let t_r_hat_prev = S.trid.t_r_hat_s;
    let i_mean = (S.i_meas_prev + i_meas) * 0.5;
    let comp_on = comp_kind() != COMP_OFF;
    let hold_start = P.startup.hold_start != 0u;
    // ω̂_f: the compensation's frequency, the release of a held start and the I-f hand-over check
    var w_sync = 0.0;
    if (comp_on || hold_start || startup_kind() == STARTUP_IF) {
        w_sync = flux_frequency(w_e_hat_prev, t_r_hat_prev, S.cm.psi_r, S.i_meas_prev);
    }
    let w_f = select(0.0, w_sync, comp_on);
    // a start-up aid closes the loop until the hand-over (observer-only runs as after one)
    let open = mode() == MODE_SENSORLESS && aided();
    let psi_v = voltage_model_step(S.u_meas_prev, S.i_meas_prev, i_meas, w_f, open);
    S.cm.psi_r = current_model_step(S.cm.psi_r, i_mean, w_e_hat_prev, t_r_hat_prev, t_s);
    let psi_i = S.cm.psi_r;
    speed_mras_step(psi_i, psi_v, t_s);
    if (startup_kind() == STARTUP_IF) {
        if (observer_held()) {
            speed_mras_hold(S.startup.if_w_e);
        }
    } else if (hold_start) {
        observer_release(k, w_sync);
        if (observer_held()) {
            speed_mras_hold_estimate(select(0.0, P.plant.pole_pairs * S.x.w_m, startup_kind() == STARTUP_SENSORED));
            if (integrator_kind() == INTEGRATOR_PURE) {
                S.vm.integrator.x = i_meas * P.vm.sigma_l_s_h + psi_i * (1.0 / P.vm.l_r_over_l_m);
            }
        }
    }
    let field_obs = unit_or_alpha(psi_i);
    let w_err = w_ref - w_e_hat() / P.plant.pole_pairs;
    let tr_active = tr_id_step(k, psi_v, psi_i, i_mean, i_meas, field_obs, inj_sin, w_f, open, w_err, t_s);
    return Observation(psi_v, psi_i, i_mean, w_sync, tr_active);
}

// 4. The start-up aid (its hand-over) and the controller: the voltage u_k.
fn control_step(k: u32, obs: Observation, i_meas: vec2<f32>, inj_sin: f32, w_ref: f32) -> vec2<f32> {
    let t_s = P.t_s;
    let w_m_hat = w_e_hat() / P.plant.pole_pairs;
    var u = vec2<f32>(0.0, 0.0);
    L.i_m_ref = 0.0;
    L.i_t_ref = 0.0;
    if (mode() == MODE_SENSORLESS || mode() == MODE_OBSERVER_ONLY) {
        // observer-only runs as a sensored start that never hands over
        var sensored = false;
        var on_aid = false;
        if (mode() == MODE_OBSERVER_ONLY) {
            sensored = true;
            on_aid = true;
        } else if (startup_kind() == STARTUP_SENSORED) {
            sensored = true;
            on_aid = sensored_step(k, w_e_hat(), P.plant.pole_pairs * S.x.w_m, w_ref);
        }
        var w_fb = w_m_hat;
        var t_r_ctl = S.trid.t_r_hat_s;
        var psi_cm = obs.psi_i;
        if (sensored && on_aid) {
            let w_e = P.plant.pole_pairs * S.x.w_m;
            S.cm_ctl.psi_r = current_model_step(S.cm_ctl.psi_r, obs.i_mean, w_e, P.trid.t_r_hat0_s, t_s);
            w_fb = S.x.w_m;
            t_r_ctl = P.trid.t_r_hat0_s;
            psi_cm = S.cm_ctl.psi_r;
        }
        var psi_field = psi_cm;
        if (field_angle() == FIELD_VOLTAGE_MODEL) {
            psi_field = obs.psi_v;
        }
        var inj = 0.0;
        if (trid_injects()) {
            inj = inj_sin;
        }
        var if_on = false;
        var theta = vec2<f32>(1.0, 0.0);
        var if_w = 0.0;
        var if_i_t = 0.0;
        if (startup_kind() == STARTUP_IF && aided()) {
            let st = if_step(k, obs.w_sync, w_ref);
            theta = if_field();
            if (st.x) {
                if_handover(i_meas, theta, unit_or_alpha(psi_field));
            }
            if_on = st.y;
            if_w = S.startup.if_w_e;
            // premagnetising, the magnetising current alone
            if_i_t = select(select(P.startup.if_i_t_a, -P.startup.if_i_t_a, w_ref < 0.0), 0.0, P.start.premagnetise != 0u && premagnetising(k));
            if_advance(if_on, P.plant.pole_pairs * w_ref, t_s);
        }
        let speed_hold = P.start.premagnetise != 0u && premagnetising(k);
        u = vector_control(w_ref, w_fb, i_meas, psi_field, t_r_ctl, inj, speed_hold, t_s, if_on, theta, if_w, if_i_t);
    } else if (mode() == MODE_VHZ) {
        u = vhz_control(w_ref, t_s);
    } else {
        loop {
            if (S.replay_idx + 1u >= D.replay_len || replay[S.replay_idx + 1u].k0 > k) {
                break;
            }
            S.replay_idx = S.replay_idx + 1u;
        }
        let row = replay[S.replay_idx];
        if (D.replay_len > 0u && row.k0 <= k) {
            u = limit_voltage(vec2<f32>(row.u_alpha_v, row.u_beta_v)).xy;
        }
    }
    return u;
}

// 5. The plant over [k, k+1] with u_k and the load of sample k held (RK4 substeps).
fn plant_step(k: u32, u: vec2<f32>, t_load: f32) {
    let brake = braked(k);
    for (var n = 0u; n < P.substeps; n = n + 1u) {
        S.x = plant_rk4_step(S.x, u, t_load, P.h_plant, brake);
    }
}

// One sample, in the order of Instance::step. Returns false when the instance diverged.
fn instance_step() -> bool {
    let k = S.k;
    // 1. measure; the scenario's speed reference and load at k
    let i_meas = measure_current(S.x.i_s, k);
    let inj_sin = phase_sin(k, P.inj_phase_inc);
    let scenario = scenario_step(k);
    let w_ref = scenario.x;
    let t_load = scenario.y;
    // 2. observer
    let obs = observer_step(k, i_meas, inj_sin, w_ref);
    // 3. metrics
    let w_m_hat = w_e_hat() / P.plant.pole_pairs;
    let finite = is_finite_v(S.x.i_s) && is_finite_v(S.x.psi_r) && is_finite_f(S.x.w_m) && is_finite_v(obs.psi_v)
        && is_finite_v(obs.psi_i) && is_finite_f(w_m_hat) && is_finite_f(S.trid.t_r_hat_s);
    let sample = Sample(w_ref, S.x.w_m, w_m_hat, length(S.x.psi_r), length(obs.psi_v), length(obs.psi_i), length(S.x.i_s),
                        S.trid.t_r_hat_s, finite, start_stop(k), obs.tr_active, S.ctl.i_t_ref_last,
                        S.ctl.i_limited_last > 0.5, S.ctl.u_limited_last > 0.5);
    if (!metrics_step(k, sample)) {
        return false;
    }
    // 4. controller, the inverter, and the observer's voltage for its next sample
    let u_cmd = delayed(control_step(k, obs, i_meas, inj_sin, w_ref));
    let u = output_voltage(modulator_reference(u_cmd, i_meas), S.x.i_s);
    if (TRACING) {
        write_trace(k, S.x, w_ref, w_m_hat, t_load, obs.psi_v, obs.psi_i, u);
    }
    if (P.sensors.reconstructed != 0u) {
        S.u_meas_prev = reconstructed_voltage(u_cmd, i_meas);
    } else {
        S.u_meas_prev = measure_voltage(u, k);
    }
    S.i_meas_prev = i_meas;
    // 5. plant
    plant_step(k, u, t_load);
    S.k = k + 1u;
    return true;
}

@compute @workgroup_size(64)
fn run_chunk(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= D.n_instances) {
        return;
    }
    P = params[i];
    SPEED_REF = P.speed_ref;
    LOAD = P.load;
    load_state(i);
    if (S.done == 0u) {
        let end = min(S.k + D.chunk_steps, P.n_steps);
        // Segments end at the current window's end, where the window is flushed (as metrics_step
        // does in the Rust model): the per-sample loop then has no window bookkeeping, whose
        // dynamically indexed arrays cost a CPU adapter a scatter every sample.
        loop {
            if (S.k >= end) {
                break;
            }
            let seg_end = min(end, max(S.metrics.open_end, S.k + 1u));
            var ok = true;
            loop {
                if (S.k >= seg_end) {
                    break;
                }
                if (!instance_step()) {
                    ok = false;
                    break;
                }
            }
            if (!ok) {
                S.done = 1u;
                break;
            }
            // after sample k = S.k − 1: flushed when k ≥ open_start and k + 1 ≥ open_end
            if (S.k > S.metrics.open_start && S.k >= S.metrics.open_end) {
                flush_window();
            }
        }
        if (S.k >= P.n_steps) {
            S.done = 1u;
        }
    }
    store_state(i);
}
