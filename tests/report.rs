//! `mrasweep report --quick`: every listed file, each figure non-blank and of the stated size, Table 2
//! with its rows, a claims table.

use mrasweep::paper::REPORT_FIGURES;
use mrasweep::report::style::{HEIGHT, WIDTH};
use std::path::Path;

/// The share of coloured pixels (channels more than 60 apart: the curves and their legend swatches,
/// not the black and grey frame, text and grid) of RGB(A) pixels with `ch` channels.
fn coloured(px: &[u8], ch: usize) -> f64 {
    let n = px.chunks(ch).filter(|p| {
        let rgb = &p[..3];
        rgb.iter().max().unwrap() - rgb.iter().min().unwrap() > 60
    });
    n.count() as f64 / (px.len() / ch) as f64
}

/// (width, height, fraction of non-white pixels) of a PNG.
fn png_ink(path: &Path) -> (u32, u32, f64) {
    let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let mut r = dec.read_info().unwrap();
    let mut buf = vec![0; r.output_buffer_size()];
    let info = r.next_frame(&mut buf).unwrap();
    let ch = info.color_type.samples();
    let px = &buf[..info.buffer_size()];
    let ink = px.chunks(ch).filter(|p| p.iter().take(3).any(|&c| c < 250)).count();
    (info.width, info.height, ink as f64 / (info.width * info.height) as f64)
}

/// The coloured share of a time chart's frame alone — title, axes, grid, labels and a three-entry
/// legend (its swatches the only colour), each curve a single point: what a figure whose curves were
/// lost still shows in colour.
fn frame_colour() -> f64 {
    use mrasweep::report::lines::{Series, line_chart};
    let (x, y) = ([0.0, 3.0], [0.0, 100.0]);
    let one = |name, k: usize| Series { name, x: &x[k..k + 1], y: &y[k..k + 1], dashed: false };
    let img = line_chart(
        "Fig. 8 — working point (sensored start, compensation, pole rule; 0.5 V, T_r law)",
        "scenario time (s; the start sequence before 0)",
        "speed (rad/s, mech.)",
        &[Series { dashed: true, ..one("reference ω*", 0) }, one("true ω_m", 1), one("estimated ω_m,est", 0)],
    )
    .unwrap();
    coloured(&img.rgb, 3)
}

/// The coloured share of a PNG.
fn png_colour(path: &Path) -> f64 {
    let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let mut r = dec.read_info().unwrap();
    let mut buf = vec![0; r.output_buffer_size()];
    let info = r.next_frame(&mut buf).unwrap();
    coloured(&buf[..info.buffer_size()], info.color_type.samples())
}

#[test]
fn quick_report_writes_every_figure_table_and_claim() {
    let out = std::env::temp_dir().join(format!("mrasweep-report-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let st = std::process::Command::new(env!("CARGO_BIN_EXE_mrasweep"))
        .args(["report", "--quick", "--backend", "auto", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    // every figure's text inside its canvas and clear of the others (Image::write warns otherwise)
    let err = String::from_utf8_lossy(&st.stderr);
    let faults: Vec<&str> = err.lines().filter(|l| l.starts_with("warning: figure")).collect();
    assert!(faults.is_empty(), "{}", faults.join("\n"));
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    // not blank, not flooded, and its curves drawn: ten times the colour of a frame whose curves are
    // single points (measured 2026-12-24: the report's charts 0.54–21 % coloured, the frame alone
    // 0.03 %; the non-white share, 4.6–39 %, is mostly the frame's own ≈ 4.5 %)
    let frame = frame_colour();
    for f in REPORT_FIGURES {
        let p = out.join(f);
        assert!(p.exists(), "{f} missing");
        let (w, h, ink) = png_ink(&p);
        assert_eq!((w, h), (WIDTH, HEIGHT), "{f}");
        assert!(ink > 0.02 && ink < 0.95, "{f}: {:.1} % ink", ink * 100.0);
        let colour = png_colour(&p);
        assert!(colour > 10.0 * frame, "{f}: {:.3} % coloured, the frame alone {:.3} %", colour * 100.0, frame * 100.0);
        assert!(md.contains(&format!("]({f})")), "{f} not in report.md");
    }
    // the study folders: the outcome map and a map per metric (a panel per observer and T_r law),
    // the Monte Carlo ECDFs, the gain maps
    let mut names: Vec<String> = std::fs::read_dir(out.join("studies/paper-tr-dc/figures"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into())
        .collect();
    names.sort();
    assert_eq!(
        names,
        ["map_ss_est_err_max_pct.png", "map_ss_speed_err_max_pct.png", "map_t_r_err_pct.png", "outcome.png"],
        "the outcome map and one small multiple per metric"
    );
    for n in &names {
        let (w, h, ink) = png_ink(&out.join("studies/paper-tr-dc/figures").join(n));
        // the outcome map draws its 20 panels in 5 rows and 4 columns; a metric's map puts the panels
        // of observers that settled nowhere (no steady-state value: §6) in thin rows of their word
        let tall = if n == "outcome.png" { 2 * HEIGHT } else { HEIGHT };
        assert!(w > WIDTH && h > tall, "{n}: {w}×{h}, 20 panels in 4 columns");
        assert!(ink > 0.3, "{n}: mostly blank");
    }
    assert!(out.join("studies/monte-carlo/figures/ecdf.png").exists());
    // the report leads with its findings: the claims, then where each observer breaks, then the
    // figures; at most 15 inline, the rest linked from the appendix
    let (claims_at, breaks_at, fig6_at) = (
        md.find("## The paper's claims").unwrap(),
        md.find("## Where each observer breaks").unwrap(),
        md.find("## Fig. 6/7").unwrap(),
    );
    assert!(claims_at < breaks_at && breaks_at < fig6_at);
    assert!(md.matches("![").count() <= 15, "{} figures inline", md.matches("![").count());
    let appendix = md.split("## Appendix").nth(1).expect("an appendix");
    for n in &names {
        assert!(appendix.contains(&format!("(studies/paper-tr-dc/figures/{n})")), "{n} linked in the appendix");
    }
    let breaks = md[breaks_at..fig6_at].lines().filter(|l| l.starts_with("| ") && !l.starts_with("| observer")).count();
    assert_eq!(breaks, 20, "a row per observer and T_r law");
    let t2 = std::fs::read_to_string(out.join("table2.csv")).unwrap();
    assert_eq!(t2.lines().count(), 5, "{t2}");
    for t in ["0.089", "0.094", "0.127", "0.156"] {
        assert!(md.lines().any(|l| l.starts_with(&format!("| {t} |"))), "Table 2 row {t}");
    }
    let claims = md[claims_at..breaks_at].split_once('\n').unwrap().1;
    assert!(claims.lines().filter(|l| l.starts_with("| ") && !l.starts_with("| claim")).count() >= 4);
    // every table row keeps its column count (no stray pipes inside cells)
    for l in claims.lines().filter(|l| l.starts_with('|')) {
        assert_eq!(l.matches('|').count(), 4, "claims row with stray pipes: {l}");
    }
    // the four-quadrant statement per observer, and the correlation law's L_m bias table: a row per
    // L_m scale, the prediction beside four measured cases
    let quadrants = md.split("## Four quadrants").nth(1).expect("the four-quadrant section");
    for v in ["neuron-working", "lpf-comp", "pure-rs-10", "pure", "pure-rs+10"] {
        assert!(quadrants.lines().any(|l| l.starts_with(&format!("| {v} |"))), "four-quadrant row {v}");
    }
    let lm = md.split("## The correlation law's inductance bias").nth(1).expect("the L_m bias section");
    let rows: Vec<&str> = lm
        .lines()
        .take_while(|l| !l.starts_with("## "))
        .filter(|l| l.starts_with("| 0.") || l.starts_with("| 1"))
        .collect();
    assert_eq!(rows.len(), 7, "a row per L_m scale: {lm}");
    assert!(rows.iter().all(|l| l.matches('|').count() == 8), "{rows:?}");
    std::fs::remove_dir_all(&out).unwrap();
}

/// A study of each shape, none with `[plot] x/y`: the tool chooses its figures, says so in the
/// summary, and links each figure there under the question it answers. One numeric axis (and a
/// categorical one): a profile; two: maps; three: maps with a panel per value of the third;
/// Monte Carlo, or nothing numeric: ECDFs. (A sensitivity design's bar chart: tests/sensitivity.rs.)
#[test]
fn every_kind_of_study_draws_a_figure() {
    use crate::support::{fresh_dir, run_cpu};
    let base = r#"
[base]
preset = "paper-working"
set = { "controller.start" = "immediate", "sim.t_end_s" = 0.8, "metrics.startup_s" = 0.5, "metrics.ss_window_s" = 0.2, "scenario.speed_changes" = [], "scenario.load_changes" = [], "trid.method" = "off" }
[[variant]]
name = "neuron"
[[variant]]
name = "pure"
set = { "observer.integrator" = "pure" }
"#;
    let tr = "[[axis]]\nparam = \"tr_ratio\"\nvalues = [0.5, 1.0, 2.0]\n";
    let off = "[[axis]]\nparam = \"u_offset_v\"\nlinspace = [0.0, 1.0, 2]\n";
    let rs = "[[axis]]\nparam = \"machine.r_s_ohm\"\nvalues = [4.0, 4.8]\n";
    let law = "[[axis]]\nparam = \"trid.method\"\nvalues = [\"off\", \"paper\"]\n";
    let mc = "[monte_carlo]\nn = 3\n[[monte_carlo.param]]\nparam = \"machine.r_s_ohm\"\ndist = \"uniform\"\nmin = 0.8\nmax = 1.2\nrelative = true\n";
    let dir = fresh_dir("figures", "kinds");
    let cases: [(&str, String, &[&str], &str); 5] = [
        ("one-axis", format!("{tr}{law}"), &["profile_ss_speed_err_max_pct.png"], "Profiles along tr_ratio"),
        ("two-axes", format!("{tr}{off}"), &["outcome.png", "map_ss_speed_err_max_pct.png"], "chosen by the tool"),
        (
            "three-axes",
            format!("{tr}{off}{rs}"),
            &["outcome.png", "map_ss_speed_err_max_pct.png"],
            "chosen by the tool",
        ),
        ("monte-carlo", mc.to_string(), &["ecdf.png"], "How are the errors spread"),
        ("categorical", law.to_string(), &["ecdf.png"], "How are the errors spread"),
    ];
    for (name, axes, expected, says) in cases {
        let study = dir.join(format!("{name}.toml"));
        std::fs::write(&study, format!("name = \"{name}\"\nseed = 3\n{base}{axes}")).unwrap();
        let out = dir.join(name);
        run_cpu(&study, &out, &["--progress", "none"]);
        let mut figs: Vec<String> = std::fs::read_dir(out.join("figures"))
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into())
            .collect();
        figs.sort();
        let mut want: Vec<String> = expected.iter().map(|s| s.to_string()).collect();
        want.sort();
        assert_eq!(figs, want, "{name}");
        let summary = std::fs::read_to_string(out.join("summary.md")).unwrap();
        assert!(summary.contains(says), "{name}: {summary}");
        // linked in the order drawn, each under its question
        let mut last = 0;
        for (k, f) in expected.iter().enumerate() {
            let at = summary.find(&format!("(figures/{f})")).unwrap_or_else(|| panic!("{name}: {f} not linked"));
            assert!(at > last, "{name}: {f} out of order");
            assert!(summary[..at].contains(&format!("**{}. ", k + 1)), "{name}: {f} without its question");
            last = at;
            let (w, h, ink) = png_ink(&out.join("figures").join(f));
            assert!(w >= WIDTH && ink > 0.02 && ink < 0.95, "{name}/{f}: {w}×{h}, {ink}");
        }
        if name == "three-axes" {
            // a panel per variant and value of the third axis, named in the caption
            assert!(summary.contains("neuron, machine.r_s_ohm=4.8"), "{summary}");
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Every figure type a study draws, at three grid sizes (2 × 2, 5 × 4, 21 × 11 cells; 4, 12, 48
/// speeds on the four-quadrant plane; 12, 60, 160 Monte Carlo draws): no text is cut at the canvas's
/// edge or overlaps another. `Image::write` measures each text's ink as the bitmap backend lays it
/// out (report/typeset.rs) and warns per fault; the runs here must print none. The grids cover maps
/// with a third axis (facets, collapsed panels), a signed metric, a contour, stator-frequency lines,
/// profiles, Monte Carlo ECDFs and why figures, and one sim's figures.
#[test]
fn no_figure_text_is_cut_or_overlaps_at_three_grid_sizes() {
    use crate::support::{bin, fresh_dir};
    let dir = fresh_dir("figures", "extents");
    let base = r#"[base]
preset = "paper-working"
set = { "sim.t_end_s" = 0.3, "metrics.startup_s" = 0.15, "metrics.ss_window_s" = 0.05, "scenario.speed_changes" = [], "scenario.load_changes" = [] }
"#;
    let base4q = r#"[base]
preset = "paper-working"
set = { "sim.t_end_s" = 0.3, "metrics.startup_s" = 0.1, "metrics.ss_window_s" = 0.05, "scenario.speed_initial_rad_s" = 100.0, "scenario.speed_changes" = [{ t_s = 0.2, to = 100.0, ramp_s = 0.02 }], "scenario.load_changes" = [{ t_s = 0.15, to = 0.0, ramp_s = 0.02 }] }
"#;
    let mut faults = Vec::new();
    for (size, (nx, ny, mc)) in [("S", (2, 2, 6)), ("M", (5, 4, 30)), ("L", (21, 11, 80))] {
        let speeds: Vec<String> =
            (0..2 * nx + 2 * (nx / 5)).map(|i| format!("{}", -150 + 300 * i / (2 * nx + 2 * (nx / 5) - 1))).collect();
        let studies = [
            format!(
                "name = \"maps-{size}\"\n{base}[[variant]]\nname = \"working+paper\"\nlabel = \"neuron chain, law (21)\"\n\
                 [[variant]]\nname = \"lpf\"\nset = {{ \"observer.integrator\" = \"lpf\", \"trid.method\" = \"off\" }}\n\
                 [[axis]]\nparam = \"tr_ratio\"\nlogspace = [0.5, 2.0, {nx}]\n[[axis]]\nparam = \"u_offset_v\"\nlinspace = [0.0, 1.0, {ny}]\n\
                 [[axis]]\nparam = \"machine.j_kgm2\"\nvalues = [0.01, 0.02]\n\
                 [plot]\nmetrics = [\"ss_speed_err_max_pct\", \"t_r_err_pct\"]\nx = \"tr_ratio\"\ny = \"u_offset_v\"\ncontour = 0.2\n"
            ),
            format!(
                "name = \"4q-{size}\"\n{base4q}[[variant]]\nname = \"neuron\"\n[[variant]]\nname = \"lpf-comp\"\n\
                 set = {{ \"observer.integrator\" = \"lpf\", \"observer.lpf_comp\" = \"exact\" }}\n\
                 [[axis]]\nparam = \"speed_step_rad_s\"\nvalues = [{}]\n[[axis]]\nparam = \"load_step_nm\"\nlinspace = [-2.5, 2.5, {ny}]\n\
                 [plot]\nmetrics = [\"ss_speed_err_max_pct\"]\nx = \"speed_step_rad_s\"\ny = \"load_step_nm\"\ncontour = 1.0\n\
                 stator_lines = [0.0, 1.2, -1.2, 1.5, -1.5]\n",
                speeds.join(", ")
            ),
            format!(
                "name = \"profile-{size}\"\n{base}[[variant]]\nname = \"working\"\n[[variant]]\nname = \"pure\"\n\
                 set = {{ \"observer.integrator\" = \"pure\" }}\n[[axis]]\nparam = \"tr_ratio\"\nlogspace = [0.5, 2.0, {nx}]\n\
                 [[axis]]\nparam = \"trid.method\"\nvalues = [\"off\", \"paper\"]\n"
            ),
            format!(
                "name = \"mc-{size}\"\n{base}[[variant]]\nname = \"working\"\n[[variant]]\nname = \"pure\"\n\
                 set = {{ \"observer.integrator\" = \"pure\" }}\n[monte_carlo]\nn = {mc}\n\
                 [[monte_carlo.param]]\nparam = \"tr_ratio\"\ndist = \"uniform\"\nmin = 0.5\nmax = 2.0\n\
                 [[monte_carlo.param]]\nparam = \"machine.r_s_ohm\"\ndist = \"uniform\"\nmin = 0.8\nmax = 1.2\nrelative = true\n\
                 [plot]\nmetrics = [\"ss_speed_err_max_pct\", \"t_r_err_pct\"]\n"
            ),
        ];
        for text in studies {
            let name = text.lines().next().unwrap().trim_start_matches("name = ").trim_matches('"').to_string();
            let study = dir.join(format!("{name}.toml"));
            std::fs::write(&study, &text).unwrap();
            let st = crate::support::run_cpu(&study, &dir.join(&name), &["--progress", "none"]);
            let figures = std::fs::read_dir(dir.join(&name).join("figures")).unwrap().count();
            assert!(figures > 0, "{name}: no figures");
            let err = String::from_utf8_lossy(&st.stderr).into_owned();
            faults.extend(err.lines().filter(|l| l.starts_with("warning: figure")).map(|l| format!("{name}: {l}")));
        }
    }
    let st = bin().args(["sim", "--out"]).arg(dir.join("sim")).output().unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let err = String::from_utf8_lossy(&st.stderr).into_owned();
    faults.extend(err.lines().filter(|l| l.starts_with("warning: figure")).map(|l| format!("sim: {l}")));
    assert!(faults.is_empty(), "{}", faults.join("\n"));
    std::fs::remove_dir_all(&dir).unwrap();
}
