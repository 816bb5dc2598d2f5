// Twin of src/model/tr_correlation.rs: the correlation T_r law (eq (8), its sensitivity, the matched
// integrator path, band-passes, normalisation, gate).

// The trapezoidal state-variable band-pass on one sample: its output k·v1 and its new state.
// (Values in, values out: naga's SPIR-V writer does not take pointers into the private state here.)
struct BandPassOut {
    y: f32,
    bp: BandPassLive,
}

fn band_pass_step(b: BandPassLive, v0: f32) -> BandPassOut {
    let v3 = v0 - b.ic2;
    let v1 = P.trid.corr.bp[0] * b.ic1 + P.trid.corr.bp[1] * v3;
    let v2 = b.ic2 + P.trid.corr.bp[1] * b.ic1 + P.trid.corr.bp[2] * v3;
    return BandPassOut(P.trid.corr.bp[3] * v1, BandPassLive(2.0 * v1 - b.ic1, 2.0 * v2 - b.ic2));
}

// The voltage model's integrator path relative to the pure integrator, on a flux signal: the output
// and the stages' new states.
struct MatchedOut {
    z: vec2<f32>,
    y0: vec2<f32>,
    y1: vec2<f32>,
}

fn matched_step(y0_in: vec2<f32>, y1_in: vec2<f32>, x: vec2<f32>) -> MatchedOut {
    var z = x;
    var y0 = y0_in;
    var y1 = y1_in;
    if (P.trid.corr.stages >= 1u) {
        z = z - y0;
        y0 = y0 + z * P.trid.corr.rate;
    }
    if (P.trid.corr.stages >= 2u) {
        z = z - y1;
        y1 = y1 + z * P.trid.corr.rate;
    }
    return MatchedOut(z * P.trid.corr.gain, y0, y1);
}

// One step: returns (increment of T̂_r, 1 if the lane adapts else 0).
fn correlation_step(psi_v: vec2<f32>, psi_i: vec2<f32>, i_mean: vec2<f32>, i_s: vec2<f32>, w_f: f32, open: bool, w_err: f32,
                    t_r_hat: f32, t_s: f32, enabled: bool) -> vec2<f32> {
    let axis = unit_or_alpha(select(psi_i, psi_v, P.trid.corr.axis_voltage != 0u));
    // 1. eq (8) and its sensitivity, the same zero-order hold, on the injection's model
    let i_sm = dot(i_mean, axis) - P.trid.corr.i_0;
    let u = P.trid.corr.g_in * i_sm;
    let t_inc = P.trid.corr.kappa * t_r_hat;
    let d = exp_small(-t_s / t_inc);
    S.trid.corr.s = d * S.trid.corr.s + d * (t_s / (t_inc * t_inc)) * (S.trid.corr.p - u);
    S.trid.corr.p = d * S.trid.corr.p + (1.0 - d) * u;
    // 2. the matched path: model stator flux and the sensitivity vector, as the voltage model sees them
    //    (both are linear: scaled by L_r/L_m, the rotor-flux side needs no rescaling after them);
    //    the voltage model subtracts its own leakage flux, the model carries the injection's
    let leak = i_s * (P.vm.l_r_over_l_m * P.vm.sigma_l_s_h);
    let leak_model = leak + axis * (P.trid.corr.d_sigma * (dot(i_s, axis) - P.trid.corr.i_0));
    let model = axis * (S.trid.corr.p + P.trid.corr.p_0) + leak_model;
    let flux = matched_step(S.trid.corr.flux_path.y[0], S.trid.corr.flux_path.y[1], model);
    S.trid.corr.flux_path.y[0] = flux.y0;
    S.trid.corr.flux_path.y[1] = flux.y1;
    let sens = matched_step(S.trid.corr.sens_path.y[0], S.trid.corr.sens_path.y[1], axis * (S.trid.corr.s * P.trid.corr.kappa));
    S.trid.corr.sens_path.y[0] = sens.y0;
    S.trid.corr.sens_path.y[1] = sens.y1;
    let psi_vm = compensate(flux.z, w_f, open) - leak;
    let sens_f = compensate(sens.z, w_f, open);
    // 3. error and sensitivity along the axis, band-passed
    let e_bp = band_pass_step(S.trid.corr.e_bp, dot(psi_v - psi_vm, axis));
    S.trid.corr.e_bp = e_bp.bp;
    let g_bp = band_pass_step(S.trid.corr.g_bp, dot(sens_f, axis));
    S.trid.corr.g_bp = g_bp.bp;
    let e = e_bp.y;
    let g = g_bp.y;
    // 4. normalisation; while the steady-state gate holds, the power eq (8) predicts for the injection
    let wt = P.trid.corr.w_inj * t_inc;
    let amp = P.trid.corr.gate_num / (1.0 + wt * wt);
    let m_inj = 0.5 * amp * amp;
    let steady = P.trid.corr.gate_w_rad_s >= abs(w_err);
    S.trid.corr.hold_left_s = select(P.trid.corr.hold_s, max(S.trid.corr.hold_left_s - t_s, 0.0), steady);
    let held = S.trid.corr.hold_left_s > 0.0;
    S.trid.corr.m = select(S.trid.corr.m + P.trid.corr.m_rate * (g * g - S.trid.corr.m), m_inj, held);
    // 5. the MIT-rule increment, and the gate: excitation present, steady state
    let step = t_s * P.trid.corr.inv_tau * e * g / (S.trid.corr.m + NORM_FLOOR);
    let excited = S.trid.corr.m > m_inj * (1.0 / GATE_POWER_RATIO) && P.trid.corr.gate_num > 0.0;
    return vec2<f32>(step, select(0.0, 1.0, enabled && excited && !held));
}
