// Twin of src/model/integrator.rs: pure, lpf and the paper's two-neuron integrator.

// One neuron, eq (28): returns z = d − y, then learns y ← y + 2·t1·(d − y).
fn neuron_step(y: ptr<function, vec2<f32>>, d: vec2<f32>) -> vec2<f32> {
    let z = d - *y;
    *y = *y + z * P.neuron_rate;
    return z;
}

fn integrate(e: vec2<f32>) -> vec2<f32> {
    if (integrator_kind() == INTEGRATOR_PURE) {
        S.integ_x = S.integ_x + e * P.t_s;
        return S.integ_x;
    }
    if (integrator_kind() == INTEGRATOR_LPF) {
        S.integ_x = S.integ_x * P.lpf_decay + e * P.lpf_gain;
        return S.integ_x;
    }
    var y1 = S.n1_y;
    let z1 = neuron_step(&y1, e);
    S.n1_y = y1;
    S.integ_x = S.integ_x + z1 * P.t_s;
    var y2 = S.n2_y;
    let z2 = neuron_step(&y2, S.integ_x);
    S.n2_y = y2;
    return z2;
}
