// Twin of src/model/sensors.rs: the counter-based noise generator, the phase transforms and the
// measurements.

fn pcg_hash(x: u32) -> u32 {
    let state = x * 747796405u + 2891336453u;
    let word = ((state >> ((state >> 28u) + 4u)) ^ state) * 277803737u;
    return (word >> 22u) ^ word;
}

fn noise_words(seed: u32, instance_id: u32, step: u32, stream: u32) -> vec2<u32> {
    let h = pcg_hash(seed ^ pcg_hash(instance_id ^ pcg_hash(step ^ pcg_hash(stream))));
    return vec2<u32>(pcg_hash(h), pcg_hash(h ^ 0x9E3779B9u));
}

// ln u of the uniform u = ((w >> 8) + 1)·2^-24 in (0, 1]: exponent plus an atanh series of the mantissa
fn ln_uniform(w: u32) -> f32 {
    let m = (w >> 8u) + 1u;
    let bits = bitcast<u32>(f32(m));
    var e = i32(bits >> 23u) - 151;
    var f = bitcast<f32>((bits & 0x007FFFFFu) | 0x3F800000u);
    if (f > SQRT_2) {
        f = f * 0.5;
        e = e + 1;
    }
    let s = (f - 1.0) / (f + 1.0);
    let s2 = s * s;
    let series = 1.0 + s2 * (1.0 / 3.0 + s2 * (0.2 + s2 * (1.0 / 7.0)));
    return f32(e) * LN_2 + 2.0 * s * series;
}

// (cos θ, sin θ) of θ = 2π·w/2^32: quarter from the top two bits, Taylor polynomials on ±π/4
fn unit_phasor(w: u32) -> vec2<f32> {
    let phi = (f32((w >> 6u) & 0x00FFFFFFu) * (1.0 / 16777216.0) - 0.5) * (PI / 2.0);
    let p2 = phi * phi;
    let c = 1.0 + p2 * (-0.5 + p2 * (1.0 / 24.0 + p2 * (-1.0 / 720.0 + p2 * (1.0 / 40320.0))));
    let s = phi * (1.0 + p2 * (-1.0 / 6.0 + p2 * (1.0 / 120.0 + p2 * (-1.0 / 5040.0 + p2 * (1.0 / 362880.0)))));
    let h = FRAC_1_SQRT_2;
    var v = vec2<f32>((c - s) * h, (c + s) * h);
    if ((w & 0x40000000u) != 0u) {
        v = j(v);
    }
    if ((w & 0x80000000u) != 0u) {
        v = -v;
    }
    return v;
}

fn gauss_pair(seed: u32, instance_id: u32, step: u32, stream: u32) -> vec2<f32> {
    let w = noise_words(seed, instance_id, step, stream);
    let r = sqrt(-2.0 * ln_uniform(w.x));
    return unit_phasor(w.y) * r;
}

// the phase values (a, b, c) of an αβ vector with no zero sequence
fn phases(v: vec2<f32>) -> vec3<f32> {
    let h = HALF_SQRT_3 * v.y;
    let m = -0.5 * v.x;
    return vec3<f32>(v.x, m + h, m - h);
}

// amplitude-invariant Clarke transform
fn clarke(p: vec3<f32>) -> vec2<f32> {
    return vec2<f32>((2.0 / 3.0) * (p.x - 0.5 * (p.y + p.z)), (p.y - p.z) / SQRT_3);
}

fn measure_voltage(u_applied: vec2<f32>, step: u32) -> vec2<f32> {
    var u = u_applied * P.sensors.u_gain + vec2<f32>(P.sensors.u_offset_v[0], P.sensors.u_offset_v[1]);
    if (u_noise()) {
        u = u + gauss_pair(P.sensors.seed, P.sensors.instance_id, step, STREAM_VOLTAGE) * P.sensors.u_noise_std_v;
    }
    return u;
}

fn measure_current(i_true: vec2<f32>, step: u32) -> vec2<f32> {
    var i = i_true;
    if (P.sensors.phase_errors != 0u) {
        let g = vec3<f32>(P.sensors.i_gain_abc[0], P.sensors.i_gain_abc[1], P.sensors.i_gain_abc[2]);
        let o = vec3<f32>(P.sensors.i_offset_abc_a[0], P.sensors.i_offset_abc_a[1], P.sensors.i_offset_abc_a[2]);
        i = clarke(g * phases(i_true) + o);
    }
    i = i * P.sensors.i_gain + vec2<f32>(P.sensors.i_offset_a[0], P.sensors.i_offset_a[1]);
    if (i_noise()) {
        i = i + gauss_pair(P.sensors.seed, P.sensors.instance_id, step, STREAM_CURRENT) * P.sensors.i_noise_std_a;
    }
    return i;
}
