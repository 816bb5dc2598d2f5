// Twin of src/model/machine.rs: the plant, RK4 with inputs held over the step.

// PlantState (i_s, psi_r: vec2<f32>; w_m) is generated from src/model/machine.rs (`PlantSaved`).

fn torque(x: PlantState) -> f32 {
    return P.plant.torque_gain * cross(x.psi_r, x.i_s);
}

// braked: a holding brake keeps ω_m
fn plant_derivatives(x: PlantState, u_s: vec2<f32>, t_load_nm: f32, braked: bool) -> PlantState {
    let w_e = P.plant.pole_pairs * x.w_m;
    let d_psi_r = x.i_s * P.plant.l_m_over_t_r - x.psi_r * P.plant.inv_t_r + j(x.psi_r) * w_e;
    let d_i_s = (u_s - x.i_s * P.plant.r_s_ohm - d_psi_r * P.plant.l_m_over_l_r) * P.plant.inv_sigma_l_s;
    let d_w_m = select((torque(x) - t_load_nm - P.plant.b_nms * x.w_m) * P.plant.inv_j, 0.0, braked);
    return PlantState(d_i_s, d_psi_r, d_w_m);
}

fn axpy(x: PlantState, h: f32, d: PlantState) -> PlantState {
    return PlantState(x.i_s + d.i_s * h, x.psi_r + d.psi_r * h, x.w_m + d.w_m * h);
}

fn plant_rk4_step(x: PlantState, u_s: vec2<f32>, t_load_nm: f32, h: f32, braked: bool) -> PlantState {
    let half = h * 0.5;
    let k1 = plant_derivatives(x, u_s, t_load_nm, braked);
    let k2 = plant_derivatives(axpy(x, half, k1), u_s, t_load_nm, braked);
    let k3 = plant_derivatives(axpy(x, half, k2), u_s, t_load_nm, braked);
    let k4 = plant_derivatives(axpy(x, h, k3), u_s, t_load_nm, braked);
    let sixth = h / 6.0;
    return PlantState(
        x.i_s + (k1.i_s + k2.i_s * 2.0 + k3.i_s * 2.0 + k4.i_s) * sixth,
        x.psi_r + (k1.psi_r + k2.psi_r * 2.0 + k3.psi_r * 2.0 + k4.psi_r) * sixth,
        x.w_m + (k1.w_m + 2.0 * k2.w_m + 2.0 * k3.w_m + k4.w_m) * sixth,
    );
}
