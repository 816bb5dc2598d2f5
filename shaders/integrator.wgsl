// Twin of src/model/integrator.rs: pure, lpf and the paper's two-neuron integrator.

// One neuron, eq (28): returns z = d − y, then learns y ← y + 2·t1·(d − y).
fn neuron_step(y: ptr<function, vec2<f32>>, rate: f32, d: vec2<f32>) -> vec2<f32> {
    let z = d - *y;
    *y = *y + z * rate;
    return z;
}

fn integrate(e: vec2<f32>) -> vec2<f32> {
    if (integrator_kind() == INTEGRATOR_PURE) {
        S.integ.x = S.integ.x + e * P.t_s;
        return S.integ.x;
    }
    if (integrator_kind() == INTEGRATOR_LPF) {
        S.integ.x = S.integ.x * P.integ.lpf_decay + e * P.integ.lpf_gain;
        return S.integ.x;
    }
    var y1 = S.integ.n1.y;
    let z1 = neuron_step(&y1, P.integ.n1.rate, e);
    S.integ.n1.y = y1;
    S.integ.x = S.integ.x + z1 * P.t_s;
    var y2 = S.integ.n2.y;
    let z2 = neuron_step(&y2, P.integ.n2.rate, S.integ.x);
    S.integ.n2.y = y2;
    return z2;
}
