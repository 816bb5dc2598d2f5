//! The results data set (issue 14): CSV and Parquet carry the same typed values, the schema lists
//! exactly the columns written, progress and JSON outputs parse, one study cell reruns alone to the
//! same metrics, and `--backend auto` picks the engine this machine runs fastest.

use crate::support::{bin, fresh_dir};
use mrasweep::study::results::{ColType, Table, column};
use parquet::file::reader::{FileReader, SerializedFileReader};
use parquet::record::Field;
use std::path::{Path, PathBuf};
use std::process::Command;

fn scratch(name: &str) -> PathBuf {
    fresh_dir("results", name)
}

/// Every column type: integers (id, an integer axis, steps_run), floats (a relative draw among them),
/// booleans (a boolean axis, diverged), strings (variant, a path axis whose values need quoting; the
/// path is not read outside replay mode).
const TYPED: &str = concat!(
    r#"
name = "typed"
seed = 5
"#,
    crate::short_base!("paper-working", 0.15, 0.05),
    r#"[[variant]]
name = "neuron"
[[variant]]
name = "lpf"
set = { "observer.integrator" = "lpf" }
[[axis]]
param = "observer.normalise"
values = [true, false]
[[axis]]
param = "sim.plant_substeps"
values = [1, 2]
[[axis]]
param = "controller.replay_csv"
values = ["a,b.csv", "say \"c\".csv"]
[monte_carlo]
n = 2
[[monte_carlo.param]]
param = "machine.r_s_ohm"
dist = "uniform"
min = 0.9
max = 1.1
relative = true
[plot]
metrics = ["est_err_rms_rad_s"]
"#
);

fn run_typed(dir: &Path, extra: &[&str]) -> (PathBuf, std::process::Output) {
    let study = dir.join("study.toml");
    std::fs::write(&study, TYPED).unwrap();
    let out = dir.join("out");
    let st = crate::support::run_cpu(&study, &out, extra);
    (out, st)
}

#[test]
fn csv_parquet_and_schema_carry_the_same_typed_columns() {
    let dir = scratch("typed");
    let (out, st) = run_typed(&dir, &["--progress", "jsonl", "--json", "--batch-size", "10"]);
    let table = Table::parse(&std::fs::read_to_string(out.join("results.csv")).unwrap()).unwrap();
    let rows = table.to_rows();
    assert_eq!(rows.len(), 32);
    // the quoted paths read back whole
    let c = table.col("controller.replay_csv").unwrap();
    let mut paths: Vec<&str> = rows.iter().map(|r| r[c].as_str()).collect();
    paths.sort();
    paths.dedup();
    assert_eq!(paths, vec!["a,b.csv", "say \"c\".csv"]);
    // booleans are 0/1
    for name in ["observer.normalise", "diverged"] {
        let c = table.col(name).unwrap();
        assert!(rows.iter().all(|r| r[c] == "0" || r[c] == "1"), "{name}");
    }
    assert!(table.col("machine.r_s_ohm_factor").is_some());
    // the schema lists exactly the columns written, in order, with their types
    let schema: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("results.schema.json")).unwrap()).unwrap();
    let order: Vec<String> =
        schema["x-column-order"].as_array().unwrap().iter().map(|v| v.as_str().unwrap().to_string()).collect();
    assert_eq!(order, table.header);
    assert_eq!(schema["properties"].as_object().unwrap().len(), table.header.len());
    assert_eq!(schema["properties"]["steps_run"]["type"], "integer");
    assert_eq!(schema["properties"]["est_err_rms_rad_s"]["x-unit"], "rad/s");
    // Parquet: every value equals the CSV's, typed
    let reader = SerializedFileReader::new(std::fs::File::open(out.join("results.parquet")).unwrap()).unwrap();
    let kv = reader.metadata().file_metadata().key_value_metadata().unwrap();
    let units = kv.iter().find(|k| k.key == "mrasweep.units").and_then(|k| k.value.clone()).unwrap();
    assert!(units.contains("\"flux_err_rms_wb\":\"Wb\""), "{units}");
    let mut n = 0;
    for (i, row) in reader.get_row_iter(None).unwrap().enumerate() {
        let row = row.unwrap();
        for (k, (name, field)) in row.get_column_iter().enumerate() {
            assert_eq!(name, &table.header[k]);
            let cell = &rows[i][k];
            let ty = column(name).ty;
            let same = match (ty, field) {
                (_, Field::Null) => cell.is_empty(),
                (ColType::Int, Field::Long(x)) => cell.parse::<i64>().unwrap() == *x,
                (ColType::Float, Field::Double(x)) => cell.parse::<f64>().unwrap() == *x,
                (ColType::Bool, Field::Bool(b)) => cell == if *b { "1" } else { "0" },
                (ColType::Text, Field::Str(s)) => cell == s,
                _ => false,
            };
            assert!(same, "row {i}, {name}: CSV `{cell}`, Parquet {field:?} ({ty:?})");
            n += 1;
        }
    }
    assert_eq!(n, 32 * table.header.len());
    // and from Python where pyarrow is installed (not a CI dependency)
    let py = "import json, sys, pyarrow.parquet as pq\n\
              f = pq.ParquetFile(sys.argv[1])\n\
              t = f.read()\n\
              u = json.loads(f.metadata.metadata[b'mrasweep.units'])\n\
              print(t.num_rows, str(t.schema.field('steps_run').type), str(t.schema.field('diverged').type), u['est_err_rms_rad_s'])";
    match Command::new("python3").arg("-c").arg(py).arg(out.join("results.parquet")).output() {
        Ok(o) if o.status.success() => {
            assert_eq!(String::from_utf8_lossy(&o.stdout).trim(), "32 int64 bool rad/s");
        }
        _ => println!("SKIP reading results.parquet from Python: no python3 with pyarrow"),
    }
    // progress: one JSON line per batch, counting up to the total
    let err = String::from_utf8_lossy(&st.stderr);
    let lines: Vec<serde_json::Value> =
        err.lines().filter(|l| l.starts_with('{')).map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(lines.len(), 4, "batches of 10 of 32: {err}");
    let done: Vec<u64> = lines.iter().map(|l| l["done"].as_u64().unwrap()).collect();
    assert_eq!(done, vec![10, 20, 30, 32]);
    assert!(lines.iter().all(|l| l["total"] == 32 && l["steps_per_s"].as_f64().unwrap() > 0.0));
    assert_eq!(lines[3]["steps_done"], lines[3]["steps_total"]);
    // the final summary as JSON
    let summary: serde_json::Value = serde_json::from_slice(&st.stdout).unwrap();
    assert_eq!(summary["instances"], 32);
    // provenance
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(m["schema_version"], mrasweep::study::results::SCHEMA_VERSION);
    let p = &m["provenance"];
    assert!(p["command"].as_array().unwrap().iter().any(|a| a == "--progress"));
    assert!(p["started_utc"].as_str().unwrap().ends_with('Z') && p["finished_utc"].as_str().unwrap().ends_with('Z'));
    // a merge writes the same data set
    let merged = dir.join("merged");
    let st = bin().arg("merge").arg(&out).arg("--json").arg("--out").arg(&merged).output().unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let v: serde_json::Value = serde_json::from_slice(&st.stdout).unwrap();
    assert_eq!(v["instances"], 32);
    assert_eq!(
        std::fs::read(merged.join("results.parquet")).unwrap(),
        std::fs::read(out.join("results.parquet")).unwrap()
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn one_study_cell_reruns_alone_to_the_same_metrics() {
    let dir = scratch("rerun");
    let (out, _) = run_typed(&dir, &[]);
    let table = Table::parse(&std::fs::read_to_string(out.join("results.csv")).unwrap()).unwrap();
    let rows = table.to_rows();
    for id in [5u64, 22] {
        for how in ["--study", "--results"] {
            let sim_out = dir.join(format!("sim{id}{how}"));
            let src = if how == "--study" { dir.join("study.toml") } else { out.clone() };
            let st = bin()
                .args(["sim", how])
                .arg(&src)
                .args(["--id", &id.to_string(), "--trace-every", "100", "--out"])
                .arg(&sim_out)
                .output()
                .unwrap();
            assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
            let m: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(sim_out.join("metrics.json")).unwrap()).unwrap();
            assert!(sim_out.join("trace.csv").exists() && sim_out.join("speed.png").exists());
            let row = &rows[id as usize];
            for k in ["ss_speed_err_max_pct", "est_err_rms_rad_s", "est_err_max_rad_s", "flux_err_rms_wb", "steps_run"]
            {
                let cell = &row[table.col(k).unwrap()];
                let v = &m["outcome"][k];
                let same = if cell.is_empty() { v.is_null() } else { v.as_f64() == Some(cell.parse().unwrap()) };
                assert!(same, "instance {id} via {how}, {k}: row {cell}, sim {v}");
            }
        }
    }
    let st = bin().args(["sim", "--study"]).arg(dir.join("study.toml")).args(["--id", "32"]).output().unwrap();
    assert_eq!(st.status.code(), Some(2), "an id beyond the study is bad input");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn json_outputs_parse_and_auto_follows_its_rule() {
    let dir = scratch("json");
    let study = dir.join("study.toml");
    std::fs::write(&study, TYPED).unwrap();
    for args in [
        vec!["run".to_string(), study.display().to_string(), "--dry-run".into(), "--json".into()],
        vec!["presets".into(), "--json".into()],
        vec!["params".into(), "--json".into()],
        vec!["devices".into(), "--json".into()],
        vec![
            "bench".into(),
            "--sizes".into(),
            "4".into(),
            "--t-end".into(),
            "0.01".into(),
            "--backends".into(),
            "cpu".into(),
            "--json".into(),
        ],
    ] {
        let st = bin().args(&args).output().unwrap();
        let v: Result<serde_json::Value, _> = serde_json::from_slice(&st.stdout);
        assert!(v.is_ok(), "{args:?}: {}", String::from_utf8_lossy(&st.stdout));
    }
    // completion scripts and the manual page
    let st = bin().args(["completions", "bash"]).output().unwrap();
    assert!(st.status.success() && String::from_utf8_lossy(&st.stdout).contains("mrasweep"));
    let st = bin().arg("man").output().unwrap();
    assert!(st.status.success() && String::from_utf8_lossy(&st.stdout).starts_with(".ie"), "roff");
    // auto by its rule: a real GPU if there is one, else the native f64 engine (lavapipe is a CPU
    // adapter); never by a timing, so two runs give the same rows byte for byte
    let real_gpu = mrasweep::engine::gpu::GpuEngine::new()
        .map(|g| mrasweep::engine::is_real_gpu(g.adapter_info().device_type))
        .unwrap_or(false);
    let auto = |out: &str| {
        let st = bin()
            .arg("run")
            .arg(&study)
            .args(["--backend", "auto", "--json", "--progress", "none", "--out"])
            .arg(dir.join(out))
            .output()
            .unwrap();
        assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
        st
    };
    let (one, two) = (auto("auto"), auto("auto-again"));
    for st in [&one, &two] {
        let v: serde_json::Value = serde_json::from_slice(&st.stdout).unwrap();
        let engine = v["engine"].as_str().unwrap();
        let err = String::from_utf8_lossy(&st.stderr);
        if real_gpu {
            assert!(engine.starts_with("gpu"), "auto chose {engine} beside a real GPU");
        } else {
            assert!(engine.starts_with("cpu (f64"), "auto chose {engine} without a real GPU");
            let notice: Vec<&str> = err.lines().filter(|l| l.starts_with("notice:")).collect();
            assert_eq!(notice.len(), 1, "one notice saying why: {err}");
            assert!(!notice[0].contains("probe"), "no timing decides: {}", notice[0]);
        }
    }
    let rows = |out: &str| std::fs::read(dir.join(out).join("results.csv")).unwrap();
    assert_eq!(rows("auto"), rows("auto-again"), "the same command, the same rows");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `--figure-format`: SVG is the same drawing as the PNG (well-formed SVG with the figure's texts), and
/// with SVG only, summary.md links the SVG files.
#[test]
fn figures_come_as_png_svg_or_both() {
    let dir = scratch("svg");
    let sim = dir.join("sim");
    let st =
        bin().args(["sim", "--figure-format", "both", "--trace-every", "100", "--out"]).arg(&sim).output().unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    for f in ["speed", "speed_error", "t_r", "flux", "flux_alphabeta"] {
        assert!(sim.join(format!("{f}.png")).exists(), "{f}.png");
        let svg = std::fs::read_to_string(sim.join(format!("{f}.svg"))).unwrap();
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"), "{f}.svg");
        assert!(svg.contains("<text") && svg.contains("<polyline"), "{f}.svg has texts and curves");
    }
    let study = dir.join("study.toml");
    std::fs::write(
        &study,
        TYPED.replace("[plot]\nmetrics", "[plot]\nx = \"sim.plant_substeps\"\ny = \"machine.j_kgm2\"\nmetrics"),
    )
    .unwrap();
    // (the heatmap needs two numeric axes: j as a third axis)
    let text = std::fs::read_to_string(&study)
        .unwrap()
        .replace("[monte_carlo]", "[[axis]]\nparam = \"machine.j_kgm2\"\nvalues = [0.01, 0.02]\n[monte_carlo]");
    std::fs::write(&study, text).unwrap();
    let out = dir.join("run");
    let st = bin()
        .arg("run")
        .arg(&study)
        .args(["--backend", "cpu", "--figure-format", "svg", "--progress", "none", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let figs: Vec<String> = std::fs::read_dir(out.join("figures"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into())
        .collect();
    assert!(!figs.is_empty() && figs.iter().all(|f| f.ends_with(".svg")), "{figs:?}");
    let summary = std::fs::read_to_string(out.join("summary.md")).unwrap();
    for f in &figs {
        assert!(summary.contains(&format!("(figures/{f})")), "{f} linked");
    }
    assert!(!summary.contains(".png"));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `mrasweep verify` judges exactly the results columns that state a tolerance (and the per-window
/// families), with their units: the column table is its metric list.
#[test]
fn verify_judges_the_columns_that_state_a_tolerance() {
    use mrasweep::study::results::{END_COLUMNS, METRIC_COLUMNS, WINDOW_METRICS};
    let tols = mrasweep::verify::tolerances();
    let with_tol: Vec<&str> = WINDOW_METRICS
        .iter()
        .map(|w| w.name)
        .chain(METRIC_COLUMNS.iter().chain(END_COLUMNS).filter(|c| c.tol.is_some()).map(|c| c.name))
        .collect();
    assert_eq!(tols.iter().map(|t| t.metric).collect::<Vec<_>>(), with_tol);
    for t in &tols {
        if let Some(w) = WINDOW_METRICS.iter().find(|w| w.name == t.metric) {
            assert_eq!(column(&format!("w1_{}", w.suffix)).unit, t.unit);
        } else {
            assert_eq!(column(t.metric).unit, t.unit, "{}", t.metric);
        }
    }
    // the ten metrics verify has judged since the GPU engine landed, and the speed error's offset and
    // ripple per window since the outcome classes
    for m in [
        "ss_speed_err_pct",
        "est_err_rms_rad_s",
        "flux_err_rms_wb",
        "t_r_hat_final_s",
        "diverged_at_s",
        "handover_at_s",
        "ss_speed_err_mean_pct",
        "ss_speed_ripple_pp_pct",
    ] {
        assert!(with_tol.contains(&m), "{m}");
    }
    assert_eq!(tols.len(), 12);
}

/// An axis named as an output column (`t_r_actual_s`, the plant's T_r) is one column, not two: a
/// Parquet file with a name twice does not load in polars or pandas.
#[test]
fn an_axis_named_as_an_output_column_is_written_once() {
    let dir = scratch("axis-output");
    let study = dir.join("study.toml");
    let text = concat!(
        "name = \"axis-output\"\n",
        crate::short_base!("paper-working", 0.1, 0.05),
        "[[axis]]\nparam = \"t_r_actual_s\"\nvalues = [0.0896, 0.12]\n"
    );
    std::fs::write(&study, text).unwrap();
    let out = dir.join("out");
    crate::support::run_cpu(&study, &out, &["--progress", "none"]);
    let table = Table::parse(&std::fs::read_to_string(out.join("results.csv")).unwrap()).unwrap();
    let mut names = table.header.clone();
    names.sort();
    let n = names.len();
    names.dedup();
    assert_eq!(names.len(), n, "a column named twice: {:?}", table.header);
    let t_r = table.numbers("t_r_actual_s").unwrap();
    assert!((t_r[0] - 0.0896).abs() < 1e-12 && (t_r[1] - 0.12).abs() < 1e-12, "{t_r:?}");
    let reader = SerializedFileReader::new(std::fs::File::open(out.join("results.parquet")).unwrap()).unwrap();
    assert_eq!(reader.metadata().file_metadata().schema_descr().num_columns(), n);
    std::fs::remove_dir_all(&dir).unwrap();
}
