// Twin of src/model/reduced_order.rs: the reduced-order flux observer with speed adaptation
// (Hinkkanen, Harnefors & Luomi 2010), inverse-Γ model, inherently sensorless gain k₁ = k₂ = k.

// The angle from a to b by its half-angle tangent, the arctangent's series to t⁹ (|t| ≤ 1).
fn angle_between(a: vec2<f32>, b: vec2<f32>) -> f32 {
    let den = length(a) * length(b) + dot(a, b);
    if (den <= 1e-12) {
        return 0.0;
    }
    let t = clamp(cross(a, b) / den, -1.0, 1.0);
    let t2 = t * t;
    var s = 1.0 / 9.0;
    s = 1.0 / 7.0 - t2 * s;
    s = 1.0 / 5.0 - t2 * s;
    s = 1.0 / 3.0 - t2 * s;
    s = 1.0 - t2 * s;
    return 2.0 * t * s;
}

// k = (g_α·α + g_ω·|ω̂|)/(α − jω̂)
fn reduced_order_gain(w: f32) -> vec2<f32> {
    let num = P.ro.gain_alpha * P.ro.alpha + P.ro.gain_speed * abs(w);
    return vec2<f32>(P.ro.alpha, w) * (num / (P.ro.alpha * P.ro.alpha + w * w));
}

// One sample k−1 → k (u over k−1, currents at k−1 and k); the T model's rotor flux estimate.
// The flux rotation ω_s goes to L.ro_w_s.
fn reduced_order_step(u: vec2<f32>, i0: vec2<f32>, i1: vec2<f32>, t_s: f32) -> vec2<f32> {
    let i_mean = (i0 + i1) * 0.5;
    let psi = S.ro.psi_rr;
    let f = unit_or_alpha(psi);
    let v_dt = (u - i_mean * P.ro.r_s_ohm) * t_s - (i1 - i0) * P.ro.l_sigma_h;
    let v_rotor = P.ro.r_rr_ohm * dot(i_mean, f) - P.ro.alpha * length(psi);
    let v_stator = dot(v_dt, f) / t_s;
    let k = reduced_order_gain(S.ro.w_e_hat);
    let next = psi + v_dt + cmul(k, f) * (2.0 * (v_rotor - v_stator) * t_s);
    L.ro_w_s = angle_between(psi, next) / t_s;
    let mid = (psi + next) * 0.5;
    let slip = P.ro.r_rr_ohm * cross(unit_or_alpha(mid), i_mean) / max(length(mid), P.ro.psi_floor_wb);
    S.ro.w_e_hat = S.ro.w_e_hat + P.ro.speed_step * (L.ro_w_s - slip - S.ro.w_e_hat);
    S.ro.psi_rr = next;
    return next * P.ro.t_scale;
}

// holds the speed estimate at w_e (a held start)
fn reduced_order_hold(w_e: f32) {
    S.ro.w_e_hat = w_e;
}
