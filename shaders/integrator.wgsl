// Twin of src/model/integrator.rs: pure, lpf and the paper's two-neuron integrator.

// One neuron, eq (28): returns z = d − y, then learns y ← y + 2·t1·(d − y).
fn neuron_step(y: ptr<function, vec2<f32>>, rate: f32, d: vec2<f32>) -> vec2<f32> {
    let z = d - *y;
    *y = *y + z * rate;
    return z;
}

fn integrate(e: vec2<f32>) -> vec2<f32> {
    if (integrator_kind() == INTEGRATOR_PURE) {
        S.vm.integrator.x = S.vm.integrator.x + e * P.t_s;
        return S.vm.integrator.x;
    }
    if (integrator_kind() == INTEGRATOR_LPF) {
        S.vm.integrator.x = S.vm.integrator.x * P.vm.integrator.lpf_decay + e * P.vm.integrator.lpf_gain;
        return S.vm.integrator.x;
    }
    var y1 = S.vm.integrator.n1.y;
    let z1 = neuron_step(&y1, P.vm.integrator.n1.rate, e);
    S.vm.integrator.n1.y = y1;
    S.vm.integrator.x = S.vm.integrator.x + z1 * P.t_s;
    var y2 = S.vm.integrator.n2.y;
    let z2 = neuron_step(&y2, P.vm.integrator.n2.rate, S.vm.integrator.x);
    S.vm.integrator.n2.y = y2;
    return z2;
}
