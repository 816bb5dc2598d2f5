// Twin of src/model/tr_id.rs: T_r identification, law (21) (paper, paper_literal), the coupled baseline
// and the correlation law (tr_correlation.wgsl).

// returns whether T̂_r adapted at this sample
fn tr_id_step(k: u32, psi_v: vec2<f32>, psi_i: vec2<f32>, i_mean: vec2<f32>, i_s: vec2<f32>, field: vec2<f32>, inj_sin: f32,
              w_f: f32, open: bool, w_err: f32, t_s: f32) -> bool {
    let learning = k >= P.trid.start_step;
    var adapted = false;
    if (tr_method() == TRID_PAPER || tr_method() == TRID_PAPER_LITERAL) {
        // eq (8), exact for i_sM held over the sample
        let i_sm = dot(i_s, field);
        let decay = exp_small(-t_s / S.trid.t_r_hat_s);
        S.trid.psi_mag_hat_wb = decay * S.trid.psi_mag_hat_wb + (1.0 - decay) * P.trid.l_m_h * i_sm;
        var psi_ref = length(psi_v);
        if (tr_method() == TRID_PAPER_LITERAL) {
            psi_ref = psi_ref + P.trid.literal_amp_wb * inj_sin;
        }
        if (learning && psi_ref > P.trid.freeze_flux_wb && S.trid.psi_mag_hat_wb > P.trid.freeze_flux_wb) {
            adapted = true;
            let eps = 1.0 / psi_ref - 1.0 / S.trid.psi_mag_hat_wb;
            S.trid.integral = S.trid.integral + P.trid.ki * eps * t_s;
            S.trid.integral = min(max(S.trid.integral, P.trid.t_r_min_s - P.trid.t_r_hat0_s), P.trid.t_r_max_s - P.trid.t_r_hat0_s);
            S.trid.t_r_hat_s = min(max(P.trid.t_r_hat0_s + P.trid.kp * eps + S.trid.integral, P.trid.t_r_min_s), P.trid.t_r_max_s);
        }
    } else if (tr_method() == TRID_CORRELATION) {
        let floor = P.trid.freeze_flux_wb * P.trid.freeze_flux_wb;
        let enabled = learning && norm2(psi_v) > floor && norm2(psi_i) > floor;
        let r = correlation_step(psi_v, psi_i, i_mean, i_s, w_f, open, w_err, S.trid.t_r_hat_s, t_s, enabled);
        if (r.y != 0.0) {
            adapted = true;
            S.trid.t_r_hat_s = min(max(S.trid.t_r_hat_s + r.x, P.trid.t_r_min_s), P.trid.t_r_max_s);
        }
    } else if (tr_method() == TRID_COUPLED) {
        let psi_i2 = norm2(psi_i);
        let floor = P.trid.freeze_flux_wb * P.trid.freeze_flux_wb;
        if (learning && psi_i2 > floor && norm2(psi_v) > floor) {
            adapted = true;
            let err = dot(psi_v - psi_i, psi_i - i_s * P.trid.l_m_h) / psi_i2;
            let rho0 = 1.0 / P.trid.t_r_hat0_s;
            let rho_min = 1.0 / P.trid.t_r_max_s;
            let rho_max = 1.0 / P.trid.t_r_min_s;
            S.trid.integral = S.trid.integral - P.trid.ki * err * t_s;
            S.trid.integral = min(max(S.trid.integral, rho_min - rho0), rho_max - rho0);
            let rho = min(max(rho0 - P.trid.kp * err + S.trid.integral, rho_min), rho_max);
            S.trid.t_r_hat_s = 1.0 / rho;
        }
    }
    return adapted;
}

// eˣ for the small x = −T_s/T̂_r of eq (8): 1 + x·(1 + x/2! + … + x⁷/8!) below |x| = 1/32, else exp
fn exp_small(x: f32) -> f32 {
    if (abs(x) < 1.0 / 32.0) {
        var phi = 1.0;
        for (var n = 8; n >= 2; n = n - 1) {
            phi = 1.0 + phi * x * (1.0 / f32(n));
        }
        return 1.0 + x * phi;
    }
    return exp(x);
}
