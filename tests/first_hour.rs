//! A new user's first hour: messages that say how to fix a mistake ("did you mean", units, whole
//! numbers), the shipped studies by name, a run that talks when piped (a line per period), says how
//! far it got when interrupted and that it resumes, and leaves a refused folder as it was.

use crate::support::{bin, fresh_dir};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// 2 variants × 3 × 2 grid × `n` Monte Carlo samples of `t_end` seconds each.
fn study(n: u32, t_end: f64) -> String {
    format!(
        r#"name = "first-hour"
seed = 7
[base]
preset = "paper"
set = {{ "sim.t_end_s" = {t_end}, "metrics.startup_s" = 0.05, "metrics.ss_window_s" = 0.05, "scenario.speed_changes" = [], "scenario.load_changes" = [] }}
[[variant]]
name = "pure"
set = {{ "observer.integrator" = "pure", "trid.method" = "off" }}
[[variant]]
name = "lpf"
set = {{ "observer.integrator" = "lpf" }}
[[axis]]
param = "tr_ratio"
values = [0.8, 1.0, 1.25]
[[axis]]
param = "u_offset_v"
linspace = [0.0, 0.5, 2]
[monte_carlo]
n = {n}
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
"#
    )
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn stderr_of(args: &[&str]) -> (Option<i32>, String) {
    let st = bin().args(args).output().unwrap();
    (st.status.code(), String::from_utf8_lossy(&st.stderr).into_owned())
}

#[test]
fn mistakes_are_answered_with_the_nearest_names_units_and_whole_numbers() {
    let (code, msg) = stderr_of(&["sim", "--set", "observer.speed_pole_rads=100"]);
    assert_eq!(code, Some(2), "{msg}");
    assert!(msg.contains("did you mean `observer.speed_pole_rad_s`?"), "{msg}");
    let (code, msg) = stderr_of(&["sim", "--preset", "papr"]);
    assert_eq!(code, Some(2), "{msg}");
    assert!(msg.contains("did you mean `paper`"), "{msg}");
    let (code, msg) = stderr_of(&["run", "four-quadrnt", "--dry-run"]);
    assert_eq!(code, Some(2), "{msg}");
    assert!(msg.contains("did you mean `four-quadrant`?") && msg.contains("mrasweep studies"), "{msg}");
    // a range error says the unit; an integer says it must be whole
    let (code, msg) = stderr_of(&["sim", "--set", "observer.speed_pole_rad_s=-1"]);
    assert_eq!(code, Some(2), "{msg}");
    assert!(msg.contains("(0, 100000] rad/s"), "{msg}");
    let (code, msg) = stderr_of(&["sim", "--set", "machine.pole_pairs=2.5"]);
    assert_eq!(code, Some(2), "{msg}");
    assert!(msg.contains("must be a whole number") && !msg.contains("integer"), "{msg}");
    // a metric name in a study, and a parameter path in a study's set table
    let dir = fresh_dir("first-hour", "names");
    let s = write(&dir, "metric.toml", &study(1, 0.2).replace("\"ss_speed_err_max_pct\"]", "\"ss_speed_err_max\"]"));
    let (code, msg) = stderr_of(&["run", s.to_str().unwrap(), "--dry-run"]);
    assert_eq!(code, Some(2), "{msg}");
    assert!(msg.contains("plot.metrics[0]") && msg.contains("did you mean `ss_speed_err_max_pct`"), "{msg}");
    let s = write(
        &dir,
        "path.toml",
        &study(1, 0.2).replace("\"observer.integrator\" = \"lpf\"", "\"observer.integrater\" = \"lpf\""),
    );
    let (code, msg) = stderr_of(&["run", s.to_str().unwrap(), "--dry-run"]);
    assert_eq!(code, Some(2), "{msg}");
    assert!(msg.contains("did you mean `observer.integrator`"), "{msg}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn shipped_studies_run_by_name_from_anywhere() {
    let st = bin().arg("studies").output().unwrap();
    assert!(st.status.success());
    let list = String::from_utf8_lossy(&st.stdout);
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("studies");
    for e in std::fs::read_dir(&root).unwrap().flatten() {
        let n = e.file_name().to_string_lossy().into_owned();
        if let Some(stem) = n.strip_suffix(".toml") {
            assert!(list.lines().any(|l| l.starts_with(&format!("{stem} "))), "{stem} missing from:\n{list}");
        }
    }
    // from a folder with no studies/ in it: the name finds the built-in study
    let dir = fresh_dir("first-hour", "by-name");
    let st = bin().current_dir(&dir).args(["run", "four-quadrant", "--dry-run"]).output().unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let text = String::from_utf8_lossy(&st.stdout);
    assert!(text.starts_with("study four-quadrant (") && text.contains("ids 0 to "), "{text}");
    // a file of that name wins over the built-in study
    write(&dir, "four-quadrant", &study(1, 0.2));
    let st = bin().current_dir(&dir).args(["run", "four-quadrant", "--dry-run"]).output().unwrap();
    assert!(String::from_utf8_lossy(&st.stdout).starts_with("study first-hour"), "the file, not the built-in");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Piped, a run prints a progress line at least every period (MRASWEEP_PROGRESS_EVERY_S, 10 s by
/// default) whether or not a batch ends, with the instances, the rate and the ETA, and a last line.
#[test]
fn a_piped_run_prints_progress_on_a_timer() {
    let dir = fresh_dir("first-hour", "progress");
    let s = write(&dir, "study.toml", &study(12, 1.0));
    let period = 0.2;
    let st = bin()
        .env("MRASWEEP_PROGRESS_EVERY_S", period.to_string())
        .args(["run", s.to_str().unwrap(), "--backend", "cpu", "--threads", "1", "--progress", "jsonl", "--out"])
        .arg(dir.join("out"))
        .output()
        .unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let err = String::from_utf8_lossy(&st.stderr);
    let events: Vec<serde_json::Value> = err.lines().filter_map(|l| serde_json::from_str(l).ok()).collect();
    let ticks: Vec<f64> =
        events.iter().filter(|e| e["event"] == "progress").map(|e| e["elapsed_s"].as_f64().unwrap()).collect();
    let last = events.last().expect("events");
    assert_eq!((last["event"].as_str(), last["done"].as_u64()), (Some("batch"), Some(144)), "{err}");
    let end = last["elapsed_s"].as_f64().unwrap();
    // the run lasts seconds on one thread: a tick every period from its start to its end
    assert!(end > 5.0 * period, "the run is long enough to see ticks ({end} s)");
    assert!(ticks.len() as f64 >= (end / period) * 0.5, "{} ticks in {end} s", ticks.len());
    for w in ticks.windows(2) {
        assert!(w[1] - w[0] < period * 2.5, "a gap of {} s between ticks", w[1] - w[0]);
    }
    let mid = events
        .iter()
        .find(|e| e["event"] == "progress" && e["steps_per_s"].as_f64().is_some_and(|r| r > 0.0))
        .expect("a rate");
    assert!(mid["eta_s"].as_f64().is_some_and(|e| e >= 0.0) && mid["total"] == 144, "{mid}");
    // the text form names instances, rate and ETA
    let st = bin()
        .env("MRASWEEP_PROGRESS_EVERY_S", period.to_string())
        .args(["run", s.to_str().unwrap(), "--backend", "cpu", "--threads", "1", "--progress", "lines", "--out"])
        .arg(dir.join("out-lines"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&st.stderr);
    let line = err.lines().find(|l| l.starts_with("run: ") && l.contains("instance-steps/s")).expect(&err);
    assert!(line.contains("of 144 instances simulated") && line.contains("eta "), "{line}");
    assert!(
        err.lines().any(|l| l == "run: done, 144 instances in ".to_string() + l.rsplit("in ").next().unwrap()),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Ctrl-C says how many instances are durable and how to go on; the rerun says it resumes and ends
/// with the uninterrupted run's rows. A finished folder holds no lock file.
#[cfg(unix)]
#[test]
fn an_interrupted_run_says_how_far_it_got_and_the_rerun_that_it_resumes() {
    let dir = fresh_dir("first-hour", "interrupt");
    let s = write(&dir, "study.toml", &study(20, 0.5));
    let out = dir.join("out");
    let child = bin()
        .args(["run", s.to_str().unwrap(), "--backend", "cpu", "--threads", "1", "--batch-size", "10"])
        .args(["--progress", "none", "--out"])
        .arg(&out)
        .stderr(std::process::Stdio::piped())
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let manifest = || -> Option<serde_json::Value> {
        serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).ok()?).ok()
    };
    let t0 = std::time::Instant::now();
    while manifest().is_none_or(|m| m["batches_done"].as_u64() < Some(1)) {
        assert!(t0.elapsed().as_secs() < 120, "no batch written");
        std::thread::sleep(Duration::from_millis(5));
    }
    // SAFETY: a signal to the child we spawned
    assert_eq!(unsafe { libc::kill(child.id() as i32, libc::SIGINT) }, 0);
    let st = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&st.stderr);
    assert_eq!(st.status.code(), Some(130), "{err}");
    let done = manifest().unwrap()["batches_done"].as_u64().unwrap();
    assert!(done < 24, "interrupted before the end");
    let line = err.lines().find(|l| l.starts_with("interrupted: ")).expect(&err);
    let n: u64 = line["interrupted: ".len()..].split(' ').next().unwrap().parse().expect(line);
    assert!(
        n >= 10
            && n <= done * 10
            && line.contains("of 240 instances")
            && line.ends_with("rerun the same command to resume"),
        "{line}"
    );
    let st = bin()
        .args(["run", s.to_str().unwrap(), "--backend", "cpu", "--batch-size", "10", "--progress", "none", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&st.stderr);
    assert!(st.status.success(), "{err}");
    assert!(err.contains("resuming: ") && err.contains(" of 240 instances done"), "{err}");
    assert!(!out.join(".mrasweep.lock").exists(), "a finished run leaves no lock");
    let whole = dir.join("whole");
    crate::support::run_cpu(&s, &whole, &["--batch-size", "10", "--progress", "none"]);
    let csv = |d: &Path| std::fs::read_to_string(d.join("results.csv")).unwrap();
    assert_eq!(csv(&out), csv(&whole));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Every file of a folder with its bytes.
fn snapshot(d: &Path) -> Vec<(String, Vec<u8>)> {
    let mut v: Vec<(String, Vec<u8>)> = Vec::new();
    let mut stack = vec![d.to_path_buf()];
    while let Some(p) = stack.pop() {
        for e in std::fs::read_dir(&p).unwrap().flatten() {
            let q = e.path();
            if q.is_dir() {
                stack.push(q);
            } else {
                v.push((q.strip_prefix(d).unwrap().display().to_string(), std::fs::read(&q).unwrap()));
            }
        }
    }
    v.sort();
    v
}

#[test]
fn a_refused_run_leaves_the_folder_byte_identical() {
    let dir = fresh_dir("first-hour", "refused");
    let s = write(&dir, "study.toml", &study(1, 0.2));
    let out = dir.join("out");
    crate::support::run_cpu(&s, &out, &["--progress", "none"]);
    let before = snapshot(&out);
    assert!(!before.iter().any(|(n, _)| n == ".mrasweep.lock"), "a finished run leaves no lock");
    let other = write(&dir, "other.toml", &study(1, 0.2).replace("seed = 7", "seed = 8"));
    let st = bin().args(["run", other.to_str().unwrap(), "--backend", "cpu", "--out"]).arg(&out).output().unwrap();
    assert_eq!(st.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&st.stderr).contains("different study"));
    assert!(snapshot(&out) == before, "the refused run changed the folder");
    // an interrupted folder keeps its lock file as it was too
    std::fs::write(out.join(".mrasweep.lock"), "pid 1 on elsewhere, since then").unwrap();
    let before = snapshot(&out);
    let st = bin().args(["run", other.to_str().unwrap(), "--backend", "cpu", "--out"]).arg(&out).output().unwrap();
    assert_eq!(st.status.code(), Some(2));
    assert!(snapshot(&out) == before, "the refused run rewrote the lock");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Labels are presentation: a finished study given variant labels, a title, axis labels and a
/// panel order redraws under them when rerun into the same folder (not refused as another study,
/// nothing simulated again), and a panel order naming no variant is refused with the nearest name.
#[test]
fn a_study_relabelled_after_its_run_redraws_with_its_labels_in_its_order() {
    let dir = fresh_dir("first-hour", "labels");
    let out = dir.join("out");
    let plain = study(1, 0.2);
    let f = write(&dir, "s.toml", &plain);
    crate::support::run_cpu(&f, &out, &["--progress", "none"]);
    let results = std::fs::read(out.join("results.csv")).unwrap();
    let labelled = plain
        .replace("name = \"pure\"\n", "name = \"pure\"\nlabel = \"pure integrator\"\n")
        .replace("name = \"lpf\"\n", "name = \"lpf\"\nlabel = \"low-pass filter\"\n")
        .replace(
            "[plot]\n",
            "[plot]\ntitle = \"Figure 3\"\ny_label = \"sensor offset (V)\"\npanel_order = [\"lpf\", \"pure\"]\n",
        );
    write(&dir, "s.toml", &labelled);
    let st = bin()
        .args(["--figure-format", "both", "run"])
        .arg(&f)
        .args(["--backend", "cpu", "--progress", "none", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    assert_eq!(std::fs::read(out.join("results.csv")).unwrap(), results, "nothing simulated again");
    for fig in ["outcome.svg", "map_ss_speed_err_max_pct.svg"] {
        let svg = std::fs::read_to_string(out.join("figures").join(fig)).unwrap();
        let (lpf, pure) = (svg.find("low-pass filter"), svg.find("pure integrator"));
        assert!(lpf.is_some() && pure.is_some() && lpf < pure, "{fig}: labels in the order asked");
        assert!(svg.contains("Figure 3") && svg.contains("sensor offset (V)"), "{fig}: title and y label");
    }
    write(&dir, "bad.toml", &labelled.replace("[\"lpf\", \"pure\"]", "[\"lfp\"]"));
    let (code, msg) = stderr_of(&["run", dir.join("bad.toml").to_str().unwrap(), "--dry-run"]);
    assert_eq!(code, Some(2), "{msg}");
    assert!(msg.contains("plot.panel_order[0]") && msg.contains("did you mean `lpf`?"), "{msg}");
    std::fs::remove_dir_all(&dir).unwrap();
}
