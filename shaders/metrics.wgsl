// Twin of src/model/metrics.rs: online metrics, the outcome class's window sums, and the stops.

struct Sample {
    w_ref: f32,
    w_m: f32,
    w_m_hat: f32,
    psi_plant: f32,
    psi_v: f32,
    psi_i: f32,
    i_s: f32,
    finite: bool,
    start_stop: u32,
    tr_active: bool,
}

fn open_window(w: u32) {
    S.open_start = P.win_start[w];
    S.open_end = P.win_end[w];
    S.open_mid = S.open_start + (S.open_end - S.open_start) / 2u;
}

fn flush_window() {
    let w = S.win_open;
    S.win_speed_err[w] = S.open_speed_err;
    S.win_est_err[w] = S.open_est_err;
    S.win_ref_abs[w] = S.open_ref_abs;
    S.win_flux_err[w] = S.open_flux_err;
    S.win_n[w] = S.open_n;
    S.win_err_sum[w] = S.open_err_sum;
    S.win_r_min[w] = S.open_r_min;
    S.win_r_max[w] = S.open_r_max;
    S.last_est_max_early = S.open_est_max_early;
    S.last_est_max_late = S.open_est_max_late;
    S.last_w_sum = S.open_w_sum;
    S.last_ref_sum = S.open_ref_sum;
    S.last_cross_n = S.open_cross_n;
    S.last_cross_first = S.open_cross_first;
    S.last_cross_last = S.open_cross_last;
    S.open_speed_err = 0.0;
    S.open_est_err = 0.0;
    S.open_ref_abs = 0.0;
    S.open_flux_err = 0.0;
    S.open_n = 0u;
    S.open_err_sum = 0.0;
    S.open_r_min = OFF_BOUND;
    S.open_r_max = -OFF_BOUND;
    S.open_est_max_early = 0.0;
    S.open_est_max_late = 0.0;
    S.open_w_sum = 0.0;
    S.open_ref_sum = 0.0;
    S.open_cross_n = 0.0;
    S.open_cross_first = 0.0;
    S.open_cross_last = 0.0;
    S.win_open = S.win_open + 1u;
    if (S.win_open < P.n_windows) {
        open_window(S.win_open);
    } else {
        S.open_start = 0xFFFFFFFFu;
        S.open_end = 0xFFFFFFFFu;
        S.open_mid = 0xFFFFFFFFu;
    }
}

// Returns false once the instance has stopped (a bound, a trip, the start's timeout).
fn metrics_step(k: u32, s: Sample) -> bool {
    let ratio = max(max(max(abs(s.w_m), abs(s.w_m_hat)) * P.inv_bound_speed, max(max(s.psi_plant, s.psi_v), s.psi_i) * P.inv_bound_flux), s.i_s * P.inv_bound_current);
    S.peak_ratio = max(S.peak_ratio, ratio);
    // the first that applies: a runaway, then a trip, then a bound beyond the trips, then the start
    var reason = STOP_NONE;
    if (!s.finite) {
        reason = STOP_NON_FINITE;
    } else if (abs(s.w_m) > P.bound_speed || abs(s.w_m_hat) > P.bound_speed) {
        reason = STOP_SPEED;
    } else if (s.i_s > P.i_trip) {
        reason = STOP_OVER_CURRENT;
    } else if (s.psi_plant > P.psi_max) {
        reason = STOP_OVER_FLUX;
    } else if (s.psi_plant > P.bound_flux || s.psi_v > P.bound_flux || s.psi_i > P.bound_flux) {
        reason = STOP_FLUX;
    } else if (s.i_s > P.bound_current) {
        reason = STOP_CURRENT;
    } else {
        reason = s.start_stop;
    }
    if (reason != STOP_NONE) {
        S.diverged = reason;
        S.diverged_step = k;
        return false;
    }
    let speed_err = abs(s.w_m - s.w_ref);
    let est_err = abs(s.w_m_hat - s.w_m);
    let flux_err = abs(s.psi_v - s.psi_plant);
    // the outcome class's speed error and its Schmitt trigger on the high-passed error
    var r = s.w_m - s.w_ref;
    if (mode() == MODE_REPLAY) {
        r = s.w_m_hat - s.w_m;
    }
    let hp = r - S.hp_lp;
    S.hp_lp = S.hp_lp + P.hp_rate * hp;
    let up = hp > P.hysteresis;
    let down = -hp > P.hysteresis;
    let flip = (up && S.schmitt < 0.0) || (down && S.schmitt > 0.0);
    S.schmitt = select(select(S.schmitt, -1.0, down), 1.0, up);
    if (s.tr_active) {
        S.tr_active_n = S.tr_active_n + 1.0;
    }
    if (k >= S.open_start) {
        S.open_speed_err = S.open_speed_err + speed_err;
        S.open_est_err = S.open_est_err + est_err;
        S.open_ref_abs = S.open_ref_abs + abs(s.w_ref);
        S.open_flux_err = S.open_flux_err + flux_err;
        S.open_err_sum = S.open_err_sum + r;
        S.open_r_min = min(S.open_r_min, r);
        S.open_r_max = max(S.open_r_max, r);
        S.open_w_sum = S.open_w_sum + s.w_m;
        S.open_ref_sum = S.open_ref_sum + s.w_ref;
        if (k >= S.open_mid) {
            S.open_est_max_late = max(S.open_est_max_late, est_err);
        } else {
            S.open_est_max_early = max(S.open_est_max_early, est_err);
        }
        if (flip) {
            let at = f32(k - S.open_start);
            if (S.open_cross_n < 0.5) {
                S.open_cross_first = at;
            }
            S.open_cross_last = at;
            S.open_cross_n = S.open_cross_n + 1.0;
        }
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
