// Twin of src/model/sensors.rs: the counter-based noise generator and the measurements.

const STREAM_VOLTAGE: u32 = 0u;
const STREAM_CURRENT: u32 = 1u;

fn pcg_hash(x: u32) -> u32 {
    let state = x * 747796405u + 2891336453u;
    let word = ((state >> ((state >> 28u) + 4u)) ^ state) * 277803737u;
    return (word >> 22u) ^ word;
}

fn noise_words(seed: u32, instance_id: u32, step: u32, stream: u32) -> vec2<u32> {
    let h = pcg_hash(seed ^ pcg_hash(instance_id ^ pcg_hash(step ^ pcg_hash(stream))));
    return vec2<u32>(pcg_hash(h), pcg_hash(h ^ 0x9E3779B9u));
}

fn gauss_pair(seed: u32, instance_id: u32, step: u32, stream: u32) -> vec2<f32> {
    let w = noise_words(seed, instance_id, step, stream);
    let scale = 1.0 / 16777216.0;
    let u1 = f32((w.x >> 8u) + 1u) * scale;
    let u2 = f32(w.y >> 8u) * scale;
    let r = sqrt(-2.0 * log(u1));
    let angle = (u2 + u2 - 1.0) * PI;
    return vec2<f32>(r * cos(angle), r * sin(angle));
}

fn measure_voltage(u_applied: vec2<f32>, step: u32) -> vec2<f32> {
    var u = u_applied * P.u_gain + vec2<f32>(P.u_offset_alpha_v, P.u_offset_beta_v);
    if (P.u_noise_std_v > 0.0) {
        u = u + gauss_pair(P.seed, P.instance_id, step, STREAM_VOLTAGE) * P.u_noise_std_v;
    }
    return u;
}

fn measure_current(i_true: vec2<f32>, step: u32) -> vec2<f32> {
    var i = i_true * P.i_gain + vec2<f32>(P.i_offset_alpha_a, P.i_offset_beta_a);
    if (P.i_noise_std_a > 0.0) {
        i = i + gauss_pair(P.seed, P.instance_id, step, STREAM_CURRENT) * P.i_noise_std_a;
    }
    return i;
}
