// Twin of src/model/controller.rs: vector control, V/Hz, voltage limit, anti-windup.

// PI with output limit and clamping anti-windup; the integral lives behind `integral`.
fn pi_step(integral: ptr<function, f32>, kp: f32, ki: f32, limit: f32, e: f32, t_s: f32) -> f32 {
    let trial = *integral + ki * e * t_s;
    let out = kp * e + trial;
    let saturating = (out > limit && e > 0.0) || (out < -limit && e < 0.0);
    if (!saturating) {
        *integral = trial;
    }
    return min(max(kp * e + *integral, -limit), limit);
}

fn limit_voltage(u: vec2<f32>) -> vec3<f32> {
    let m = length(u);
    if (m > P.ctl.u_max_v) {
        let s = u * (P.ctl.u_max_v / m);
        return vec3<f32>(s, 1.0);
    }
    return vec3<f32>(u, 0.0);
}

// if_on: an I-f start drives this instance (field if_field, frequency if_w_e, i_sT* = if_i_t_a);
// speed_hold: the speed loop idles (premagnetisation)
fn vector_control(w_ref: f32, w_fb: f32, i_s: vec2<f32>, psi_field: vec2<f32>, t_r_hat_s: f32, inj_sin: f32,
                  speed_hold: bool, t_s: f32, if_on: bool, if_field: vec2<f32>, if_w_e: f32, if_i_t_a: f32) -> vec2<f32> {
    let psi_mag = length(psi_field);
    var field = vec2<f32>(1.0, 0.0);
    if (psi_mag > 1e-6) {
        field = psi_field * (1.0 / psi_mag);
    }
    if (if_on) {
        field = if_field;
    }
    let i_mt = to_frame(i_s, field);
    let i_m_ref = P.ctl.i_m_ref_a + P.ctl.inj_amp_a * inj_sin;
    var i_t_ref = 0.0;
    if (psi_mag >= P.ctl.flux_ready_wb && !speed_hold && !if_on) {
        var integ = S.ctl.speed_pi.integral;
        i_t_ref = pi_step(&integ, P.ctl.speed_pi.kp, P.ctl.speed_pi.ki, P.ctl.speed_pi.limit, w_ref - w_fb, t_s);
        S.ctl.speed_pi.integral = integ;
    }
    let slip = P.ctl.l_m_h * i_mt.y / (t_r_hat_s * max(psi_mag, 0.1 * P.ctl.psi_ref_wb));
    var w_field = P.ctl.pole_pairs * w_fb + slip;
    if (if_on) {
        i_t_ref = if_i_t_a;
        w_field = if_w_e;
    }
    let e_m = i_m_ref - i_mt.x;
    let e_t = i_t_ref - i_mt.y;
    let m_trial = S.ctl.m_pi.integral + P.ctl.m_pi.ki * e_m * t_s;
    let t_trial = S.ctl.t_pi.integral + P.ctl.t_pi.ki * e_t * t_s;
    let u_m = P.ctl.m_pi.kp * e_m + m_trial - w_field * P.ctl.sigma_l_s_h * i_mt.y;
    let u_t = P.ctl.t_pi.kp * e_t + t_trial + w_field * (P.ctl.sigma_l_s_h * i_mt.x + P.ctl.l_m_over_l_r * psi_mag);
    // with a computation delay, the frame the voltage will be applied in (on average)
    var frame = field;
    if (P.ctl.lead != 0u) {
        let th = w_field * P.ctl.lead_s;
        frame = from_frame(vec2<f32>(cos(th), sin(th)), field);
    }
    let lim = limit_voltage(from_frame(vec2<f32>(u_m, u_t), frame));
    if (lim.z == 0.0) {
        S.ctl.m_pi.integral = m_trial;
        S.ctl.t_pi.integral = t_trial;
    }
    L.i_m_ref = i_m_ref;
    L.i_t_ref = i_t_ref;
    S.ctl.i_t_ref_last = i_t_ref;
    S.ctl.i_limited_last = select(0.0, 1.0, abs(i_t_ref) >= P.ctl.speed_pi.limit);
    S.ctl.u_limited_last = lim.z;
    return lim.xy;
}

// I-f hand-over (bumpless): speed integral = measured i_T in the new frame (within the limit),
// current integrals rotated from the I-f frame `from_f` into it
fn if_handover(i_s: vec2<f32>, from_f: vec2<f32>, to_f: vec2<f32>) {
    S.ctl.speed_pi.integral = min(max(to_frame(i_s, to_f).y, -P.ctl.speed_pi.limit), P.ctl.speed_pi.limit);
    let v = to_frame(from_frame(vec2<f32>(S.ctl.m_pi.integral, S.ctl.t_pi.integral), from_f), to_f);
    S.ctl.m_pi.integral = v.x;
    S.ctl.t_pi.integral = v.y;
}

fn vhz_control(w_ref: f32, t_s: f32) -> vec2<f32> {
    let w_e = P.ctl.pole_pairs * w_ref;
    let f_hz = abs(w_e) / (2.0 * PI);
    let amp = P.ctl.vhz_boost_v + P.ctl.vhz_v_per_hz * f_hz;
    let u = vec2<f32>(amp * cos(S.ctl.vhz_angle), amp * sin(S.ctl.vhz_angle));
    S.ctl.vhz_angle = wrap_angle(S.ctl.vhz_angle + w_e * t_s);
    return limit_voltage(u).xy;
}
