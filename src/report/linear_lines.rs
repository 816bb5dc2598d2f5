//! A linearised study's lines over its maps, read from linear.csv (the run's `[linearise]` stage
//! wrote it): per map case, the ρ = 1 contour (where stable meets unstable) and the line beyond
//! which no equilibrium was found.

use super::error::ReportError;
use crate::model::classify::LinClass;
use crate::study::axes::AxisValue;
use crate::study::expand::Plan;
use crate::study::map_line::{MapLine, key_text};
use crate::study::results::{ResultsError, Rows};
use std::collections::BTreeMap;
use std::path::Path;

/// The ρ = 1 contour's colour (white: the maps' stator-frequency lines are black, blue and purple),
/// and the no-equilibrium line's.
const RHO_RGB: (u8, u8, u8) = (255, 255, 255);
const FOLD_RGB: (u8, u8, u8) = (240, 140, 0);

/// Per map case (variant, the further axes' key), its lines.
pub type Lines = BTreeMap<(String, String), Vec<MapLine>>;

/// One linearised instance as linear.csv gives it, placed on the grid.
struct Item {
    variant: usize,
    picks: Vec<usize>,
    inputs: Vec<(String, AxisValue)>,
    class: Option<LinClass>,
}

/// linear.csv's rows, each with its grid position and inputs from the plan.
fn read_items(out: &Path, plan: &Plan) -> Result<Vec<Item>, ReportError> {
    let path = out.join("linear.csv");
    let mut rows = Rows::open(&path, &|c| c == "id" || c == "lin_class")?;
    let (ic, cc) =
        (rows.need("id").map_err(|e| e.in_file(&path))?, rows.need("lin_class").map_err(|e| e.in_file(&path))?);
    let mut items = Vec::new();
    while let Some(row) = rows.next_row().map_err(|e| e.in_file(&path))? {
        let id: u64 = row.cell(ic).parse().map_err(|_| ResultsError::NoId(row.line).in_file(&path))?;
        let (variant, picks, _) = plan.grid_position(id);
        let inputs = plan.instance(id)?.inputs;
        items.push(Item { variant, picks, inputs, class: LinClass::from_name(row.cell(cc)) });
    }
    Ok(items)
}

/// The ρ = 1 contour and the no-equilibrium line of each map case, over the map's axes `x`, `y`
/// (the refiner's marching squares between cell centres, as the outcome map draws its cells).
pub fn overlay(out_dir: &Path, plan: &Plan, x: &str, y: &str) -> Result<Lines, ReportError> {
    let mut out = BTreeMap::new();
    let (Some(kx), Some(ky)) =
        (plan.axes.iter().position(|a| a.param == x), plan.axes.iter().position(|a| a.param == y))
    else {
        return Ok(out);
    };
    let items = read_items(out_dir, plan)?;
    let (xs, ys) = (&plan.axes[kx].values, &plan.axes[ky].values);
    let (Some(xv), Some(yv)) = (
        xs.iter().map(AxisValue::as_f64).collect::<Option<Vec<f64>>>(),
        ys.iter().map(AxisValue::as_f64).collect::<Option<Vec<f64>>>(),
    ) else {
        return Ok(out);
    };
    // the map's cells are the sorted values
    let order = |v: &[f64]| {
        let mut o: Vec<usize> = (0..v.len()).collect();
        o.sort_by(|a, b| v[*a].total_cmp(&v[*b]));
        o
    };
    let (ox, oy) = (order(&xv), order(&yv));
    let (sx, sy): (Vec<f64>, Vec<f64>) = (ox.iter().map(|&i| xv[i]).collect(), oy.iter().map(|&j| yv[j]).collect());
    let mut planes: BTreeMap<(usize, Vec<usize>), Vec<&Item>> = BTreeMap::new();
    for it in &items {
        let mut rest = it.picks.clone();
        rest[kx] = 0;
        rest[ky] = 0;
        planes.entry((it.variant, rest)).or_default().push(it);
    }
    let value_at = |vals: &[f64], f: f64| {
        let i = f.floor() as usize;
        if i + 1 >= vals.len() { vals[vals.len() - 1] } else { vals[i] + (f - i as f64) * (vals[i + 1] - vals[i]) }
    };
    for ((v, _), members) in planes {
        let (nx, ny) = (sx.len(), sy.len());
        let mut grid: Vec<Option<Option<LinClass>>> = vec![None; nx * ny];
        let mut further = String::new();
        for it in &members {
            let i = ox.iter().position(|&o| o == it.picks[kx]).expect("a pick is a value");
            let j = oy.iter().position(|&o| o == it.picks[ky]).expect("a pick is a value");
            grid[j * nx + i] = Some(it.class);
            further = it
                .inputs
                .iter()
                .enumerate()
                .filter(|(a, _)| *a != kx && *a != ky && *a < plan.axes.len() && plan.axes[*a].values.len() > 1)
                .map(|(_, (p, val))| format!("{p}={}", key_text(p, val)))
                .collect::<Vec<_>>()
                .join(",");
        }
        let mut lines = Vec::new();
        for (test, rgb, label) in [
            (
                (|l: Option<LinClass>| match l {
                    Some(LinClass::Stable) => Some(true),
                    Some(LinClass::Unstable | LinClass::Neutral) => Some(false),
                    _ => None,
                }) as fn(Option<LinClass>) -> Option<bool>,
                RHO_RGB,
                "ρ = 1",
            ),
            (
                |l: Option<LinClass>| match l {
                    Some(LinClass::NoEquilibrium) => Some(false),
                    Some(LinClass::NotApplicable) | None => None,
                    _ => Some(true),
                },
                FOLD_RGB,
                "no equilibrium",
            ),
        ] {
            // the refiner's marching squares over the grid as its coarse cells (no refinement)
            let cells =
                (0..ny.saturating_sub(1)).flat_map(|j| (0..nx.saturating_sub(1)).map(move |i| (i as u32, j as u32)));
            let mut r = crate::study::refine::Refiner::new(cells, 0);
            for j in 0..ny {
                for i in 0..nx {
                    if let Some(v) = grid[j * nx + i].and_then(test) {
                        r.record((i as u32, j as u32), v, 0);
                    }
                }
            }
            let segs = r.segments();
            for (n, line) in crate::study::boundary::chain(&segs).into_iter().enumerate() {
                let points = line.into_iter().map(|(fi, fj)| (value_at(&sx, fi), value_at(&sy, fj))).collect();
                lines.push(MapLine { points, label: if n == 0 { label.into() } else { String::new() }, rgb });
            }
        }
        out.insert((plan.variants[v].0.clone(), further), lines);
    }
    Ok(out)
}
