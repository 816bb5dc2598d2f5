// Twin of src/model/inverter.rs: the inverter between the controller and the machine, averaged over
// a PWM period (dead time and on-state drop), and the drive's estimate of its error. Its switches
// are read per instance, not kernel choices: the work is a few dozen flops a sample, less than a
// pipeline per combination would cost (one compilation each).

// the averaged model's sign, linear within the zero-current band
fn band_sign(i: vec3<f32>, inv_band: f32) -> vec3<f32> {
    return min(max(i * inv_band, vec3<f32>(-1.0)), vec3<f32>(1.0));
}

fn signed_error(i: vec2<f32>, u_e: f32, inv_band: f32) -> vec2<f32> {
    return clarke(band_sign(phases(i), inv_band)) * u_e;
}

// each phase with its own 1/I_b
fn signed_error_banded(i: vec2<f32>, u_e: f32, inv_bands: vec3<f32>) -> vec2<f32> {
    return clarke(min(max(phases(i) * inv_bands, vec3<f32>(-1.0)), vec3<f32>(1.0))) * u_e;
}

// space-vector PWM duties (min-max zero sequence), clamped to [0, 1]
fn duties(u_mod: vec2<f32>, inv_u_dc: f32) -> vec3<f32> {
    let p = phases(u_mod);
    let mid = (max(max(p.x, p.y), p.z) + min(min(p.x, p.y), p.z)) * 0.5;
    return clamp(vec3<f32>(0.5) + (p - vec3<f32>(mid)) * inv_u_dc, vec3<f32>(0.0), vec3<f32>(1.0));
}

// r_x(θ) = (θ − θ_x)⁺ − ⅓·Σ_y (θ − θ_y)⁺ − (d_x − d̄)·θ at θ = t, for phase x
fn ripple_at(t: f32, x: u32, d: vec3<f32>, theta: vec3<f32>) -> f32 {
    let ramps = max(vec3<f32>(t) - theta, vec3<f32>(0.0));
    let mean = (d.x + d.y + d.z) / 3.0;
    return abs(ramps[x] - (ramps.x + ramps.y + ramps.z) / 3.0 - (d[x] - mean) * t);
}

// each phase's half peak-to-peak ripple over a carrier period: max over the legs' switching instants θ_y
fn ripple_bands(d: vec3<f32>, scale: f32) -> vec3<f32> {
    let theta = (vec3<f32>(1.0) - d) * 0.5;
    var b = vec3<f32>(0.0);
    for (var x = 0u; x < 3u; x = x + 1u) {
        b[x] = max(max(ripple_at(theta.x, x, d, theta), ripple_at(theta.y, x, d, theta)), ripple_at(theta.z, x, d, theta)) * scale;
    }
    return b;
}

fn estimated_error(i_meas: vec2<f32>) -> vec2<f32> {
    return signed_error(i_meas, P.inverter.comp_u_e_v, P.inverter.comp_inv_band);
}

// the command the modulator gets now: u_cmd, or with a computation delay the previous sample's
fn delayed(u_cmd: vec2<f32>) -> vec2<f32> {
    if (P.inverter.delay == 0u) {
        return u_cmd;
    }
    let u = S.inverter.pending;
    S.inverter.pending = u_cmd;
    return u;
}

fn modulator_reference(u_cmd: vec2<f32>, i_meas: vec2<f32>) -> vec2<f32> {
    if (inverter_averaged() && P.inverter.comp != 0u) {
        return u_cmd + estimated_error(i_meas);
    }
    return u_cmd;
}

fn output_voltage(u_mod: vec2<f32>, i_s: vec2<f32>) -> vec2<f32> {
    if (!inverter_averaged()) {
        return u_mod;
    }
    var signed = signed_error(i_s, P.inverter.u_e_v, P.inverter.inv_band);
    if (inverter_ripple()) {
        // a band below 1 µA is the sign itself
        let inv = vec3<f32>(1.0) / max(ripple_bands(duties(u_mod, P.inverter.inv_u_dc), P.inverter.ripple_scale_a), vec3<f32>(1e-6));
        signed = signed_error_banded(i_s, P.inverter.u_e_v, inv);
    }
    let e = signed + i_s * P.inverter.r_on_ohm;
    return u_mod - e;
}

fn reconstructed_voltage(u_cmd: vec2<f32>, i_meas: vec2<f32>) -> vec2<f32> {
    if (inverter_averaged() && P.inverter.comp == 0u) {
        return u_cmd - estimated_error(i_meas);
    }
    return u_cmd;
}
