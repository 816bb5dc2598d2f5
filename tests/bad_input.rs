//! Bad input, class by class (issue 13): every refusal exits 2 with one line naming the field the user
//! wrote, and creates nothing — with `--out` and without it (under `runs/` of the working folder).
//! Then the cases that are accepted now where they were mislabelled or broke outputs before, a
//! seeded property test over mutated shipped studies, and a replay study against `sim`.

use crate::support::{bin, fresh_dir};
use mrasweep::study::axes::AxisValue;
use mrasweep::study::{Plan, plan_from_str};
use std::path::{Path, PathBuf};
use std::process::Output;

fn scratch(name: &str) -> PathBuf {
    fresh_dir("bad", name)
}

/// 2 variants × 3 × 2 grid × 2 samples of 0.2 s.
const SMALL: &str = concat!(
    r#"
name = "small"
seed = 7
"#,
    crate::short_base!("paper-working", 0.2, 0.05),
    r#"[[variant]]
name = "pure"
set = { "observer.integrator" = "pure", "trid.method" = "off" }
[[variant]]
name = "lpf"
set = { "observer.integrator" = "lpf" }
[[axis]]
param = "tr_ratio"
values = [0.8, 1.0, 1.25]
[[axis]]
param = "u_offset_v"
linspace = [0.0, 0.5, 2]
[monte_carlo]
n = 2
sampling = "lhs"
[[monte_carlo.param]]
param = "machine.r_s_ohm"
dist = "uniform"
min = 0.8
max = 1.2
relative = true
[plot]
metrics = ["ss_speed_err_max_pct"]
x = "tr_ratio"
y = "u_offset_v"
contour = 0.5
"#
);

fn entries(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> =
        std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    v.sort();
    v
}

/// Runs `mrasweep run study.toml` in a fresh working folder, once with `--out` and once without;
/// asserts exit 2, one line naming `needle`, and that neither run created anything.
fn refused(case: &str, text: &str, extra: &[&str], needle: &str) -> String {
    let dir = scratch(case);
    let study = dir.join("study.toml");
    std::fs::write(&study, text).unwrap();
    let mut msg = String::new();
    for with_out in [true, false] {
        let mut c = bin();
        c.current_dir(&dir).arg("run").arg(&study).args(["--backend", "cpu"]).args(extra);
        if with_out {
            c.arg("--out").arg(dir.join("out"));
        }
        let st = c.output().unwrap();
        let err = String::from_utf8_lossy(&st.stderr).into_owned();
        assert_eq!(st.status.code(), Some(2), "{case} (--out: {with_out}): {err}");
        assert!(err.starts_with("error: ") && err.trim_end().lines().count() == 1, "{case}: one line, got {err}");
        assert!(err.contains(needle), "{case}: `{needle}` not in {err}");
        let left = entries(&dir);
        assert_eq!(left, vec!["study.toml".to_string()], "{case} (--out: {with_out}): created {left:?}");
        msg = err;
    }
    std::fs::remove_dir_all(&dir).unwrap();
    msg
}

fn sub(text: &str, from: &str, to: &str) -> String {
    assert!(text.contains(from), "`{from}` not in the study");
    text.replacen(from, to, 1)
}

const UNIFORM: &str = "dist = \"uniform\"\nmin = 0.8\nmax = 1.2\nrelative = true";

#[test]
fn class_1_non_finite_numbers_are_refused_where_they_are_read() {
    let s = SMALL;
    refused("nan-axis", &sub(s, "[0.8, 1.0, 1.25]", "[0.8, nan, 1.25]"), &[], "axis[0].values[1] = NaN");
    refused("inf-linspace", &sub(s, "[0.0, 0.5, 2]", "[0.0, inf, 2]"), &[], "axis[1].linspace[1] = inf");
    refused("nan-min", &sub(s, "min = 0.8", "min = nan"), &[], "monte_carlo.param[0].min = NaN");
    let normal = |m: &str, sd: &str| format!("dist = \"normal\"\nmean = {m}\nstd = {sd}\nrelative = true");
    refused("inf-mean", &sub(s, UNIFORM, &normal("inf", "0.1")), &[], "monte_carlo.param[0].mean = inf");
    refused("nan-std", &sub(s, UNIFORM, &normal("1.0", "nan")), &[], "monte_carlo.param[0].std = NaN");
    refused(
        "lognormal-below-zero",
        &sub(s, UNIFORM, "dist = \"lognormal\"\nmean = 0.0\nstd = 0.1\nmin = -1.0\nrelative = true"),
        &[],
        "monte_carlo.param[0].min = -1",
    );
    refused("nan-contour", &sub(s, "contour = 0.5", "contour = nan"), &[], "plot.contour = NaN");
    refused(
        "nan-set",
        &sub(s, "\"sim.t_end_s\" = 0.2", "\"sim.t_end_s\" = nan"),
        &[],
        "base.set.\"sim.t_end_s\" = NaN",
    );
    refused(
        "nan-in-changes",
        &sub(
            s,
            "\"scenario.speed_changes\" = []",
            "\"scenario.speed_changes\" = [{ t_s = 0.1, to = nan, ramp_s = 0.0 }]",
        ),
        &[],
        "base.set.\"scenario.speed_changes\"[0].to = NaN",
    );
    // sim: --set reads the same way
    let st = bin().args(["sim", "--set", "machine.r_s_ohm=nan", "--out"]).arg(scratch("sim-nan").join("o")).output();
    let st = st.unwrap();
    assert_eq!(st.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&st.stderr).contains("machine.r_s_ohm = NaN"));
}

#[test]
fn class_2_values_that_would_run_as_something_else_are_refused() {
    let s = SMALL;
    let int_axis =
        sub(s, "param = \"tr_ratio\"\nvalues = [0.8, 1.0, 1.25]", "param = \"sim.plant_substeps\"\nvalues = [1, 2.5]");
    let int_axis = sub(&int_axis, "x = \"tr_ratio\"", "x = \"sim.plant_substeps\"");
    refused("fractional-integer", &int_axis, &[], "axis[0].values[1] = 2.5");
    let seed_axis = sub(s, "param = \"tr_ratio\"\nvalues = [0.8, 1.0, 1.25]", "param = \"sim.seed\"\nvalues = [1, 2]");
    let m = refused("seed-axis", &seed_axis, &[], "axis[0].param = sim.seed");
    assert!(m.contains("top-level `seed`"), "says how seeds work: {m}");
    refused(
        "instance-id-set",
        &sub(s, "\"trid.method\" = \"off\"", "\"trid.method\" = \"off\", \"sim.instance_id\" = 3"),
        &[],
        "variant[0].set.\"sim.instance_id\"",
    );
    refused(
        "seed-mc",
        &sub(s, "param = \"machine.r_s_ohm\"", "param = \"sim.seed\""),
        &[],
        "monte_carlo.param[0].param = sim.seed",
    );
    // a truncation 100 standard deviations out holds no mass: refused, not drawn outside its bounds
    let m = refused(
        "far-tail",
        &sub(s, UNIFORM, "dist = \"normal\"\nmean = 1.0\nstd = 0.001\nmin = 1.1\nmax = 1.2\nrelative = true"),
        &[],
        "monte_carlo.param[0].min = 1.1",
    );
    assert!(m.contains("no probability mass"), "{m}");
    for p in ["u_offset_v", "tr_ratio", "l_m_scale"] {
        let t = sub(s, "param = \"machine.r_s_ohm\"", &format!("param = \"{p}\""));
        let t = t.replace("[[axis]]\nparam = \"tr_ratio\"", "[[axis]]\nparam = \"t_r_actual_s\"");
        let t = t.replace("[[axis]]\nparam = \"u_offset_v\"", "[[axis]]\nparam = \"sensors.u_offset_beta_v\"");
        let t =
            t.replace("x = \"tr_ratio\"\ny = \"u_offset_v\"", "x = \"t_r_actual_s\"\ny = \"sensors.u_offset_beta_v\"");
        let t = t.replace("values = [0.8, 1.0, 1.25]", "values = [0.08, 0.1, 0.12]");
        refused(&format!("relative-{p}"), &t, &[], "monte_carlo.param[0].relative = true");
    }
}

#[test]
fn class_2_truncated_normals_in_a_tail_draw_within_their_bounds() {
    // 4 to 5 σ above the mean: the CDF near 1 used to clamp and draw outside [min, max]
    let t = sub(SMALL, UNIFORM, "dist = \"normal\"\nmean = 1.0\nstd = 0.02\nmin = 1.08\nmax = 1.1\nrelative = true");
    let t = sub(&t, "n = 2", "n = 50");
    let plan = plan_from_str(&t, "tail", false).unwrap();
    let mut xs: Vec<f64> = (0..plan.n_instances)
        .map(|id| match plan.instance(id).unwrap().inputs[2].1 {
            AxisValue::Num(x) => x,
            _ => panic!(),
        })
        .collect();
    assert!(xs.iter().all(|x| (1.08..=1.1).contains(x)), "{xs:?}");
    // a relative draw is a factor, and its column says so
    let head = mrasweep::study::row::header(&plan);
    assert!(head.contains(",machine.r_s_ohm_factor,") && !head.contains(",machine.r_s_ohm,"), "{head}");
    // and they follow the truncated density: most mass near the lower bound (the exact conditional
    // median of N(1, 0.02) on [1.08, 1.1] is ≈ 1.0834)
    xs.sort_by(f64::total_cmp);
    let median = xs[xs.len() / 2];
    assert!((median - 1.0834).abs() < 0.002, "median {median}");
}

#[test]
fn class_3_instance_counts_never_wrap() {
    // 2 variants × 3 × 2 × (10^5)^4 × 2 samples > 2^64
    let axes: String = ["machine.j_kgm2", "machine.b_nms", "sensors.u_noise_std_v", "sensors.i_noise_std_a"]
        .iter()
        .map(|p| format!("[[axis]]\nparam = \"{p}\"\nlinspace = [0.01, 1.0, 100000]\n"))
        .collect();
    let t = sub(SMALL, "[monte_carlo]", &format!("{axes}[monte_carlo]"));
    let m = refused("overflow", &t, &["--force"], "2^64");
    assert!(!m.contains("0 instances"), "{m}");
    // the --force limit applies to the true count
    refused("force", &t, &[], "2^64");
    // 2 × 3 × 2 × 1000 × 10^6 > 2^32
    let t =
        sub(SMALL, "[monte_carlo]", "[[axis]]\nparam = \"machine.b_nms\"\nlinspace = [0.0, 1.0, 1000]\n[monte_carlo]");
    refused("over-u32", &sub(&t, "n = 2", "n = 1000000"), &["--force"], "2^32");
}

#[test]
fn class_4_plot_is_checked_before_anything_runs() {
    let s = SMALL;
    refused(
        "metric",
        &sub(s, "metrics = [\"ss_speed_err_max_pct\"]", "metrics = [\"ss_speed_err\"]"),
        &[],
        "plot.metrics[0] = ss_speed_err",
    );
    refused("x-without-y", &sub(s, "y = \"u_offset_v\"\n", ""), &[], "plot.x = tr_ratio");
    refused("x-is-y", &sub(s, "y = \"u_offset_v\"", "y = \"tr_ratio\""), &[], "plot.y = tr_ratio");
    let m = refused("x-metric", &sub(s, "x = \"tr_ratio\"", "x = \"t_r_err_pct\""), &[], "plot.x = t_r_err_pct");
    assert!(m.contains("is a metric"), "{m}");
    let cat = sub(
        s,
        "[[axis]]\nparam = \"tr_ratio\"",
        "[[axis]]\nparam = \"trid.method\"\nvalues = [\"off\", \"paper\"]\n[[axis]]\nparam = \"tr_ratio\"",
    );
    let m =
        refused("x-categorical", &sub(&cat, "x = \"tr_ratio\"", "x = \"trid.method\""), &[], "plot.x = trid.method");
    assert!(m.contains("categorical"), "{m}");
    refused("x-mc", &sub(s, "x = \"tr_ratio\"", "x = \"machine.r_s_ohm\""), &[], "Monte Carlo");
}

#[test]
fn class_5_names_that_would_break_outputs_are_refused() {
    let s = SMALL;
    refused("newline", &sub(s, "name = \"pure\"", "name = \"pu\\nre\""), &[], "variant[0].name");
    let long = "v".repeat(300);
    let m = refused("long", &sub(s, "name = \"pure\"", &format!("name = \"{long}\"")), &[], "variant[0].name");
    assert!(m.contains("at most 64"), "{m}");
    refused(
        "same-file-name",
        &sub(&sub(s, "name = \"pure\"", "name = \"a b\""), "name = \"lpf\"", "name = \"a_b\""),
        &[],
        "same file name",
    );
    refused("study-name-newline", &sub(s, "name = \"small\"", "name = \"sm\\u0007all\""), &[], "name");
}

#[test]
fn class_6_paths_stay_inside_their_folder() {
    // names that would choose where the default folder goes are refused
    for (case, name) in [("climb", "../../x"), ("absolute", "/tmp/x"), ("backslash", "..\\\\x")] {
        refused(case, &sub(SMALL, "name = \"small\"", &format!("name = \"{name}\"")), &[], "name = ");
    }
    // other characters are mapped to a safe folder name under runs/, and the run says so
    let dir = scratch("mapped");
    let work = dir.join("a").join("b");
    std::fs::create_dir_all(&work).unwrap();
    let study = work.join("study.toml");
    let t = sub(&sub(SMALL, "name = \"small\"", "name = \".T_r sweep: ü\""), "n = 2", "n = 1");
    std::fs::write(&study, t).unwrap();
    let st = bin().current_dir(&work).arg("run").arg(&study).args(["--backend", "cpu"]).output().unwrap();
    let err = String::from_utf8_lossy(&st.stderr);
    assert!(st.status.success(), "{err}");
    assert!(err.contains("is written `_T_r_sweep___`"), "{err}");
    assert_eq!(entries(&dir), vec!["a"], "nothing above the working folder");
    assert_eq!(entries(&dir.join("a")), vec!["b"]);
    let runs = entries(&work.join("runs"));
    assert!(runs.len() == 1 && runs[0].starts_with("_T_r_sweep___-"), "{runs:?}");
    // --out naming a file
    let file = work.join("a-file");
    std::fs::write(&file, "x").unwrap();
    for cmd in [&["run"][..], &["sim"], &["report", "--quick"]] {
        let mut c = bin();
        c.args(cmd);
        if cmd[0] == "run" {
            c.arg(&study);
        }
        let st = c.arg("--out").arg(&file).output().unwrap();
        let err = String::from_utf8_lossy(&st.stderr);
        assert_eq!(st.status.code(), Some(2), "{cmd:?}: {err}");
        assert!(err.contains("is not a folder"), "{cmd:?}: {err}");
    }
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "x");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn class_7_a_replay_study_needs_its_file_before_anything_runs() {
    let t = sub(
        SMALL,
        "\"scenario.load_changes\" = [] }",
        "\"scenario.load_changes\" = [], \"controller.mode\" = \"replay\", \"controller.replay_csv\" = \"/nonexistent/u.csv\" }",
    );
    refused("replay-missing", &t, &[], "controller.replay_csv = /nonexistent/u.csv");
    let dir = scratch("replay-csv-dir");
    let csv = dir.join("u.csv");
    std::fs::write(&csv, "t_s,u_alpha_v,u_beta_v\n0,1,0\n0.1,x,0\n").unwrap();
    let t = t.replace("/nonexistent/u.csv", &csv.display().to_string());
    refused("replay-bad-row", &t, &[], "line 3");
}

#[test]
fn class_8_messages_are_one_line_and_say_what_to_do() {
    let s = SMALL;
    // a list of changes as an axis
    let t =
        sub(s, "param = \"tr_ratio\"\nvalues = [0.8, 1.0, 1.25]", "param = \"scenario.speed_changes\"\nvalues = [1.0]");
    let m = refused("changes-axis", &t, &[], "axis[0].param = scenario.speed_changes");
    assert!(m.contains("cannot be an axis") && m.contains("[[variant]]"), "{m}");
    // booleans given numbers
    let t = sub(
        s,
        "[[axis]]\nparam = \"tr_ratio\"",
        "[[axis]]\nparam = \"observer.normalise\"\nvalues = [1, 0]\n[[axis]]\nparam = \"tr_ratio\"",
    );
    refused("bool-axis", &t, &[], "true or false");
    refused(
        "bool-set",
        &sub(s, "\"trid.method\" = \"off\"", "\"trid.method\" = \"off\", \"observer.normalise\" = 1"),
        &[],
        "true or false",
    );
    // the seed's range, not "expected u32"
    let m = refused("seed-range", &sub(s, "seed = 7", "seed = -1"), &[], "[0, 4294967295]");
    assert!(!m.contains("u32"), "{m}");
    // a malformed list of changes: one prefix, not two
    let m = refused(
        "changes-set",
        &sub(s, "\"scenario.speed_changes\" = []", "\"scenario.speed_changes\" = [1, 2]"),
        &[],
        "base.set",
    );
    assert_eq!(m.matches("base.set").count(), 1, "{m}");
    // the RK4 check names both knobs
    let m = refused(
        "div-factor",
        &sub(s, "\"sim.t_end_s\" = 0.2", "\"sim.t_end_s\" = 0.2, \"metrics.div_speed_factor\" = 900.0"),
        &[],
        "sim.t_s_s",
    );
    assert!(m.contains("metrics.div_speed_factor"), "{m}");
    // TOML errors: one line with the line number and the line itself
    let m = refused("toml", &sub(s, "seed = 7", "seed = 7\nbogus = 1"), &[], "line 4");
    assert!(m.contains("`bogus = 1`"), "{m}");
    // unquoted dotted keys are read as the paths they spell
    let t = sub(
        s,
        "set = { \"observer.integrator\" = \"pure\", \"trid.method\" = \"off\" }",
        "set = { observer.integrator = \"pure\", trid.method = \"off\" }",
    );
    let plan = plan_from_str(&t, "dotted", false).unwrap();
    assert_eq!(plan.variants[0].1.observer.integrator, mrasweep::params::IntegratorKind::Pure);
    refused("dotted-unknown", &sub(s, "\"trid.method\" = \"off\"", "trid.methd = \"off\""), &[], "trid.methd");
}

/// The value a results column says was used, read back from the configuration that ran: plain paths
/// from the configuration tree, derived parameters through their definitions (docs/method.md §6).
fn check_labels(plan: &Plan, id: u64) -> Result<(), String> {
    let spec = plan.instance(id).map_err(|e| e.to_string())?;
    let tree = toml::Value::try_from(&spec.cfg).unwrap();
    let base_cfg = &plan.variants.iter().find(|v| v.0 == spec.variant).unwrap().1;
    let base = toml::Value::try_from(base_cfg).unwrap();
    let get = |t: &toml::Value, path: &str| path.split('.').try_fold(t, |v, k| v.get(k)).cloned();
    let num = |v: Option<toml::Value>| v.and_then(|v| v.as_float().or(v.as_integer().map(|i| i as f64)));
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * b.abs().max(1e-12);
    for (n, (name, label)) in spec.inputs.iter().enumerate() {
        let relative = n >= plan.axes.len() && plan.mc[n - plan.axes.len()].relative;
        let ok = match (name.as_str(), label) {
            ("u_offset_v", AxisValue::Num(x)) => {
                spec.cfg.sensors.u_offset_alpha_v == *x && spec.cfg.sensors.u_offset_beta_v == *x
            }
            ("tr_ratio", AxisValue::Num(x)) => close(spec.cfg.nominal.t_r_hat0_s / spec.cfg.t_r_actual_s(), *x),
            ("t_r_actual_s", AxisValue::Num(x)) => {
                let want = if relative { x * base_cfg.t_r_actual_s() } else { *x };
                close(spec.cfg.t_r_actual_s(), want)
            }
            ("l_m_scale", AxisValue::Num(x)) => close(spec.cfg.machine.l_m_h / base_cfg.machine.l_m_h, *x),
            ("load_step_nm", AxisValue::Num(x)) => {
                let want = if relative { x * base_cfg.scenario.load_changes[0].to } else { *x };
                spec.cfg.scenario.load_changes.first().is_some_and(|c| c.to == want)
            }
            ("speed_step_rad_s", AxisValue::Num(x)) => {
                let want = if relative { x * base_cfg.scenario.speed_changes[0].to } else { *x };
                let initial = spec.cfg.scenario.speed_initial_rad_s;
                spec.cfg.scenario.speed_changes.first().is_some_and(|c| c.to == want)
                    && (want == 0.0 || initial == 0.0 || (initial > 0.0) == (want > 0.0))
            }
            (path, AxisValue::Num(x)) => {
                let used = num(get(&tree, path)).ok_or(format!("{path} not in the configuration"))?;
                let want = if relative { x * num(get(&base, path)).unwrap() } else { *x };
                used == want
            }
            (path, AxisValue::Text(t)) => {
                let used = get(&tree, path).ok_or(format!("{path} not in the configuration"))?;
                match used {
                    toml::Value::String(s) => &s == t,
                    toml::Value::Boolean(b) => &b.to_string() == t,
                    other => return Err(format!("{path}: {other} under a text label {t}")),
                }
            }
        };
        if !ok {
            return Err(format!("instance {id}: column {name} says {label}, the configuration holds otherwise"));
        }
    }
    // the noise key: the instance id, or in a sensitivity design one of its 2n realisations
    let key_ok = match &plan.sensitivity {
        None => spec.cfg.sim.instance_id as u64 == id,
        Some(sp) => spec.cfg.sim.instance_id < 2 * sp.design.n,
    };
    if spec.cfg.sim.seed != plan.file.seed || !key_ok {
        return Err(format!("instance {id}: seed/instance id not the study's"));
    }
    Ok(())
}

/// The shipped studies, shrunk so that each plan expands quickly (samples ≤ 3, lists ≤ 3 values,
/// linspace/logspace ≤ 3 points), as TOML trees.
fn shipped_small() -> Vec<(String, toml::Table)> {
    let mut out = Vec::new();
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("studies");
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    for f in files {
        let mut t: toml::Table = toml::from_str(&std::fs::read_to_string(&f).unwrap()).unwrap();
        if let Some(mc) = t.get_mut("monte_carlo").and_then(|m| m.as_table_mut()) {
            mc.insert("n".into(), toml::Value::Integer(mc["n"].as_integer().unwrap().min(3)));
        }
        if let Some(sa) = t.get_mut("sensitivity").and_then(|m| m.as_table_mut()) {
            sa.insert("n".into(), toml::Value::Integer(4));
        }
        if let Some(axes) = t.get_mut("axis").and_then(|a| a.as_array_mut()) {
            for a in axes.iter_mut().filter_map(|a| a.as_table_mut()) {
                if let Some(v) = a.get_mut("values").and_then(|v| v.as_array_mut()) {
                    v.truncate(3);
                }
                for k in ["linspace", "logspace"] {
                    if let Some(v) = a.get_mut(k).and_then(|v| v.as_array_mut()) {
                        v[2] = toml::Value::Integer(v[2].as_integer().unwrap().min(3));
                    }
                }
            }
        }
        out.push((f.file_name().unwrap().to_string_lossy().into_owned(), t));
    }
    out
}

/// SplitMix64: the test's own seeded generator.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn pick(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

/// Every leaf of a TOML tree as a path of keys and indices.
fn leaves(v: &toml::Value, path: Vec<String>, out: &mut Vec<Vec<String>>) {
    match v {
        toml::Value::Table(t) => {
            if t.is_empty() {
                out.push(path.clone());
            }
            for (k, x) in t {
                let mut p = path.clone();
                p.push(k.clone());
                leaves(x, p, out);
            }
        }
        toml::Value::Array(a) if a.iter().any(|x| x.is_table() || x.is_array()) => {
            for (i, x) in a.iter().enumerate() {
                let mut p = path.clone();
                p.push(format!("#{i}"));
                leaves(x, p, out);
            }
        }
        _ => out.push(path),
    }
}

fn slot<'a>(v: &'a mut toml::Value, path: &[String]) -> &'a mut toml::Value {
    path.iter().fold(v, |v, k| match k.strip_prefix('#') {
        Some(i) => &mut v.as_array_mut().unwrap()[i.parse::<usize>().unwrap()],
        None => v.as_table_mut().unwrap().get_mut(k).unwrap(),
    })
}

/// One random mutation: drop, duplicate or retype a key, swap two values, or put in an odd value.
fn mutate(t: &toml::Table, rng: &mut Rng) -> toml::Table {
    let mut v = toml::Value::Table(t.clone());
    let mut paths = Vec::new();
    leaves(&v, Vec::new(), &mut paths);
    let p = paths[rng.pick(paths.len())].clone();
    let odd = [
        toml::Value::Float(f64::NAN),
        toml::Value::Float(f64::INFINITY),
        toml::Value::Float(f64::NEG_INFINITY),
        toml::Value::Float(1e300),
        toml::Value::Float(-1.0),
        toml::Value::Integer(0),
        toml::Value::Integer(-7),
        toml::Value::Integer(i64::MAX),
        toml::Value::Float(2.5),
        toml::Value::String("odd\nline, \"quoted\"".into()),
        toml::Value::String("../../../etc".into()),
        toml::Value::String(String::new()),
        toml::Value::String("x".repeat(300)),
        toml::Value::Boolean(true),
        toml::Value::Array(Vec::new()),
    ];
    match rng.pick(5) {
        0 if p.len() > 1 => {
            // drop the key (or array element)
            let (last, parent) = p.split_last().unwrap();
            match (last.strip_prefix('#'), slot(&mut v, parent)) {
                (Some(i), toml::Value::Array(a)) => {
                    a.remove(i.parse().unwrap());
                }
                (None, toml::Value::Table(t)) => {
                    t.remove(last);
                }
                _ => {}
            }
        }
        1 if p.len() > 1 && !p.last().unwrap().starts_with('#') => {
            // duplicate the value under another key of the same table
            let (last, parent) = p.split_last().unwrap();
            let x = slot(&mut v, &p).clone();
            if let toml::Value::Table(t) = slot(&mut v, parent) {
                let other = ["param", "name", "min", "max", "values", "x", "y", "n"][rng.pick(8)];
                let _ = last;
                t.insert(other.into(), x);
            }
        }
        2 => {
            // swap with another leaf's value
            let q = paths[rng.pick(paths.len())].clone();
            let a = slot(&mut v, &p).clone();
            let b = slot(&mut v, &q).clone();
            *slot(&mut v, &p) = b;
            *slot(&mut v, &q) = a;
        }
        3 => {
            // retype: number ↔ string, list ↔ scalar
            let x = slot(&mut v, &p);
            *x = match x.clone() {
                toml::Value::String(s) => s.parse::<f64>().map(toml::Value::Float).unwrap_or(toml::Value::Integer(1)),
                toml::Value::Array(a) => a.first().cloned().unwrap_or(toml::Value::Integer(1)),
                other => toml::Value::String(other.to_string()),
            };
        }
        _ => {
            let x = slot(&mut v, &p);
            *x = match x {
                // inside a list: replace one element
                toml::Value::Array(a) if !a.is_empty() => {
                    let mut a = a.clone();
                    let i = rng.pick(a.len());
                    a[i] = odd[rng.pick(odd.len())].clone();
                    toml::Value::Array(a)
                }
                _ => odd[rng.pick(odd.len())].clone(),
            };
        }
    }
    match v {
        toml::Value::Table(t) => t,
        _ => unreachable!(),
    }
}

/// Random mutations of the shipped studies never panic, never plan a study whose rows would carry
/// labels that differ from the values used, and when refused create nothing (checked through the
/// command line for a share of the refusals).
#[test]
fn mutated_shipped_studies_never_panic_mislabel_or_create_when_refused() {
    let studies = shipped_small();
    let mut rng = Rng(13);
    let dir = scratch("mutations");
    let (mut accepted, mut refused_n, mut cli_checked) = (0, 0, 0);
    for case in 0..300 {
        let (name, base) = &studies[case % studies.len()];
        let mut t = mutate(base, &mut rng);
        if rng.pick(3) == 0 {
            t = mutate(&t, &mut rng);
        }
        let Ok(text) = toml::to_string(&t) else { continue }; // a tree TOML cannot write (e.g. a NaN key)
        let result = std::panic::catch_unwind(|| plan_from_str(&text, "mutant", true));
        let plan = match result {
            Err(_) => panic!("case {case} ({name}) panicked on:\n{text}"),
            Ok(p) => p,
        };
        match plan {
            Ok(plan) => {
                accepted += 1;
                let n = plan.n_instances;
                for id in [0, n / 2, n.saturating_sub(1)] {
                    if let Err(e) = check_labels(&plan, id) {
                        panic!("case {case} ({name}): {e}\n{text}");
                    }
                }
            }
            Err(e) => {
                refused_n += 1;
                let msg = e.to_string();
                assert!(!msg.contains('\n'), "case {case} ({name}): a message over two lines: {msg}");
                if refused_n % 8 == 1 {
                    cli_checked += 1;
                    let work = dir.join(format!("c{case}"));
                    std::fs::create_dir_all(&work).unwrap();
                    let study = work.join("study.toml");
                    std::fs::write(&study, &text).unwrap();
                    let st: Output =
                        bin().current_dir(&work).arg("run").arg(&study).args(["--backend", "cpu"]).output().unwrap();
                    assert_eq!(
                        st.status.code(),
                        Some(2),
                        "case {case} ({name}): {}",
                        String::from_utf8_lossy(&st.stderr)
                    );
                    assert_eq!(entries(&work), vec!["study.toml"], "case {case} ({name}) created something");
                }
            }
        }
    }
    eprintln!("{accepted} accepted, {refused_n} refused ({cli_checked} through the command line)");
    // (the split moves with the set of shipped studies: 19 of 300 accepted with tr-law-saturation added)
    assert!(accepted > 15 && refused_n > 50, "{accepted} accepted, {refused_n} refused: the mutations should do both");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A replay study (two voltage files, one with a comma in its name) gives what `sim` gives on the
/// same CSV and settings, on the CPU and on the GPU; speed errors, which follow no reference under
/// replay, are left empty.
#[test]
fn a_replay_study_equals_sim_on_the_same_csv_cpu_and_gpu() {
    let dir = scratch("replay-study");
    let csvs = [dir.join("u,ramp.csv"), dir.join("u-dc.csv")];
    // a rotating vector whose frequency and amplitude ramp (V/Hz-like), and 10 V DC on α
    let mut ramp = String::from("t_s,u_alpha_v,u_beta_v\n");
    for k in 0..=300 {
        let t = k as f64 * 1e-3;
        let (w, u) = (2.0 * std::f64::consts::PI * 50.0 * t / 0.3, 5.0 + 300.0 * t);
        let th = 0.5 * w * t;
        ramp += &format!("{t},{},{}\n", u * th.cos(), u * th.sin());
    }
    std::fs::write(&csvs[0], ramp).unwrap();
    std::fs::write(&csvs[1], "t_s,u_alpha_v,u_beta_v\n0,0,0\n0.01,10,0\n0.2,400,0\n").unwrap();
    let study = format!(
        r#"
name = "replay"
seed = 3
[base]
preset = "default"
set = {{ "controller.mode" = "replay", "sim.t_end_s" = 0.3, "metrics.startup_s" = 0.05, "metrics.ss_window_s" = 0.05, "scenario.speed_changes" = [], "scenario.load_changes" = [] }}
[[axis]]
param = "controller.replay_csv"
values = ["{}", "{}"]
[[axis]]
param = "machine.j_kgm2"
values = [0.01, 0.02]
[plot]
metrics = ["est_err_rms_rad_s"]
"#,
        csvs[0].display(),
        csvs[1].display()
    );
    let sp = dir.join("study.toml");
    std::fs::write(&sp, study).unwrap();
    let gpu = mrasweep::engine::gpu::GpuEngine::new().is_ok();
    assert!(gpu || std::env::var("REQUIRE_GPU").is_err(), "REQUIRE_GPU is set and no adapter exists");
    if !gpu {
        println!("SKIP the GPU half of a_replay_study_equals_sim: no GPU adapter");
    }
    let backends: &[&str] = if gpu { &["cpu", "gpu"] } else { &["cpu"] };
    for backend in backends {
        let out = dir.join(format!("run-{backend}"));
        let st = bin().arg("run").arg(&sp).args(["--backend", backend, "--out"]).arg(&out).output().unwrap();
        let err = String::from_utf8_lossy(&st.stderr);
        assert!(st.status.success(), "{backend}: {err}");
        assert!(err.contains("u-dc.csv: 1 of 3 rows exceed"), "the clamped row is said once: {err}");
        let table =
            mrasweep::study::results::Table::parse(&std::fs::read_to_string(out.join("results.csv")).unwrap()).unwrap();
        let rows = table.to_rows();
        assert_eq!(rows.len(), 4);
        let col = |r: &Vec<String>, c: &str| r[table.col(c).unwrap()].clone();
        for r in &rows {
            let (id, csv, j) = (col(r, "id"), col(r, "controller.replay_csv"), col(r, "machine.j_kgm2"));
            assert!(csvs.iter().any(|c| c.display().to_string() == csv), "the path read back whole: {csv}");
            assert_eq!(col(r, "ss_speed_err_max_pct"), "", "no speed error under replay");
            assert_eq!(col(r, "speed_err_rms_rad_s"), "");
            let sim_out = dir.join(format!("sim-{backend}-{id}"));
            let st = bin()
                .args(["sim", "--preset", "default", "--backend", backend, "--trace-every", "1000"])
                .args(["--set", "controller.mode=replay", "--set"])
                .arg(format!("controller.replay_csv={csv}"))
                .args([
                    "--set",
                    "sim.t_end_s=0.3",
                    "--set",
                    "metrics.startup_s=0.05",
                    "--set",
                    "metrics.ss_window_s=0.05",
                ])
                .args(["--set", "scenario.speed_changes=[]", "--set", "scenario.load_changes=[]"])
                .args(["--set", &format!("machine.j_kgm2={j}"), "--set", "sim.seed=3", "--set"])
                .arg(format!("sim.instance_id={id}"))
                .arg("--out")
                .arg(&sim_out)
                .output()
                .unwrap();
            assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
            let m: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(sim_out.join("metrics.json")).unwrap()).unwrap();
            for k in ["est_err_rms_rad_s", "est_err_max_rad_s", "flux_err_rms_wb", "t_r_hat_final_s", "steps_run"] {
                let from_sim = m["outcome"][k].as_f64().unwrap();
                let from_study: f64 = col(r, k).parse().unwrap();
                assert_eq!(from_study, from_sim, "{backend}, instance {id}, {k}");
            }
            assert!(m["outcome"]["ss_speed_err_max_pct"].is_null());
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_linearise_section_is_checked_like_every_other() {
    let with = |body: &str| format!("{SMALL}[linearise]\n{body}\n");
    refused("linearise-unknown", &with("mode_check = 2"), &[], "mode_check");
    refused("linearise-negative", &with("mode_checks = -1"), &[], "mode_checks");
    refused("linearise-text", &with("mode_checks = \"ten\""), &[], "mode_checks");
}
