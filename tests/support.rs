//! Helpers shared by the test modules.

use mrasweep::params::{self, Config};

/// The configuration of a preset with `--set` style overrides, validated.
pub fn cfg(preset: &str, sets: &[&str]) -> Config {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    let mut v = params::load(Some(preset), None, &sets).unwrap_or_else(|e| panic!("{preset} {sets:?}: {e}"));
    assert_eq!(v.len(), 1, "single-instance preset expected");
    v.remove(0).1
}

/// Relative difference |a − b| / |b|.
pub fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

/// The mrasweep binary, without the cluster variables that would pick a shard.
pub fn bin() -> std::process::Command {
    let mut c = std::process::Command::new(env!("CARGO_BIN_EXE_mrasweep"));
    c.env_remove("SLURM_ARRAY_TASK_ID").env_remove("SLURM_ARRAY_TASK_COUNT").env_remove("JOB_COMPLETION_INDEX");
    c
}

/// A fresh, empty scratch folder `mrasweep-<prefix>-<pid>-<name>` in the temporary directory.
pub fn fresh_dir(prefix: &str, name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("mrasweep-{prefix}-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// `mrasweep run STUDY --backend cpu --out OUT EXTRA...`, which must succeed.
pub fn run_cpu(study: &std::path::Path, out: &std::path::Path, extra: &[&str]) -> std::process::Output {
    run_cpu_env(study, out, extra, &[])
}

/// [`run_cpu`] with environment variables set for the run (e.g. `MRASWEEP_CHUNK`).
pub fn run_cpu_env(
    study: &std::path::Path,
    out: &std::path::Path,
    extra: &[&str],
    env: &[(&str, &str)],
) -> std::process::Output {
    let mut c = bin();
    c.arg("run").arg(study).args(["--backend", "cpu", "--out"]).arg(out).args(extra);
    for (k, v) in env {
        c.env(k, v);
    }
    let st = c.output().unwrap();
    assert!(st.status.success(), "{extra:?} {env:?}: {}", String::from_utf8_lossy(&st.stderr));
    st
}

/// The `[base]` table of a short test study: `preset`, `t_end_s` seconds, start-up and steady-state
/// windows of `settle_s` each, no speed or load steps (a `&'static str`, for `concat!`).
#[macro_export]
macro_rules! short_base {
    ($preset:literal, $t_end_s:literal, $settle_s:literal) => {
        concat!(
            "[base]\npreset = \"",
            $preset,
            "\"\nset = { \"sim.t_end_s\" = ",
            $t_end_s,
            ", \"metrics.startup_s\" = ",
            $settle_s,
            ", \"metrics.ss_window_s\" = ",
            $settle_s,
            ", \"scenario.speed_changes\" = [], \"scenario.load_changes\" = [] }\n"
        )
    };
}

/// `mrasweep run STUDY --backend cpu --batch-size BATCH --out OUT`, killed with SIGKILL as soon as its
/// manifest satisfies `until` (e.g. enough batches written); returns the manifest it left.
pub fn run_killed_when(
    study: &std::path::Path,
    out: &std::path::Path,
    batch: &str,
    until: impl Fn(&serde_json::Value) -> bool,
) -> serde_json::Value {
    let mut child = bin()
        .arg("run")
        .arg(study)
        .args(["--backend", "cpu", "--batch-size", batch, "--progress", "none", "--out"])
        .arg(out)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let manifest = || -> Option<serde_json::Value> {
        serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).ok()?).ok()
    };
    let t0 = std::time::Instant::now();
    while !manifest().is_some_and(|m| until(&m)) {
        assert!(t0.elapsed().as_secs() < 120, "the run never reached the point to kill it at");
        std::thread::sleep(std::time::Duration::from_millis(1));
    }
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    manifest().unwrap()
}

/// The four-quadrant study's drive on `paper-working` (premagnetised, sensored start at ±100 rad/s,
/// the load ramped in at 0.5–0.7 s, the speed ramped to `w` at 1.5–2.0 s, 3.5 s), no offset, no T_r
/// law, with `extra` overrides after these.
pub fn four_quadrant_drive(w: f64, load: f64, extra: &[&str]) -> Config {
    let start = if w < 0.0 { -100.0 } else { 100.0 };
    let sets = [
        "trid.method=off".to_string(),
        "sensors.u_offset_alpha_v=0".into(),
        "sensors.u_offset_beta_v=0".into(),
        "sim.t_end_s=3.5".into(),
        "metrics.startup_s=0.3".into(),
        "metrics.ss_window_s=0.4".into(),
        format!("scenario.speed_initial_rad_s={start}"),
        format!("scenario.speed_changes=[{{t_s=1.5,to={w},ramp_s=0.5}}]"),
        format!("scenario.load_changes=[{{t_s=0.5,to={load},ramp_s=0.2}}]"),
    ];
    let mut all: Vec<&str> = sets.iter().map(String::as_str).collect();
    all.extend(extra);
    cfg("paper-working", &all)
}
