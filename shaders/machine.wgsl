// Twin of src/model/machine.rs: the plant, RK4 with inputs held over the step.

// PlantState (i_s, psi_r, psi_s: vec2<f32>; w_m) is generated from src/model/machine.rs (`PlantSaved`).

fn torque(x: PlantState) -> f32 {
    if (plant_saturated()) {
        return 1.5 * P.plant.pole_pairs * cross(x.psi_s, x.i_s);
    }
    return P.plant.torque_gain * cross(x.psi_r, x.i_s);
}

fn stator_flux(x: PlantState) -> vec2<f32> {
    if (plant_saturated()) {
        return x.psi_s;
    }
    return x.i_s * P.plant.sigma_l_s_h + x.psi_r * P.plant.l_m_over_l_r;
}

// braked: a holding brake keeps ω_m
fn plant_derivatives(x: PlantState, u_s: vec2<f32>, t_load_nm: f32, braked: bool) -> PlantState {
    let w_e = P.plant.pole_pairs * x.w_m;
    let d_psi_r = x.i_s * P.plant.l_m_over_t_r - x.psi_r * P.plant.inv_t_r + j(x.psi_r) * w_e;
    let d_i_s = (u_s - x.i_s * P.plant.r_s_ohm - d_psi_r * P.plant.l_m_over_l_r) * P.plant.inv_sigma_l_s;
    let d_w_m = select((torque(x) - t_load_nm - P.plant.b_nms * x.w_m) * P.plant.inv_j, 0.0, braked);
    return PlantState(d_i_s, d_psi_r, x.psi_s, d_w_m);
}

fn axpy(x: PlantState, h: f32, d: PlantState) -> PlantState {
    return PlantState(x.i_s + d.i_s * h, x.psi_r + d.psi_r * h, x.psi_s, x.w_m + d.w_m * h);
}

// x^n by repeated squaring (the saturation curve's integer exponent, at most 15: four bits)
fn powi(x: f32, n: u32) -> f32 {
    var r = 1.0;
    var b = x;
    for (var bit = 0u; bit < 4u; bit = bit + 1u) {
        if (((n >> bit) & 1u) == 1u) {
            r = r * b;
        }
        b = b * b;
    }
    return r;
}

// The saturated machine's Γ model: flux states psi_s, psi_rr = γ·ψ_r, and w_m.
struct GammaState {
    psi_s: vec2<f32>,
    psi_rr: vec2<f32>,
    w_m: f32,
}

fn gamma_axpy(g: GammaState, h: f32, d: GammaState) -> GammaState {
    return GammaState(g.psi_s + d.psi_s * h, g.psi_rr + d.psi_rr * h, g.w_m + d.w_m * h);
}

// 1/L_M(|ψ_s|) = (1 + (β·|ψ_s|)^S)/L_u
fn inverse_magnetising_inductance(psi_s: vec2<f32>) -> f32 {
    return (1.0 + powi(P.plant.sat_beta * length(psi_s), P.plant.sat_exponent)) * P.plant.inv_l_unsat;
}

// i_R = (ψ_R − ψ_s)/L_σ
fn gamma_rotor_current(g: GammaState) -> vec2<f32> {
    return (g.psi_rr - g.psi_s) * P.plant.inv_l_sigma;
}

// i_s = ψ_s/L_M(|ψ_s|) − i_R
fn gamma_stator_current(g: GammaState) -> vec2<f32> {
    return g.psi_s * inverse_magnetising_inductance(g.psi_s) - gamma_rotor_current(g);
}

fn gamma_derivatives(g: GammaState, u_s: vec2<f32>, t_load_nm: f32, braked: bool) -> GammaState {
    let i_rr = gamma_rotor_current(g);
    let i_s = g.psi_s * inverse_magnetising_inductance(g.psi_s) - i_rr;
    let w_e = P.plant.pole_pairs * g.w_m;
    let d_psi_s = u_s - i_s * P.plant.r_s_ohm;
    let d_psi_rr = j(g.psi_rr) * w_e - i_rr * P.plant.r_rr_ohm;
    let t_e = 1.5 * P.plant.pole_pairs * cross(g.psi_s, i_s);
    let d_w_m = select((t_e - t_load_nm - P.plant.b_nms * g.w_m) * P.plant.inv_j, 0.0, braked);
    return GammaState(d_psi_s, d_psi_rr, d_w_m);
}

fn saturated_rk4_step(x: PlantState, u_s: vec2<f32>, t_load_nm: f32, h: f32, braked: bool) -> PlantState {
    let g = GammaState(x.psi_s, x.psi_r * P.plant.gamma, x.w_m);
    let half = h * 0.5;
    let k1 = gamma_derivatives(g, u_s, t_load_nm, braked);
    let k2 = gamma_derivatives(gamma_axpy(g, half, k1), u_s, t_load_nm, braked);
    let k3 = gamma_derivatives(gamma_axpy(g, half, k2), u_s, t_load_nm, braked);
    let k4 = gamma_derivatives(gamma_axpy(g, h, k3), u_s, t_load_nm, braked);
    let sixth = h / 6.0;
    let next = GammaState(
        g.psi_s + (k1.psi_s + k2.psi_s * 2.0 + k3.psi_s * 2.0 + k4.psi_s) * sixth,
        g.psi_rr + (k1.psi_rr + k2.psi_rr * 2.0 + k3.psi_rr * 2.0 + k4.psi_rr) * sixth,
        g.w_m + (k1.w_m + 2.0 * k2.w_m + 2.0 * k3.w_m + k4.w_m) * sixth,
    );
    return PlantState(gamma_stator_current(next), next.psi_rr * P.plant.inv_gamma, next.psi_s, next.w_m);
}

fn plant_rk4_step(x: PlantState, u_s: vec2<f32>, t_load_nm: f32, h: f32, braked: bool) -> PlantState {
    if (plant_saturated()) {
        return saturated_rk4_step(x, u_s, t_load_nm, h, braked);
    }
    let half = h * 0.5;
    let k1 = plant_derivatives(x, u_s, t_load_nm, braked);
    let k2 = plant_derivatives(axpy(x, half, k1), u_s, t_load_nm, braked);
    let k3 = plant_derivatives(axpy(x, half, k2), u_s, t_load_nm, braked);
    let k4 = plant_derivatives(axpy(x, h, k3), u_s, t_load_nm, braked);
    let sixth = h / 6.0;
    return PlantState(
        x.i_s + (k1.i_s + k2.i_s * 2.0 + k3.i_s * 2.0 + k4.i_s) * sixth,
        x.psi_r + (k1.psi_r + k2.psi_r * 2.0 + k3.psi_r * 2.0 + k4.psi_r) * sixth,
        x.psi_s,
        x.w_m + (k1.w_m + 2.0 * k2.w_m + 2.0 * k3.w_m + k4.w_m) * sixth,
    );
}
