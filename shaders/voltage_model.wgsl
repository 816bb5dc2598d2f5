// Twin of src/model/voltage_model.rs: reference model, eq (1).

// Returns the voltage-model rotor flux; the stator flux (compensated at w_f where that is on) goes
// to L.psi_s (for traces).
fn voltage_model_step(u_prev: vec2<f32>, i_prev: vec2<f32>, i: vec2<f32>, w_f: f32, open: bool) -> vec2<f32> {
    let i_mean = (i_prev + i) * 0.5;
    let emf = u_prev - i_mean * P.vm.r_s_ohm;
    L.psi_s = compensate(integrate(emf), w_f, open);
    return (L.psi_s - i * P.vm.sigma_l_s_h) * P.vm.l_r_over_l_m;
}
