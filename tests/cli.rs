//! The command line end to end: outputs written, figures non-blank, bad input → exit 2, nothing written.

use std::path::PathBuf;
use std::process::Command;

fn bin() -> Command {
    crate::support::bin()
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("mrasweep-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

#[test]
fn sim_writes_trace_metrics_and_figures() {
    let out = scratch("sim");
    let st = bin()
        .args(["sim", "--out"])
        .arg(&out)
        .args([
            "--set",
            "observer.integrator=pure",
            "--set",
            "sensors.u_offset_alpha_v=0",
            "--set",
            "sensors.u_offset_beta_v=0",
            "--trace-every",
            "20",
        ])
        .output()
        .unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let trace = std::fs::read_to_string(out.join("trace.csv")).unwrap();
    // paper-working premagnetises and ramps first: the scenario's 3 s follow its t0 (4·T̂_r0 = 0.358 s
    // of premagnetisation and 80/252 s of ramp, rounded up to 0.7 s)
    assert_eq!(trace.lines().count(), 1 + 37_000 / 20, "header + one row per 20 samples over 3.7 s (unless diverged)");
    assert!(trace.lines().next().unwrap().starts_with("t_s,w_ref_rad_s,w_m_rad_s,w_m_hat_rad_s"));
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    assert!(m["outcome"]["windows"].as_array().unwrap().len() == 3);
    assert_eq!(m["config"]["observer"]["integrator"], "pure");
    for f in ["speed.png", "speed_error.png", "t_r.png", "flux.png", "flux_alphabeta.png"] {
        let bytes = std::fs::read(out.join(f)).unwrap();
        assert_eq!(&bytes[1..4], b"PNG", "{f}");
        let w = u32::from_be_bytes(bytes[16..20].try_into().unwrap());
        let h = u32::from_be_bytes(bytes[20..24].try_into().unwrap());
        assert_eq!((w, h), (mrasweep::report::style::WIDTH, mrasweep::report::style::HEIGHT), "{f}");
    }
    assert!(std::fs::read_dir(&out).unwrap().all(|e| !e.unwrap().file_name().to_string_lossy().ends_with(".tmp")));
    std::fs::remove_dir_all(&out).unwrap();
}

#[test]
fn table2_preset_writes_its_table() {
    let out = scratch("table2");
    let st = bin().args(["sim", "--preset", "table2", "--trace-every", "100", "--out"]).arg(&out).output().unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let csv = std::fs::read_to_string(out.join("table2.csv")).unwrap();
    assert_eq!(csv.lines().count(), 5, "{csv}");
    for t in ["0.089", "0.094", "0.127", "0.156"] {
        assert!(csv.lines().any(|l| l.starts_with(t)), "row {t} in {csv}");
        assert!(out.join(format!("tr{t}_paper")).join("metrics.json").exists());
    }
    std::fs::remove_dir_all(&out).unwrap();
}

#[test]
fn bad_input_exits_2_and_writes_nothing() {
    let cases: &[&[&str]] = &[
        &["--set", "machine.r_s_ohm=-4.37"],
        &["--set", "machine.j_kgm2=0"],
        &["--set", "machine.l_m_h=0.5"],
        &["--set", "sim.t_s_s=0.005"],
        &["--set", "bogus.key=1"],
        &["--set", "metrics.ss_window_s=2"],
        &["--preset", "nope"],
        &["--config", "/nonexistent/study.toml"],
        &["--set", "controller.mode=replay", "--set", "controller.replay_csv=/nonexistent.csv"],
    ];
    for args in cases {
        let out = scratch("bad");
        let st = bin().arg("sim").args(*args).arg("--out").arg(&out).output().unwrap();
        assert_eq!(st.status.code(), Some(2), "{args:?}: {}", String::from_utf8_lossy(&st.stderr));
        let msg = String::from_utf8_lossy(&st.stderr);
        assert!(msg.starts_with("error: ") && msg.lines().count() == 1, "{args:?}: one-line message, got {msg}");
        assert!(!out.exists(), "{args:?}: wrote {}", out.display());
    }
}

#[test]
fn replay_mode_drives_the_plant_from_a_csv() {
    let out = scratch("replay");
    std::fs::create_dir_all(&out).unwrap();
    let csv = out.join("u.csv");
    // 10 V DC on α from 0.01 s: the plant fluxes along α and the current settles at 10/R_s
    std::fs::write(&csv, "t_s,u_alpha_v,u_beta_v\n0,0,0\n0.01,10,0\n").unwrap();
    let res = out.join("res");
    let st = bin()
        .args(["sim", "--preset", "default", "--set", "controller.mode=replay", "--set"])
        .arg(format!("controller.replay_csv={}", csv.display()))
        .args([
            "--set",
            "scenario.speed_changes=[]",
            "--set",
            "scenario.load_changes=[]",
            "--set",
            "scenario.speed_initial_rad_s=0",
            "--set",
            "sim.t_end_s=1.5",
            // 10 V DC fluxes the machine to L_m·10/R_s = 0.68 Wb, above the saturation trip at 1.5·ψ_r*:
            // the test is of the replay, so the machine's protection is off
            "--set",
            "protection.psi_max_wb=0",
            "--trace-every",
            "100",
            "--out",
        ])
        .arg(&res)
        .output()
        .unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let trace = std::fs::read_to_string(res.join("trace.csv")).unwrap();
    let last: Vec<f64> = trace.lines().last().unwrap().split(',').map(|x| x.parse().unwrap()).collect();
    let (i_a, u_a) = (last[21], last[25]);
    assert_eq!(trace.lines().count(), 1 + 15_000 / 100, "ran to the end");
    assert!((u_a - 10.0).abs() < 1e-9, "replayed u_α = {u_a}");
    assert!((i_a - 10.0 / 4.37).abs() < 1e-3, "DC steady state i_α = {i_a}, expected U/R_s = {}", 10.0 / 4.37);
    std::fs::remove_dir_all(&out).unwrap();
}

#[test]
fn params_lists_every_path() {
    let st = bin().arg("params").output().unwrap();
    assert!(st.status.success());
    let text = String::from_utf8_lossy(&st.stdout);
    for s in mrasweep::params::spec::SPECS {
        assert!(text.contains(s.path), "{} missing", s.path);
    }
}

#[test]
fn gpu_backend_without_adapter_exits_3_and_auto_falls_back() {
    // WGPU_BACKEND names a backend this platform lacks, so no adapter exists
    let out = scratch("noadapter");
    let st = bin().env("WGPU_BACKEND", "dx12").args(["sim", "--backend", "gpu", "--out"]).arg(&out).output().unwrap();
    assert_eq!(st.status.code(), Some(3), "{}", String::from_utf8_lossy(&st.stderr));
    assert!(String::from_utf8_lossy(&st.stderr).contains("no GPU adapter"));
    assert!(!out.exists());
    let st = bin()
        .env("WGPU_BACKEND", "dx12")
        .args(["sim", "--backend", "auto", "--trace-every", "1000", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let err = String::from_utf8_lossy(&st.stderr);
    assert_eq!(err.lines().filter(|l| l.starts_with("notice:")).count(), 1, "one-line notice: {err}");
    assert!(out.join("metrics.json").exists());
    std::fs::remove_dir_all(&out).unwrap();
}

#[test]
fn bench_rejects_bad_sizes() {
    let st = bin().args(["bench", "--sizes", "0"]).output().unwrap();
    assert_eq!(st.status.code(), Some(2));
    let st = bin().args(["bench", "--t-end", "-1"]).output().unwrap();
    assert_eq!(st.status.code(), Some(2));
}

/// Every `docs/method.md §N` the code, the shaders, the studies, the README and docs/guide.md and
/// docs/findings.md cite is a section of
/// docs/method.md, and the README links the document.
#[test]
fn every_cited_method_section_exists() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let doc = std::fs::read_to_string(root.join("docs/method.md")).unwrap();
    let headings: Vec<String> = doc
        .lines()
        .filter(|l| l.starts_with("## ") || l.starts_with("### "))
        .filter_map(|l| l.split_whitespace().nth(1).map(|n| n.trim_end_matches('.').to_string()))
        .collect();
    let mut files = vec![root.join("README.md"), root.join("docs/guide.md"), root.join("docs/findings.md")];
    for dir in ["src", "shaders", "studies", "tests"] {
        let mut stack = vec![root.join(dir)];
        while let Some(d) = stack.pop() {
            for e in std::fs::read_dir(&d).unwrap() {
                let p = e.unwrap().path();
                if p.is_dir() { stack.push(p) } else { files.push(p) }
            }
        }
    }
    let mut cited = 0;
    for f in files {
        let Ok(text) = std::fs::read_to_string(&f) else { continue };
        for (n, part) in text.split("method.md §").enumerate().skip(1) {
            let section: String = part.chars().take_while(|c| c.is_ascii_digit() || *c == '.').collect();
            let section = section.trim_end_matches('.');
            if section.is_empty() {
                continue; // not a citation (this test's own text)
            }
            assert!(
                headings.iter().any(|h| h == section),
                "{}: cites §{section} (citation {n}), not a heading",
                f.display()
            );
            cited += 1;
        }
    }
    assert!(cited >= 20, "{cited} citations");
    assert!(
        std::fs::read_to_string(root.join("README.md")).unwrap().contains("(docs/method.md)"),
        "README links docs/method.md"
    );
}
