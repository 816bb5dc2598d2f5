//! Parameters: the catalogue covers the configuration, presets load, and each bad input gets an error
//! that names the parameter.

use mrasweep::params::{self, Config, ConfigError, spec::SPECS};

fn leaves(v: &toml::Value, prefix: &str, out: &mut Vec<String>) {
    match v {
        toml::Value::Table(t) => {
            for (k, v) in t {
                let p = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
                leaves(v, &p, out);
            }
        }
        _ => out.push(prefix.to_string()),
    }
}

#[test]
fn the_catalogue_lists_exactly_the_configuration_fields() {
    let mut paths = Vec::new();
    leaves(&toml::Value::try_from(Config::default()).unwrap(), "", &mut paths);
    let mut specs: Vec<String> = SPECS.iter().map(|s| s.path.to_string()).collect();
    paths.sort();
    specs.sort();
    assert_eq!(paths, specs);
}

#[test]
fn presets_load_and_validate() {
    for &(p, _) in params::presets::PRESETS {
        let v = params::load(Some(p), None, &[]).unwrap_or_else(|e| panic!("{p}: {e}"));
        assert!(!v.is_empty());
    }
    assert_eq!(params::load(Some("table2"), None, &[]).unwrap().len(), 12);
}

#[test]
fn corrected_seed_machine() {
    let c = params::Config::default();
    let m = &c.machine;
    assert!((c.t_r_actual_s() - 0.0896).abs() < 1e-4, "T_r = {}", c.t_r_actual_s());
    assert!((m.sigma() - 0.1332).abs() < 1e-4, "σ = {}", m.sigma());
    assert_eq!(m.pole_pairs, 2.0);
    assert!((m.rated_torque_nm - 2.52).abs() < 0.01);
}

fn err(sets: &[&str]) -> String {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    match params::load(Some("paper"), None, &sets) {
        Ok(_) => panic!("{sets:?} should be refused"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn bad_inputs_name_the_parameter_its_value_and_the_range() {
    let cases: &[(&[&str], &[&str])] = &[
        (&["machine.r_s_ohm=-1"], &["machine.r_s_ohm", "-1", "(0, 1000]"]),
        (&["machine.j_kgm2=0"], &["machine.j_kgm2", "0"]),
        (&["machine.l_m_h=0.4"], &["machine.l_m_h", "0.4", "machine.l_s_h"]),
        (&["nominal.l_m_h=0.33"], &["nominal.l_m_h", "0.33"]),
        (&["sim.t_s_s=0.005"], &["sim.t_s_s", "unstable", "plant_substeps"]),
        (&["sim.t_s_s=1"], &["sim.t_s_s", "1"]),
        (&["machine.pole_pairs=2.5"], &["machine.pole_pairs", "2.5", "must be a whole number", "[1, 32]"]),
        (&["no.such=1"], &["no.such", "mrasweep params"]),
        (&["machine.r_s_oh=1"], &["machine.r_s_oh"]),
        (&["observer.integrator=trapezoid"], &["trapezoid", "pure", "neuron"]),
        (&["machine.r_s_ohm=abc"], &["machine.r_s_ohm"]),
        (&["metrics.ss_window_s=1.5"], &["metrics.ss_window_s", "1.5"]),
        (&["metrics.startup_s=5"], &["metrics.startup_s", "5"]),
        (&["scenario.speed_changes=[{t_s=4.0, to=100.0}]"], &["scenario.speed_changes[0].t_s", "4"]),
        (&["scenario.load_changes=[{t_s=2.0, to=1.0}, {t_s=1.0, to=2.0}]"], &["scenario.load_changes[1].t_s"]),
        (&["trid.t_r_min_s=0.6"], &["trid.t_r_min_s", "0.6", "t_r_max_s"]),
        (&["nominal.t_r_hat0_s=0.01"], &["nominal.t_r_hat0_s", "0.01"]),
        (&["controller.mode=replay"], &["controller.replay_csv"]),
        (&["observer.neuron_t1=0.6"], &["observer.neuron_t1", "0.6"]),
        (&["observer.lpf_corner_hz=6000"], &["observer.lpf_corner_hz", "Nyquist"]),
        (&["controller.current_bw_hz=5000"], &["controller.current_bw_hz"]),
        (&["sensors.u_noise_std_v=-1"], &["sensors.u_noise_std_v", "-1"]),
        (&["sim.plant_substeps=0"], &["sim.plant_substeps", "0"]),
        (&["noequals"], &["noequals", "PATH=VALUE"]),
    ];
    for (sets, needles) in cases {
        let e = err(sets);
        for n in *needles {
            assert!(e.contains(n), "{sets:?}: error `{e}` does not mention `{n}`");
        }
    }
}

#[test]
fn more_substeps_make_a_long_sample_time_acceptable() {
    let sets = vec![
        "sim.t_s_s=0.005".to_string(),
        "sim.plant_substeps=20".to_string(),
        "controller.current_bw_hz=10".to_string(),
    ];
    match params::load(Some("default"), None, &sets) {
        Ok(_) => {}
        Err(ConfigError::Inconsistent { path, .. }) if path == "sim.t_s_s" => {
            panic!("20 substeps should make 5 ms stable")
        }
        Err(e) => assert!(!e.to_string().contains("unstable"), "{e}"),
    }
}

#[test]
fn unknown_preset_is_refused_with_the_list() {
    let e = params::load(Some("nope"), None, &[]).unwrap_err().to_string();
    assert!(e.contains("nope") && e.contains("paper") && e.contains("table2"), "{e}");
}

#[test]
fn config_file_errors_carry_line_and_column() {
    let dir = std::env::temp_dir().join(format!("mrasweep-params-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let f = dir.join("bad.toml");
    std::fs::write(&f, "preset = \"paper\"\n[machine]\nr_s_ohm = 4.0\nr_s_ohmm = 3.0\n").unwrap();
    let e = params::load(None, Some(&f), &[]).unwrap_err().to_string();
    assert!(e.contains("r_s_ohmm") && e.contains("line 4"), "{e}");
    std::fs::write(&f, "[machine]\nr_s_ohm = \"four\"\n").unwrap();
    let e = params::load(None, Some(&f), &[]).unwrap_err().to_string();
    assert!(e.contains("r_s_ohm") && e.contains("line 2"), "{e}");
    std::fs::write(&f, "preset = \"default\"\n[observer]\nintegrator = \"pure\"\n").unwrap();
    let v = params::load(None, Some(&f), &[]).unwrap();
    assert_eq!(v[0].1.observer.integrator, params::IntegratorKind::Pure);
    assert_eq!(v[0].1.sensors.u_offset_alpha_v, 0.0, "the file's preset (default) was used");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The names serde accepts for a configuration enum, read from its own "expected one of" message.
fn serde_names<T: serde::de::DeserializeOwned>() -> Vec<String> {
    let e = toml::from_str::<std::collections::BTreeMap<String, T>>("v = \"?\"").err().expect("refused").to_string();
    // "expected `a`", "expected `a` or `b`", "expected one of `a`, `b`, `c`"
    let list = e.split("expected").nth(1).unwrap_or_else(|| panic!("{e}"));
    list.split('`').skip(1).step_by(2).map(String::from).collect()
}

/// Every enumeration of the catalogue lists exactly the variants of its configuration enum, so a new
/// integrator, law or mode is selectable (and enters the verification batch) once it exists.
#[test]
fn each_catalogue_enumeration_lists_exactly_its_enum_variants() {
    use mrasweep::params::spec::{Kind, find};
    use mrasweep::params::*;
    let cases: Vec<(&str, Vec<String>)> = vec![
        ("controller.mode", serde_names::<ControlMode>()),
        ("controller.startup", serde_names::<Startup>()),
        ("controller.start", serde_names::<StartKind>()),
        ("controller.field_angle", serde_names::<FieldAngle>()),
        ("observer.neuron_comp", serde_names::<NeuronComp>()),
        ("observer.lpf_comp", serde_names::<LpfComp>()),
        ("observer.kind", serde_names::<ObserverKind>()),
        ("observer.integrator", serde_names::<IntegratorKind>()),
        ("trid.method", serde_names::<TrIdMethod>()),
        ("trid.corr_axis", serde_names::<CorrAxis>()),
        ("inverter.model", serde_names::<InverterModel>()),
        ("sensors.voltage", serde_names::<VoltageSource>()),
    ];
    for (path, names) in &cases {
        let Kind::Enum(listed) = find(path).unwrap().kind else { panic!("{path} is not an enumeration") };
        let mut a: Vec<&str> = listed.to_vec();
        let mut b: Vec<&str> = names.iter().map(String::as_str).collect();
        a.sort();
        b.sort();
        assert_eq!(a, b, "{path}: catalogue vs the enum's variants");
    }
    let enums = SPECS.iter().filter(|s| matches!(s.kind, Kind::Enum(_))).count();
    assert_eq!(enums, cases.len(), "an enumeration of the catalogue without a case here");
}

/// The typed field table (what studies set and validation reads, without a TOML tree) holds exactly
/// the catalogue's numeric paths, and each entry reads and writes the field the TOML form names.
#[test]
fn each_numeric_parameter_has_a_typed_field_that_reads_and_writes_its_toml_value() {
    use mrasweep::params::fields::{NUM_FIELDS, num_field};
    use mrasweep::params::spec::Kind;
    let numeric: Vec<&str> = SPECS.iter().filter(|s| matches!(s.kind, Kind::Num { .. })).map(|s| s.path).collect();
    let table: Vec<&str> = NUM_FIELDS.iter().map(|(p, _)| *p).collect();
    assert_eq!(table, numeric, "the typed table and the catalogue's numeric paths, in order");
    let cfg = params::load(Some("paper-working"), None, &[]).unwrap().remove(0).1;
    let at = |c: &Config, path: &str| {
        let tree = toml::Value::try_from(c).unwrap();
        let v = path.split('.').try_fold(&tree, |v, k| v.get(k)).unwrap().clone();
        v.as_float().or(v.as_integer().map(|i| i as f64)).unwrap()
    };
    for (k, path) in numeric.iter().enumerate() {
        let f = num_field(path).unwrap();
        assert_eq!((f.get)(&cfg), at(&cfg, path), "{path} reads its field");
        let mut c = cfg.clone();
        let x = 3.0 + k as f64; // whole: integer fields take it too
        (f.set)(&mut c, x);
        assert_eq!(at(&c, path), x, "{path} writes its field");
        // and only its field
        let mut d = c.clone();
        (f.set)(&mut d, (f.get)(&cfg));
        assert_eq!(toml::to_string(&d).unwrap(), toml::to_string(&cfg).unwrap(), "{path} touches nothing else");
    }
}
