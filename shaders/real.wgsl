// Twin of src/model/real.rs: αβ vectors are vec2<f32>; cross, j, cmul, frames and angle wrapping.

// J·x = (−x_β, x_α)
fn j(x: vec2<f32>) -> vec2<f32> {
    return vec2<f32>(-x.y, x.x);
}

// self × o = self_α o_β − self_β o_α
fn cross(a: vec2<f32>, o: vec2<f32>) -> f32 {
    return a.x * o.y - a.y * o.x;
}

fn norm2(a: vec2<f32>) -> f32 {
    return dot(a, a);
}

fn cmul(a: vec2<f32>, o: vec2<f32>) -> vec2<f32> {
    return vec2<f32>(a.x * o.x - a.y * o.y, a.x * o.y + a.y * o.x);
}

// αβ → MT (frame with unit phasor u)
fn to_frame(a: vec2<f32>, u: vec2<f32>) -> vec2<f32> {
    return vec2<f32>(a.x * u.x + a.y * u.y, a.y * u.x - a.x * u.y);
}

// MT → αβ
fn from_frame(a: vec2<f32>, u: vec2<f32>) -> vec2<f32> {
    return vec2<f32>(a.x * u.x - a.y * u.y, a.x * u.y + a.y * u.x);
}

fn is_finite_f(x: f32) -> bool {
    // NaN fails the comparison; ±inf exceeds the largest finite f32
    return abs(x) <= 3.4028235e38;
}

fn is_finite_v(a: vec2<f32>) -> bool {
    return is_finite_f(a.x) && is_finite_f(a.y);
}

fn wrap_angle(x: f32) -> f32 {
    var y = x;
    if (y > PI) {
        y = y - 2.0 * PI;
    }
    if (y < -PI) {
        y = y + 2.0 * PI;
    }
    return y;
}
