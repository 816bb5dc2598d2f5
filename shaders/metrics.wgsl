// Twin of src/model/metrics.rs: online metrics and divergence.

struct Sample {
    w_ref: f32,
    w_m: f32,
    w_m_hat: f32,
    psi_plant: f32,
    psi_v: f32,
    psi_i: f32,
    i_s: f32,
    finite: bool,
}

fn flush_window() {
    let w = S.win_open;
    S.win_speed_err[w] = S.open_speed_err;
    S.win_est_err[w] = S.open_est_err;
    S.win_ref_abs[w] = S.open_ref_abs;
    S.win_flux_err[w] = S.open_flux_err;
    S.win_n[w] = S.open_n;
    S.open_speed_err = 0.0;
    S.open_est_err = 0.0;
    S.open_ref_abs = 0.0;
    S.open_flux_err = 0.0;
    S.open_n = 0u;
    S.win_open = S.win_open + 1u;
    if (S.win_open < P.n_windows) {
        S.open_start = P.win_start[S.win_open];
        S.open_end = P.win_end[S.win_open];
    } else {
        S.open_start = 0xFFFFFFFFu;
        S.open_end = 0xFFFFFFFFu;
    }
}

// Returns false once the instance has diverged.
fn metrics_step(k: u32, s: Sample) -> bool {
    let ratio = max(max(max(abs(s.w_m), abs(s.w_m_hat)) * P.inv_bound_speed, max(max(s.psi_plant, s.psi_v), s.psi_i) * P.inv_bound_flux), s.i_s * P.inv_bound_current);
    S.peak_ratio = max(S.peak_ratio, ratio);
    var reason = DIV_NONE;
    if (!s.finite) {
        reason = DIV_NON_FINITE;
    } else if (abs(s.w_m) > P.bound_speed || abs(s.w_m_hat) > P.bound_speed) {
        reason = DIV_SPEED;
    } else if (s.psi_plant > P.bound_flux || s.psi_v > P.bound_flux || s.psi_i > P.bound_flux) {
        reason = DIV_FLUX;
    } else if (s.i_s > P.bound_current) {
        reason = DIV_CURRENT;
    }
    if (reason != DIV_NONE) {
        S.diverged = reason;
        S.diverged_step = k;
        return false;
    }
    let speed_err = abs(s.w_m - s.w_ref);
    let est_err = abs(s.w_m_hat - s.w_m);
    let flux_err = abs(s.psi_v - s.psi_plant);
    if (k >= S.open_start) {
        S.open_speed_err = S.open_speed_err + speed_err;
        S.open_est_err = S.open_est_err + est_err;
        S.open_ref_abs = S.open_ref_abs + abs(s.w_ref);
        S.open_flux_err = S.open_flux_err + flux_err;
        S.open_n = S.open_n + 1u;
        // flush_window() after the window's last sample: run_chunk ends its inner loop there
    }
    if (k >= P.startup_step) {
        S.n_after = S.n_after + 1u;
        S.speed_err_sq = S.speed_err_sq + speed_err * speed_err;
        S.est_err_sq = S.est_err_sq + est_err * est_err;
        S.flux_err_sq = S.flux_err_sq + flux_err * flux_err;
        S.speed_err_max = max(S.speed_err_max, speed_err);
        S.est_err_max = max(S.est_err_max, est_err);
    }
    return true;
}
