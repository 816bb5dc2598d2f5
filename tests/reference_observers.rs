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
