// Twin of src/model/speed_mras.rs: speed adaptation, eq (3)(4); ω̂ electrical.

fn speed_mras_step(psi_i: vec2<f32>, psi_v: vec2<f32>, t_s: f32) -> f32 {
    var e1 = cross(psi_i, psi_v);
    if (mras_normalise()) {
        e1 = e1 / max(length(psi_i) * length(psi_v), NORM_FLOOR_WB2);
    }
    L.mras_e1 = e1;
    S.mras.integral = S.mras.integral + P.mras.ki * e1 * t_s;
    S.mras.w_e_hat = P.mras.kp * e1 + S.mras.integral;
    return S.mras.w_e_hat;
}

// holds the integral at w_e (an I-f start before its release)
fn speed_mras_hold(w_e: f32) {
    S.mras.integral = w_e;
    S.mras.w_e_hat = P.mras.kp * L.mras_e1 + w_e;
}

// holds the estimate itself, and its integral, at w_e (a held premagnetise start)
fn speed_mras_hold_estimate(w_e: f32) {
    S.mras.integral = w_e;
    S.mras.w_e_hat = w_e;
}
