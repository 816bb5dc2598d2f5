//! Named starting points: the paper's scenarios (docs/method.md §5).

use super::config::{Change, Config, IntegratorKind, NeuronComp, StartKind, Startup, TrIdMethod};
use super::error::ConfigError;

pub const PRESETS: &[(&str, &str)] = &[
    (
        "paper-working",
        "paper + the working point: premagnetise, ramp, sensored start handed over once the observer agrees, exact neuron compensation, pole rule, fade rule",
    ),
    (
        "paper-working-corr",
        "paper-working with the correlation T_r law: 0.1 A at 10 Hz on i_sM*, τ_id = 0.2 s, T̂_r0 = 0.0896 s",
    ),
    (
        "paper",
        "Sect. 3 literally: 80 → 100 rad/s at 1 s, rated load at 2 s, 0.5 V offset, neuron integrator, T_r law (21) (diverges)",
    ),
    ("experiment", "Sect. 4 simulated: 540 → 800 r/min ramp at 1.5 s, half-rated load at 3 s, sensor noise"),
    (
        "table2",
        "Table 2: actual T_r ∈ {0.089, 0.094, 0.127, 0.156} s, coupled, law (21) and the correlation law at the working point, T̂_r0 = 0.0896 s, 0.1 A at 10 Hz",
    ),
    (
        "bare",
        "the seed machine with the parameter table's defaults only (`mrasweep params`): neuron integrator, no offset, T_r identification off, no start-up aid (also accepted as `default`; the default preset is paper-working)",
    ),
];

/// The actual rotor time constants of the paper's Table 2 and the paper's printed estimates
/// (traditional, proposed), for comparison only: nothing is tuned toward them.
pub const TABLE2_PAPER: &[(f64, f64, f64)] =
    &[(0.089, 0.071, 0.083), (0.094, 0.096, 0.095), (0.127, 0.103, 0.119), (0.156, 0.149, 0.153)];

/// The paper's simulation (Sect. 3).
pub fn paper() -> Config {
    let mut c = Config::default();
    c.sensors.u_offset_alpha_v = 0.5;
    c.sensors.u_offset_beta_v = 0.5;
    c.observer.integrator = IntegratorKind::Neuron;
    c.trid.method = TrIdMethod::Paper;
    c
}

/// The paper's configuration at a working point: the smallest standard set of additions with which
/// its observer runs at T_s = 100 µs — a sensored start handed over once the observer agrees (from
/// 0.3 s), exact compensation of the neuron chain at ω̂_f, and the speed-adaptation pole from the
/// compensation-loop rule, and the compensation faded in below the frequencies that loop holds at (the
/// fade rule, docs/method.md §11.5: the default fade at the corner ω_c leaves a sample-to-sample
/// unstable band at 80–120 rad/s el; `observer.comp_fade_w_rad_s = 0` is that corner fade) — started
/// as a drive starts: premagnetised, the reference ramped, the observer held below its valid
/// frequency, the paper's scenario after that. The T_r law is the paper's, as in `paper`; for the
/// correlation law the gate rule (`trid.corr_gate_pct = 10`).
pub fn paper_working() -> Config {
    let mut c = paper();
    c.controller.start = StartKind::Premagnetise;
    c.controller.startup = Startup::Sensored;
    c.observer.neuron_comp = NeuronComp::Exact;
    c.observer.speed_pole_auto = true;
    c.observer.comp_fade_w_rad_s = FADE_RULE;
    c.trid.corr_gate_pct = GATE_RULE;
    c
}

/// `observer.comp_fade_w_rad_s` for the fade rule (any negative value).
pub const FADE_RULE: f64 = -1.0;
/// `trid.corr_gate_pct` by the correlation law's gate rule (docs/method.md §3.5): above half the
/// peak-to-peak of the largest limit cycle a detuned T̂_r0 causes over T̂_r0/T_r ∈ [0.5, 2] (8.8 % of
/// rated speed, at 0.5), so that the law sees whole cycles and ends them, and below the speed PI's
/// linear range `i_T,max/K_p,ω` (16.4 %, 24.0 rad/s at `paper-working`), where starts and steps saturate the loop and would kick
/// T̂_r. The 1 % of before never opened in a limit cycle.
pub const GATE_RULE: f64 = 10.0;

/// The working point with T_r identified by the correlation law: 0.1 A at 10 Hz on i_sM* (inside the
/// injection window `1.25·a ≲ 2π f_inj ≤ ω_e,min − 1.2·ω_c`, 7.6–10.1 Hz here), from T̂_r0 = 0.0896 s.
pub fn paper_working_corr() -> Config {
    let mut c = paper_working();
    c.trid.method = TrIdMethod::Correlation;
    c.trid.inj_amp_a = 0.1;
    c.trid.inj_freq_hz = 10.0;
    c.nominal.t_r_hat0_s = 0.0896;
    c
}

/// The paper's experiment (Sect. 4), simulated. The paper gives 540 r/min and no magnitudes for the
/// speed increase and load change; we choose 540 → 800 r/min over 0.5 s from 1.5 s and half-rated load
/// from 3 s, with 1 V and 10 mA of sensor noise, as a DSP drive's converters would show.
pub fn experiment() -> Config {
    let mut c = paper();
    let rpm = std::f64::consts::PI / 30.0;
    c.sim.t_end_s = 4.5;
    c.scenario.speed_initial_rad_s = 540.0 * rpm;
    c.scenario.speed_changes = vec![Change { at_s: 1.5, to: 800.0 * rpm, ramp_s: 0.5 }];
    c.scenario.load_initial_nm = 0.0;
    c.scenario.load_changes = vec![Change { at_s: 3.0, to: 0.5 * c.machine.rated_torque_nm, ramp_s: 0.0 }];
    c.sensors.u_noise_std_v = 1.0;
    c.sensors.i_noise_std_a = 0.01;
    c
}

/// One instance per (actual T_r, law) of Table 2, on the paper scenario at the working point
/// (`paper-working`: neuron integrator, 0.5 V offset, sensored start, exact compensation, pole rule),
/// from T̂_r0 = 0.0896 s. Every law gets the same excitation, 0.1 A at 10 Hz on i_sM* (the correlation
/// law's window; law (21) and the coupled law are blind to it in steady state, see docs/method.md §3.5).
pub fn table2() -> Vec<(String, Config)> {
    let mut out = Vec::new();
    for &(t_r, _, _) in TABLE2_PAPER {
        for method in TABLE2_LAWS {
            let mut c = paper_working_corr();
            c.set_t_r_actual_s(t_r);
            c.trid.method = method;
            out.push((format!("tr{t_r:.3}_{}", law_name(method)), c));
        }
    }
    out
}

/// The laws Table 2 compares, in its column order.
pub const TABLE2_LAWS: [TrIdMethod; 3] = [TrIdMethod::Coupled, TrIdMethod::Paper, TrIdMethod::Correlation];

/// A law's name as `trid.method` spells it (its serde name: one spelling, in the enum).
pub fn law_name(m: TrIdMethod) -> String {
    serde_json::to_value(m)
        .ok()
        .and_then(|v| v.as_str().map(str::to_owned))
        .expect("a unit variant serialises as its name")
}

/// The instances a preset stands for, each with a label (one for single-instance presets).
pub fn preset(name: &str) -> Result<Vec<(String, Config)>, ConfigError> {
    match name {
        "paper" => Ok(vec![("paper".into(), paper())]),
        "paper-working" => Ok(vec![("paper-working".into(), paper_working())]),
        "paper-working-corr" => Ok(vec![("paper-working-corr".into(), paper_working_corr())]),
        "experiment" => Ok(vec![("experiment".into(), experiment())]),
        "table2" => Ok(table2()),
        "bare" | "default" => Ok(vec![(name.into(), Config::default())]),
        _ => Err(ConfigError::UnknownPreset {
            name: name.into(),
            known: PRESETS.iter().map(|p| p.0).collect::<Vec<_>>().join(", "),
            hint: crate::suggest::did_you_mean(name, PRESETS.iter().map(|p| p.0)),
        }),
    }
}
