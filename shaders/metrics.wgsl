// Twin of src/model/metrics.rs: online metrics, the outcome class's window sums, and the stops.

struct Sample {
    w_ref: f32,
    w_m: f32,
    w_m_hat: f32,
    psi_plant: f32,
    psi_v: f32,
    psi_i: f32,
    i_s: f32,
    t_r_hat: f32,
    finite: bool,
    start_stop: u32,
    tr_active: bool,
    i_t_ref: f32,
    i_limited: bool,
    u_limited: bool,
}

fn open_window(w: u32) {
    S.metrics.open_start = P.metrics.win_start[w];
    S.metrics.open_end = P.metrics.win_end[w];
    S.metrics.open_mid = S.metrics.open_start + (S.metrics.open_end - S.metrics.open_start) / 2u;
}

// A trigger's dominant frequency in cycles per sample (0 for fewer than three transitions).
fn cycles_per_sample(n: f32, first: f32, last: f32) -> f32 {
    if (n > 2.5 && last > first) {
        let span = last - first;
        return (n - 1.0) / (span + span);
    }
    return 0.0;
}

fn flush_window() {
    let w = S.metrics.win_open;
    S.metrics.win_speed_err[w] = S.metrics.open_speed_err;
    S.metrics.win_est_err[w] = S.metrics.open_est_err;
    S.metrics.win_ref_abs[w] = S.metrics.open_ref_abs;
    S.metrics.win_flux_err[w] = S.metrics.open_flux_err;
    S.metrics.win_n[w] = S.metrics.open_n;
    S.metrics.win_err_sum[w] = S.metrics.open_err_sum;
    S.metrics.win_r_min[w] = S.metrics.open_r_min;
    S.metrics.win_r_max[w] = S.metrics.open_r_max;
    S.metrics.win_ref_sum[w] = S.metrics.open_ref_sum;
    S.metrics.win_est_max_early[w] = S.metrics.open_est_max_early;
    S.metrics.win_est_max_late[w] = S.metrics.open_est_max_late;
    S.metrics.win_cycle[w] = cycles_per_sample(S.metrics.open_cross_n, S.metrics.open_cross_first, S.metrics.open_cross_last);
    S.metrics.win_est_cycle[w] = cycles_per_sample(S.metrics.open_ecross_n, S.metrics.open_ecross_first, S.metrics.open_ecross_last);
    S.metrics.win_est_pp[w] = S.metrics.open_e_max - S.metrics.open_e_min;
    S.metrics.win_r_pp_late[w] = S.metrics.open_r_max_late - S.metrics.open_r_min_late;
    S.metrics.win_e_pp_late[w] = S.metrics.open_e_max_late - S.metrics.open_e_min_late;
    S.metrics.win_p2_w[w] = S.metrics.open_p2_w;
    S.metrics.win_p2_i[w] = S.metrics.open_p2_i;
    S.metrics.win_psi[w] = S.metrics.open_psi;
    S.metrics.win_i_lim[w] = S.metrics.open_i_lim;
    S.metrics.win_u_lim[w] = S.metrics.open_u_lim;
    S.metrics.win_tr_early[w] = S.metrics.open_tr_early;
    S.metrics.win_tr_late[w] = S.metrics.open_tr_late;
    S.metrics.open_speed_err = 0.0;
    S.metrics.open_est_err = 0.0;
    S.metrics.open_ref_abs = 0.0;
    S.metrics.open_flux_err = 0.0;
    S.metrics.open_n = 0u;
    S.metrics.open_err_sum = 0.0;
    S.metrics.open_r_min = OFF_BOUND;
    S.metrics.open_r_max = -OFF_BOUND;
    S.metrics.open_ref_sum = 0.0;
    S.metrics.open_est_max_early = 0.0;
    S.metrics.open_est_max_late = 0.0;
    S.metrics.open_cross_n = 0.0;
    S.metrics.open_cross_first = 0.0;
    S.metrics.open_cross_last = 0.0;
    S.metrics.open_e_min = OFF_BOUND;
    S.metrics.open_e_max = -OFF_BOUND;
    S.metrics.open_ecross_n = 0.0;
    S.metrics.open_ecross_first = 0.0;
    S.metrics.open_ecross_last = 0.0;
    S.metrics.open_p2_w = 0.0;
    S.metrics.open_p2_i = 0.0;
    S.metrics.open_psi = 0.0;
    S.metrics.open_i_lim = 0.0;
    S.metrics.open_u_lim = 0.0;
    S.metrics.open_tr_early = 0.0;
    S.metrics.open_tr_late = 0.0;
    S.metrics.open_r_min_late = OFF_BOUND;
    S.metrics.open_r_max_late = -OFF_BOUND;
    S.metrics.open_e_min_late = OFF_BOUND;
    S.metrics.open_e_max_late = -OFF_BOUND;
    S.metrics.win_open = S.metrics.win_open + 1u;
    if (S.metrics.win_open < P.metrics.n_windows) {
        open_window(S.metrics.win_open);
    } else {
        S.metrics.open_start = 0xFFFFFFFFu;
        S.metrics.open_end = 0xFFFFFFFFu;
        S.metrics.open_mid = 0xFFFFFFFFu;
    }
}

// Returns false once the instance has stopped (a bound, a trip, the start's timeout).
fn metrics_step(k: u32, s: Sample) -> bool {
    let ratio = max(max(max(abs(s.w_m), abs(s.w_m_hat)) * P.metrics.inv_bound_speed, max(max(s.psi_plant, s.psi_v), s.psi_i) * P.metrics.inv_bound_flux), s.i_s * P.metrics.inv_bound_current);
    S.metrics.peak_ratio = max(S.metrics.peak_ratio, ratio);
    // the first that applies: a runaway, then a trip, then a bound beyond the trips, then the start
    var reason = STOP_NONE;
    if (!s.finite) {
        reason = STOP_NON_FINITE;
    } else if (abs(s.w_m) > P.metrics.bound_speed || abs(s.w_m_hat) > P.metrics.bound_speed) {
        reason = STOP_SPEED;
    } else if (s.i_s > P.metrics.i_trip) {
        reason = STOP_OVER_CURRENT;
    } else if (s.psi_plant > P.metrics.psi_max) {
        reason = STOP_OVER_FLUX;
    } else if (s.psi_plant > P.metrics.bound_flux || s.psi_v > P.metrics.bound_flux || s.psi_i > P.metrics.bound_flux) {
        reason = STOP_FLUX;
    } else if (s.i_s > P.metrics.bound_current) {
        reason = STOP_CURRENT;
    } else {
        reason = s.start_stop;
    }
    if (reason != STOP_NONE) {
        S.metrics.diverged = reason;
        S.metrics.diverged_step = k;
        return false;
    }
    let speed_err = abs(s.w_m - s.w_ref);
    let est_err = abs(s.w_m_hat - s.w_m);
    let flux_err = abs(s.psi_v - s.psi_plant);
    // the outcome class's speed error and its Schmitt trigger on the high-passed error; the estimate
    // against the reference and its own trigger
    var r = s.w_m - s.w_ref;
    if (mode() == MODE_REPLAY) {
        r = s.w_m_hat - s.w_m;
    }
    let e = s.w_m_hat - s.w_ref;
    let hp = r - S.metrics.hp_lp;
    S.metrics.hp_lp = S.metrics.hp_lp + P.metrics.hp_rate * hp;
    let up = hp > P.metrics.hysteresis;
    let down = -hp > P.metrics.hysteresis;
    let flip = (up && S.metrics.schmitt < 0.0) || (down && S.metrics.schmitt > 0.0);
    S.metrics.schmitt = select(select(S.metrics.schmitt, -1.0, down), 1.0, up);
    let ehp = e - S.metrics.ehp_lp;
    S.metrics.ehp_lp = S.metrics.ehp_lp + P.metrics.hp_rate * ehp;
    let eup = ehp > P.metrics.hysteresis;
    let edown = -ehp > P.metrics.hysteresis;
    let eflip = (eup && S.metrics.eschmitt < 0.0) || (edown && S.metrics.eschmitt > 0.0);
    S.metrics.eschmitt = select(select(S.metrics.eschmitt, -1.0, edown), 1.0, eup);
    // the sample-rate components: |Δ²x|/4 is a (−1)^k oscillation's amplitude
    let p2_w = abs(s.w_m_hat - (S.metrics.w_hat_1 + S.metrics.w_hat_1) + S.metrics.w_hat_2) * 0.25;
    let p2_i = abs(s.i_t_ref - (S.metrics.i_t_1 + S.metrics.i_t_1) + S.metrics.i_t_2) * 0.25;
    S.metrics.w_hat_2 = S.metrics.w_hat_1;
    S.metrics.w_hat_1 = s.w_m_hat;
    S.metrics.i_t_2 = S.metrics.i_t_1;
    S.metrics.i_t_1 = s.i_t_ref;
    if (s.tr_active) {
        S.metrics.tr_active_n = S.metrics.tr_active_n + 1.0;
    }
    if (k >= S.metrics.open_start) {
        S.metrics.open_speed_err = S.metrics.open_speed_err + speed_err;
        S.metrics.open_est_err = S.metrics.open_est_err + est_err;
        S.metrics.open_ref_abs = S.metrics.open_ref_abs + abs(s.w_ref);
        S.metrics.open_flux_err = S.metrics.open_flux_err + flux_err;
        S.metrics.open_err_sum = S.metrics.open_err_sum + r;
        S.metrics.open_r_min = min(S.metrics.open_r_min, r);
        S.metrics.open_r_max = max(S.metrics.open_r_max, r);
        S.metrics.open_ref_sum = S.metrics.open_ref_sum + s.w_ref;
        S.metrics.open_e_min = min(S.metrics.open_e_min, e);
        S.metrics.open_e_max = max(S.metrics.open_e_max, e);
        S.metrics.open_p2_w = S.metrics.open_p2_w + p2_w;
        S.metrics.open_p2_i = S.metrics.open_p2_i + p2_i;
        S.metrics.open_psi = S.metrics.open_psi + s.psi_plant;
        if (s.i_limited) {
            S.metrics.open_i_lim = S.metrics.open_i_lim + 1.0;
        }
        if (s.u_limited) {
            S.metrics.open_u_lim = S.metrics.open_u_lim + 1.0;
        }
        if (k >= S.metrics.open_mid) {
            S.metrics.open_est_max_late = max(S.metrics.open_est_max_late, est_err);
            S.metrics.open_tr_late = S.metrics.open_tr_late + s.t_r_hat;
            S.metrics.open_r_min_late = min(S.metrics.open_r_min_late, r);
            S.metrics.open_r_max_late = max(S.metrics.open_r_max_late, r);
            S.metrics.open_e_min_late = min(S.metrics.open_e_min_late, e);
            S.metrics.open_e_max_late = max(S.metrics.open_e_max_late, e);
        } else {
            S.metrics.open_est_max_early = max(S.metrics.open_est_max_early, est_err);
            S.metrics.open_tr_early = S.metrics.open_tr_early + s.t_r_hat;
        }
        let at = f32(k - S.metrics.open_start);
        if (flip) {
            if (S.metrics.open_cross_n < 0.5) {
                S.metrics.open_cross_first = at;
            }
            S.metrics.open_cross_last = at;
            S.metrics.open_cross_n = S.metrics.open_cross_n + 1.0;
        }
        if (eflip) {
            if (S.metrics.open_ecross_n < 0.5) {
                S.metrics.open_ecross_first = at;
            }
            S.metrics.open_ecross_last = at;
            S.metrics.open_ecross_n = S.metrics.open_ecross_n + 1.0;
        }
        S.metrics.open_n = S.metrics.open_n + 1u;
        // flush_window() after the window's last sample: run_chunk ends its inner loop there
    }
    if (k >= P.metrics.startup_step) {
        S.metrics.n_after = S.metrics.n_after + 1u;
        S.metrics.speed_err_sq = S.metrics.speed_err_sq + speed_err * speed_err;
        S.metrics.est_err_sq = S.metrics.est_err_sq + est_err * est_err;
        S.metrics.flux_err_sq = S.metrics.flux_err_sq + flux_err * flux_err;
        S.metrics.speed_err_max = max(S.metrics.speed_err_max, speed_err);
        S.metrics.est_err_max = max(S.metrics.est_err_max, est_err);
    }
    return true;
}
