//! A sensitivity study's analysis: Sobol' indices per output and variant from results.csv, written to
//! `sensitivity.csv` (SALib's column names), one bar chart per output and variant, and a ranking in
//! words for summary.md.
//!
//! Outputs: `diverged` (0/1) always, then each analysed metric. A diverged instance has no
//! trustworthy metric, and dropping it would leave the design's rows unpaired and the inputs no
//! longer independent (the indices would describe a conditional model nobody asked about), so a
//! diverged instance's metric takes the stated cap — `sensitivity.cap.<metric>`, by default the
//! largest value among the variant's instances that have one — as does an instance that did not
//! settle for a steady-state metric (empty there: docs/method.md §6), and values above the cap are
//! lowered to it. The summary says how many instances that concerns.

use super::bars::{BarPanel, FactorBars, index_bars};
use super::error::ReportError;
use super::numbers::fmt;
use crate::sensitivity::{Indices, Options, sobol_indices};
use crate::study::draws::SensitivityPlan;
use crate::study::file::StudyFile;
use crate::study::results::{ResultsError, Table, unit_of};

/// The indices of one output of one variant.
pub struct OutputIndices {
    pub output: String,
    pub variant: String,
    /// Per factor, in design order; None when the output could not be analysed (`note` says why).
    pub indices: Option<Vec<Indices>>,
    /// How the output was formed (capped instances) or why it was not analysed.
    pub note: String,
}

/// The whole analysis of a study folder's results.
pub struct Analysis {
    pub factors: Vec<String>,
    pub outputs: Vec<OutputIndices>,
}

/// Analyses a sensitivity study's results: Ok(None) for another kind of study, Err when the results
/// do not hold the whole design (a single shard).
pub fn analyse(table: &Table, study: &StudyFile) -> Result<Option<Analysis>, ReportError> {
    let (Some(sp), Some(sa)) = (SensitivityPlan::of(study), study.sensitivity.as_ref()) else { return Ok(None) };
    let d = sp.design;
    let points = d.points();
    let col = |n: &str| table.need(n);
    let (idc, vc, dc) = (col("id")?, col("variant")?, col("diverged")?);
    // each variant's rows in design order (ids: variant × design point)
    let mut variants: Vec<(String, Vec<Option<usize>>)> = Vec::new();
    for r in 0..table.len() {
        let id = table.num(r, idc);
        if !(id >= 0.0 && id.fract() == 0.0) {
            return Err(ResultsError::NoId(r + 2).into());
        }
        let id = id as u64;
        let (v, s) = ((id / points) as usize, (id % points) as usize);
        while variants.len() <= v {
            variants.push((String::new(), vec![None; points as usize]));
        }
        variants[v].0 = table.cell(r, vc).into_owned();
        variants[v].1[s] = Some(r);
    }
    let expected = study.variant.len().max(1);
    if variants.len() < expected || variants.iter().any(|v| v.0.is_empty()) {
        let have = variants.iter().filter(|v| !v.0.is_empty()).count();
        return Err(ReportError::Partial(format!(
            "the results hold instances of {have} of the study's {expected} variants; the indices need all of them (merge every shard first)"
        )));
    }
    let opt = Options { resamples: sa.resamples, confidence: sa.confidence, seed: study.seed };
    let mut outputs = Vec::new();
    for (variant, rows) in &variants {
        let have = rows.iter().filter(|r| r.is_some()).count();
        if have < points as usize {
            return Err(ReportError::Partial(format!(
                "variant {variant}: the results hold {have} of the design's {points} points; the indices need all of them (merge every shard first)"
            )));
        }
        let rows: Vec<usize> = rows.iter().map(|r| r.unwrap()).collect();
        let diverged: Vec<bool> = rows.iter().map(|&r| table.is_true(r, dc)).collect();
        let ndiv = diverged.iter().filter(|d| **d).count();
        let y: Vec<f64> = diverged.iter().map(|&d| d as u8 as f64).collect();
        let constant = ndiv == 0 || ndiv == rows.len();
        outputs.push(OutputIndices {
            output: "diverged".into(),
            variant: variant.clone(),
            indices: (!constant).then(|| sobol_indices(&y, &d, &opt)),
            note: if constant {
                format!("{ndiv} of {} instances diverged: a constant output has no variance to apportion", rows.len())
            } else {
                format!("{ndiv} of {} instances diverged", rows.len())
            },
        });
        for metric in sa.metrics(&study.plot) {
            let c = col(metric)?;
            let v: Vec<f64> = rows.iter().map(|&r| table.num(r, c)).collect();
            // without a value: diverged, or (a steady-state metric) not settled — the cap stands for both
            let capped: Vec<bool> = (0..v.len()).map(|i| diverged[i] || !v[i].is_finite()).collect();
            let ncap = capped.iter().filter(|&&x| x).count();
            let base =
                OutputIndices { output: metric.clone(), variant: variant.clone(), indices: None, note: String::new() };
            let largest = (0..v.len()).filter(|&i| !capped[i]).map(|i| v[i]).fold(f64::NEG_INFINITY, f64::max);
            let (cap, stated) = match sa.cap.get(metric) {
                Some(&c) => (c, true),
                None => (largest, false),
            };
            if !cap.is_finite() {
                outputs.push(OutputIndices {
                    note: "not analysed: no instance has a value (every one diverged or did not settle)".into(),
                    ..base
                });
                continue;
            }
            let lowered = (0..v.len()).filter(|&i| !capped[i] && v[i] > cap).count();
            let y: Vec<f64> = (0..v.len()).map(|i| if capped[i] { cap } else { v[i].min(cap) }).collect();
            let unit = unit_of(metric);
            let mut note = format!(
                "cap {} {unit} ({}): {ncap} instances without a value take it ({ndiv} diverged, {} not settled)",
                fmt(cap),
                if stated { "sensitivity.cap" } else { "largest value of an instance that has one" },
                ncap - ndiv
            );
            if lowered > 0 {
                note += &format!(", {lowered} values above it were lowered to it");
            }
            let constant = y.iter().all(|x| *x == y[0]);
            if constant {
                note += "; the output is constant: no variance to apportion";
            }
            outputs.push(OutputIndices { indices: (!constant).then(|| sobol_indices(&y, &d, &opt)), note, ..base });
        }
    }
    Ok(Some(Analysis { factors: sp.factors, outputs }))
}

/// `sensitivity.csv`: metric, variant, parameter, S1, S1_conf, ST, ST_conf (empty cells where an
/// output was not analysed).
pub fn csv(a: &Analysis) -> Result<Vec<u8>, csv::Error> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(["metric", "variant", "parameter", "S1", "S1_conf", "ST", "ST_conf"])?;
    let num = |x: f64| if x.is_finite() { format!("{x}") } else { String::new() };
    for o in &a.outputs {
        for (j, name) in a.factors.iter().enumerate() {
            let i = o.indices.as_ref().map(|v| v[j]);
            let cells = match i {
                Some(i) => [num(i.s1), num(i.s1_conf), num(i.st), num(i.st_conf)],
                None => Default::default(),
            };
            let mut rec = vec![o.output.clone(), o.variant.clone(), name.clone()];
            rec.extend(cells);
            w.write_record(&rec)?;
        }
    }
    w.into_inner().map_err(|e| csv::Error::from(e.into_error()))
}

/// The bar chart of one output: a panel per variant that could be analysed, side by side on one
/// scale (None when none could).
pub fn figure(
    a: &Analysis,
    output: &str,
    confidence: f64,
) -> Result<Option<super::lines::Image>, super::draw_error::DrawError> {
    let panels: Vec<BarPanel> = a
        .outputs
        .iter()
        .filter(|o| o.output == output)
        .filter_map(|o| {
            let ix = o.indices.as_ref()?;
            let factors = a
                .factors
                .iter()
                .zip(ix)
                .map(|(name, i)| FactorBars { name, s1: (i.s1, i.s1_conf), st: (i.st, i.st_conf) })
                .collect();
            Some(BarPanel { title: o.variant.clone(), factors })
        })
        .collect();
    if panels.is_empty() {
        return Ok(None);
    }
    let case = if panels.len() == 1 && panels[0].title != "base" {
        format!(" — {}", panels[0].title)
    } else {
        String::new()
    };
    let whiskers = format!("whiskers: {:.0} % intervals", 100.0 * confidence);
    // beside each other the panels are narrow: the whiskers' note goes into the title
    let (title, x) = if panels.len() > 1 {
        (format!("Sobol' indices of {output} ({whiskers})"), "share of the variance".to_string())
    } else {
        (format!("Sobol' indices of {output}{case}"), format!("share of the variance ({whiskers})"))
    };
    index_bars(&title, &x, &panels).map(Some)
}

/// An interval that holds 0 (no detectable effect at this sample size).
fn holds_zero(v: f64, c: f64) -> bool {
    v - c <= 0.0
}

/// The summary's section: per output and variant, the factors ranked by total index, in words.
pub fn summary(a: &Analysis, n: u32, resamples: u32, confidence: f64) -> String {
    let pm = |v: f64, c: f64| format!("{} ± {}", fmt2(v), fmt2(c));
    let mut md = format!(
        "## Sensitivity: which uncertain parameter drives each output\n\n\
         Sobol' indices from Saltelli's design (n = {n} base samples, {} factors, n·(k + 2) = {} instances per variant): \
         S1 is the share of the output's variance a factor explains alone, S_T its share with all its interactions \
         (S_T − S1: through interactions). ± is the {:.0} % bootstrap interval ({resamples} resamples); \
         an S_T interval reaching 0 means no effect is detectable at this n. Table: `sensitivity.csv`.\n\n",
        a.factors.len(),
        n as u64 * (a.factors.len() as u64 + 2),
        100.0 * confidence
    );
    for o in &a.outputs {
        md += &format!("**{}**, variant {}: ", o.output, o.variant);
        let Some(ix) = &o.indices else {
            md += &format!("{}.\n\n", o.note);
            continue;
        };
        if ix.iter().all(|i| i.st.is_nan()) {
            md += &format!(
                "the rows of A and B hold one value (the few instances that differ all lie in the A_B rows): no variance to \
                 apportion at this n. {}.\n\n",
                o.note
            );
            continue;
        }
        let mut order: Vec<usize> = (0..ix.len()).collect();
        order.sort_by(|&p, &q| ix[q].st.total_cmp(&ix[p].st));
        let (some, none): (Vec<usize>, Vec<usize>) = order.iter().partition(|&&j| !holds_zero(ix[j].st, ix[j].st_conf));
        if some.is_empty() {
            md += "no factor has a detectable effect";
        } else {
            let words: Vec<String> = some
                .iter()
                .map(|&j| {
                    format!(
                        "`{}` (S_T {}, S1 {})",
                        a.factors[j],
                        pm(ix[j].st, ix[j].st_conf),
                        pm(ix[j].s1, ix[j].s1_conf)
                    )
                })
                .collect();
            md += &format!("ranked by total effect: {}", words.join(", then "));
        }
        if !none.is_empty() {
            let names: Vec<String> = none.iter().map(|&j| format!("`{}`", a.factors[j])).collect();
            md += &format!("; no detectable effect: {}", names.join(", "));
        }
        let sum_s1: f64 = ix.iter().map(|i| i.s1).sum();
        md += &format!(
            ". Σ S1 = {}{}. {}.\n\n",
            fmt2(sum_s1),
            if sum_s1 < 0.9 { " (well below 1: interactions carry much of the variance)" } else { "" },
            o.note
        );
    }
    md
}

fn fmt2(x: f64) -> String {
    format!("{x:.3}")
}
