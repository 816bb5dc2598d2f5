// Twin of src/model/compensation.rs: the neuron chain's (C²) and the LPF's (C) compensation at ω̂_f.

// ω̂_f = ω̂_e + (L_m/T̂_r)·(ψ̂_i × i_s)/|ψ̂_i|², previous-sample values
fn flux_frequency(w_e_hat: f32, t_r_hat_s: f32, psi_i: vec2<f32>, i_s: vec2<f32>) -> f32 {
    return w_e_hat + P.vm.comp.l_m_h * cross(psi_i, i_s) / (t_r_hat_s * max(norm2(psi_i), P.vm.comp.psi_floor2));
}

// The compensated stator flux C_b(ω̂_f)ⁿ · raw; open: a start-up aid, not the observer, closes the loop.
fn compensate(raw: vec2<f32>, w_f: f32, open: bool) -> vec2<f32> {
    let w_fade = select(P.vm.comp.w_fade, P.vm.comp.w_fade_open, open);
    let inv_fade_width = select(P.vm.comp.inv_fade_width, P.vm.comp.inv_fade_width_open, open);
    let h_floor = select(P.vm.comp.h_floor, P.vm.comp.h_floor_open, open);
    var c = vec2<f32>(1.0, 0.0);
    if (comp_kind() == COMP_OFF) {
        return raw;
    } else if (comp_kind() == COMP_EXACT) {
        var h = w_f * P.vm.comp.half_t_s;
        h = select(min(h, -h_floor), max(h, h_floor), h >= 0.0);
        c = vec2<f32>(P.vm.comp.re, -P.vm.comp.im * cot(h));
    } else {
        let w = select(min(w_f, -w_fade), max(w_f, w_fade), w_f >= 0.0);
        c = vec2<f32>(1.0, -P.vm.comp.w_c / w);
    }
    let b = min(max((abs(w_f) - w_fade) * inv_fade_width, 0.0), 1.0);
    let one = vec2<f32>(1.0, 0.0);
    var c_n = one + (c - one) * b;
    if (P.vm.comp.squared != 0u) {
        c_n = cmul(c_n, c_n);
    }
    return cmul(c_n, raw);
}

// cot h (h ≠ 0): 1/h − h/3 − h³/45 − 2h⁵/945 − h⁷/4725 below |h| = 0.25, cos h / sin h beyond
fn cot(h: f32) -> f32 {
    if (abs(h) < 0.25) {
        let h2 = h * h;
        let tail = 1.0 / 3.0 + h2 * (1.0 / 45.0 + h2 * (2.0 / 945.0 + h2 * (1.0 / 4725.0)));
        return 1.0 / h - h * tail;
    }
    return cos(h) / sin(h);
}
