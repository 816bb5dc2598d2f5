// Twin of src/model/current_model.rs: adjustable model, eq (2), exact for inputs held over T_s.

// φ₁(x) = (eˣ − 1)/x for complex x; series below |x| = 0.25.
fn phi1(x: vec2<f32>) -> vec2<f32> {
    if (norm2(x) < 0.0625) {
        var acc = vec2<f32>(1.0, 0.0);
        for (var n = 8; n >= 2; n = n - 1) {
            acc = vec2<f32>(1.0, 0.0) + cmul(acc, x) * (1.0 / f32(n));
        }
        return acc;
    }
    let e = exp(x.x);
    let em1 = vec2<f32>(e * cos(x.y) - 1.0, e * sin(x.y));
    let d = norm2(x);
    return vec2<f32>((em1.x * x.x + em1.y * x.y) / d, (em1.y * x.x - em1.x * x.y) / d);
}

fn current_model_step(psi: vec2<f32>, i: vec2<f32>, w_e_hat: f32, t_r_hat: f32, t_s: f32) -> vec2<f32> {
    let x = vec2<f32>(-t_s / t_r_hat, w_e_hat * t_s);
    let p = phi1(x);
    let e_at = vec2<f32>(1.0, 0.0) + cmul(x, p);
    let drive = cmul(p, i) * (t_s * P.cm.l_m_h / t_r_hat);
    return cmul(e_at, psi) + drive;
}
