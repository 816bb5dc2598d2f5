//! `mrasweep report --quick`: every listed file, each figure non-blank and of the stated size, Table 2
//! with its rows, a claims table.

use mrasweep::report::paper_report::REPORT_FIGURES;
use mrasweep::report::style::{HEIGHT, WIDTH};
use std::path::Path;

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
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    for f in REPORT_FIGURES {
        let p = out.join(f);
        assert!(p.exists(), "{f} missing");
        let (w, h, ink) = png_ink(&p);
        assert_eq!((w, h), (WIDTH, HEIGHT), "{f}");
        assert!(ink > 0.05 && ink < 0.95, "{f}: {:.1} % ink", ink * 100.0);
        assert!(md.contains(&format!("]({f})")), "{f} not in report.md");
    }
    let heatmaps: Vec<_> =
        std::fs::read_dir(out.join("studies/paper-tr-dc/figures")).unwrap().map(|e| e.unwrap().path()).collect();
    assert_eq!(heatmaps.len(), 80, "5 observers × 4 T_r variants × (3 metrics + the outcome map)");
    for p in &heatmaps {
        let (_, _, ink) = png_ink(p);
        assert!(ink > 0.3, "{}: heatmap mostly blank", p.display());
    }
    assert!(out.join("studies/monte-carlo/figures").read_dir().unwrap().count() >= 4);
    let t2 = std::fs::read_to_string(out.join("table2.csv")).unwrap();
    assert_eq!(t2.lines().count(), 5, "{t2}");
    for t in ["0.089", "0.094", "0.127", "0.156"] {
        assert!(md.lines().any(|l| l.starts_with(&format!("| {t} |"))), "Table 2 row {t}");
    }
    let claims = md.split("## The paper's claims").nth(1).expect("claims section");
    assert!(claims.lines().filter(|l| l.starts_with("| ") && !l.starts_with("| claim")).count() >= 4);
    // every table row keeps its column count (no stray pipes inside cells)
    for l in claims.lines().filter(|l| l.starts_with('|')) {
        assert_eq!(l.matches('|').count(), 4, "claims row with stray pipes: {l}");
    }
    std::fs::remove_dir_all(&out).unwrap();
}
