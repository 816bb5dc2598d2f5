// Twin of src/model/profile.rs: piecewise profiles located by sample index.

// `p` points at a private copy (SPEED_REF or LOAD): passing the struct by value copied it every sample.
fn profile_value(p: ptr<private, Profile>, k: u32) -> f32 {
    var v = (*p).initial;
    // a constant bound when specialised: the loop unrolls and the arrays stay in registers
    for (var n = 0u; n < profile_changes((*p).count); n = n + 1u) {
        if (n < (*p).count && k >= (*p).start_step[n]) {
            let into = k - (*p).start_step[n];
            if (into < (*p).ramp_steps[n]) {
                let f = f32(into) / f32((*p).ramp_steps[n]);
                v = (*p).from_value[n] + ((*p).to_value[n] - (*p).from_value[n]) * f;
            } else {
                v = (*p).to_value[n];
            }
        }
    }
    return v;
}
