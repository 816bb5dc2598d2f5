//! The errors of a real drive: the averaged inverter against its closed form, dead-time compensation's
//! residual, per-phase current sensors' ripple in ω̂ (at ω_s for an offset, at 2ω_s for a gain), and
//! the rotor's temperature.

use crate::support::cfg;
use mrasweep::model::inverter::Inverter;
use mrasweep::model::{Instance, Vec2, run_instance};
use mrasweep::params::Config;
use std::f64::consts::PI;

/// The αβ vector of three phase values, written as the complex sum `(2/3)(a + b·e^{j2π/3} + c·e^{j4π/3})`
/// (not the model's Clarke transform).
fn space_vector(a: f64, b: f64, c: f64) -> (f64, f64) {
    let k = 2.0 / 3.0;
    let (c1, s1) = ((2.0 * PI / 3.0).cos(), (2.0 * PI / 3.0).sin());
    (k * (a + (b + c) * c1), k * (b - c) * s1)
}

fn averaged(extra: &[&str]) -> Config {
    let mut sets = vec!["inverter.model=averaged"];
    sets.extend_from_slice(extra);
    cfg("paper", &sets)
}

/// Per-phase error at full current for the paper drive's defaults: t_d·f_sw·U_dc + v_on.
const U_E: f64 = 2e-6 * 10e3 * 311.0 + 1.0;

#[test]
fn dead_time_error_matches_its_closed_form_and_its_fundamental() {
    let c = averaged(&["inverter.zero_band_a=0", "inverter.r_on_ohm=0"]);
    let inv = Inverter::<f64>::new(&c);
    let n = 3600;
    let (mut fund, mut worst) = (0.0, 0.0f64);
    for j in 0..n {
        let th = 2.0 * PI * (j as f64 + 0.5) / n as f64;
        let i = Vec2::new(3.0 * th.cos(), 3.0 * th.sin());
        // the error the machine sees: reference 0 → output −e
        let u = inv.output_voltage(Vec2::zero(), i);
        let sign = |phase: f64| (th - phase).cos().signum();
        let (ea, eb) = space_vector(U_E * sign(0.0), U_E * sign(2.0 * PI / 3.0), U_E * sign(4.0 * PI / 3.0));
        worst = worst.max(((-u.a - ea).powi(2) + (-u.b - eb).powi(2)).sqrt());
        fund += -(u.a * th.cos() + u.b * th.sin()) / n as f64;
    }
    assert!(worst < 1e-9 * U_E, "αβ error against the closed form: {worst:e} V");
    let closed = 4.0 / PI * U_E;
    assert!((fund / closed - 1.0).abs() < 0.01, "fundamental {fund:.4} V against (4/π)·U_e = {closed:.4} V");
}

#[test]
fn the_zero_current_band_is_linear_and_automatic() {
    // automatic band U_dc/(8·σL_s·f_sw) of the plant
    let c = averaged(&["inverter.r_on_ohm=0"]);
    let m = &c.machine;
    let sigma_l_s = (1.0 - m.l_m_h * m.l_m_h / (m.l_s_h * m.l_r_h)) * m.l_s_h;
    let band = 311.0 / (8.0 * sigma_l_s * 10e3);
    let inv = Inverter::<f64>::new(&c);
    // a current along α of a quarter of the band: phase a at +band/4, b and c at −band/8
    let i = Vec2::new(band / 4.0, 0.0);
    let u = inv.output_voltage(Vec2::zero(), i);
    let (ea, eb) = space_vector(U_E * 0.25, -U_E * 0.125, -U_E * 0.125);
    assert!((-u.a - ea).abs() < 1e-6 && (-u.b - eb).abs() < 1e-9, "{u:?} against ({ea}, {eb})");
}

#[test]
fn compensation_leaves_the_stated_residual() {
    let c = averaged(&["inverter.comp=true", "inverter.zero_band_a=0.2", "inverter.comp_band_a=0.2"]);
    let inv = Inverter::<f64>::new(&c);
    let u_cmd = Vec2::new(30.0, -12.0);
    let s = |x: f64| (x / 0.2).clamp(-1.0, 1.0);
    for (i, i_meas) in [((2.0, 1.0), (2.0, 1.0)), ((0.05, 1.5), (-0.1, 1.5)), ((-1.0, 0.02), (-1.0, 0.3))] {
        let (i, i_meas) = (Vec2::new(i.0, i.1), Vec2::new(i_meas.0, i_meas.1));
        let u = inv.output_voltage(inv.modulator_reference(u_cmd, i_meas), i);
        // stated residual per phase: U_e·(ŝ(î_x) − s(i_x)) − r_on·i_x
        let ph = |v: Vec2<f64>| {
            let (a, b) = (v.a, v.b);
            [a, -0.5 * a + 0.75f64.sqrt() * b, -0.5 * a - 0.75f64.sqrt() * b]
        };
        let (p, q) = (ph(i), ph(i_meas));
        let r: Vec<f64> = (0..3).map(|x| U_E * (s(q[x]) - s(p[x])) - 0.1 * p[x]).collect();
        let (ra, rb) = space_vector(r[0], r[1], r[2]);
        let got = (u.a - u_cmd.a, u.b - u_cmd.b);
        assert!(
            (got.0 - ra).abs() < 1e-9 && (got.1 - rb).abs() < 1e-9,
            "i {i:?}, î {i_meas:?}: {got:?} vs ({ra}, {rb})"
        );
    }
    // exact knowledge and the same current: only the slope is left
    let i = Vec2::new(1.2, -0.7);
    let u = inv.output_voltage(inv.modulator_reference(u_cmd, i), i);
    assert!((u.a - (u_cmd.a - 0.1 * i.a)).abs() < 1e-9 && (u.b - (u_cmd.b - 0.1 * i.b)).abs() < 1e-9);
}

/// A DC voltage replayed on the machine at standstill: the steady current is
/// `(u − (4/3)·U_e)/(R_s + r_on)` (phase a positive, b and c negative: one sector), and the observer
/// sees what its voltage source says. (ψ_r = L_m·i exceeds the saturation trip: it is off.)
#[test]
fn a_dc_voltage_through_the_inverter_gives_the_closed_form_current() {
    for (source, sensed) in [("measured", true), ("reconstructed", false)] {
        let c = averaged(&[
            "controller.mode=replay",
            "controller.replay_csv=(in memory)",
            "inverter.zero_band_a=0",
            "inverter.comp_band_a=0",
            &format!("sensors.voltage={source}"),
            "sensors.u_offset_alpha_v=0",
            "sensors.u_offset_beta_v=0",
            "scenario.speed_changes=[]",
            "scenario.load_changes=[]",
            "sim.t_end_s=1.5",
            "protection.psi_max_wb=0",
            "metrics.startup_s=0.5",
            "metrics.ss_window_s=0.3",
        ]);
        let mut inst = Instance::<f64>::new(&c, vec![(0, 20.0, 0.0)]);
        while inst.step() {}
        let want = (20.0 - 4.0 / 3.0 * U_E) / (4.37 + 0.1);
        let i = inst.x.i_s;
        assert_eq!(inst.k, inst.n_steps, "{source}: {:?}", inst.outcome());
        assert!((i.a / want - 1.0).abs() < 1e-4 && i.b.abs() < 1e-6, "{source}: i = {i:?}, closed form {want}");
        // measured: the inverter's output; reconstructed: the command less the drive's estimate
        let u_obs = inst.u_meas_prev;
        let want_u = if sensed { 20.0 - 4.0 / 3.0 * U_E - 0.1 * want } else { 20.0 - 4.0 / 3.0 * U_E };
        assert!(
            (u_obs.a - want_u).abs() < 1e-3 && u_obs.b.abs() < 1e-6,
            "{source}: observer's u = {u_obs:?}, want {want_u}"
        );
    }
}

/// Amplitude of `x` (sampled every `dt`) at frequency `f`, Hann-windowed.
fn amplitude(x: &[f64], dt: f64, f: f64) -> f64 {
    let n = x.len() as f64;
    let mean = x.iter().sum::<f64>() / n;
    let (mut re, mut im) = (0.0, 0.0);
    for (k, v) in x.iter().enumerate() {
        let w = 0.5 - 0.5 * (2.0 * PI * k as f64 / n).cos();
        let ph = 2.0 * PI * f * k as f64 * dt;
        re += w * (v - mean) * ph.cos();
        im -= w * (v - mean) * ph.sin();
    }
    4.0 * (re * re + im * im).sqrt() / n
}

/// ω̂_m over the last second of a 100 rad/s run at the working point (no load), sampled at 1 kHz.
fn speed_estimate(extra: &[&str]) -> Vec<f64> {
    let mut sets = vec![
        "scenario.speed_initial_rad_s=100",
        "scenario.speed_changes=[]",
        "scenario.load_changes=[]",
        "sim.t_end_s=2.5",
        "metrics.startup_s=1",
        "metrics.ss_window_s=0.5",
        "trid.method=off",
    ];
    sets.extend_from_slice(extra);
    let c = cfg("paper-working", &sets);
    let (o, trace) = run_instance::<f64>(&c, vec![], 10);
    assert!(!o.diverged, "{extra:?}: {o:?}");
    trace.iter().filter(|r| r.t_scenario_s >= 1.5).map(|r| r.w_m_hat_rad_s).collect()
}

/// The frequency in 2 … 150 Hz (0.1 Hz steps) where `x`'s spectrum peaks, and that peak.
fn peak(x: &[f64]) -> (f64, f64) {
    (20..1500)
        .map(|j| j as f64 * 0.1)
        .map(|f| (f, amplitude(x, 1e-3, f)))
        .fold((0.0, 0.0), |b, p| if p.1 > b.1 { p } else { b })
}

#[test]
fn current_sensor_offset_ripples_at_the_stator_frequency_and_gain_at_twice_it() {
    let f_s = 2.0 * 100.0 / (2.0 * PI); // p·ω_m/2π (no-load slip ≈ 0.1 Hz)
    let clean = speed_estimate(&[]);
    let offset = speed_estimate(&["sensors.i_offset_a_a=0.05"]);
    let gain = speed_estimate(&["sensors.i_gain_a=1.02"]);
    let (f1, a1) = peak(&offset);
    let (f2, a2) = peak(&gain);
    println!("offset: peak {a1:.4} rad/s at {f1:.1} Hz; gain: {a2:.4} rad/s at {f2:.1} Hz; f_s = {f_s:.2} Hz");
    assert!((f1 - f_s).abs() < 1.0, "offset ripple at {f1} Hz, expected ω_s/2π = {f_s:.2} Hz");
    assert!((f2 - 2.0 * f_s).abs() < 1.0, "gain ripple at {f2} Hz, expected 2ω_s/2π = {:.2} Hz", 2.0 * f_s);
    // the ripple is the sensors': the clean run has (almost) nothing there
    let (c1, c2) = (amplitude(&clean, 1e-3, f1), amplitude(&clean, 1e-3, f2));
    assert!(a1 > 20.0 * c1 && a2 > 20.0 * c2, "clean run: {c1:e} at {f1} Hz, {c2:e} at {f2} Hz");
}

#[test]
fn per_phase_sensors_without_errors_change_nothing_and_a_common_offset_cancels() {
    let base = cfg("paper", &[]);
    let (a, _) = run_instance::<f64>(&base, vec![], 0);
    let exact = cfg("paper", &["sensors.i_gain_a=1", "sensors.i_offset_b_a=0"]);
    let (b, _) = run_instance::<f64>(&exact, vec![], 0);
    assert_eq!(format!("{a:?}"), format!("{b:?}"));
    // the same offset on all three phases is zero sequence: the Clarke transform removes it
    let common = cfg("paper", &["sensors.i_offset_a_a=0.3", "sensors.i_offset_b_a=0.3", "sensors.i_offset_c_a=0.3"]);
    let s = mrasweep::model::sensors::Sensors::<f64>::new(&common.sensors, 1, 0);
    let i = Vec2::new(1.3, -0.4);
    let m = s.measure_current(i, 0);
    assert!((m.a - i.a).abs() < 1e-12 && (m.b - i.b).abs() < 1e-12, "{m:?}");
}

#[test]
fn rotor_temperature_sets_the_rotor_resistance() {
    let cold = cfg("paper", &[]);
    // equal temperatures: the resistance as given, to the bit
    assert_eq!(cold.t_r_actual_s(), cold.machine.l_r_h / cold.machine.r_r_ohm);
    let hot = cfg("paper", &["machine.rotor_temp_c=150"]);
    // aluminium, α₂₀ = 0.00403/K: R_r(150 °C)/R_r(20 °C) = 1 + 0.00403·130
    let ratio = hot.t_r_actual_s() / cold.t_r_actual_s();
    assert!((ratio - 1.0 / (1.0 + 0.00403 * 130.0)).abs() < 1e-12, "T_r ratio {ratio}");
    // commissioned warm (75 °C), running at 20 °C: a colder rotor has the longer T_r
    let warm = cfg("paper", &["nominal.rotor_temp_c=75"]);
    let r = warm.t_r_actual_s() / cold.t_r_actual_s();
    assert!((r - (1.0 + 0.00403 * 55.0)).abs() < 1e-12, "{r}");
    // the plant uses it
    let (o_hot, _) = run_instance::<f64>(&hot, vec![], 0);
    assert!((o_hot.t_r_actual_s - hot.t_r_actual_s()).abs() < 1e-15);
    // t_r_actual_s still sets T_r exactly, whatever the temperature
    let mut c = hot.clone();
    c.set_t_r_actual_s(0.1);
    assert!((c.t_r_actual_s() - 0.1).abs() < 1e-15);
}

/// `studies/four-quadrant.toml` on a few of its cells: its summary states the regenerating low-speed
/// failure of the pure integrator with R̂_s 10 % low (7 rad/s against the rated load) where the same
/// speed motoring settles, its absence with exact R_s, and the neuron chain with the corner fade of
/// before failing regenerating at 60 rad/s (ω_s inside its fade band ω_c … 1.5·ω_c) where motoring
/// settles (ω_s above), which the working point's fade rule settles.
#[test]
fn four_quadrant_summary_states_the_regenerating_failures_with_their_cells() {
    use crate::support::{fresh_dir, run_cpu};
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/studies/four-quadrant.toml")).unwrap();
    let speeds = text.lines().find(|l| l.starts_with("values = [-150.0")).expect("the speed axis");
    let loads = text.lines().find(|l| l.starts_with("linspace = [-2.5238")).expect("the load axis");
    let corner = "\n[[variant]]\nname = \"neuron-corner-fade\"\nset = { \"observer.comp_fade_w_rad_s\" = 0.0 }\n";
    let small =
        text.replace(speeds, "values = [-7.0, 7.0, 60.0]").replace(loads, "values = [-2.5238, 2.5238]") + corner;
    let dir = fresh_dir("drive", "four-quadrant");
    let study = dir.join("four-quadrant.toml");
    std::fs::write(&study, small).unwrap();
    run_cpu(&study, &dir.join("out"), &[]);
    let md = std::fs::read_to_string(dir.join("out/summary.md")).unwrap();
    let section = &md[md.find("## Four quadrants").expect("the four-quadrant section")..];
    let row = |case: &str| {
        section.lines().find(|l| l.starts_with(&format!("| {case} |"))).unwrap_or_else(|| panic!("{case}: {section}"))
    };
    let mirror = |case: &str| section.lines().find(|l| l.starts_with(&format!("- **{case}**"))).unwrap_or("");
    // exact R_s: nothing fails, motoring or regenerating
    assert!(row("pure").contains("| none | none |"), "{}", row("pure"));
    assert!(mirror("pure").is_empty(), "{section}");
    // R̂_s 10 % low: regenerating at ±7 rad/s fails, motoring at the same speed settles
    let low = mirror("pure-rs-10");
    assert!(low.contains("(7, -2.52)") && low.contains("(-7, 2.52)"), "{section}");
    // the neuron chain with the corner fade: 60 rad/s regenerating (ω_s = 105 rad/s < 1.5·ω_c = 120)
    // fails where motoring (ω_s = 135 rad/s) settles
    assert!(mirror("neuron-corner-fade").contains("(60, -2.52)"), "{section}");
    assert!(!row("neuron-corner-fade").contains("| 60 |"), "motoring at 60 rad/s settles: {section}");
    // the working point's fade rule: the same cell settles (its fade tops out at ω_1 = 63 rad/s el, below 1.5·ω_c)
    assert!(!mirror("neuron-working").contains("(60, -2.52)"), "{section}");
    assert!(!row("neuron-working").contains("| 60 |"), "{}", row("neuron-working"));
}

/// With one sample of computation delay every command reaches the machine one sample later: a replayed
/// voltage sequence (no feedback, the machine at rest and unloaded before it) gives, sample for
/// sample, the undelayed run's plant state one sample later — exactly, in f64.
#[test]
fn a_one_sample_delay_applies_each_command_one_sample_later() {
    let sets = |delay: &str| {
        averaged(&[
            "controller.mode=replay",
            "controller.replay_csv=(in memory)",
            &format!("inverter.delay_samples={delay}"),
            "metrics.div_speed_factor=50",
            "metrics.div_flux_factor=999",
            "scenario.speed_changes=[]",
            "scenario.load_changes=[]",
            "sim.t_end_s=0.1",
            "protection.psi_max_wb=0",
            "metrics.startup_s=0.05",
            "metrics.ss_window_s=0.04",
        ])
    };
    // (the observer runs on too, on different samples' noise: wide divergence bounds let it, and only
    // the plant is compared)
    let table = vec![(0, 20.0, 0.0), (300, 0.0, 25.0), (700, -30.0, 10.0)];
    let mut now = Instance::<f64>::new(&sets("0"), table.clone());
    let mut late = Instance::<f64>::new(&sets("1"), table);
    assert!(late.step(), "the delayed run's first sample");
    assert_eq!(late.x, now.x, "nothing is applied in the delayed run's first sample");
    let mut n = 0;
    while now.step() && late.step() {
        assert_eq!(late.x, now.x, "sample {n}: the delayed run one sample behind");
        assert_eq!(late.u_applied, now.u_applied, "sample {n}: the applied voltage");
        n += 1;
    }
    assert!(n + 2 >= now.n_steps as usize && now.x.i_s.norm() > 1.0, "{n} samples, i_s = {:?}", now.x.i_s);
}

/// Each phase's ripple over one carrier period, by brute force: the three legs switched by a
/// triangle carrier against their duties on a fine time grid, the phase-to-neutral voltage's
/// deviation from its mean integrated, half of its peak-to-peak (A).
fn ripple_by_simulation(d: [f64; 3], u_dc: f64, f_sw: f64, l: f64) -> [f64; 3] {
    let n = 200_000;
    let dt = 1.0 / (f_sw * n as f64);
    let mean: f64 = d.iter().sum::<f64>() / 3.0;
    let mut r = [0.0f64; 3];
    let (mut lo, mut hi) = ([0.0f64; 3], [0.0f64; 3]);
    for k in 0..n {
        // triangle carrier 0 → 1 → 0 over the period; a leg is on where its duty is above it
        let t = (k as f64 + 0.5) / n as f64;
        let carrier = if t < 0.5 { 1.0 - 2.0 * t } else { 2.0 * t - 1.0 };
        let s = d.map(|dx| if dx > carrier { 1.0 } else { 0.0 });
        let s_mean = (s[0] + s[1] + s[2]) / 3.0;
        for x in 0..3 {
            r[x] += u_dc * ((s[x] - s_mean) - (d[x] - mean)) * dt / l;
            lo[x] = lo[x].min(r[x]);
            hi[x] = hi[x].max(r[x]);
        }
    }
    [0, 1, 2].map(|x| 0.5 * (hi[x] - lo[x]))
}

#[test]
fn the_ripple_band_matches_the_switched_legs_and_vanishes_at_zero_modulation() {
    use mrasweep::model::inverter::{duties, ripple_bands};
    let c = Config::default();
    let (u_dc, f_sw) = (c.inverter.u_dc_v, c.inverter.f_sw_hz);
    let l = c.machine.sigma() * c.machine.l_s_h;
    let scale = u_dc / (f_sw * l);
    let worst = u_dc / (8.0 * l * f_sw);
    let mut low = 0.0f64;
    for (u, angle) in [(0.0, 0.0), (5.0, 0.3), (20.0, 1.0), (60.0, 2.0), (120.0, 0.1), (170.0, 4.0)] {
        let u_mod = Vec2::new(u * f64::cos(angle), u * f64::sin(angle));
        let d = duties(u_mod, 1.0 / u_dc);
        let band = ripple_bands(d, scale);
        let brute = ripple_by_simulation(d, u_dc, f_sw, l);
        for x in 0..3 {
            assert!(
                (band[x] - brute[x]).abs() < 1e-4 * worst + 1e-9,
                "|u| = {u} V: phase {x}: closed form {} A, switched legs {} A",
                band[x],
                brute[x]
            );
            assert!(
                band[x] <= worst * (1.0 + 1e-9),
                "|u| = {u} V: {} A above the single-leg worst case {worst} A",
                band[x]
            );
        }
        if u == 5.0 {
            low = band.iter().cloned().fold(0.0, f64::max);
        }
        if u == 0.0 {
            assert!(band.iter().all(|b| *b < 1e-12), "no modulation, no ripple: {band:?}");
        }
    }
    // at low modulation the single-leg worst case overstates the band many times over
    assert!(low < 0.2 * worst, "5 V: band {low} A against the single-leg {worst} A");
}
