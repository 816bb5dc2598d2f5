//! Variance-based sensitivity: the sampling design and the estimators against functions whose Sobol'
//! indices are known in closed form (Ishigami; Sobol's G-function), a parameter the metric cannot
//! depend on, and sharded against unsharded analysis.

use mrasweep::sensitivity::{Options, Saltelli, sobol_indices};
use mrasweep::study::draws::quantile;
use mrasweep::study::file::{Dist, McParam};

fn uniform(min: f64, max: f64) -> McParam {
    McParam {
        param: "x".into(),
        dist: Dist::Uniform,
        min: Some(min),
        max: Some(max),
        mean: None,
        std: None,
        relative: false,
    }
}

/// The design's points for `dists`, mapped through the same quantiles a study uses, fed to `f`.
fn outputs(d: &Saltelli, dists: &[McParam], f: impl Fn(&[f64]) -> f64) -> Vec<f64> {
    (0..d.points())
        .map(|s| {
            let x: Vec<f64> = (0..d.k).map(|j| quantile(&dists[j as usize], d.unit(s, j))).collect();
            f(&x)
        })
        .collect()
}

const OPT: Options = Options { resamples: 1000, confidence: 0.95, seed: 11 };

/// Each estimate within its 95 % interval of the analytic value and within `tol` of it.
fn check(name: &str, est: &[mrasweep::sensitivity::Indices], s1: &[f64], st: &[f64], tol: f64) {
    for (i, e) in est.iter().enumerate() {
        println!(
            "{name} x{}: S1 {:.4} ± {:.4} (analytic {:.4}), ST {:.4} ± {:.4} (analytic {:.4})",
            i + 1,
            e.s1,
            e.s1_conf,
            s1[i],
            e.st,
            e.st_conf,
            st[i]
        );
        assert!(
            (e.s1 - s1[i]).abs() <= e.s1_conf,
            "{name} S1[{i}] {} outside its interval ±{} of {}",
            e.s1,
            e.s1_conf,
            s1[i]
        );
        assert!(
            (e.st - st[i]).abs() <= e.st_conf,
            "{name} ST[{i}] {} outside its interval ±{} of {}",
            e.st,
            e.st_conf,
            st[i]
        );
        assert!((e.s1 - s1[i]).abs() <= tol && (e.st - st[i]).abs() <= tol, "{name} x{}: more than {tol} off", i + 1);
    }
}

/// Ishigami (a = 7, b = 0.1) on [−π, π]³: V_1 = b·π⁴/5 + b²·π⁸/50 + 1/2, V_2 = a²/8,
/// V_13 = b²·π⁸·(1/18 − 1/50), V = a²/8 + b·π⁴/5 + b²·π⁸/18 + 1/2 (Ishigami & Homma 1990).
#[test]
fn ishigami_indices_match_the_analytic_ones() {
    let (a, b) = (7.0f64, 0.1f64);
    let pi = std::f64::consts::PI;
    let v1 = b * pi.powi(4) / 5.0 + b * b * pi.powi(8) / 50.0 + 0.5;
    let v2 = a * a / 8.0;
    let v13 = b * b * pi.powi(8) * (1.0 / 18.0 - 1.0 / 50.0);
    let v = v1 + v2 + v13;
    let s1 = [v1 / v, v2 / v, 0.0];
    let st = [(v1 + v13) / v, v2 / v, v13 / v];
    // the issue's rounded values
    for (x, y) in s1.iter().chain(&st).zip([0.3139, 0.4424, 0.0, 0.5576, 0.4424, 0.2437]) {
        assert!((x - y).abs() < 5e-5, "{x} vs {y}");
    }
    let d = Saltelli { n: 1 << 12, k: 3, seed: 5 };
    let y = outputs(&d, &[uniform(-pi, pi), uniform(-pi, pi), uniform(-pi, pi)], |x| {
        x[0].sin() + a * x[1].sin().powi(2) + b * x[2].powi(4) * x[0].sin()
    });
    check("Ishigami", &sobol_indices(&y, &d, &OPT), &s1, &st, 0.02);
}

/// Sobol's G-function Π (|4x_i − 2| + a_i)/(1 + a_i) on [0, 1]^k: V_i = 1/(3(1 + a_i)²),
/// S_i = V_i / V and S_Ti = V_i Π_{j≠i} (1 + V_j) / V with V = Π (1 + V_i) − 1 (Saltelli et al. 2010).
#[test]
fn g_function_indices_match_the_analytic_ones() {
    let a = [0.0, 1.0, 4.5, 9.0, 99.0, 99.0];
    let vi: Vec<f64> = a.iter().map(|a| 1.0 / (3.0 * (1.0 + a) * (1.0 + a))).collect();
    let v = vi.iter().map(|v| 1.0 + v).product::<f64>() - 1.0;
    let s1: Vec<f64> = vi.iter().map(|x| x / v).collect();
    let st: Vec<f64> = (0..a.len())
        .map(|i| vi[i] * (0..a.len()).filter(|&j| j != i).map(|j| 1.0 + vi[j]).product::<f64>() / v)
        .collect();
    let d = Saltelli { n: 1 << 12, k: a.len() as u32, seed: 9 };
    let dists = vec![uniform(0.0, 1.0); a.len()];
    let y = outputs(&d, &dists, |x| x.iter().zip(&a).map(|(x, a)| ((4.0 * x - 2.0).abs() + a) / (1.0 + a)).product());
    check("G", &sobol_indices(&y, &d, &OPT), &s1, &st, 0.02);
}

/// The design's two matrices are independent samples of each marginal: the first four moments of a
/// standard normal factor mapped through the quantile, over A and B together, at n = 2^12.
#[test]
fn design_points_follow_each_distribution() {
    let d = Saltelli { n: 1 << 12, k: 2, seed: 3 };
    let normal = McParam {
        param: "x".into(),
        dist: Dist::Normal,
        min: None,
        max: None,
        mean: Some(0.0),
        std: Some(1.0),
        relative: false,
    };
    let mut x = Vec::new();
    for s in 0..d.points() {
        if matches!(d.position(s).1, mrasweep::sensitivity::Matrix::A | mrasweep::sensitivity::Matrix::B) {
            x.push(quantile(&normal, d.unit(s, 1)));
        }
        let u = d.unit(s, 0);
        assert!(u > 0.0 && u < 1.0);
    }
    let n = x.len() as f64;
    let m = |p: i32| x.iter().map(|v| v.powi(p)).sum::<f64>() / n;
    println!("moments {} {} {} {}", m(1), m(2), m(3), m(4));
    assert!(m(1).abs() < 0.01 && (m(2) - 1.0).abs() < 0.02 && m(3).abs() < 0.05 && (m(4) - 3.0).abs() < 0.1);
    // A and B are not the same points: their correlation is near 0
    let (mut ab, mut count) = (0.0, 0.0);
    for row in 0..d.n as u64 {
        let (sa, sb) = (row * 4, row * 4 + 3);
        ab += (d.unit(sa, 0) - 0.5) * (d.unit(sb, 0) - 0.5);
        count += 1.0;
    }
    assert!((ab / count / (1.0 / 12.0)).abs() < 0.05, "A and B correlate: {}", ab / count * 12.0);
}

/// A short working-point study: R_s and the load matter, the paper law's gain cannot (the law is
/// off), and the sensors are noisy. n = 16: 16·(3 + 1 + 2) = 96 instances of 0.8 s.
const SMALL: &str = r#"
name = "sens-small"
seed = 4
[base]
preset = "paper-working"
set = { "controller.start" = "immediate", "sim.t_end_s" = 0.8, "metrics.startup_s" = 0.5, "metrics.ss_window_s" = 0.2, "scenario.speed_changes" = [], "scenario.load_changes" = [], "trid.method" = "off", "sensors.u_noise_std_v" = 0.5 }
[sensitivity]
n = 16
metrics = ["ss_speed_err_max_pct", "est_err_rms_rad_s"]
[[sensitivity.param]]
param = "machine.r_s_ohm"
dist = "uniform"
min = 0.8
max = 1.2
relative = true
[[sensitivity.param]]
param = "trid.paper_ki"
dist = "uniform"
min = 0.1
max = 1.0
[[sensitivity.param]]
param = "scenario.load_initial_nm"
dist = "uniform"
min = 0.0
max = 2.5
"#;

fn run(study: &std::path::Path, out: &std::path::Path, args: &[&str]) {
    let args: Vec<&str> = ["--progress", "none"].into_iter().chain(args.iter().copied()).collect();
    crate::support::run_cpu(study, out, &args);
}

/// sensitivity.csv as (metric, parameter) → (S1, S1_conf, ST, ST_conf).
fn indices(dir: &std::path::Path) -> std::collections::BTreeMap<(String, String), [f64; 4]> {
    let text = std::fs::read_to_string(dir.join("sensitivity.csv")).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next().unwrap(), "metric,variant,parameter,S1,S1_conf,ST,ST_conf", "SALib's names");
    lines
        .map(|l| {
            let c: Vec<&str> = l.split(',').collect();
            let num = |i: usize| c[i].parse::<f64>().unwrap_or(f64::NAN);
            ((c[0].to_string(), c[2].to_string()), [num(3), num(4), num(5), num(6)])
        })
        .collect()
}

#[test]
fn a_parameter_the_model_ignores_has_zero_total_index_and_shards_give_the_same_table() {
    let dir = crate::support::fresh_dir("sens", "small");
    let study = dir.join("s.toml");
    std::fs::write(&study, SMALL).unwrap();
    run(&study, &dir.join("whole"), &[]);
    let rows = std::fs::read_to_string(dir.join("whole/results.csv")).unwrap().lines().count() - 1;
    assert_eq!(rows, 16 * (4 + 2), "n·(k + 2) instances, the noise realisation a factor");
    let ix = indices(&dir.join("whole"));
    for metric in ["ss_speed_err_max_pct", "est_err_rms_rad_s"] {
        let ignored = ix[&(metric.to_string(), "trid.paper_ki".to_string())];
        assert!(ignored[2].abs() < 1e-12, "{metric}: S_T of an ignored parameter {}", ignored[2]);
        assert!(ignored[2] - ignored[3] <= 0.0 && ignored[2] + ignored[3] >= 0.0, "its interval holds 0");
        let load = ix[&(metric.to_string(), "scenario.load_initial_nm".to_string())];
        assert!(load[2] - load[3] > 0.0, "{metric}: the load's effect is detectable: {load:?}");
    }
    let summary = std::fs::read_to_string(dir.join("whole/summary.md")).unwrap();
    assert!(summary.contains("## Sensitivity") && summary.contains("no detectable effect"), "{summary}");
    assert!(dir.join("whole/figures/sensitivity_ss_speed_err_max_pct.png").exists());
    // why it fails, as for a Monte Carlo: the rank test over the design's rows, and the figure
    // of each class's share along each parameter for a variant with failures
    assert!(summary.contains("## Which drawn parameter separates the failures"), "{summary}");
    let failed = std::fs::read_to_string(dir.join("whole/results.csv"))
        .unwrap()
        .lines()
        .skip(1)
        .filter(|l| !l.contains(",settled,"))
        .count();
    assert_eq!(dir.join("whole/figures/why_base.png").exists(), failed > 0, "{failed} failed");
    // two shards, each alone not analysable, merged: the same table byte for byte
    for i in 0..2 {
        run(&study, &dir.join(format!("shard{i}")), &["--shard", &format!("{i}/2")]);
        let s = std::fs::read_to_string(dir.join(format!("shard{i}/summary.md"))).unwrap();
        assert!(s.contains("merge every shard first") && !dir.join(format!("shard{i}/sensitivity.csv")).exists());
    }
    let st = crate::support::bin()
        .arg("merge")
        .args([dir.join("shard0"), dir.join("shard1")])
        .arg("--out")
        .arg(dir.join("merged"))
        .output()
        .unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    assert_eq!(
        std::fs::read(dir.join("merged/sensitivity.csv")).unwrap(),
        std::fs::read(dir.join("whole/sensitivity.csv")).unwrap()
    );
}

/// The noise stream follows the design: A_B^(i) shares A's noise for every parameter i and B's for
/// the noise-realisation factor; with `noise = "common"` every instance sees one realisation.
#[test]
fn the_noise_realisation_follows_the_design() {
    let plan = mrasweep::study::plan_from_str(SMALL, "small", false).unwrap();
    let key = |id: u64| plan.instance(id).unwrap().cfg.sim.instance_id;
    let step = 4 + 2;
    for row in 0..16u64 {
        let (a, b) = (key(row * step), key(row * step + step - 1));
        assert_ne!(a, b);
        for i in 0..3 {
            assert_eq!(key(row * step + 1 + i), a, "A_B^({i}) keeps A's noise");
        }
        assert_eq!(key(row * step + 4), b, "A_B^(noise) takes B's noise");
    }
    let common = SMALL.replace("n = 16\n", "n = 16\nnoise = \"common\"\n");
    let plan = mrasweep::study::plan_from_str(&common, "small", false).unwrap();
    assert_eq!(plan.n_instances, 16 * 5);
    assert!((0..plan.n_instances).all(|id| plan.instance(id).unwrap().cfg.sim.instance_id == 0));
}

#[test]
fn bad_sensitivity_designs_are_refused_with_the_field() {
    let cases = [
        ("n = 16\n", "n = 12\n", "sensitivity.n = 12"),
        ("n = 16\n", "n = 16\nresamples = 0\n", "sensitivity.resamples = 0"),
        ("n = 16\n", "n = 16\nconfidence = 1.0\n", "sensitivity.confidence = 1"),
        ("n = 16\n", "n = 16\ncap = { t_r_err_pct = 1.0 }\n", "sensitivity.cap.t_r_err_pct"),
        ("[\"ss_speed_err_max_pct\", \"est_err_rms_rad_s\"]", "[\"speed\"]", "sensitivity.metrics[0] = speed"),
        ("min = 0.1\nmax = 1.0\n", "min = 1.0\nmax = 0.1\n", "sensitivity.param[1].min = 1"),
        (
            "[sensitivity]\n",
            "[[axis]]\nparam = \"tr_ratio\"\nvalues = [1.0]\n[sensitivity]\n",
            "axis[0].param = tr_ratio",
        ),
        ("[sensitivity]\n", "[monte_carlo]\nn = 2\n[sensitivity]\n", "sensitivity = [sensitivity] and [monte_carlo]"),
    ];
    for (from, to, want) in cases {
        assert!(SMALL.contains(from), "{from}");
        let text = SMALL.replacen(from, to, 1);
        let e = mrasweep::study::plan_from_str(&text, "s", false).err().unwrap_or_else(|| panic!("{to} accepted"));
        assert!(e.to_string().starts_with(want), "{to}: {e}");
    }
}

/// A shard that holds one variant's whole design but not the other's is not analysed either: its
/// summary asks for the merge instead of reporting some variants as if they were the study.
#[test]
fn a_shard_with_whole_variants_is_not_analysed_as_the_study() {
    let dir = crate::support::fresh_dir("sens", "variants");
    let two = SMALL.replace("n = 16\n", "n = 4\n").replace(
        "[sensitivity]",
        "[[variant]]\nname = \"a\"\n[[variant]]\nname = \"b\"\nset = { \"observer.integrator\" = \"lpf\" }\n[sensitivity]",
    );
    let study = dir.join("s.toml");
    std::fs::write(&study, two).unwrap();
    run(&study, &dir.join("shard0"), &["--shard", "0/2"]);
    let rows = std::fs::read_to_string(dir.join("shard0/results.csv")).unwrap().lines().count() - 1;
    assert_eq!(rows, 4 * 6, "shard 0 is variant a's whole design");
    let s = std::fs::read_to_string(dir.join("shard0/summary.md")).unwrap();
    assert!(s.contains("1 of the study's 2 variants") && !dir.join("shard0/sensitivity.csv").exists(), "{s}");
}
