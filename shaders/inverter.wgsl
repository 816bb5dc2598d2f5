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
    if (P.inverter.averaged != 0u && P.inverter.comp != 0u) {
        return u_cmd + estimated_error(i_meas);
    }
    return u_cmd;
}

fn output_voltage(u_mod: vec2<f32>, i_s: vec2<f32>) -> vec2<f32> {
    if (P.inverter.averaged == 0u) {
        return u_mod;
    }
    let e = signed_error(i_s, P.inverter.u_e_v, P.inverter.inv_band) + i_s * P.inverter.r_on_ohm;
    return u_mod - e;
}

fn reconstructed_voltage(u_cmd: vec2<f32>, i_meas: vec2<f32>) -> vec2<f32> {
    if (P.inverter.averaged != 0u && P.inverter.comp == 0u) {
        return u_cmd - estimated_error(i_meas);
    }
    return u_cmd;
}
