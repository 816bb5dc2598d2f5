//! Observer parts against closed forms: the neuron filter's gain and phase, DC removal, the pure
//! integrator's ramp, the exact current-model discretisation against a fine RK4 of eq (2).

use mrasweep::model::Vec2;
use mrasweep::model::current_model::{CurrentModel, phi1};
use mrasweep::model::integrator::{Integrator, Neuron, neuron_corner_rad_s, neuron_t1};
use mrasweep::params::{IntegratorKind, Observer};

const T_S: f64 = 100e-6;

/// Amplitude and phase of `z` relative to `cos(w t)` over whole periods at the end of a run.
fn gain_phase(w: f64, mut filter: impl FnMut(f64) -> f64) -> (f64, f64) {
    let n_total = 400_000; // 40 s: settled for every corner tested
    let period = (2.0 * std::f64::consts::PI / w / T_S).round() as usize;
    let n_fit = period * (100_000 / period);
    let (mut c, mut s) = (0.0, 0.0);
    for k in 0..n_total {
        let t = k as f64 * T_S;
        let z = filter((w * t).cos());
        if k >= n_total - n_fit {
            c += z * (w * t).cos();
            s += z * (w * t).sin();
        }
    }
    let (c, s) = (2.0 * c / n_fit as f64, 2.0 * s / n_fit as f64);
    ((c * c + s * s).sqrt(), s.atan2(c)) // z = A cos(wt − φ): s/c = tan φ; lead = −φ
}

#[test]
fn neuron_gain_and_phase_match_the_closed_form() {
    let t1 = 0.004;
    let w_c = neuron_corner_rad_s(t1, T_S);
    assert!((w_c / (2.0 * std::f64::consts::PI) - 12.76).abs() < 0.05, "corner {w_c} rad/s");
    for f_hz in [3.0, 12.7, 32.0, 100.0] {
        let w = 2.0 * std::f64::consts::PI * f_hz;
        let mut n = Neuron::<f64>::new(t1);
        // the wave must be exactly sampled: f chosen so the period is not an integer → fit handles it
        let (g, phi) = gain_phase(w, |d| n.neuron_step(Vec2::new(d, 0.0)).a);
        let lead = -phi;
        let g_cf = w / (w * w + w_c * w_c).sqrt();
        let lead_cf = (w_c / w).atan();
        assert!((g / g_cf - 1.0).abs() < 0.01, "{f_hz} Hz: gain {g:.5} vs closed form {g_cf:.5}");
        assert!((lead / lead_cf - 1.0).abs() < 0.01, "{f_hz} Hz: lead {lead:.5} rad vs closed form {lead_cf:.5}");
    }
}

#[test]
fn neuron_removes_a_dc_input() {
    let mut n = Neuron::<f64>::new(0.004);
    let (mut z_mean, mut y_mean, mut z) = (0.0, 0.0, Vec2::zero());
    let w = 2.0 * std::f64::consts::PI * 50.0; // 200 samples a period
    for k in 0..20_000 {
        let t = k as f64 * T_S;
        z = n.neuron_step(Vec2::new(0.5 + (w * t).sin(), -0.7));
        if k >= 18_000 {
            z_mean += z.a / 2000.0;
            y_mean += n.y.a / 2000.0;
        }
    }
    assert!((y_mean - 0.5).abs() < 1e-3, "learned DC {y_mean}");
    assert!(z_mean.abs() < 1e-3, "output mean {z_mean}");
    assert!(z.b.abs() < 1e-6, "a pure DC input is removed: z_β = {}", z.b);
}

#[test]
fn neuron_t1_from_a_corner_frequency_round_trips() {
    let o = Observer { neuron_corner_hz: 2.0, ..Observer::default() };
    let t1 = neuron_t1(&o, T_S);
    let back = neuron_corner_rad_s(t1, T_S) / (2.0 * std::f64::consts::PI);
    assert!((back - 2.0).abs() < 1e-9, "corner {back} Hz from t1 = {t1}");
}

#[test]
fn pure_integrator_with_offset_ramps_by_u0_t() {
    let o = Observer { integrator: IntegratorKind::Pure, ..Observer::default() };
    let mut integ = Integrator::<f64>::new(&o, T_S);
    let u0 = 0.5;
    let n = 20_000;
    let mut psi = Vec2::zero();
    for k in 0..n {
        let t = k as f64 * T_S;
        // zero-mean emf over whole periods of 50 Hz plus the offset
        psi = integ.integrate(Vec2::new(100.0 * (2.0 * std::f64::consts::PI * 50.0 * t).cos() + u0, u0));
    }
    let t = n as f64 * T_S;
    let drift = psi.b; // β: the sinusoid is only on α
    assert!((drift - u0 * t).abs() < 1e-9, "ψ_β = {drift}, U_0·t = {}", u0 * t);
    assert!((psi.a - u0 * t).abs() < 0.02, "ψ_α = {} (sinusoid integrates to ≤ 100/ω)", psi.a);
}

#[test]
fn neuron_integrator_with_offset_stays_bounded() {
    let o = Observer { integrator: IntegratorKind::Neuron, ..Observer::default() };
    let mut integ = Integrator::<f64>::new(&o, T_S);
    let w = 2.0 * std::f64::consts::PI * 32.0;
    let mut max_late: f64 = 0.0;
    let mut mean = Vec2::zero();
    let n = 100_000;
    for k in 0..n {
        let t = k as f64 * T_S;
        let psi = integ.integrate(Vec2::new(100.0 * (w * t).cos() + 0.5, 100.0 * (w * t).sin() + 0.5));
        if k > n / 2 {
            max_late = max_late.max(psi.norm());
            mean = mean.add(psi.scale(1.0 / (n / 2) as f64));
        }
    }
    let amp = 100.0 / w;
    assert!(max_late < 1.1 * amp, "bounded: max |ψ| = {max_late}, sinusoid amplitude {amp}");
    assert!(mean.norm() < 0.01 * amp, "no DC drift: mean ψ = {mean:?}");
}

#[test]
fn phi1_series_and_closed_form_agree_at_the_switch() {
    for &(a, b) in &[(-0.2499, 0.0), (-0.1, 0.2), (0.0, 0.2499), (-0.001, 0.03)] {
        let x = Vec2::new(a, b);
        let s = phi1::<f64>(x);
        // closed form directly
        let e = a.exp();
        let em1 = (e * b.cos() - 1.0, e * b.sin());
        let d = a * a + b * b;
        let cf = ((em1.0 * a + em1.1 * b) / d, (em1.1 * a - em1.0 * b) / d);
        assert!((s.a - cf.0).abs() < 1e-9 && (s.b - cf.1).abs() < 1e-9, "x = {x:?}: series {s:?} vs {cf:?}");
    }
}

#[test]
fn current_model_exact_discretisation_matches_fine_rk4() {
    let (l_m, t_r, w_e) = (0.297, 0.0896, 2.0 * 100.0);
    let f = |psi: Vec2<f64>, i: Vec2<f64>| psi.scale(-1.0 / t_r).add(psi.j().scale(w_e)).add(i.scale(l_m / t_r));
    let mut cm = CurrentModel::<f64>::new(l_m);
    let mut psi_rk = Vec2::zero();
    let n_sub = 200;
    let h = T_S / n_sub as f64;
    for k in 0..2000 {
        // current held over each sample, changing from sample to sample
        let t = k as f64 * T_S;
        let i = Vec2::new(1.5 * (210.0 * t).cos() + 0.2, 1.5 * (210.0 * t).sin());
        cm.current_model_step(i, w_e, t_r, T_S);
        for _ in 0..n_sub {
            let k1 = f(psi_rk, i);
            let k2 = f(psi_rk.add(k1.scale(h / 2.0)), i);
            let k3 = f(psi_rk.add(k2.scale(h / 2.0)), i);
            let k4 = f(psi_rk.add(k3.scale(h)), i);
            psi_rk = psi_rk.add(k1.add(k2.scale(2.0)).add(k3.scale(2.0)).add(k4).scale(h / 6.0));
        }
    }
    let err = cm.psi_r.sub(psi_rk).norm() / psi_rk.norm();
    assert!(err < 1e-10, "exact vs RK4: relative error {err:.2e}");
}

#[test]
fn the_eq8_decay_series_equals_the_library_exponential() {
    use mrasweep::model::real::exp_small;
    let mut worst = (0.0f64, 0.0f32);
    for n in -4000..=4000 {
        // x over ±1/16: the series inside ±1/32, the library function outside
        let x = n as f64 / 64000.0;
        let rel = (exp_small(x) - x.exp()).abs() / x.exp();
        let rel32 = (exp_small(x as f32) - (x as f32).exp()).abs() / (x as f32).exp();
        worst = (worst.0.max(rel), worst.1.max(rel32));
    }
    assert!(worst.0 < 4e-16, "f64: {:e}", worst.0);
    assert!(worst.1 < 2.5e-7, "f32: {:e}", worst.1);
}

/// The steady-state response of `chain` (integrator + compensation, fed `E·e^{jθk}` with the
/// compensation evaluated at ω) relative to the discrete pure integrator's closed form
/// `T_s·e^{jθ}/(e^{jθ} − 1)` (x ← x + T_s·e, output after the update). Returns (ratio re, ratio im).
fn chain_over_pure(cfg: &mrasweep::params::Config, w: f64) -> (f64, f64) {
    use mrasweep::model::compensation::Compensation;
    let t_s = cfg.sim.t_s_s;
    let mut it = Integrator::<f64>::new(&cfg.observer, t_s);
    let comp = Compensation::<f64>::new(cfg);
    let th = w * t_s;
    let (mut re, mut im) = (0.0, 0.0);
    let n = 12_000; // the neurons' double pole 0.992: transients below 1e-30 by then
    for k in 0..n {
        let e = Vec2::new((th * k as f64).cos(), (th * k as f64).sin());
        let y = comp.compensate(it.integrate(e), w, false);
        if k == n - 1 {
            // pure: T_s·e^{jθ}/(e^{jθ} − 1)·e_k ; ratio = y / pure
            let (ca, sa) = (th.cos(), th.sin());
            let d = Vec2::new(ca - 1.0, sa);
            let num = Vec2::new(t_s * ca, t_s * sa);
            let d2 = d.norm2();
            let g = Vec2::new((num.a * d.a + num.b * d.b) / d2, (num.b * d.a - num.a * d.b) / d2);
            let pure = g.cmul(e);
            let p2 = pure.norm2();
            re = (y.a * pure.a + y.b * pure.b) / p2;
            im = (y.b * pure.a - y.a * pure.b) / p2;
        }
    }
    (re, im)
}

#[test]
fn exact_compensation_makes_the_neuron_chain_and_the_lpf_respond_as_the_pure_integrator() {
    let neuron = crate::support::cfg("paper", &["observer.neuron_comp=exact"]);
    let lpf = crate::support::cfg("paper", &["observer.integrator=lpf", "observer.lpf_comp=exact"]);
    let w_c_neuron = neuron_corner_rad_s(0.004, T_S);
    let w_c_lpf = 2.0 * std::f64::consts::PI * lpf.observer.lpf_corner_hz;
    for (name, c, w_c) in [("neuron", &neuron, w_c_neuron), ("lpf", &lpf, w_c_lpf)] {
        // from where the fade-in is complete (1.5·ω_c) to 50·ω_c, both directions of rotation
        for m in [1.5, 2.0, 3.0, 5.0, 10.0, 20.0, 50.0, -2.0, -10.0] {
            let (re, im) = chain_over_pure(c, m * w_c);
            assert!(
                (re - 1.0).abs() < 1e-6 && im.abs() < 1e-6,
                "{name} at {m}·ω_c: response / pure integrator = {re:.9} {im:+.9}j"
            );
        }
    }
    // uncompensated, the neuron chain is off by the closed form H(e^{jθ})² at 2·ω_c (|H|² ≈ 0.8)
    let plain = crate::support::cfg("paper", &[]);
    let (re, im) = chain_over_pure(&plain, 2.0 * w_c_neuron);
    let th = 2.0 * w_c_neuron * T_S;
    let a = 1.0 - 2.0 * 0.004;
    let z = Vec2::new(th.cos(), th.sin());
    let h = {
        let (n, d) = (Vec2::new(z.a - 1.0, z.b), Vec2::new(z.a - a, z.b));
        Vec2::new((n.a * d.a + n.b * d.b) / d.norm2(), (n.b * d.a - n.a * d.b) / d.norm2())
    };
    let h2 = h.cmul(h);
    assert!((re - h2.a).abs() < 1e-9 && (im - h2.b).abs() < 1e-9, "uncompensated {re} {im} vs H² {h2:?}");
}

#[test]
fn continuous_compensation_leaves_the_closed_form_error_of_its_approximation() {
    // the chain compensated by C_c = 1 − jω_c/ω responds as the pure integrator times (C_c/C)²,
    // C = (e^{jθ} − a)/(e^{jθ} − 1) the exact inverse of one neuron
    let c = crate::support::cfg("paper", &["observer.neuron_comp=continuous"]);
    let w_c = neuron_corner_rad_s(0.004, T_S);
    let a = 1.0 - 2.0 * 0.004;
    for m in [1.5, 2.0, 5.0, 20.0] {
        let w = m * w_c;
        let th = w * T_S;
        let (num, den) = (Vec2::new(th.cos() - a, th.sin()), Vec2::new(th.cos() - 1.0, th.sin()));
        let exact =
            Vec2::new((num.a * den.a + num.b * den.b) / den.norm2(), (num.b * den.a - num.a * den.b) / den.norm2());
        let cont = Vec2::new(1.0, -w_c / w);
        let q = Vec2::new(
            (cont.a * exact.a + cont.b * exact.b) / exact.norm2(),
            (cont.b * exact.a - cont.a * exact.b) / exact.norm2(),
        );
        let q2 = q.cmul(q);
        let (re, im) = chain_over_pure(&c, w);
        assert!((re - q2.a).abs() < 1e-6 && (im - q2.b).abs() < 1e-6, "{m}·ω_c: {re} {im} vs (C_c/C)² {q2:?}");
    }
    // at 2·ω_c the approximation is off by about +1 % in magnitude: the flux bias the README names
    let (re, im) = chain_over_pure(&c, 2.0 * w_c);
    let mag = (re * re + im * im).sqrt();
    assert!(mag > 1.002 && mag < 1.02, "continuous form's magnitude error at 2·ω_c: {mag}");
}
