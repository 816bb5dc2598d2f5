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
