//! `[refine]`: the refined edge against a brute-force grid of the same resolution on a real
//! observer, resume after an interruption in a round, shards merged, bad sections refused.

use crate::support::{bin, fresh_dir, run_cpu};
use std::path::{Path, PathBuf};

/// The plane: the plain LPF's steady-state error over the initial T_r mismatch and the voltage
/// sensor's offset (0.3 s runs); `{axes}` and `{refine}` filled in per test.
pub fn study(axes: &str, refine: &str) -> String {
    format!(
        "name = \"refine-test\"\nseed = 3\n{}[[variant]]\nname = \"lpf\"\nset = {{ \"observer.integrator\" = \"lpf\", \"trid.method\" = \"off\" }}\n{axes}{refine}[plot]\nmetrics = [\"ss_speed_err_max_pct\"]\nx = \"tr_ratio\"\ny = \"u_offset_v\"\n",
        crate::short_base!("paper", 0.3, 0.1)
    )
}

pub fn axes(n: u32) -> String {
    format!(
        "[[axis]]\nparam = \"tr_ratio\"\nlinspace = [0.7, 1.4, {n}]\n[[axis]]\nparam = \"u_offset_v\"\nlinspace = [0.0, 2.0, {n}]\n"
    )
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// The median of a results column (the level that puts an edge through the plane, whatever the
/// engine measures).
pub fn median(results: &Path, col: &str) -> f64 {
    let t = mrasweep::study::results::Table::read(results, &|n| n == col).unwrap();
    let mut v: Vec<f64> = t.numbers(col).unwrap().into_iter().filter(|x| x.is_finite()).collect();
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

#[test]
fn the_refined_edge_matches_a_brute_force_grid_with_a_fraction_of_its_instances() {
    let dir = fresh_dir("refine", "brute");
    // the brute-force grid: 65 × 65 = the lattice of a 9 × 9 grid refined three times
    let grid = write(&dir, "grid.toml", &study(&axes(65), ""));
    run_cpu(&grid, &dir.join("grid"), &[]);
    let level = median(&dir.join("grid/results.csv"), "speed_err_rms_rad_s");
    let refine = format!(
        "[refine]\nx = \"tr_ratio\"\ny = \"u_offset_v\"\nmetric = \"speed_err_rms_rad_s\"\nabove = {level}\nfinest_fraction = [0.015625, 0.015625]\n"
    );
    let refined = write(&dir, "refined.toml", &study(&axes(9), &refine));
    run_cpu(&refined, &dir.join("refined"), &[]);
    let st = bin().arg("edge-check").arg(dir.join("refined")).arg(dir.join("grid")).arg("--json").output().unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let c: serde_json::Value = serde_json::from_slice(&st.stdout).unwrap();
    let n = |k: &str| c[k].as_u64().unwrap();
    println!("edge-check: {c}");
    assert_eq!(n("level"), 3);
    assert_eq!(n("grid_instances"), 65 * 65);
    assert!(n("grid_edges") > 50, "an edge through the plane: {c}");
    // every edge of the fine grid within the refined edge's bracket, and the other way round
    assert!(n("grid_edges_matched") * 100 >= 97 * n("grid_edges"), "{c}");
    assert!(n("refined_edges_matched") * 100 >= 97 * n("refined_edges"), "{c}");
    // where both ran the same position, they agree (the criterion sits on a smooth metric)
    assert!(n("node_disagreements") * 50 <= n("common_nodes"), "{c}");
    // with a fraction of the instances
    assert!(n("refined_instances") * 10 <= n("grid_instances"), "{c}");
    // the outputs: every instance with its level, boundary.csv, the summary line, the figures
    let results = mrasweep::study::results::Table::read(&dir.join("refined/results.csv"), &|_| true).unwrap();
    let levels = results.numbers("refine_level").unwrap();
    assert_eq!(levels.iter().filter(|l| **l == 0.0).count(), 81, "the grid's 81 nodes at level 0");
    assert!(levels.contains(&3.0));
    let boundary = read(&dir.join("refined/boundary.csv"));
    assert!(boundary.starts_with("variant,tr_ratio,u_offset_v,bracket_axis,bracket_lo,bracket_hi,fails_at,level"));
    assert_eq!(boundary.lines().count() as u64 - 1, n("refined_edges"));
    let summary = read(&dir.join("refined/summary.md"));
    assert!(
        summary.contains("## Refined edge") && summary.contains("a uniform grid of equal resolution would take 4225"),
        "{summary}"
    );
    assert!(dir.join("refined/figures/boundaries.png").exists() && dir.join("refined/figures/outcome.png").exists());
    // a refined instance reruns alone with its trace
    let id = results.numbers("id").unwrap().into_iter().zip(&levels).find(|(_, l)| **l == 3.0).unwrap().0 as u64;
    let st = bin()
        .args(["sim", "--results"])
        .arg(dir.join("refined"))
        .args(["--id", &id.to_string(), "--backend", "cpu", "--out"])
        .arg(dir.join("one"))
        .output()
        .unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A refinement interrupted in its grid or in a later round resumes to the uninterrupted results;
/// two shards merged give one run's results and edge.
#[test]
fn an_interrupted_or_sharded_refinement_gives_the_results_of_one_run() {
    let dir = fresh_dir("refine", "resume");
    let refine = "[refine]\nx = \"tr_ratio\"\ny = \"u_offset_v\"\nmetric = \"speed_err_rms_rad_s\"\nabove = LEVEL\nfinest_fraction = [0.03125, 0.03125]\n";
    // a level inside the plane, from a coarse look
    let probe = write(&dir, "probe.toml", &study(&axes(5), ""));
    run_cpu(&probe, &dir.join("probe"), &[]);
    let level = median(&dir.join("probe/results.csv"), "speed_err_rms_rad_s");
    let text = study(&axes(5), &refine.replace("LEVEL", &level.to_string()));
    let s = write(&dir, "refined.toml", &text);
    run_cpu(&s, &dir.join("whole"), &["--batch-size", "8"]);
    let whole = read(&dir.join("whole/results.csv"));
    // the refinement's criterion judged chunk by chunk: batches of 8 fed to the engine in chunks
    // of 3 refine the same cells
    let chunked = dir.join("chunked");
    crate::support::run_cpu_env(&s, &chunked, &["--batch-size", "8"], &[("MRASWEEP_CHUNK", "3")]);
    assert_eq!(read(&chunked.join("results.csv")), whole, "chunks of 3");
    let m: serde_json::Value = serde_json::from_str(&read(&dir.join("whole/manifest.json"))).unwrap();
    let rounds: Vec<u64> = m["refine"]["rounds"].as_array().unwrap().iter().map(|r| r.as_u64().unwrap()).collect();
    assert_eq!(rounds.len(), 4, "the grid and three rounds: {rounds:?}");
    assert!(rounds.iter().all(|r| *r > 0));
    // interrupted in the grid (batch 2 of 4) and in the last round
    let first_batches: u64 = rounds[..3].iter().map(|r| r.div_ceil(8)).sum();
    for abort in [2, first_batches + 1] {
        let out = dir.join(format!("interrupted-{abort}"));
        let st = bin()
            .arg("run")
            .arg(&s)
            .args(["--backend", "cpu", "--batch-size", "8", "--out"])
            .arg(&out)
            .env("MRASWEEP_ABORT_AFTER_BATCHES", abort.to_string())
            .output()
            .unwrap();
        assert_eq!(st.status.code(), Some(1), "the hook stops the run after {abort} batches");
        assert!(!out.join("results.csv").exists());
        run_cpu(&s, &out, &["--batch-size", "8"]);
        assert_eq!(read(&out.join("results.csv")), whole, "resumed after {abort} batches");
        assert_eq!(read(&out.join("boundary.csv")), read(&dir.join("whole/boundary.csv")));
    }
    // killed with SIGKILL in a refinement round (batches of one instance: the grid is 25 of them)
    let out = dir.join("killed");
    let m = crate::support::run_killed_when(&s, &out, "1", |m| {
        m["batches_done"].as_u64() >= Some(rounds[0] + 5) || m["complete"] == true
    });
    println!("killed after {} batches, complete: {}", m["batches_done"], m["complete"]);
    run_cpu(&s, &out, &["--batch-size", "1"]);
    let one = dir.join("whole-1");
    run_cpu(&s, &one, &["--batch-size", "1"]);
    assert_eq!(read(&out.join("results.csv")), read(&one.join("results.csv")));
    assert_eq!(read(&one.join("results.csv")), whole, "the batch size changes no row");
    // two shards of the coarse cells, merged
    let shards: Vec<PathBuf> = (0..2).map(|i| dir.join(format!("s{i}"))).collect();
    for (i, out) in shards.iter().enumerate() {
        run_cpu(&s, out, &["--shard", &format!("{i}/2")]);
    }
    let merged = dir.join("merged");
    let st = bin().arg("merge").args(&shards).arg("--out").arg(&merged).output().unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    assert_eq!(read(&merged.join("results.csv")), whole);
    assert_eq!(read(&merged.join("boundary.csv")), read(&dir.join("whole/boundary.csv")));
    // one shard alone is not the study
    let st = bin().arg("merge").arg(&shards[0]).arg("--out").arg(dir.join("half")).output().unwrap();
    assert_eq!(st.status.code(), Some(2));
    // with the halo a cell's refinement depends on its neighbours': shards take whole planes (here
    // two variants), and merged they are the one run
    let two = text
        .replacen(
            "[[axis]]",
            "[[variant]]\nname = \"lpf-r\"\nset = { \"observer.integrator\" = \"lpf\", \"trid.method\" = \"off\", \"nominal.r_s_ohm\" = 4.8 }\n[[axis]]",
            1,
        )
        .replace("finest_fraction", "halo = true\nfinest_fraction");
    let h = write(&dir, "halo.toml", &two);
    run_cpu(&h, &dir.join("halo-whole"), &[]);
    let hm: serde_json::Value = serde_json::from_str(&read(&dir.join("halo-whole/manifest.json"))).unwrap();
    assert!(hm["refine"]["rounds"].as_array().unwrap().len() > 1, "{hm}");
    let hs: Vec<PathBuf> = (0..2).map(|i| dir.join(format!("h{i}"))).collect();
    for (i, out) in hs.iter().enumerate() {
        run_cpu(&h, out, &["--shard", &format!("{i}/2")]);
    }
    let st = bin().arg("merge").args(&hs).arg("--out").arg(dir.join("halo-merged")).output().unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    assert_eq!(read(&dir.join("halo-merged/results.csv")), read(&dir.join("halo-whole/results.csv")));
    assert_eq!(read(&dir.join("halo-merged/boundary.csv")), read(&dir.join("halo-whole/boundary.csv")));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_refine_sections_exit_2_name_the_field_and_create_nothing() {
    let ok = "[refine]\nx = \"tr_ratio\"\ny = \"u_offset_v\"\nfails = [\"runaway\"]\n";
    let cases: Vec<(String, &str)> = vec![
        (ok.replace("x = \"tr_ratio\"", "x = \"machine.r_s_ohm\""), "refine.x"),
        (ok.replace("y = \"u_offset_v\"", "y = \"tr_ratio\""), "refine.y"),
        (ok.replace("[\"runaway\"]", "[\"exploded\"]"), "refine.fails[0]"),
        (ok.replace("[\"runaway\"]", "[]"), "refine.fails"),
        (ok.replace("fails = [\"runaway\"]", ""), "criterion"),
        (ok.replace("fails = [\"runaway\"]", "metric = \"ss_speed_err_max_pct\""), "above"),
        (ok.replace("fails = [\"runaway\"]", "metric = \"variant\"\nabove = 1.0"), "refine.metric"),
        (ok.to_string() + "finest_fraction = [0.0, 0.1]\n", "refine.finest_fraction[0]"),
        (ok.to_string() + "finest_fraction = [0.5, 0.5]\n", "nothing to refine"),
        (ok.to_string() + "finest_step = [1e-9, 0.1]\n", "halvings"),
        (ok.to_string() + "budget = 3\n", "refine.budget"),
        (ok.to_string() + "bogus = 1\n", "bogus"),
        (ok.to_string() + "above = 1.0\n", "refine.above"),
        (
            ok.to_string()
                + "[monte_carlo]\nn = 2\n[[monte_carlo.param]]\nparam = \"machine.r_s_ohm\"\ndist = \"uniform\"\nmin = 3.0\nmax = 4.0\n",
            "refine",
        ),
    ];
    for (n, (refine, needle)) in cases.iter().enumerate() {
        let dir = fresh_dir("refine", &format!("bad{n}"));
        let s = write(&dir, "s.toml", &study(&axes(3), refine));
        let out = dir.join("out");
        let st = bin().arg("run").arg(&s).args(["--backend", "cpu", "--out"]).arg(&out).output().unwrap();
        let err = String::from_utf8_lossy(&st.stderr);
        assert_eq!(st.status.code(), Some(2), "case {n} ({needle}): {err}");
        assert!(err.contains(needle), "case {n}: `{needle}` not in: {err}");
        assert!(!out.exists(), "case {n}: output folder created");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
