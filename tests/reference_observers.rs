//! The field's reference observers against results known without the simulator: the reduced-order
//! flux observer's steady state under parameter errors from its phasor equations (docs/method.md
//! §3.6, solved here by Newton), and its sensorless drive at points where the literature says it
//! holds.

use crate::support::four_quadrant_drive;
use mrasweep::model::{OutcomeClass, TraceRow, run_instance};
use mrasweep::params::Config;

use nalgebra::Complex;

type C = Complex<f64>;
const J: C = C::new(0.0, 1.0);

/// The reduced-order observer on the four-quadrant drive (`support::four_quadrant_drive`).
fn drive(w: f64, load: f64, extra: &[&str]) -> Config {
    let mut sets = vec!["observer.kind=reduced_order", "observer.neuron_comp=off", "observer.lpf_comp=off"];
    sets.extend(extra);
    four_quadrant_drive(w, load, &sets)
}

/// Mean of a trace column over its last `n` rows.
fn tail_mean(trace: &[TraceRow], n: usize, f: impl Fn(&TraceRow) -> f64) -> f64 {
    let rows = &trace[trace.len() - n..];
    rows.iter().map(f).sum::<f64>() / n as f64
}

/// The machine's steady state as the plant ran it (the sensored drive's own, detuned where T̂_r0 is
/// wrong): over the trace's last `n` rows, the stator frequency from the plant rotor flux's rotation,
/// and the current and the applied voltage in that flux's frame (the voltage, applied over the
/// sample, moved back by half a sample to the current's instant), in the inverse-Γ scale: (u, i, ψ_R, ω_s).
fn plant_steady_state(c: &Config, trace: &[TraceRow], n: usize) -> (C, C, f64, f64) {
    let rows = &trace[trace.len() - n..];
    let angle = |r: &TraceRow| r.psi_r_beta_wb.atan2(r.psi_r_alpha_wb);
    let mut turned = 0.0;
    for w in rows.windows(2) {
        let d = angle(&w[1]) - angle(&w[0]);
        turned += (d + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI) - std::f64::consts::PI;
    }
    let w_s = turned / (rows[n - 1].time_s - rows[0].time_s);
    let half = C::new(0.0, -0.5 * w_s * c.sim.t_s_s).exp();
    let (mut u, mut i, mut psi) = (C::new(0.0, 0.0), C::new(0.0, 0.0), 0.0);
    for r in rows {
        let frame = C::new(0.0, -angle(r)).exp();
        u += C::new(r.u_alpha_v, r.u_beta_v) * frame * half;
        i += C::new(r.i_alpha_a, r.i_beta_a) * frame;
        psi += r.psi_r_alpha_wb.hypot(r.psi_r_beta_wb);
    }
    let k = c.machine.l_m_h / c.machine.l_r_h;
    (u / n as f64, i / n as f64, k * psi / n as f64, w_s)
}

/// The observer's steady state on the signals `u`, `i` at ω_s (docs/method.md §3.6): in its own
/// frame, turned by δ from the true flux, with its flux ψ̂ real,
/// `jω_s ψ̂ = v̂ + 2k(ω̂)(R̂_R Re i' − α̂ ψ̂ − Re v̂)`, `v̂ = u' − R̂_s i' − jω_s L̂_σ i'`,
/// `ω̂ = ω_s − R̂_R Im i'/ψ̂` (the speed filter passes DC). Newton on (ψ̂, δ, ω̂). Returns ω̂ (el).
fn observer_steady_state(c: &Config, u: C, i: C, w_s: f64, guess: (f64, f64)) -> f64 {
    let n = &c.nominal;
    let k = n.l_m_h / n.l_r_h;
    let (l_sigma, alpha) = (n.l_s_h - n.l_m_h * k, 1.0 / n.t_r_hat0_s);
    let r_rr = alpha * n.l_m_h * k;
    let (g_a, g_w) = (c.observer.ro_gain_alpha, c.observer.ro_gain_speed);
    let residual = |x: [f64; 3]| -> [f64; 3] {
        let (psi, delta, w) = (x[0], x[1], x[2]);
        let rot = C::new(delta.cos(), -delta.sin());
        let (u1, i1) = (u * rot, i * rot);
        let v = u1 - i1 * n.r_s_ohm - J * w_s * l_sigma * i1;
        let gain = C::new(g_a * alpha + g_w * w.abs(), 0.0) / C::new(alpha, -w);
        let e = J * w_s * psi - v - gain * 2.0 * (r_rr * i1.re - alpha * psi - v.re);
        [e.re, e.im, w - (w_s - r_rr * i1.im / psi)]
    };
    let mut x = [guess.0, 0.0, guess.1];
    for _ in 0..50 {
        let r = residual(x);
        if r.iter().all(|v| v.abs() < 1e-12) {
            break;
        }
        let mut jac = nalgebra::Matrix3::<f64>::zeros();
        for col in 0..3 {
            let h = 1e-7 * x[col].abs().max(1e-3);
            let (mut xp, mut xm) = (x, x);
            xp[col] += h;
            xm[col] -= h;
            let (rp, rm) = (residual(xp), residual(xm));
            for row in 0..3 {
                jac[(row, col)] = (rp[row] - rm[row]) / (2.0 * h);
            }
        }
        let dx = jac.lu().solve(&nalgebra::Vector3::new(r[0], r[1], r[2])).expect("a regular Jacobian");
        for j in 0..3 {
            x[j] -= dx[j];
        }
    }
    let r = residual(x);
    assert!(r.iter().all(|v| v.abs() < 1e-9), "no steady state: {r:?} at {x:?}");
    x[2]
}

/// Beside the sensored drive, the observer's steady-state speed error is what its phasor equations
/// give for the machine's steady state (taken from the plant's own signals) — with exact parameters
/// (none), with R̂_s 20 % high and with T̂_r 20 % low, at 20 rad/s under rated load.
#[test]
fn the_reduced_order_observers_steady_state_speed_error_matches_its_phasor_equations() {
    let cases: [(&str, &[&str]); 3] =
        [("exact", &[]), ("R_s +20 %", &["nominal.r_s_ohm=5.244"]), ("T_r -20 %", &["nominal.t_r_hat0_s=0.07168"])];
    let (w_m, load) = (20.0, 2.5238);
    let mut errors = Vec::new();
    for (what, extra) in cases {
        let mut sets = vec!["controller.mode=observer_only"];
        sets.extend(extra);
        let c = drive(w_m, load, &sets);
        let (o, trace) = run_instance::<f64>(&c, vec![], 10);
        assert!(!o.diverged, "{what}: {o:?}");
        let shaft = tail_mean(&trace, 200, |r| r.w_m_rad_s);
        let est = tail_mean(&trace, 200, |r| r.w_m_hat_rad_s);
        assert!((shaft - w_m).abs() < 1e-3 * w_m, "{what}: the sensored drive holds the speed: {shaft}");
        let (u, i, psi_rr, w_s) = plant_steady_state(&c, &trace, 200);
        let p = c.machine.pole_pairs;
        let predicted = (observer_steady_state(&c, u, i, w_s, (psi_rr, p * shaft)) / p - shaft) / shaft;
        let measured = (est - shaft) / shaft;
        errors.push((what, predicted, measured));
        // the discrete observer's own error floor: 5e-4 of the speed (measured with exact parameters
        // +3.7e-4, and +1.1e-3 before the slip took the sample's middle flux)
        assert!(
            (measured - predicted).abs() < 0.05 * predicted.abs() + 5e-4,
            "{what}: measured {measured}, predicted {predicted}"
        );
        if what != "exact" {
            assert!(predicted.abs() > 0.003, "{what}: an error worth checking: {predicted}");
        }
    }
    println!("{errors:?}");
}

/// The sensorless drive on the reduced-order observer with exact parameters settles in motoring and
/// regenerating operation away from zero stator frequency (Hinkkanen 2010: its gain keeps the
/// linearised estimation error stable there).
#[test]
fn the_reduced_order_observer_holds_the_sensorless_drive_in_four_quadrants_away_from_zero_frequency() {
    for (w, load) in [(100.0, 2.5238), (100.0, -2.5238), (-50.0, 2.5238), (-50.0, -2.5238), (20.0, 1.26)] {
        let (o, _) = run_instance::<f64>(&drive(w, load, &[]), vec![], 0);
        assert_eq!(o.outcome, OutcomeClass::Settled, "{w} rad/s, {load} N·m: {o:?}");
    }
}

/// The adaptive full-order observer (`kind` = full_order_kubota or full_order_stabilised) on the
/// four-quadrant drive.
fn full_order(kind: &str, w: f64, load: f64) -> Config {
    let k = format!("observer.kind={kind}");
    four_quadrant_drive(w, load, &[&k, "observer.neuron_comp=off", "observer.lpf_comp=off"])
}

/// The steady-state sign condition of the full-order observer's speed adaptation, written again
/// from the inverse-Γ equations of docs/method.md §3.7 (not from src/): in the current form
/// `L_σ dî/dt = u − R_σî + (α − jω̂)ψ̂_R + L_σ g_s e`, `dψ̂_R/dt = R_R î − (α − jω̂)ψ̂_R + g_r e`, a
/// steady speed error moves `ε = Im{ψ̂_R e*}/|ψ̂_R|²` by `Im H(jω_s)·(ω − ω̂)` with
/// `H(jω_s) = −ω_s/(L_σ D)`, `D = (jω_s + R_σ/L_σ + g_s)(α + jω_r) − (α − jω)(R_R − g_r)/L_σ`; the
/// adaptation corrects the error where `ω_s·Im D > 0`. Returns ω_s·Im D at the cell's steady state
/// (speed, load at ψ_r*, the nominal parameters exact).
fn full_order_sign(c: &Config, w_m: f64, load: f64) -> f64 {
    let n = &c.nominal;
    let p = c.machine.pole_pairs;
    let k = n.l_m_h / n.l_r_h;
    let (l_sigma, alpha) = (n.l_s_h - n.l_m_h * k, 1.0 / n.t_r_hat0_s);
    let r_rr = alpha * n.l_m_h * k;
    let r_sigma = n.r_s_ohm + r_rr;
    let psi = c.controller.psi_r_ref_wb;
    // the torque current for the load (and friction) at ψ_r*, and its slip
    let i_t = (load + c.machine.b_nms * w_m) / (1.5 * p * k * psi);
    let w_r = n.l_m_h * i_t / (n.t_r_hat0_s * psi);
    let w = p * w_m;
    let w_s = w + w_r;
    let (g_s, g_r) = match c.observer.kind {
        mrasweep::params::ObserverKind::FullOrderKubota => {
            let kappa = c.observer.fo_pole_ratio;
            let g_s = (r_sigma / l_sigma + alpha - J * w) * (kappa - 1.0);
            (g_s, C::new((kappa * kappa - 1.0) * n.r_s_ohm, 0.0) - g_s * l_sigma)
        }
        _ => {
            // ω_λ = the slip at the torque-current limit
            let w_l = n.l_m_h * c.controller.i_t_max_a / (n.t_r_hat0_s * psi);
            (J * w.clamp(-w_l, w_l) * n.r_s_ohm / (alpha * l_sigma), C::new(0.0, 0.0))
        }
    };
    let d = (J * w_s + r_sigma / l_sigma + g_s) * C::new(alpha, w_r)
        - (C::new(alpha, -w)) * (C::new(r_rr, 0.0) - g_r) / l_sigma;
    w_s * d.im
}

/// Kubota's gain (poles 1.5× the machine's) fails regenerating at low speed under load, where the
/// steady-state sign condition fails, and the stabilised gain holds the same cells; motoring at the
/// same speeds both hold. The simulated outcome, the linearised loop's verdict and the closed form
/// agree cell by cell (the published result: Kubota et al.'s gain leaves an unstable region in the
/// regenerating mode at low speed, Hinkkanen & Luomi 2004 and Suwankawin & Sangwongwanich 2002
/// remove it by the observer gain).
#[test]
fn kubotas_full_order_gain_fails_regenerating_at_low_speed_where_the_stabilised_gain_holds() {
    use mrasweep::linear::{LinClass, linearise, sensored_twin_start, simulate};
    let regenerating = [(-20.0, 2.5238), (-10.0, 1.89285), (15.0, -1.89285)];
    let motoring = [(-20.0, -2.5238), (15.0, 1.89285), (100.0, 2.5238)];
    for (cells, regen) in [(&regenerating, true), (&motoring, false)] {
        for &(w, load) in cells.iter() {
            for kind in ["full_order_kubota", "full_order_stabilised"] {
                let c = full_order(kind, w, load);
                let fails = regen && kind == "full_order_kubota";
                let sign = full_order_sign(&c, w, load);
                assert_eq!(sign < 0.0, fails, "{kind} at {w} rad/s, {load} N·m: ω_s·Im D = {sign}");
                let (o, _) = run_instance::<f64>(&c, vec![], 0);
                assert_eq!(o.outcome == OutcomeClass::Settled, !fails, "{kind} at {w} rad/s, {load} N·m: {o:?}");
                // the loop linearised at its own end state (Newton from there, then the sensored twin)
                let end = simulate(&c, Vec::new());
                let starts: Vec<_> = sensored_twin_start(&c, Vec::new()).into_iter().collect();
                let l = linearise(&c, &end, &starts);
                let want = if fails { LinClass::Unstable } else { LinClass::Stable };
                assert_eq!(l.lin_class, Some(want), "{kind} at {w} rad/s, {load} N·m: {l:?}");
                if fails {
                    // a real eigenvalue: the estimate drifts off (not an oscillation)
                    assert!(l.lin_mode_hz.abs() < 1e-9 && l.lin_sigma_per_s > 1.0, "{l:?}");
                }
            }
        }
    }
}

/// The sampled speed adaptation's proportional step K_p·T_s/L_σ (docs/method.md §3.7, recomputed
/// here from the inverse-Γ parameters: `2α_ω(R_R + L_σα)T_s/L_σ`) is the design's where it is at most
/// 1, and the bandwidth is lowered to make it 1 where it would exceed it (at 10 Hz with this
/// machine, 1.053; with T̂_r0 half of T_r, 2.1), so that ω̂ does not alternate sample to sample.
#[test]
fn the_full_order_adaptations_sampled_step_is_held_at_one() {
    let step_of = |c: &Config| {
        let n = &c.nominal;
        let k = n.l_m_h / n.l_r_h;
        let (l_sigma, alpha) = (n.l_s_h - n.l_m_h * k, 1.0 / n.t_r_hat0_s);
        let r_rr = alpha * n.l_m_h * k;
        2.0 * 2.0 * std::f64::consts::PI * c.observer.fo_speed_bw_hz * (r_rr + l_sigma * alpha) * c.sim.t_s_s / l_sigma
    };
    let mut c = full_order("full_order_stabilised", 100.0, 2.5238);
    let kp_step = mrasweep::model::full_order::kp_step;
    c.observer.fo_speed_bw_hz = 5.0;
    assert!((kp_step(&c) - step_of(&c)).abs() < 1e-12 && step_of(&c) < 1.0, "{} {}", kp_step(&c), step_of(&c));
    c.observer.fo_speed_bw_hz = 10.0;
    assert!(step_of(&c) > 1.05 && (kp_step(&c) - 1.0).abs() < 1e-12, "{}", step_of(&c));
    c.nominal.t_r_hat0_s *= 0.5;
    assert!(step_of(&c) > 2.0 && (kp_step(&c) - 1.0).abs() < 1e-12, "{}", step_of(&c));
    // the capped drive with T̂_r0 half of T_r runs without an f_s/2 mode
    let (o, _) = run_instance::<f64>(&c, vec![], 0);
    assert!(o.ripple_freq_hz.is_nan() || o.ripple_freq_hz < 4000.0, "{o:?}");
}
