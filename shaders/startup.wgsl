// Twin of src/model/startup.rs and src/model/start_sequence.rs: the start sequence (premagnetise,
// brake, ramp), the start-up aids (sensored, I-f), their hand-over check and timeout.

fn aided() -> bool {
    return S.startup.handover_step == NEVER;
}

fn observer_held() -> bool {
    return S.startup.release_step == NEVER;
}

fn premagnetising(k: u32) -> bool {
    return k < P.start.premag_step;
}

fn braked(k: u32) -> bool {
    return P.start.brake != 0u && premagnetising(k);
}

// the speed reference at k < t0: 0 while premagnetising, then ramped to w0 and held; advances the ramp
fn start_reference(k: u32, w0: f32) -> f32 {
    let r = S.start.ramp_w;
    let next = min(S.start.ramp_w + P.start.ramp_per_step, abs(w0));
    S.start.ramp_w = select(next, 0.0, premagnetising(k));
    return select(r, -r, w0 < 0.0);
}

// a held premagnetise start: released once premagnetisation has ended and |ω̂_f| is valid
fn observer_release(k: u32, w_f: f32) {
    if (observer_held() && !premagnetising(k) && abs(w_f) >= P.startup.valid_w_e) {
        S.startup.release_step = k;
    }
}

// the hand-over check in an open window: agreement (electrical, within the tolerance of |ω*|, same
// sign) counted in a row; true once it has lasted long enough
fn agreed(k: u32, window: bool, est: f32, truth: f32, w_ref: f32) -> bool {
    if (window && S.startup.check_step == NEVER) {
        S.startup.check_step = k;
    }
    let tol = P.startup.agree_frac * max(abs(w_ref), P.startup.agree_floor_rad_s);
    let agree = tol >= abs(est - truth) && est * truth > 0.0;
    S.startup.agree_n = select(0.0, S.startup.agree_n + 1.0, window && agree);
    return window && S.startup.agree_n >= P.startup.agree_steps;
}

// sensored: hands over in the open window once ω̂_e has agreed with ω_e long enough; returns still aided
fn sensored_step(k: u32, w_e_hat: f32, w_e: f32, w_ref: f32) -> bool {
    let on = aided();
    if (k >= P.startup.handover_step_min) {
        let window = on && !observer_held() && abs(w_e_hat) >= P.startup.handover_min_w_e;
        let now = agreed(k, window, w_e_hat, w_e, w_ref);
        if (now) {
            S.startup.handover_step = k;
        }
        return on && !now;
    }
    return on;
}

// I-f, before the controller: release, the window the delay later, hand over once ω̂_f has agreed
// with ω_if; (handed over now, still on I-f)
fn if_step(k: u32, w_f: f32, w_ref: f32) -> vec2<bool> {
    let on = aided();
    if (on && observer_held() && abs(S.startup.if_w_e) >= P.startup.if_release_w_e) {
        S.startup.release_step = k;
    }
    // (release_step + delay saturating, as u32 arithmetic in the Rust model)
    let due = S.startup.release_step != NEVER && k >= S.startup.release_step + min(P.startup.if_delay_steps, NEVER - S.startup.release_step);
    let now = agreed(k, on && due, w_f, S.startup.if_w_e, w_ref);
    if (now) {
        S.startup.handover_step = k;
    }
    return vec2<bool>(now, on && !now);
}

// the stop code of a start that has not handed over by its timeout
fn start_stop(k: u32) -> u32 {
    if (aided() && k >= P.startup.timeout_step) {
        return select(STOP_START_FAILED, STOP_NO_HANDOVER, S.startup.check_step != NEVER);
    }
    return STOP_NONE;
}

fn if_field() -> vec2<f32> {
    return vec2<f32>(cos(S.startup.if_angle), sin(S.startup.if_angle));
}

fn if_advance(on: bool, w_e_target: f32, t_s: f32) {
    if (on) {
        let angle = wrap_angle(S.startup.if_angle + S.startup.if_w_e * t_s);
        let dw = min(max(w_e_target - S.startup.if_w_e, -P.startup.if_ramp_per_step), P.startup.if_ramp_per_step);
        S.startup.if_angle = angle;
        S.startup.if_w_e = S.startup.if_w_e + dw;
    }
}
