//! Studies: deterministic expansion, shards that merge into the unsharded result, resume after an
//! interruption, refusal to resume a changed study, and bad study files.

use crate::support::bin;
use mrasweep::study::axes::AxisValue;
use mrasweep::study::plan_from_str;
use std::path::{Path, PathBuf};

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("mrasweep-study-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// A small, quick study: 2 variants × 3 × 2 grid × 3 Monte Carlo samples = 36 instances of 0.2 s.
const SMALL: &str = concat!(
    r#"
name = "small"
seed = 7
"#,
    crate::short_base!("paper", 0.2, 0.05),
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
n = 3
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

fn write_study(dir: &Path, text: &str) -> PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    let p = dir.join("study.toml");
    std::fs::write(&p, text).unwrap();
    p
}

fn run_ok(args: &[&str], study: &Path, out: &Path) -> String {
    crate::support::run_cpu(study, out, args);
    std::fs::read_to_string(out.join("results.csv")).unwrap()
}

#[test]
fn expansion_is_deterministic_and_latin_hypercube_covers_every_stratum() {
    let a = plan_from_str(SMALL, "small", false).unwrap();
    let b = plan_from_str(SMALL, "small", false).unwrap();
    assert_eq!(a.n_instances, 36);
    assert_eq!(a.fingerprint, b.fingerprint);
    for id in 0..a.n_instances {
        let (x, y) = (a.instance(id).unwrap(), b.instance(id).unwrap());
        assert_eq!(x.cfg, y.cfg);
        assert_eq!(x.inputs, y.inputs);
        assert_eq!(x.cfg.sim.instance_id as u64, id);
    }
    // each grid cell's 3 samples fall one into each third of [0.8, 1.2] × R_s
    let r_s = 4.37;
    for cell in 0..12 {
        let mut strata: Vec<usize> = (0..3)
            .map(|s| {
                let spec = a.instance(cell * 3 + s).unwrap();
                let AxisValue::Num(f) = spec.inputs[2].1 else { panic!() };
                assert!((spec.cfg.machine.r_s_ohm - f * r_s).abs() < 1e-12, "relative draw applied");
                ((f - 0.8) / (0.4 / 3.0)) as usize
            })
            .collect();
        strata.sort();
        assert_eq!(strata, vec![0, 1, 2], "cell {cell}");
    }
    // the T_r ratio is applied against the actual T_r
    let spec = a.instance(0).unwrap();
    assert!((spec.cfg.nominal.t_r_hat0_s / spec.cfg.t_r_actual_s() - 0.8).abs() < 1e-12);
}

#[test]
fn three_shards_merge_into_the_unsharded_results_row_for_row() {
    let dir = scratch("shards");
    let study = write_study(&dir, SMALL);
    let whole = run_ok(&[], &study, &dir.join("whole"));
    let mut shards = Vec::new();
    for i in 0..3 {
        let out = dir.join(format!("s{i}"));
        run_ok(&["--shard", &format!("{i}/3")], &study, &out);
        shards.push(out);
    }
    let merged = dir.join("merged");
    let st = bin().arg("merge").args(&shards).arg("--out").arg(&merged).output().unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    assert_eq!(std::fs::read_to_string(merged.join("results.csv")).unwrap(), whole);
    assert_eq!(whole.lines().count(), 37);
    assert!(merged.join("summary.md").exists() && merged.join("figures").read_dir().unwrap().count() > 0);
    // a missing shard is refused
    let st = bin().arg("merge").args(&shards[..2]).arg("--out").arg(dir.join("partial")).output().unwrap();
    assert_eq!(st.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&st.stderr).contains("missing"));
    // Slurm array variables pick the shard
    let out = dir.join("slurm1");
    let st = bin()
        .arg("run")
        .arg(&study)
        .args(["--backend", "cpu", "--out"])
        .arg(&out)
        .env("SLURM_ARRAY_TASK_ID", "1")
        .env("SLURM_ARRAY_TASK_COUNT", "3")
        .output()
        .unwrap();
    assert!(st.status.success());
    assert_eq!(
        std::fs::read_to_string(out.join("results.csv")).unwrap(),
        std::fs::read_to_string(shards[1].join("results.csv")).unwrap()
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `mrasweep run STUDY --backend BACKEND --batch-size 10 --out OUT`, stopped after `abort_after`
/// batches when given (as an interruption would).
fn run_batched(study: &Path, backend: &str, out: &Path, abort_after: Option<&str>) -> std::process::Output {
    let mut c = bin();
    c.arg("run").arg(study).args(["--backend", backend, "--batch-size", "10", "--out"]).arg(out);
    if let Some(n) = abort_after {
        c.env("MRASWEEP_ABORT_AFTER_BATCHES", n);
    }
    c.output().unwrap()
}

#[test]
fn an_interrupted_run_resumes_to_the_uninterrupted_result() {
    let dir = scratch("resume");
    let study = write_study(&dir, SMALL);
    let whole = run_ok(&["--batch-size", "10"], &study, &dir.join("whole"));
    let out = dir.join("interrupted");
    let st = run_batched(&study, "cpu", &out, Some("2"));
    assert_eq!(st.status.code(), Some(1), "the hook stops the run");
    assert!(!out.join("results.csv").exists());
    let part = std::fs::read_to_string(out.join("results.csv.part")).unwrap();
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(m["batches_done"], 2);
    assert_eq!(m["results_bytes"].as_u64(), Some(part.len() as u64), "the manifest counts what is durable");
    assert_eq!(part.lines().count(), 1 + 20, "the header and two complete batches, nothing half-written");
    // a half-written third batch (a kill between the append and the manifest) is cut off on resume
    std::fs::write(out.join("results.csv.part"), format!("{part}99,half a row")).unwrap();
    let resumed = run_ok(&["--batch-size", "10"], &study, &out);
    assert_eq!(resumed, whole);
    // one batch fed to the CPU engine in chunks of 3 (each expanded just before it runs, the rows
    // expanded again by the writer) gives the same rows
    let chunked = dir.join("chunked");
    crate::support::run_cpu_env(&study, &chunked, &["--batch-size", "1000"], &[("MRASWEEP_CHUNK", "3")]);
    assert_eq!(std::fs::read_to_string(chunked.join("results.csv")).unwrap(), whole, "chunks of 3");
    let names: Vec<String> =
        std::fs::read_dir(&out).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    assert!(!names.iter().any(|n| n.ends_with(".part") || n == "batches"), "no second copy of the rows: {names:?}");
    // the Parquet table, rebuilt from the part on resume, holds the same rows as the whole run's
    let rows = |d: &Path| {
        let f = std::fs::File::open(d.join("results.parquet")).unwrap();
        let r = parquet::file::reader::SerializedFileReader::new(f).unwrap();
        parquet::file::reader::FileReader::get_row_iter(&r, None)
            .unwrap()
            .map(|r| r.unwrap().to_string())
            .collect::<Vec<_>>()
    };
    assert_eq!(rows(&out), rows(&dir.join("whole")));
    // a changed study refuses to resume into the old folder
    let changed = write_study(&dir.join("changed"), &SMALL.replace("seed = 7", "seed = 8"));
    let st = run_batched(&changed, "cpu", &out, None);
    assert_eq!(st.status.code(), Some(2));
    let msg = String::from_utf8_lossy(&st.stderr);
    assert!(msg.contains("different study") && msg.contains("fingerprint"), "{msg}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A folder whose CSV part is shorter than its manifest counts (damaged outside the tool) is refused
/// with the file named and left as it was: the run does not guess which rows are missing.
#[test]
fn a_damaged_folder_is_refused_and_left_as_it_was() {
    let dir = scratch("damaged");
    let study = write_study(&dir, SMALL);
    let out = dir.join("interrupted");
    let st = run_batched(&study, "cpu", &out, Some("2"));
    assert_eq!(st.status.code(), Some(1), "the hook stops the run");
    let part = std::fs::read_to_string(out.join("results.csv.part")).unwrap();
    let cut = &part[..part.len() - 40];
    std::fs::write(out.join("results.csv.part"), cut).unwrap();
    let st = run_batched(&study, "cpu", &out, None);
    assert_eq!(st.status.code(), Some(1), "a failure, not a refusal of the input");
    let msg = String::from_utf8_lossy(&st.stderr);
    assert!(
        msg.contains("results.csv.part")
            && msg.contains(&format!("{} bytes, fewer than the {}", cut.len(), part.len())),
        "{msg}"
    );
    assert_eq!(std::fs::read_to_string(out.join("results.csv.part")).unwrap(), cut, "the part is not touched");
    assert!(!out.join("results.csv").exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `--dry-run` prints the plan and a measured time estimate, and creates nothing.
#[test]
fn a_dry_run_prints_the_plan_and_a_time_estimate_and_writes_nothing() {
    let dir = scratch("dry-run");
    let study = write_study(&dir, SMALL);
    let out = dir.join("out");
    let st = bin().arg("run").arg(&study).args(["--dry-run", "--out"]).arg(&out).output().unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let text = String::from_utf8_lossy(&st.stdout);
    assert!(text.contains("instances: 36 in the study"), "{text}");
    let line = text.lines().find(|l| l.starts_with("time on the f64 CPU engine")).expect("an estimate");
    let secs: f64 = line.split("≈ ").nth(1).and_then(|r| r.split(' ').next()).and_then(|v| v.parse().ok()).expect(line);
    assert!(secs.is_finite() && secs >= 0.0, "{line}");
    assert!(!out.exists(), "a dry run writes nothing");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A folder with finished batches resumes only on the build and engine numerics that wrote them; a
/// complete one is redrawn by any build.
#[test]
fn a_run_refuses_to_resume_on_another_engine_or_build() {
    let dir = scratch("resume-engine");
    let study = write_study(&dir, SMALL);
    let out = dir.join("interrupted");
    let run = |backend: &str, abort: Option<&str>| run_batched(&study, backend, &out, abort);
    assert_eq!(run("cpu", Some("1")).status.code(), Some(1), "the hook stops the run");
    let before = std::fs::read_to_string(out.join("manifest.json")).unwrap();
    // f32 results must not join f64 ones
    let st = run("cpu-f32", None);
    assert_eq!(st.status.code(), Some(2));
    let msg = String::from_utf8_lossy(&st.stderr);
    assert!(msg.contains("cpu f64") && msg.contains("cpu f32") && msg.contains("mix"), "{msg}");
    assert_eq!(std::fs::read_to_string(out.join("manifest.json")).unwrap(), before, "refused: nothing rewritten");
    // nor another build's
    let m: serde_json::Value = serde_json::from_str(&before).unwrap();
    let mut other = m.clone();
    other["git_revision"] = "0123456789ab".into();
    std::fs::write(out.join("manifest.json"), serde_json::to_string_pretty(&other).unwrap()).unwrap();
    let st = run("cpu", None);
    assert_eq!(st.status.code(), Some(2));
    let msg = String::from_utf8_lossy(&st.stderr);
    assert!(msg.contains("0123456789ab") && msg.contains("mix"), "{msg}");
    // the same build and engine resume
    std::fs::write(out.join("manifest.json"), &before).unwrap();
    assert!(run("cpu", None).status.success());
    assert!(out.join("results.csv").exists());
    // a complete folder mixes nothing: another build redraws its report without simulating
    let done = std::fs::read_to_string(out.join("manifest.json")).unwrap();
    let mut other: serde_json::Value = serde_json::from_str(&done).unwrap();
    other["git_revision"] = "0123456789ab".into();
    std::fs::write(out.join("manifest.json"), serde_json::to_string_pretty(&other).unwrap()).unwrap();
    let rows = std::fs::read(out.join("results.csv")).unwrap();
    let st = run("cpu", None);
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    assert!(String::from_utf8_lossy(&st.stderr).contains("nothing to run"));
    assert_eq!(std::fs::read(out.join("results.csv")).unwrap(), rows);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_default_study_runs_end_to_end() {
    let out = scratch("default");
    let st = bin().args(["run", "--backend", "auto", "--out"]).arg(&out).output().unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let results = std::fs::read_to_string(out.join("results.csv")).unwrap();
    assert!(results.lines().count() > 2000, "a few thousand instances");
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(m["complete"], true);
    assert_eq!(m["instances_total"], results.lines().count() as u64 - 1);
    let figs: Vec<_> = std::fs::read_dir(out.join("figures")).unwrap().map(|e| e.unwrap().path()).collect();
    assert_eq!(figs.len(), 3, "the outcome map and a map per metric, a panel per variant in each");
    for f in &figs {
        let bytes = std::fs::read(f).unwrap();
        assert_eq!(&bytes[1..4], b"PNG");
    }
    let summary = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(
        summary.contains("| working+paper |") && summary.contains("| working+correlation |") && summary.contains("p95")
    );
    assert!(
        summary.contains(
            "| settled | unsettled | wrong_speed | limit_cycle | runaway | tripped | no_handover | start_failed |"
        ),
        "{summary}"
    );
    // the summary's rows, recounted here from results.csv: instances per class and the settled
    // instances' nearest-rank p50 and maximum of the first metric, per variant
    let mut rd = csv::Reader::from_path(out.join("results.csv")).unwrap();
    let head = rd.headers().unwrap().clone();
    let col = |n: &str| head.iter().position(|h| h == n).unwrap();
    let (v, o, m) = (col("variant"), col("outcome"), col("ss_speed_err_max_pct"));
    let classes =
        ["settled", "unsettled", "wrong_speed", "limit_cycle", "runaway", "tripped", "no_handover", "start_failed"];
    let mut per: std::collections::BTreeMap<String, ([usize; 8], Vec<f64>)> = Default::default();
    for rec in rd.records() {
        let rec = rec.unwrap();
        let e = per.entry(rec[v].to_string()).or_default();
        e.0[classes.iter().position(|c| *c == &rec[o]).unwrap()] += 1;
        // the error column is filled exactly where the run settled
        assert_eq!(rec[m].is_empty(), &rec[o] != "settled", "{rec:?}");
        if let Ok(x) = rec[m].parse::<f64>() {
            e.1.push(x);
        }
    }
    // every variant of the study file has its rows
    let study = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/studies/default.toml")).unwrap();
    assert_eq!(per.len(), study.matches("[[variant]]").count());
    assert!(per.contains_key("reduced-order+off"), "{:?}", per.keys());
    for (variant, (counts, mut vals)) in per {
        vals.sort_by(f64::total_cmp);
        let rank = |p: f64| vals[((p * vals.len() as f64).ceil() as usize).max(1) - 1];
        let stat = |p: f64| if vals.is_empty() { "—".to_string() } else { format!("{:.4}", rank(p)) };
        let n: usize = counts.iter().sum();
        let cells: Vec<String> = counts.iter().map(|c| c.to_string()).collect();
        let row =
            format!("| {variant} | {n} | {} | {} | {} | {} |", cells.join(" | "), stat(0.5), stat(0.95), stat(1.0));
        assert!(summary.contains(&row), "{row} not in\n{summary}");
    }
    std::fs::remove_dir_all(&out).unwrap();
}

/// Each bad study (or bad command line) exits 2 with one message naming the field, and writes nothing.
#[test]
fn bad_studies_exit_2_name_the_field_and_create_nothing() {
    let base = SMALL.to_string();
    let cases: Vec<(String, Vec<&str>, &str)> = vec![
        (base.replace("seed = 7", "seed = 7\nbogus = 1"), vec![], "bogus"),
        (base.replace("seed = 7", "seed = \"seven\""), vec![], "seed"),
        (base.replace("param = \"tr_ratio\"", "param = \"machine.no_such\""), vec![], "machine.no_such"),
        (base.replace("linspace = [0.0, 0.5, 2]", "linspace = [0.5, 0.0, 2]"), vec![], "reversed"),
        (base.replace("linspace = [0.0, 0.5, 2]", "linspace = [0.0, 0.5, 1]"), vec![], "axis[1].linspace"),
        (base.replace("linspace = [0.0, 0.5, 2]", "logspace = [0.0, 0.5, 3]"), vec![], "logspace"),
        (base.replace("values = [0.8, 1.0, 1.25]", "values = []"), vec![], "axis[0].values"),
        (base.replace("values = [0.8, 1.0, 1.25]", "values = [0.8, 1.0, 50.0]"), vec![], "axis[0].values[2]"),
        (
            base.replace("dist = \"uniform\"\nmin = 0.8\nmax = 1.2", "dist = \"normal\"\nmean = 1.0\nstd = -0.1"),
            vec![],
            "std",
        ),
        (base.replace("min = 0.8\nmax = 1.2", "min = 1.2\nmax = 0.8"), vec![], "monte_carlo.param[0].min"),
        (base.replace("param = \"machine.r_s_ohm\"", "param = \"observer.integrator\""), vec![], "observer.integrator"),
        (base.replace("dist = \"uniform\"", "dist = \"cauchy\""), vec![], "dist"),
        (base.replace("sampling = \"lhs\"", "sampling = \"sobol\""), vec![], "sampling"),
        (base.replace("n = 3", "n = 0"), vec![], "monte_carlo.n"),
        (base.replace("name = \"pure\"", "name = \"lpf\""), vec![], "variant[1].name"),
        (
            base.replace("\"observer.integrator\" = \"pure\"", "\"observer.integrator\" = \"trapezoid\""),
            vec![],
            "variant[0]",
        ),
        (base.replace("\"sim.t_end_s\" = 0.2", "\"sim.t_end_s\" = -1.0"), vec![], "sim.t_end_s"),
        (base.replace("preset = \"paper\"", "preset = \"nope\""), vec![], "nope"),
        (base.replace("name = \"small\"", "name = \"\""), vec![], "name"),
        (base.replace("param = \"u_offset_v\"", "param = \"tr_ratio\""), vec![], "twice"),
        // 2 × 3 × 2 × 10^7 instances of 2000 samples: hours on any engine here
        (base.replace("n = 3", "n = 10000000"), vec![], "more than 1.0 h; pass --force"),
        (base.replace("values = [0.8, 1.0, 1.25]", "values = [\"a\", \"b\"]"), vec![], "axis[0].values[0]"),
        (
            base.replace(
                "[[axis]]\nparam = \"tr_ratio\"",
                "[[axis]]\nparam = \"observer.integrator\"\nlinspace = [0.0, 1.0, 3]\n[[axis]]\nparam = \"tr_ratio\"",
            ),
            vec![],
            "categorical",
        ),
        (base.clone(), vec!["--shard", "3/3"], "--shard"),
        (base.clone(), vec!["--shard", "x"], "--shard"),
        (base.clone(), vec!["--shard-count", "4"], "JOB_COMPLETION_INDEX"),
        (base.replace("x = \"tr_ratio\"", "x = \"tr_ratio\"\nbogus = 2"), vec![], "bogus"),
    ];
    assert!(cases.len() >= 20);
    for (n, (text, args, needle)) in cases.iter().enumerate() {
        let dir = scratch(&format!("bad{n}"));
        let study = write_study(&dir, text);
        let out = dir.join("out");
        let st =
            bin().arg("run").arg(&study).args(["--backend", "cpu", "--out"]).arg(&out).args(args).output().unwrap();
        let err = String::from_utf8_lossy(&st.stderr);
        assert_eq!(st.status.code(), Some(2), "case {n} ({needle}): {err}");
        assert!(err.starts_with("error: "), "case {n}: {err}");
        assert!(err.contains(needle), "case {n}: `{needle}` not in: {err}");
        assert!(!out.exists(), "case {n}: output folder created");
        std::fs::remove_dir_all(&dir).unwrap();
    }
    // TOML errors carry line and column
    let dir = scratch("badline");
    let study = write_study(&dir, &base.replace("seed = 7", "seed = 7\nbogus = 1"));
    let st = bin().arg("run").arg(&study).args(["--out"]).arg(dir.join("o")).output().unwrap();
    assert!(String::from_utf8_lossy(&st.stderr).contains("line 4"), "{}", String::from_utf8_lossy(&st.stderr));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn normal_quantile_inverts_the_normal_cdf() {
    use mrasweep::sample::{normal_cdf, normal_quantile};
    // Φ(1.959964) = 0.975 (tables)
    assert!((normal_cdf(1.959964) - 0.975).abs() < 2e-7);
    assert!((normal_quantile(0.975) - 1.959964).abs() < 1e-5);
    for k in -30..=30 {
        let x = k as f64 / 10.0;
        assert!((normal_quantile(normal_cdf(x)) - x).abs() < 1e-5 * (1.0 + x.abs()), "x = {x}");
    }
}

/// The typed expansion (a template per variant and categorical values, numbers set through typed
/// fields) builds for every instance the configuration the TOML route builds: categorical, boolean
/// and integer axes, a derived axis, relative, absolute and derived draws.
#[test]
fn the_typed_expansion_builds_what_the_toml_tree_builds() {
    let text = concat!(
        r#"
name = "mixed"
seed = 3
"#,
        crate::short_base!("paper-working", 0.5, 0.1),
        r#"[[variant]]
name = "law21"
set = { "trid.method" = "paper" }
[[variant]]
name = "off"
set = { "trid.method" = "off" }
[[axis]]
param = "observer.integrator"
values = ["pure", "lpf", "neuron"]
[[axis]]
param = "controller.brake"
values = [true, false]
[[axis]]
param = "sim.plant_substeps"
values = [2, 3]
[[axis]]
param = "tr_ratio"
values = [0.8, 1.2]
[monte_carlo]
n = 3
[[monte_carlo.param]]
param = "machine.r_s_ohm"
dist = "uniform"
min = 0.9
max = 1.1
relative = true
[[monte_carlo.param]]
param = "scenario.load_initial_nm"
dist = "uniform"
min = 0.0
max = 1.0
[[monte_carlo.param]]
param = "t_r_actual_s"
dist = "uniform"
min = 0.9
max = 1.1
relative = true
[[monte_carlo.param]]
param = "l_m_scale"
dist = "uniform"
min = 0.95
max = 1.05
"#
    );
    let p = plan_from_str(text, "mixed", false).unwrap();
    assert_eq!(p.n_instances, 2 * 3 * 2 * 2 * 2 * 3);
    let mut integrators = std::collections::BTreeSet::new();
    for id in 0..p.n_instances {
        let (a, b) = (p.instance(id).unwrap(), p.instance_via_toml(id).unwrap());
        assert_eq!(toml::to_string(&a.cfg).unwrap(), toml::to_string(&b.cfg).unwrap(), "instance {id}");
        assert_eq!((a.inputs, a.variant), (b.inputs, b.variant));
        integrators.insert(format!("{:?}", a.cfg.observer.integrator));
    }
    assert_eq!(integrators.len(), 3, "the categorical axis reaches the configurations");
}

/// A folder belongs to one run: a second run into a held folder exits 2 at once, naming the holder;
/// the folder's files are created with the process's umask.
#[cfg(unix)]
#[test]
fn a_held_folder_is_refused_and_results_follow_the_umask() {
    use std::os::unix::fs::PermissionsExt;
    let dir = scratch("lock");
    let study = write_study(&dir, SMALL);
    let out = dir.join("out");
    std::fs::create_dir_all(&out).unwrap();
    // hold the lock as a running run would
    let held =
        std::fs::OpenOptions::new().create(true).truncate(false).write(true).open(out.join(".mrasweep.lock")).unwrap();
    held.try_lock().unwrap();
    std::fs::write(out.join(".mrasweep.lock"), "pid 4242 on node17, since then").unwrap();
    let t0 = std::time::Instant::now();
    let st = run_batched(&study, "cpu", &out, None);
    assert_eq!(st.status.code(), Some(2));
    assert!(t0.elapsed().as_secs_f64() < 5.0, "refused at once");
    let msg = String::from_utf8_lossy(&st.stderr);
    assert!(msg.contains("in use by another run") && msg.contains("pid 4242 on node17"), "{msg}");
    assert!(!out.join("manifest.json").exists(), "refused: nothing written");
    drop(held);
    // released (as when the holder ends): the run proceeds; under umask 022 its files are 0644
    let st = std::process::Command::new("sh")
        .arg("-c")
        .arg(r#"umask 022; exec "$0" run "$1" --backend cpu --out "$2""#)
        .arg(env!("CARGO_BIN_EXE_mrasweep"))
        .arg(&study)
        .arg(&out)
        .output()
        .unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    for f in ["results.csv", "results.parquet", "results.schema.json", "manifest.json", "summary.md"] {
        let mode = std::fs::metadata(out.join(f)).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, 0o644, "{f}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A run killed with SIGKILL mid-study leaves its folder resumable and unlocked: the rerun continues
/// after the last counted batch and ends with the uninterrupted run's results, byte for byte.
#[test]
fn a_run_killed_with_sigkill_resumes_to_the_uninterrupted_result() {
    let dir = scratch("kill9");
    let long = SMALL.replace("n = 3", "n = 20").replace("\"sim.t_end_s\" = 0.2", "\"sim.t_end_s\" = 0.5");
    let study = write_study(&dir, &long);
    let out = dir.join("killed");
    let m = crate::support::run_killed_when(&study, &out, "10", |m| m["batches_done"].as_u64() >= Some(1));
    assert_eq!(m["complete"], false, "killed before the end (24 batches of 10 instances of 0.5 s)");
    assert!(out.join("results.csv.part").exists() && !out.join("results.csv").exists());
    let resumed = run_ok(&["--batch-size", "10"], &study, &out);
    let whole = run_ok(&["--batch-size", "10"], &study, &dir.join("whole"));
    assert_eq!(resumed, whole);
    std::fs::remove_dir_all(&dir).unwrap();
}
