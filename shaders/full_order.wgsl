// Twin of src/model/full_order.rs: the adaptive full-order flux observer (Kubota 1993), inverse-Γ
// model, states ψ̂_s and ψ̂_R, gains k = k₀ + j·k₁·sat(ω̂) (Kubota's or the stabilised design).

// the gains (k_s, k_r) at the speed estimate w, as columns
fn full_order_gains(w: f32) -> mat2x2<f32> {
    let ws = clamp(w, -P.fo.w_lambda, P.fo.w_lambda);
    return mat2x2<f32>(vec2<f32>(P.fo.ks0, P.fo.ks1 * ws), vec2<f32>(P.fo.kr0, P.fo.kr1 * ws));
}

// (dψ̂_s/dt, dψ̂_R/dt) at the estimates (psi_s, psi_rr), voltage u, measured current i, speed w
fn full_order_derivative(psi_s: vec2<f32>, psi_rr: vec2<f32>, u: vec2<f32>, i: vec2<f32>, k: mat2x2<f32>, w: f32) -> mat2x2<f32> {
    let i_hat = (psi_s - psi_rr) * P.fo.inv_l_sigma;
    let e = i - i_hat;
    let d_s = u - i_hat * P.fo.r_s_ohm + cmul(k[0], e);
    let d_r = i_hat * P.fo.r_rr_ohm - psi_rr * P.fo.alpha + vec2<f32>(-psi_rr.y, psi_rr.x) * w + cmul(k[1], e);
    return mat2x2<f32>(d_s, d_r);
}

// One sample k−1 → k (u over k−1, currents at k−1 and k), Heun's method; the T model's rotor
// flux estimate. The flux rotation ω_s goes to L.fo_w_s.
fn full_order_step(u: vec2<f32>, i0: vec2<f32>, i1: vec2<f32>, t_s: f32) -> vec2<f32> {
    let w = S.fo.w_e_hat;
    let k = full_order_gains(w);
    let s0 = S.fo.psi_s;
    let r0 = S.fo.psi_rr;
    let d0 = full_order_derivative(s0, r0, u, i0, k, w);
    let d1 = full_order_derivative(s0 + d0[0] * t_s, r0 + d0[1] * t_s, u, i1, k, w);
    let h = t_s * 0.5;
    let psi_s = s0 + (d0[0] + d1[0]) * h;
    let psi_rr = r0 + (d0[1] + d1[1]) * h;
    L.fo_w_s = angle_between(r0, psi_rr) / t_s;
    let e = i1 - (psi_s - psi_rr) * P.fo.inv_l_sigma;
    let eps = cross(e, psi_rr) / max(dot(psi_rr, psi_rr), P.fo.psi_floor2);
    S.fo.integral = S.fo.integral + P.fo.ki * t_s * eps;
    S.fo.w_e_hat = P.fo.kp * eps + S.fo.integral;
    S.fo.w_e_filt = S.fo.w_e_filt + P.fo.filter_step * (S.fo.w_e_hat - S.fo.w_e_filt);
    S.fo.psi_s = psi_s;
    S.fo.psi_rr = psi_rr;
    return psi_rr * P.fo.t_scale;
}

// holds the speed estimate (and the integral and the filter) at w_e (a held start)
fn full_order_hold(w_e: f32) {
    S.fo.w_e_hat = w_e;
    S.fo.w_e_filt = w_e;
    S.fo.integral = w_e;
}
