//! The linearised closed loop (docs/method.md §11) against what is known without it: the analytic
//! poles of its sub-models, the growth of a small push through the full nonlinear step, and the
//! configurations it must refuse.

use crate::support::{bin, cfg, four_quadrant_drive, fresh_dir, rel, run_cpu};
use mrasweep::linear::coords::{coords, read, write};
use mrasweep::linear::point::{central_differences, eigenvalues};
use mrasweep::linear::{LinClass, Linearised, linearise, mode_growth, sensored_twin_start, simulate};
use mrasweep::model::compensation::Compensation;
use mrasweep::model::current_model::CurrentModel;
use mrasweep::model::integrator::Integrator;
use mrasweep::model::{Instance, Vec2};
use mrasweep::params::Config;

/// The neuron chain with the corner fade of before (the working point's is the fade rule).
const CORNER_FADE: [&str; 1] = ["observer.comp_fade_w_rad_s=0"];

/// The four-quadrant study's drive (`support::four_quadrant_drive`).
fn drive(w: f64, load: f64, extra: &[&str]) -> Config {
    four_quadrant_drive(w, load, extra)
}

const LPF: [&str; 2] = ["observer.integrator=lpf", "observer.lpf_comp=exact"];
const PURE_RS_LOW: [&str; 2] = ["observer.integrator=pure", "nominal.r_s_ohm=3.933"];

/// The instance's end state and its linearisation (Newton from there, then its sensored twin).
fn lin(c: &Config) -> (Instance<f64>, Linearised) {
    let end = simulate(c, Vec::new());
    let starts: Vec<_> = sensored_twin_start(c, Vec::new()).into_iter().collect();
    let l = linearise(c, &end, &starts);
    (end, l)
}

#[test]
fn the_state_coordinates_are_the_tagged_states_in_the_flux_frame_and_round_trip() {
    let end = simulate(&drive(100.0, 1.0, &[]), Vec::new());
    let names: Vec<String> = coords(&end).into_iter().map(|c| c.name).collect();
    for n in [
        "x.i_s.d",
        "x.i_s.q",
        "x.psi_r.d",
        "x.w_m",
        "vm.integrator.x.d",
        "vm.integrator.n1.y.q",
        "cm.psi_r.d",
        "mras.w_e_hat",
        "ctl.speed_pi.integral",
        "u_meas_prev.q",
        "i_meas_prev.d",
    ] {
        assert!(names.contains(&n.to_string()), "{n} missing from {names:?}");
    }
    // the frame's own vector gives its magnitude only; the gauge's neuron none at all
    assert!(!names.contains(&"cm.psi_r.q".to_string()));
    assert!(!names.iter().any(|n| n.starts_with("vm.integrator.n2")), "{names:?}");
    let mut a = end.clone();
    let (z, u) = read(&mut a);
    let d_psi = z[names.iter().position(|n| n == "cm.psi_r.d").unwrap()];
    assert!((d_psi - end.cm.psi_r.norm()).abs() < 1e-14, "{d_psi}");
    // the gauge: the raw integral carries x − y of the second neuron, and y is 0
    assert!(a.vm.integrator.n2.y.norm() == 0.0 && end.vm.integrator.n2.y.norm() > 0.0);
    let d = end.vm.integrator.x.sub(end.vm.integrator.n2.y);
    assert!(a.vm.integrator.x.sub(d).norm() < 1e-15);
    // written into another instance in another frame and read back: the same coordinates
    let mut b = Instance::<f64>::new(&drive(100.0, 1.0, &[]), Vec::new());
    let turned = u.cmul(Vec2::new(0.3f64.cos(), 0.3f64.sin()));
    write(&mut b, &z, turned);
    let (z2, u2) = read(&mut b);
    assert!(u2.sub(turned).norm() < 1e-15);
    for (k, (x, y)) in z.iter().zip(&z2).enumerate() {
        assert!((x - y).abs() <= 1e-12 * x.abs().max(1.0), "{}: {x} vs {y}", names[k]);
    }
}

#[test]
fn the_current_model_alone_on_a_given_speed_has_its_analytic_pole() {
    // ψ̂ ← e^{(−1/T̂_r + jω)T_s}·ψ̂ + …: the pole of dψ̂/dt = (−1/T̂_r + jω)ψ̂ + (L_m/T̂_r)·i, sampled
    let (t_r, w, t_s) = (0.0896, 150.0, 1e-4);
    let map = |z: &[f64]| {
        let mut m = CurrentModel::<f64>::new(0.2);
        m.psi_r = Vec2::new(z[0], z[1]);
        let p = m.current_model_step(Vec2::new(3.0, -1.0), w, t_r, t_s);
        vec![p.a, p.b]
    };
    let j = central_differences(&map, &[0.4, 0.1], &[1e-6, 1e-6]);
    let pole = nalgebra::Complex::new(-t_s / t_r, w * t_s).exp();
    let eig = eigenvalues(&j);
    for l in [pole, pole.conj()] {
        let near = eig.iter().map(|e| (e - l).norm()).fold(f64::INFINITY, f64::min);
        assert!(near < 1e-9, "{eig:?} against {l}");
    }
}

#[test]
fn the_pure_voltage_model_has_its_pole_on_the_unit_circle_alone_and_in_the_closed_loop() {
    // alone: x ← x + T_s·e, a pole at 1
    let c = drive(100.0, 1.0, &["observer.integrator=pure"]);
    let map = |z: &[f64]| {
        let mut i = Integrator::<f64>::new(&c.observer, c.sim.t_s_s);
        i.x = Vec2::new(z[0], z[1]);
        let x = i.integrate(Vec2::new(50.0, -20.0));
        vec![x.a, x.b]
    };
    let j = central_differences(&map, &[0.5, 0.2], &[1e-6, 1e-6]);
    assert!(eigenvalues(&j).iter().all(|e| (e - 1.0).norm() < 1e-9));
    // closed, with the observer's R_s exact: the integrator's DC mode stays neutral (nothing feeds the
    // flux error back), |λ| = 1 to ~1e-7 — the class says so; a constant in the stationary frame, it
    // turns at the stator frequency in the flux frame (ω_s = p·ω + slip, the slip a few % here)
    let (end, l) = lin(&c);
    assert_eq!(l.lin_class, Some(LinClass::Neutral), "{l:?}");
    assert!(l.lin_sigma_per_s.abs() < 2e-3, "{l:?}");
    let f_rotor = end.plant.pole_pairs * end.x.w_m / (2.0 * std::f64::consts::PI);
    assert!(l.lin_mode_hz > f_rotor && l.lin_mode_hz < 1.1 * f_rotor, "{} Hz against {f_rotor} Hz", l.lin_mode_hz);
    // the integrator with R_s 10 % low: that mode is no longer neutral
    let (_, low) = lin(&drive(100.0, 1.0, &PURE_RS_LOW));
    assert!(matches!(low.lin_class, Some(LinClass::Stable | LinClass::Unstable)), "{low:?}");
    assert!(low.lin_sigma_per_s.abs() > 0.05, "{low:?}");
}

/// Positive-sequence response `y/e` of a linear αβ map at `e = e^{jθk}` from its 2-input/2-output
/// state-space matrices (A, B, C, D by central differences).
fn positive_sequence_response(
    a: &nalgebra::DMatrix<f64>,
    b: &nalgebra::DMatrix<f64>,
    c: &nalgebra::DMatrix<f64>,
    d: &nalgebra::DMatrix<f64>,
    theta: f64,
) -> nalgebra::Complex<f64> {
    use nalgebra::{Complex, DMatrix};
    let n = a.nrows();
    let z = Complex::new(theta.cos(), theta.sin());
    let cx = |m: &DMatrix<f64>| m.map(|x| Complex::new(x, 0.0));
    let zi_a = DMatrix::from_fn(n, n, |r, k| if r == k { z } else { Complex::new(0.0, 0.0) }) - cx(a);
    let g = cx(c) * zi_a.lu().try_inverse().unwrap() * cx(b) + cx(d);
    // input (1, −j)·e^{jθk} is the positive sequence; its output's α part divided by the input's
    let e = nalgebra::DVector::from_vec(vec![Complex::new(1.0, 0.0), Complex::new(0.0, -1.0)]);
    (g * e)[0]
}

#[test]
fn exact_compensation_makes_the_neuron_chain_respond_as_the_pure_integrator_at_the_fundamental() {
    // the chain neuron → integrator → neuron, compensated by C_b(ω̂_f)² at ω̂_f held, linearised as a
    // map of (its states, the emf) by central differences, against T_s·z/(z − 1) at z = e^{jω̂_f T_s}
    let c = drive(100.0, 1.0, &[]);
    let t_s = c.sim.t_s_s;
    let w_f = 200.0;
    let chain = |z: &[f64]| -> (Vec<f64>, Vec<f64>) {
        let mut i = Integrator::<f64>::new(&c.observer, t_s);
        i.n1.y = Vec2::new(z[0], z[1]);
        i.x = Vec2::new(z[2], z[3]);
        i.n2.y = Vec2::new(z[4], z[5]);
        let raw = i.integrate(Vec2::new(z[6], z[7]));
        let out = Compensation::<f64>::new(&c).compensate(raw, w_f, false);
        (vec![i.n1.y.a, i.n1.y.b, i.x.a, i.x.b, i.n2.y.a, i.n2.y.b], vec![out.a, out.b])
    };
    let z0 = [0.0; 8];
    let j_state = central_differences(&|z| chain(z).0, &z0, &[1e-6; 8]);
    let j_out = central_differences(&|z| chain(z).1, &z0, &[1e-6; 8]);
    let (a, b) = (j_state.columns(0, 6).into_owned(), j_state.columns(6, 2).into_owned());
    let (cm, d) = (j_out.columns(0, 6).into_owned(), j_out.columns(6, 2).into_owned());
    // the output is read after the sample's update: y_k = C·x_{k+1} … written as C·A x_k + (C·B + D)…
    // here the map gives y directly from (x_k, e_k), so G(z) = C(zI − A)⁻¹B·… for the next sample:
    // compare the chain's response with the pure integrator's, both as maps (x_k, e_k) → y_k
    let pure = |theta: f64| {
        let z = nalgebra::Complex::new(theta.cos(), theta.sin());
        z * t_s / (z - 1.0)
    };
    let theta = w_f * t_s;
    let g = positive_sequence_response(&a, &b, &cm, &d, theta);
    assert!((g - pure(theta)).norm() < 1e-6 * pure(theta).norm(), "{g} vs {}", pure(theta));
    // off the fundamental (ω = 1.3·ω̂_f) it is not the pure integrator's
    let g_off = positive_sequence_response(&a, &b, &cm, &d, 1.3 * theta);
    assert!((g_off - pure(1.3 * theta)).norm() > 1e-3 * pure(1.3 * theta).norm());
}

#[test]
fn a_push_along_the_dominant_mode_grows_at_ln_rho_over_t_s_at_ten_operating_points() {
    let points: [(f64, f64, &[&str]); 10] = [
        (100.0, 0.0, &[]),
        (-100.0, -2.5238, &[]),
        (50.0, 2.5238, &CORNER_FADE),
        (-50.0, -2.5238, &CORNER_FADE),
        (100.0, 2.5238, &LPF),
        (-50.0, 0.0, &LPF),
        (5.0, -2.5238, &LPF),
        (20.0, -2.5238, &PURE_RS_LOW),
        (-100.0, 1.0, &PURE_RS_LOW),
        (50.0, 0.0, &PURE_RS_LOW),
    ];
    let mut signs = (0, 0);
    for (w, load, extra) in points {
        let c = drive(w, load, extra);
        let (end, l) = lin(&c);
        let z = l.fixed_point.as_ref().unwrap_or_else(|| panic!("{w} {load} {extra:?}: {l:?}"));
        let (predicted, measured) = mode_growth(&c, &end, z).expect("a mode to push");
        assert!(predicted.abs() > 0.5, "{w} {load} {extra:?}: σ = {predicted}");
        assert!(rel(measured, predicted) < 0.01, "{w} {load} {extra:?}: predicted {predicted}, measured {measured}");
        if predicted > 0.0 { signs.1 += 1 } else { signs.0 += 1 }
    }
    assert!(signs.0 >= 3 && signs.1 >= 3, "both decaying and growing modes checked: {signs:?}");
}

#[test]
fn the_neuron_chain_is_unstable_inside_the_corner_fade_with_a_period_two_mode_and_stable_with_the_fade_rule() {
    // ω̂_f ≈ 2·50 rad/s + slip: inside the corner fade (ω_c … 1.5·ω_c, ω_c ≈ 80 rad/s): the fade's
    // slope reverses ∂arg(C_b²)/∂ω̂_f; the dominant eigenvalue is real and negative (5 kHz at 100 µs),
    // closed through ω̂ and, relative to the states' sizes at the fixed point, mostly the observer's
    // voltage of k − 1 (as the independent model of the next test finds)
    let (_, l) = lin(&drive(50.0, 2.5238, &CORNER_FADE));
    assert_eq!(l.lin_class, Some(LinClass::Unstable), "{l:?}");
    assert!((l.lin_mode_hz - 5000.0).abs() < 1e-6, "{l:?}");
    assert!(l.lin_mode_states.starts_with("u_meas_prev"), "{l:?}");
    assert!(l.lin_mode_states.contains("mras.w_e_hat"), "{l:?}");
    assert!(l.lin_active.contains("compensation fade"), "{l:?}");
    // above the fade the same drive is stable
    let (_, above) = lin(&drive(100.0, 2.5238, &CORNER_FADE));
    assert_eq!(above.lin_class, Some(LinClass::Stable), "{above:?}");
    // the working point's fade rule moves the fade below the frequencies the compensated loop holds
    // at: the same operating point is stable
    let (_, rule) = lin(&drive(50.0, 2.5238, &[]));
    assert_eq!(rule.lin_class, Some(LinClass::Stable), "{rule:?}");
}

/// The fade band's verdict, with and without one sample of delay, against a model of the same loop
/// written again from docs/method.md alone (tests/independent/fade_band_delay.py, numpy): dominant
/// eigenvalue within 1e-6, verdict, the state leading the mode, the fixed point's distance to the
/// fade top. Needs python3 with numpy; without it the test prints SKIP — unless REQUIRE_NUMPY is set
/// (CI), when it fails.
#[test]
fn the_fade_band_verdict_with_and_without_delay_matches_an_independent_discrete_model() {
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/independent/fade_band_delay.py");
    let numpy = std::process::Command::new("python3").args(["-c", "import numpy"]).output();
    if !numpy.is_ok_and(|o| o.status.success()) {
        assert!(std::env::var("REQUIRE_NUMPY").is_err(), "REQUIRE_NUMPY is set and python3 with numpy is not there");
        println!("SKIP the independent model: no python3 with numpy (apt-get install python3-numpy)");
        return;
    }
    let out = std::process::Command::new("python3")
        .args([script, "--tool", env!("CARGO_BIN_EXE_mrasweep")])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}{}", String::from_utf8_lossy(&out.stderr));
    assert!(text.contains("delay 1, fade corner") && text.trim_end().ends_with("agree"), "{text}");
}

#[test]
fn loops_that_are_not_invariant_under_rotation_are_not_linearised() {
    for (why, extra) in [
        ("sensor offset", &["sensors.u_offset_alpha_v=0.5"][..]),
        (
            "dead time",
            &[
                "inverter.model=averaged",
                "inverter.comp=true",
                "inverter.comp_dead_time_s=1.8e-6",
                "sensors.voltage=reconstructed",
            ][..],
        ),
    ] {
        let (_, l) = lin(&drive(100.0, 1.0, extra));
        assert_eq!(l.lin_class, Some(LinClass::NotApplicable), "{why}: {l:?}");
        assert!(l.lin_note.contains("not invariant under rotation"), "{why}: {}", l.lin_note);
    }
    let (_, vhz) = lin(&cfg("paper-working", &["controller.mode=vhz", "trid.method=off"]));
    assert_eq!(vhz.lin_class, Some(LinClass::NotApplicable));
}

#[test]
fn a_linearised_study_writes_linear_csv_and_compares_it_with_the_outcome() {
    let dir = fresh_dir("lin", "study");
    let study = dir.join("s.toml");
    std::fs::write(
        &study,
        r#"name = "lin-small"
[base]
preset = "paper-working"
set = { "trid.method" = "off", "sensors.u_offset_alpha_v" = 0.0, "sensors.u_offset_beta_v" = 0.0, "sim.t_end_s" = 3.5, "metrics.startup_s" = 0.3, "metrics.ss_window_s" = 0.4, "scenario.speed_initial_rad_s" = 100.0, "scenario.speed_changes" = [{ t_s = 1.5, to = 100.0, ramp_s = 0.5 }], "scenario.load_changes" = [{ t_s = 0.5, to = 0.0, ramp_s = 0.2 }] }
[[axis]]
param = "speed_step_rad_s"
values = [50.0, 100.0]
[[axis]]
param = "load_step_nm"
values = [0.0, 2.5238]
[linearise]
mode_checks = 2
"#,
    )
    .unwrap();
    let out = dir.join("out");
    run_cpu(&study, &out, &[]);
    let csv = std::fs::read_to_string(out.join("linear.csv")).unwrap();
    let t = mrasweep::study::results::Table::parse(&csv).unwrap();
    assert_eq!(t.len(), 4);
    for c in ["id", "speed_step_rad_s", "outcome", "lin_class", "lin_rho", "lin_sigma_per_s", "verdict", "disagreement"]
    {
        assert!(t.col(c).is_some(), "{c} missing: {csv}");
    }
    // the 100 rad/s cells are stable and settled, the rated-load 50 rad/s one inside the fade unstable
    let rows = t.to_rows();
    let h = |n: &str| t.col(n).unwrap();
    for r in &rows {
        if r[h("speed_step_rad_s")] == "100" {
            assert_eq!((r[h("lin_class")].as_str(), r[h("verdict")].as_str()), ("stable", "agree"), "{r:?}");
        }
    }
    let summary = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(summary.contains("## Linearised loop") && summary.contains("Mode check"), "{summary}");
    // a shard linearises its own instances only, with the same verdicts
    let shard = dir.join("shard");
    run_cpu(&study, &shard, &["--shard", "1/2"]);
    let part =
        mrasweep::study::results::Table::parse(&std::fs::read_to_string(shard.join("linear.csv")).unwrap()).unwrap();
    assert_eq!(part.len(), 2);
    let whole: Vec<Vec<String>> = t.to_rows().into_iter().filter(|r| r[0] == "2" || r[0] == "3").collect();
    assert_eq!(part.to_rows(), whole);
}

#[test]
fn the_linearise_command_prints_the_verdict_as_json() {
    let o = bin()
        .args(["linearise", "--set", "trid.method=off", "--set", "sensors.u_offset_alpha_v=0", "--set"])
        .args(["sensors.u_offset_beta_v=0", "--mode-check", "--json"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let l = &v[0];
    assert_eq!(l["lin_class"], "stable", "{l}");
    let (p, m) = (
        l["mode_check"]["predicted_sigma_per_s"].as_f64().unwrap(),
        l["mode_check"]["measured_sigma_per_s"].as_f64().unwrap(),
    );
    assert!(rel(m, p) < 0.01, "{p} {m}");
    assert!(l["eigenvalues"].as_array().unwrap().len() >= 10);
}

#[test]
fn the_fade_rule_moves_the_fade_below_the_frequencies_the_compensation_loop_holds_at() {
    // the working neuron chain: ω_c = −ln(1 − 2·0.004)/100 µs = 80.32 rad/s, the pole rule's a = 38,
    // K_p = 2a − 1/T̂_r0 = 64.84 (normalised); K_p·g(ω_1) = 1 at ω_1² = 2·K_p·ω_c − ω_c² = 63.0² → ω_0 = 41
    let c = drive(50.0, 2.5238, &["observer.comp_fade_w_rad_s=-1"]);
    let w_c = mrasweep::model::integrator::neuron_corner_rad_s(0.004, 1e-4);
    assert_eq!(mrasweep::model::compensation::fade_w_rad_s(&c, w_c), 41.0);
    // where the fade band made the loop unstable (the test above), it is stable now
    let (_, l) = lin(&c);
    assert_eq!(l.lin_class, Some(LinClass::Stable), "{l:?}");
    assert!(!l.lin_active.contains("compensation fade"), "{l:?}");
}

/// The command a computation delay holds is a state of the one-sample map where the delay is on, and
/// only there (off, the coordinates are those of before).
#[test]
fn a_computation_delay_adds_its_pending_command_to_the_loop() {
    let names = |extra: &[&str]| -> Vec<String> {
        coords(&simulate(&drive(100.0, 1.0, extra), Vec::new())).into_iter().map(|c| c.name).collect()
    };
    let off = names(&[]);
    let on = names(&["inverter.delay_samples=1"]);
    assert!(!off.iter().any(|n| n.starts_with("inverter.")), "{off:?}");
    let extra: Vec<&String> = on.iter().filter(|n| !off.contains(n)).collect();
    assert_eq!(extra, ["inverter.pending.d", "inverter.pending.q"], "{on:?}");
}
