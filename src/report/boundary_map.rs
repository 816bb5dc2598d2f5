//! A refined study's edge in its report: boundary.csv, the summary's statement, the edge drawn over
//! the outcome map at its refined resolution, and every variant's edge together on one figure.

use super::aggregate::{Layout, figure_layout};
use super::error::{ReportError, file_err};
use super::lines::{Series, line_chart};
use super::study_figures::{Figure, Figures, safe, study_axis_label};
use crate::io::write_atomic;
use crate::study::boundary::{Replayed, replay};
use crate::study::expand::Plan;
use crate::study::map_line::{MapLine, key_text};
use crate::study::run::Manifest;
use std::collections::BTreeMap;
use std::path::Path;

/// The edge's colour over an outcome map.
const EDGE_RGB: (u8, u8, u8) = (0, 0, 0);

/// What the report takes from a refined folder.
pub struct RefinedEdge {
    /// The summary's statement.
    pub statement: String,
    /// Per map case (variant, the further axes' key as the map names it), its edge as lines.
    pub overlay: BTreeMap<(String, String), Vec<MapLine>>,
}

/// Replays the refinement over `out/results.csv`, writes boundary.csv and the figure of every
/// variant's edge; `None` for a study without `[refine]`.
pub fn refined_edge(
    out: &Path,
    plan: &Plan,
    manifest: &Manifest,
    figs: &mut Figures,
) -> Result<Option<RefinedEdge>, ReportError> {
    let study = &plan.file;
    let Some(r) = &study.refine else { return Ok(None) };
    let rp = plan.refine.as_ref().expect("a plan of a study with [refine] has its refinement");
    let cells = manifest.refine.as_ref().map_or((0, rp.n_cells()), |r| r.cells);
    let rep: Replayed = replay(plan, rp, &out.join("results.csv"), cells)?;
    let p = out.join("boundary.csv");
    write_atomic(&p, rep.csv(plan, rp).as_bytes()).map_err(file_err(&p))?;
    let (ax, ay) = (&plan.axes[rp.kx], &plan.axes[rp.ky]);
    // over the outcome map, when the map's axes are the refined ones
    let mut overlay = BTreeMap::new();
    if let (Layout::Maps { x, y }, _) = figure_layout(study)
        && ((x == r.x && y == r.y) || (x == r.y && y == r.x))
    {
        let swap = x == r.y;
        for plane in &rep.planes {
            let key = plane.others.iter().map(|(p, v)| format!("{p}={}", key_text(p, v))).collect::<Vec<_>>().join(",");
            let lines = Replayed::polylines(plane)
                .into_iter()
                .map(|line| {
                    let points = line
                        .into_iter()
                        .map(|(i, j)| {
                            let (u, v) = (rp.plot_value(ax, i), rp.plot_value(ay, j));
                            if swap { (v, u) } else { (u, v) }
                        })
                        .collect();
                    MapLine { points, label: "refined edge".into(), rgb: EDGE_RGB }
                })
                .collect();
            overlay.insert((plane.variant.clone(), key), lines);
        }
    }
    // every variant's edge on one figure, one per combination of the further axes
    let mut by_others: BTreeMap<String, Vec<usize>> = BTreeMap::new();
    for (k, plane) in rep.planes.iter().enumerate() {
        let others = plane.others.iter().map(|(p, v)| format!("{p} = {v}")).collect::<Vec<_>>().join(", ");
        by_others.entry(others).or_default().push(k);
    }
    for (others, planes) in &by_others {
        let mut xs: Vec<Vec<f64>> = Vec::new();
        let mut ys: Vec<Vec<f64>> = Vec::new();
        let mut counts = Vec::new();
        for &k in planes {
            let plane = &rep.planes[k];
            let (mut x, mut y) = (Vec::new(), Vec::new());
            for line in Replayed::polylines(plane) {
                for (i, j) in line {
                    x.push(rp.value_at(ax, i));
                    y.push(rp.value_at(ay, j));
                }
                x.push(f64::NAN);
                y.push(f64::NAN);
            }
            xs.push(x);
            ys.push(y);
            counts.push(format!("{} ({} points)", plane.variant, plane.refiner.boundary().len()));
        }
        let names: Vec<String> =
            planes.iter().map(|&k| study.variant_label(&rep.planes[k].variant).to_string()).collect();
        let mut series: Vec<Series> =
            names.iter().zip(xs.iter().zip(&ys)).map(|(n, (x, y))| Series { name: n, x, y, dashed: false }).collect();
        // the refined plane's extent, so that every variant's edge is seen against the whole plane
        let end = |a: &crate::study::axes::ResolvedAxis| {
            (a.values[0].as_f64().unwrap_or(0.0), a.values[a.values.len() - 1].as_f64().unwrap_or(1.0))
        };
        let ((x0, x1), (y0, y1)) = (end(ax), end(ay));
        let (bx, by) = ([x0, x1, x1, x0, x0], [y0, y0, y1, y1, y0]);
        series.push(Series { name: "refined plane", x: &bx, y: &by, dashed: true });
        let title = if others.is_empty() {
            format!("Where each variant's edge lies — {}", study.title())
        } else {
            format!("Where each variant's edge lies — {}, {others}", study.title())
        };
        let img =
            line_chart(&title, &study_axis_label(study, &ax.param), &study_axis_label(study, &ay.param), &series)?;
        let stem = if others.is_empty() { "boundaries".to_string() } else { format!("boundaries_{}", safe(others)) };
        let name = figs.name(stem);
        figs.save(&name, img)?;
        figs.list.push(Figure {
            name,
            question: "Where does each observer stop working, side by side?".into(),
            caption: format!(
                "the edge where {} starts to hold, refined to level {} (boundary.csv), a colour per variant: {}",
                rp.criterion.describe(),
                rep.level,
                counts.join(", ")
            ),
        });
    }
    Ok(Some(RefinedEdge { statement: rep.statement(plan, rp), overlay }))
}
