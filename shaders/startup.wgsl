// Twin of src/model/startup.rs: start-up aids (sensored, I-f) and their hand-over to the observer.

fn aided() -> bool {
    return S.handover_step == NEVER;
}

// sensored: hands over once the time has come and |ω̂_e| reached the threshold; returns still aided
fn sensored_step(k: u32, w_e_hat: f32) -> bool {
    let on = aided();
    if (k >= P.handover_step_min) {
        let now = on && abs(w_e_hat) >= P.handover_min_w_e;
        if (now) {
            S.handover_step = k;
        }
        return on && !now;
    }
    return on;
}

fn if_holding() -> bool {
    return S.release_step == NEVER;
}

// I-f, before the controller: release, then hand over the delay later; (handed over now, still on I-f)
fn if_step(k: u32) -> vec2<bool> {
    let on = aided();
    if (on && if_holding() && abs(S.if_w_e) >= P.if_release_w_e) {
        S.release_step = k;
    }
    // (release_step + delay saturating, as u32 arithmetic in the Rust model)
    let due = S.release_step != NEVER && k >= S.release_step + min(P.if_delay_steps, NEVER - S.release_step);
    let now = on && due;
    if (now) {
        S.handover_step = k;
    }
    return vec2<bool>(now, on && !now);
}

fn if_field() -> vec2<f32> {
    return vec2<f32>(cos(S.if_angle), sin(S.if_angle));
}

fn if_advance(on: bool, w_e_target: f32, t_s: f32) {
    if (on) {
        let angle = wrap_angle(S.if_angle + S.if_w_e * t_s);
        let dw = min(max(w_e_target - S.if_w_e, -P.if_ramp_per_step), P.if_ramp_per_step);
        S.if_angle = angle;
        S.if_w_e = S.if_w_e + dw;
    }
}
