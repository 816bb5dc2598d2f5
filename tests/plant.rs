//! The plant against results we did not write: the T-equivalent circuit's phasor solution, RK4's
//! convergence order, and the power balance.

use mrasweep::model::Vec2;
use mrasweep::model::machine::{PlantParams, PlantState, magnetic_energy, plant_rk4_step, rotor_current, torque};
use mrasweep::params::{Config, Machine};
use nalgebra::Complex;

/// Steady-state stator current from the T-equivalent circuit (leakages L_s − L_m, L_r − L_m, rotor
/// branch R_r/s), at supply `w` (rad/s) and electrical rotor speed `w_r`.
fn phasor_current(m: &Machine, u: f64, w: f64, w_r: f64) -> Complex<f64> {
    let j = Complex::new(0.0, 1.0);
    let slip = (w - w_r) / w;
    let z_rotor = Complex::new(m.r_r_ohm / slip, 0.0) + j * w * (m.l_r_h - m.l_m_h);
    let z_mag = j * w * m.l_m_h;
    let z = Complex::new(m.r_s_ohm, 0.0) + j * w * (m.l_s_h - m.l_m_h) + z_mag * z_rotor / (z_mag + z_rotor);
    Complex::new(u, 0.0) / z
}

#[test]
fn steady_state_current_equals_the_t_circuit_phasor() {
    let m = Machine::default();
    let mut p = PlantParams::<f64>::new(&Config { machine: m.clone(), ..Config::default() });
    p.fixed_speed = true;
    for &(w_m, f_hz) in &[(70.0, 25.0), (140.0, 50.0), (0.0, 10.0), (100.0, 30.0)] {
        let (u, w) = (100.0, 2.0 * std::f64::consts::PI * f_hz);
        let h = 1e-5;
        let mut x = PlantState { w_m, ..Default::default() };
        let n = 150_000; // 1.5 s: > 16 T_r, transients decayed below 1e-7
        for k in 0..n {
            // voltage sampled at the step's midpoint: the held sequence then has no phase delay
            let t_mid = (k as f64 + 0.5) * h;
            x = plant_rk4_step(&p, &x, Vec2::new(u * (w * t_mid).cos(), u * (w * t_mid).sin()), 0.0, h, false);
        }
        let t = n as f64 * h;
        let i = phasor_current(&m, u, w, 2.0 * w_m) * Complex::new((w * t).cos(), (w * t).sin());
        let err = ((x.i_s.a - i.re).powi(2) + (x.i_s.b - i.im).powi(2)).sqrt() / i.norm();
        assert!(err <= 1e-4, "ω_m = {w_m}, f = {f_hz} Hz: |i − I| / |I| = {err:.2e} (i = {:?}, phasor {i})", x.i_s);
    }
}

fn start_up(h: f64, t_end: f64) -> PlantState<f64> {
    let p = PlantParams::<f64>::new(&Config::default());
    let mut x = PlantState::default();
    let n = (t_end / h).round() as usize;
    for _ in 0..n {
        x = plant_rk4_step(&p, &x, Vec2::new(60.0, 20.0), 0.5, h, false);
    }
    x
}

fn dist(a: &PlantState<f64>, b: &PlantState<f64>) -> f64 {
    (a.i_s.sub(b.i_s).norm2() + a.psi_r.sub(b.psi_r).norm2() * 100.0 + (a.w_m - b.w_m).powi(2)).sqrt()
}

#[test]
fn rk4_error_shrinks_sixteenfold_when_the_step_halves() {
    // A DC voltage is the same input at every step size, so only the integrator's error changes.
    let t_end = 0.05;
    let reference = start_up(1e-6, t_end);
    let e1 = dist(&start_up(4e-4, t_end), &reference);
    let e2 = dist(&start_up(2e-4, t_end), &reference);
    let e3 = dist(&start_up(1e-4, t_end), &reference);
    for (r, what) in [(e1 / e2, "400→200 µs"), (e2 / e3, "200→100 µs")] {
        assert!(
            (12.0..=20.0).contains(&r),
            "{what}: error ratio {r:.2} (errors {e1:.3e} {e2:.3e} {e3:.3e}), expected ≈ 16"
        );
    }
}

#[test]
fn power_balance_holds_along_a_trajectory() {
    // ∫ p_in = ∫ (copper losses + T_e ω_m) + ΔW_magnetic, integrated by the trapezoid rule.
    let m = Machine::default();
    let p = PlantParams::<f64>::new(&Config { machine: m.clone(), ..Config::default() });
    let h = 2e-6;
    let mut x = PlantState::default();
    let (mut e_in, mut e_out) = (0.0, 0.0);
    let power = |x: &PlantState<f64>, u: Vec2<f64>| {
        let i_r = rotor_current(&p, x);
        let p_in = 1.5 * u.dot(x.i_s);
        let p_cu = 1.5 * (m.r_s_ohm * x.i_s.norm2() + m.r_r_ohm * i_r.norm2());
        (p_in, p_cu + torque(&p, x) * x.w_m)
    };
    let w0 = magnetic_energy(&p, &x);
    for k in 0..100_000 {
        // constant voltage over each step, rotating slowly; load torque changing
        let t = k as f64 * h;
        let u = Vec2::new(120.0 * (150.0 * t).cos(), 120.0 * (150.0 * t).sin());
        let (pi0, po0) = power(&x, u);
        x = plant_rk4_step(&p, &x, u, 1.0 + t, h, false);
        let (pi1, po1) = power(&x, u);
        e_in += 0.5 * h * (pi0 + pi1);
        e_out += 0.5 * h * (po0 + po1);
    }
    let dw = magnetic_energy(&p, &x) - w0;
    let residual = e_in - e_out - dw;
    assert!(e_in > 10.0, "the trajectory should carry energy (E_in = {e_in} J)");
    assert!(residual.abs() / e_in < 1e-5, "energy residual {residual:.3e} J of E_in {e_in:.3} J (ΔW {dw:.3} J)");
}

/// The saturated machine of `Machine::default()` (the shipped curve), or with `beta` instead.
fn saturated_plant(beta: Option<f64>) -> (Machine, PlantParams<f64>) {
    let mut m = Machine { saturation: true, ..Machine::default() };
    if let Some(b) = beta {
        m.sat_beta_per_wb = b;
    }
    let mut p = PlantParams::<f64>::new(&Config { machine: m.clone(), ..Config::default() });
    p.fixed_speed = true;
    (m, p)
}

/// Slemon's Γ equivalent of the T circuit: `γ = L_s/L_m`, `L_σ = γ²L_r − L_s`, `R_R = γ²R_r`.
fn gamma_circuit(m: &Machine) -> (f64, f64, f64) {
    let g = m.l_s_h / m.l_m_h;
    (g, g * g * m.l_r_h - m.l_s_h, g * g * m.r_r_ohm)
}

/// The stated magnetising curve, written out here: `i_m(ψ) = ψ·(1 + (β·ψ)^S)/L_u` with `L_u` the
/// inductance that makes the curve's secant `ψ_ref/i_m(ψ_ref)` equal to the table's `L_s`.
fn magnetising_current(m: &Machine, psi: f64) -> f64 {
    let s = m.sat_exponent as i32;
    let l_u = m.l_s_h * (1.0 + (m.sat_beta_per_wb * m.sat_ref_flux_wb).powi(s));
    psi * (1.0 + (m.sat_beta_per_wb * psi).powi(s)) / l_u
}

#[test]
fn the_saturated_form_with_beta_zero_is_the_linear_machine() {
    // β = 0: L_M = L_s at every flux, the Γ model is the T model in other coordinates (a linear
    // change of variables, which RK4 commutes with): the same trajectory to rounding
    let lin = PlantParams::<f64>::new(&Config::default());
    let (_, mut sat) = saturated_plant(Some(0.0));
    sat.fixed_speed = false;
    let (mut a, mut b) = (PlantState::default(), PlantState { saturated: true, ..Default::default() });
    let h = 1e-4;
    for k in 0..5000 {
        let t = k as f64 * h;
        let u = Vec2::new(150.0 * (60.0 * t).cos(), 150.0 * (60.0 * t).sin());
        let t_load = if k > 2500 { 2.0 } else { 0.0 };
        a = plant_rk4_step(&lin, &a, u, t_load, h, false);
        b = plant_rk4_step(&sat, &b, u, t_load, h, false);
    }
    let rel = |x: f64, y: f64, scale: f64| (x - y).abs() / scale;
    assert!(a.w_m.abs() > 10.0 && a.i_s.norm() > 1.0, "the run did something: {a:?}");
    for (x, y, s, what) in [
        (a.i_s.a, b.i_s.a, a.i_s.norm(), "i_sα"),
        (a.i_s.b, b.i_s.b, a.i_s.norm(), "i_sβ"),
        (a.psi_r.a, b.psi_r.a, a.psi_r.norm(), "ψ_rα"),
        (a.psi_r.b, b.psi_r.b, a.psi_r.norm(), "ψ_rβ"),
        (a.w_m, b.w_m, a.w_m.abs(), "ω_m"),
        (torque(&lin, &a), torque(&sat, &b), 1.0, "T_e"),
    ] {
        assert!(rel(x, y, s) < 1e-9, "{what}: linear {x}, Γ form {y}");
    }
}

#[test]
fn no_load_flux_follows_the_stated_magnetising_curve() {
    // at standstill on DC, i_R → 0 and ψ_s = ψ_R = L_M(ψ_s)·i_s: the flux the plant settles to is the
    // curve's ψ at that current, from below the knee (0.5 A) to well past it (4 A)
    let (m, p) = saturated_plant(None);
    let (gamma, _, _) = gamma_circuit(&m);
    for i0 in [0.5, 1.0, 1.5, 2.5, 4.0] {
        let mut x = PlantState { saturated: true, ..Default::default() };
        let h = 1e-4;
        for _ in 0..40_000 {
            x = plant_rk4_step(&p, &x, Vec2::new(m.r_s_ohm * i0, 0.0), 0.0, h, false);
        }
        let psi = x.psi_s.norm();
        assert!((x.i_s.a - i0).abs() < 1e-6 && x.i_s.b.abs() < 1e-9, "i0 = {i0}: settled current {:?}", x.i_s);
        let i_curve = magnetising_current(&m, psi);
        assert!(
            (i_curve - i0).abs() / i0 < 1e-6,
            "i0 = {i0} A: ψ_s = {psi:.6} Wb, the curve's i_m(ψ_s) = {i_curve:.6} A"
        );
        // the rotor flux, in the T model's scale, is ψ_R/γ = ψ_s/γ at no load
        assert!((x.psi_r.norm() - psi / gamma).abs() < 1e-6, "i0 = {i0}: |ψ_r| = {}", x.psi_r.norm());
    }
    // and the curve is the stated one: the table's L_s at ψ_ref, half the unsaturated value at 1/β
    let l = |psi: f64| psi / magnetising_current(&m, psi);
    assert!((l(m.sat_ref_flux_wb) - m.l_s_h).abs() < 1e-12);
    assert!((l(1.0 / m.sat_beta_per_wb) / l(1e-6) - 0.5).abs() < 1e-6);
}

#[test]
fn saturated_steady_state_matches_the_gamma_circuit_at_its_operating_point() {
    // a supply U at ω_s, the rotor held at a slip ω_r: the Γ circuit's phasors with L_M at the
    // operating point's |Ψ_s| (found here by bisection), against the simulated machine
    let (m, p) = saturated_plant(None);
    let (_, l_sigma, r_rr) = gamma_circuit(&m);
    let j = Complex::new(0.0, 1.0);
    for &(u, f_hz, w_r) in &[(180.0, 50.0, 6.0), (100.0, 25.0, -4.0), (60.0, 20.0, 3.0)] {
        let w_s = 2.0 * std::f64::consts::PI * f_hz;
        // per unit Ψ_R: Ψ_s = a·Ψ_R, I_s = (a/L_M(|Ψ_s|) + jω_r/R_R)·Ψ_R, U = R_s·I_s + jω_s·Ψ_s
        let a = 1.0 + j * w_r * l_sigma / r_rr;
        let u_per_psi = |psi_rr: f64| {
            let psi_s = psi_rr * a.norm();
            let l_m = psi_s / magnetising_current(&m, psi_s);
            m.r_s_ohm * (a / l_m + j * w_r / r_rr) + j * w_s * a
        };
        let (mut lo, mut hi) = (1e-6, 3.0);
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if mid * u_per_psi(mid).norm() < u { lo = mid } else { hi = mid }
        }
        let psi_rr = 0.5 * (lo + hi);
        let i_s = psi_rr * (a / (psi_rr * a.norm() / magnetising_current(&m, psi_rr * a.norm())) + j * w_r / r_rr);
        let t_e = 1.5 * m.pole_pairs * psi_rr * psi_rr * w_r / r_rr;

        let h = 1e-5;
        let mut x = PlantState { saturated: true, w_m: (w_s - w_r) / m.pole_pairs, ..Default::default() };
        for k in 0..200_000 {
            let t_mid = (k as f64 + 0.5) * h;
            x = plant_rk4_step(&p, &x, Vec2::new(u * (w_s * t_mid).cos(), u * (w_s * t_mid).sin()), 0.0, h, false);
        }
        let psi_s = x.psi_s.norm();
        assert!(psi_s > 0.3, "the point is in the curve's bend: |ψ_s| = {psi_s}");
        let di = (x.i_s.norm() - i_s.norm()).abs() / i_s.norm();
        let dt = (torque(&p, &x) - t_e).abs() / t_e.abs();
        assert!(di < 1e-4, "U = {u} V, {f_hz} Hz, ω_r = {w_r}: |i_s| {} vs the circuit's {}", x.i_s.norm(), i_s.norm());
        assert!(dt < 1e-4, "U = {u} V, {f_hz} Hz, ω_r = {w_r}: T_e {} vs the circuit's {t_e}", torque(&p, &x));
    }
}
