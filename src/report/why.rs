//! Why a Monte Carlo fails: per variant and drawn parameter, the share of each outcome class along
//! the parameter's range (a small-multiple figure, a panel per parameter), and the parameters that
//! separate the runs that failed from those that settled, by the Mann–Whitney rank test.
//!
//! The statistic: A = U/(n_f·n_s), the probability that a failed run's draw exceeds a settled run's
//! (0.5: no separation; ties count half), with a two-sided p from the normal approximation of U
//! (mean n_f·n_s/2, variance n_f·n_s·(n_f + n_s + 1)/12). The same test runs a second time on each
//! draw's distance from the median of all the parameter's draws, |x − m|: a parameter whose
//! failures lie at both ends (a sensor offset of either sign) leaves A at 0.5 in the first test and
//! shows in the second (A_far > 0.5: failures far from the middle). A parameter *separates* a
//! variant's failures when either test has p < 0.001/(2k) (Bonferroni over its k parameters' 2k
//! tests) and |A − 0.5| ≥ 0.1 — a shift a reader can see in the figure, not only one a large sample
//! makes significant; where both do, the larger effect names how.

use super::curves::{Curve, Panel, curve_panels};
use super::draw_error::DrawError;
use super::lines::Image;
use crate::model::OutcomeClass;
use crate::study::file::StudyFile;
use crate::study::results::{ResultsError, Rows};
use std::path::Path;

/// Bins along each parameter's range (equal counts: quantile bins).
const BINS: usize = 10;
/// The separation rule's effect size: |A − 0.5| at least this.
pub const MIN_EFFECT: f64 = 0.1;
/// The separation rule's family-wise level, split over a variant's parameters.
pub const ALPHA: f64 = 0.001;

/// One variant's draws of one parameter, with the outcome class of each run.
pub struct Draws {
    pub variant: String,
    pub param: String,
    /// Drawn relative to the base value: the values are factors.
    pub relative: bool,
    pub values: Vec<(f64, OutcomeClass)>,
}

/// The rank test of one parameter's draws: failed (not settled) against settled.
#[derive(Clone, Debug)]
pub struct Separation {
    pub variant: String,
    pub param: String,
    pub failed: usize,
    pub settled: usize,
    /// P(a failed run's draw > a settled run's), ties half.
    pub a: f64,
    pub p: f64,
    /// The same on the distance from the median of all the draws, |x − m|: P(a failed run's draw
    /// lies farther from the middle than a settled run's).
    pub a_far: f64,
    pub p_far: f64,
    pub separates: bool,
    /// How, where it separates.
    pub how: Option<Side>,
}

/// Where a separating parameter's failures lie.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Side {
    High,
    Low,
    /// Far from the middle of the draws, at both ends.
    Far,
    Near,
}

impl Side {
    pub fn words(self) -> &'static str {
        match self {
            Side::High => "failures at high values",
            Side::Low => "failures at low values",
            Side::Far => "failures far from the middle (both ends)",
            Side::Near => "failures near the middle",
        }
    }
}

impl Separation {
    /// The statistic that named the separation, for a short mention: "A = 0.31" or "A_far = 0.67".
    pub fn effect(&self) -> String {
        match self.how {
            Some(Side::Far | Side::Near) => format!("A_far = {:.2}", self.a_far),
            _ => format!("A = {:.2}", self.a),
        }
    }
}

/// The Mann–Whitney A and two-sided p of `x` (failed) against `y` (settled), by ranks (midranks for
/// ties); NaN when either is empty.
pub fn mann_whitney(x: &[f64], y: &[f64]) -> (f64, f64) {
    let (n1, n2) = (x.len() as f64, y.len() as f64);
    if x.is_empty() || y.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let mut all: Vec<(f64, bool)> = x.iter().map(|&v| (v, true)).chain(y.iter().map(|&v| (v, false))).collect();
    all.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut rank_sum = 0.0;
    let mut i = 0;
    while i < all.len() {
        let mut j = i;
        while j + 1 < all.len() && all[j + 1].0 == all[i].0 {
            j += 1;
        }
        let mid = (i + j) as f64 / 2.0 + 1.0;
        rank_sum += all[i..=j].iter().filter(|e| e.1).count() as f64 * mid;
        i = j + 1;
    }
    let u = rank_sum - n1 * (n1 + 1.0) / 2.0;
    let mean = n1 * n2 / 2.0;
    let sd = (n1 * n2 * (n1 + n2 + 1.0) / 12.0).sqrt();
    let z = (u - mean) / sd;
    (u / (n1 * n2), 2.0 * (1.0 - crate::sample::normal_cdf(z.abs())))
}

/// The column a drawn parameter's values are in: the parameter, or its `_factor` for a relative draw.
fn column_of(rows_header: &[String], param: &str) -> Option<usize> {
    let factor = format!("{param}_factor");
    rows_header.iter().position(|h| h == &factor).or_else(|| rows_header.iter().position(|h| h == param))
}

/// Every variant's draws of every drawn parameter (of `[monte_carlo]`, or of `[sensitivity]`'s
/// design: every row of its matrices A, B and AB_i is a point of the same distributions), from
/// results.csv.
pub fn read_draws(results: &Path, study: &StudyFile) -> Result<Vec<Draws>, ResultsError> {
    let drawn = study.monte_carlo.as_ref().map(|m| &m.param).or(study.sensitivity.as_ref().map(|s| &s.param));
    let params: Vec<String> = drawn.map(|ps| ps.iter().map(|p| p.param.clone()).collect()).unwrap_or_default();
    if params.is_empty() {
        return Ok(Vec::new());
    }
    let keep =
        |h: &str| h == "variant" || h == "outcome" || params.iter().any(|p| h == p || h == format!("{p}_factor"));
    let mut rows = Rows::open(results, &keep)?;
    let (Some(cv), Some(co)) = (rows.col("variant"), rows.col("outcome")) else { return Ok(Vec::new()) };
    let cols: Vec<(String, usize)> =
        params.iter().filter_map(|p| column_of(&rows.header, p).map(|c| (p.clone(), c))).collect();
    let factor: Vec<bool> = cols.iter().map(|(_, c)| rows.header[*c].ends_with("_factor")).collect();
    let mut out: Vec<Draws> = Vec::new();
    while let Some(r) = rows.next_row().map_err(|e| e.in_file(results))? {
        let Some(class) = OutcomeClass::from_name(r.cell(co)) else { continue };
        let variant = r.cell(cv);
        for ((p, c), &relative) in cols.iter().zip(&factor) {
            let x = r.num(*c);
            if !x.is_finite() {
                continue;
            }
            match out.iter_mut().find(|d| d.variant == variant && &d.param == p) {
                Some(d) => d.values.push((x, class)),
                None => out.push(Draws {
                    variant: variant.to_string(),
                    param: p.clone(),
                    relative,
                    values: vec![(x, class)],
                }),
            }
        }
    }
    Ok(out)
}

/// A drawn parameter's axis label: its name and unit, or "× base value" for a relative draw (the
/// values are then the factor).
fn drawn_label(d: &Draws) -> String {
    if d.relative { format!("{} (× base value)", d.param) } else { super::study_figures::axis_label(&d.param) }
}

/// The rank test of every variant's every parameter.
pub fn separations(draws: &[Draws]) -> Vec<Separation> {
    let per_variant = |v: &str| draws.iter().filter(|d| d.variant == v).count().max(1) as f64;
    draws
        .iter()
        .map(|d| {
            let pick = |settled: bool| -> Vec<f64> {
                d.values.iter().filter(|(_, c)| (*c == OutcomeClass::Settled) == settled).map(|v| v.0).collect()
            };
            let (f, s) = (pick(false), pick(true));
            let (a, p) = mann_whitney(&f, &s);
            let m = median(d.values.iter().map(|v| v.0).collect());
            let far = |xs: &[f64]| -> Vec<f64> { xs.iter().map(|x| (x - m).abs()).collect() };
            let (a_far, p_far) = mann_whitney(&far(&f), &far(&s));
            let level = ALPHA / (2.0 * per_variant(&d.variant));
            let passes = |a: f64, p: f64| p < level && (a - 0.5).abs() >= MIN_EFFECT;
            let shift = passes(a, p).then_some(if a > 0.5 { Side::High } else { Side::Low });
            let spread = passes(a_far, p_far).then_some(if a_far > 0.5 { Side::Far } else { Side::Near });
            let how = match (shift, spread) {
                (Some(x), Some(y)) => Some(if (a_far - 0.5).abs() > (a - 0.5).abs() { y } else { x }),
                (x, y) => x.or(y),
            };
            Separation {
                variant: d.variant.clone(),
                param: d.param.clone(),
                failed: f.len(),
                settled: s.len(),
                a,
                p,
                a_far,
                p_far,
                separates: how.is_some(),
                how,
            }
        })
        .collect()
}

/// The median of `v` (NaN when empty).
fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    let n = v.len();
    if n % 2 == 1 { v[n / 2] } else { 0.5 * (v[n / 2 - 1] + v[n / 2]) }
}

/// One variant's figure: a panel per parameter, the share of each outcome class in each of
/// [`BINS`] equal-count bins of the parameter's draws, at the bin's median.
pub fn figure(draws: &[&Draws], title: &str) -> Result<Option<Image>, DrawError> {
    let mut panels = Vec::new();
    for d in draws {
        let mut v = d.values.clone();
        if v.len() < 2 * BINS {
            continue;
        }
        v.sort_by(|a, b| a.0.total_cmp(&b.0));
        let classes: Vec<OutcomeClass> =
            OutcomeClass::ALL.iter().copied().filter(|c| v.iter().any(|x| x.1 == *c)).collect();
        let bins: Vec<&[(f64, OutcomeClass)]> =
            (0..BINS).map(|b| &v[b * v.len() / BINS..(b + 1) * v.len() / BINS]).collect();
        let xs: Vec<f64> = bins.iter().map(|b| b[b.len() / 2].0).collect();
        let curves = classes
            .iter()
            .map(|c| Curve {
                name: c.name().replace('_', " "),
                x: xs.clone(),
                y: bins.iter().map(|b| b.iter().filter(|x| x.1 == *c).count() as f64 / b.len() as f64).collect(),
                band: None,
                markers: true,
                // the class's colour of the outcome maps
                color: Some(super::class_map::class_rgb(*c)),
            })
            .collect();
        panels.push(Panel {
            title: d.param.clone(),
            x_label: drawn_label(d),
            y_label: "share of the runs in the bin".into(),
            log_x: false,
            log_y: false,
            x_ticks: None,
            y_range: Some((0.0, 1.03)),
            curves,
        });
    }
    if panels.is_empty() {
        return Ok(None);
    }
    curve_panels(title, &panels).map(Some)
}

/// summary.md's section: per variant, the parameters that separate its failures, with the statistic.
pub fn summary(seps: &[Separation]) -> String {
    if seps.is_empty() {
        return String::new();
    }
    let mut md = format!(
        "## Which drawn parameter separates the failures\n\nPer variant and drawn parameter: the Mann–Whitney A = P(a failed run's draw > a settled run's) \
         (0.5: no separation; above: failures at high values) and its two-sided p, and the same test on the distance from the median of the draws, \
         A_far = P(a failed run's draw lies farther from the middle than a settled run's) (above 0.5: failures at both ends, as from an offset of either sign). \
         A parameter separates a variant's failures when either test has p < {ALPHA}/(2k) (Bonferroni over the variant's k parameters' 2k tests) and \
         |A − 0.5| ≥ {MIN_EFFECT}; where both do, the larger effect says how. The figures named why_VARIANT show each class's share along each range.\n\n"
    );
    md += "| variant | parameter | failed | settled | A | p | A_far | p_far | separates |\n|---|---|---|---|---|---|---|---|---|\n";
    let num = |x: f64, p: bool| {
        if x.is_nan() {
            "—".to_string()
        } else if p {
            format!("{x:.1e}")
        } else {
            format!("{x:.3}")
        }
    };
    for s in seps {
        md += &format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            s.variant,
            s.param,
            s.failed,
            s.settled,
            num(s.a, false),
            num(s.p, true),
            num(s.a_far, false),
            num(s.p_far, true),
            s.how.map_or("no".to_string(), |h| format!("yes, {}", h.words()))
        );
    }
    let mut variants: Vec<&str> = Vec::new();
    for s in seps {
        if !variants.contains(&s.variant.as_str()) {
            variants.push(&s.variant);
        }
    }
    md += "\n";
    for v in variants {
        let mut named: Vec<&Separation> = seps.iter().filter(|s| s.variant == v && s.separates).collect();
        let size = |s: &Separation| (s.a - 0.5).abs().max((s.a_far - 0.5).abs());
        named.sort_by(|a, b| size(b).total_cmp(&size(a)));
        let failed = seps.iter().find(|s| s.variant == v).map_or(0, |s| s.failed);
        md += &match (failed, named.is_empty()) {
            (0, _) => format!("- {v}: no run failed.\n"),
            (_, true) => format!(
                "- {v}: {failed} runs failed; no drawn parameter separates them (the failures are spread over every range).\n"
            ),
            (_, false) => format!(
                "- {v}: {failed} runs failed, separated by {}.\n",
                named.iter().map(|s| format!("{} ({})", s.param, s.effect())).collect::<Vec<_>>().join(", ")
            ),
        };
    }
    md + "\n"
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_rank_test_gives_the_published_u_and_sees_a_shift() {
        // U of x = {1, 2, 4} against y = {3, 5, 6}: x ranks 1, 2, 4 → R = 7, U = 7 − 6 = 1, A = 1/9
        let (a, _) = mann_whitney(&[1.0, 2.0, 4.0], &[3.0, 5.0, 6.0]);
        assert!((a - 1.0 / 9.0).abs() < 1e-12);
        // ties count half: identical samples give A = 0.5, p = 1
        let (a, p) = mann_whitney(&[1.0, 1.0], &[1.0, 1.0]);
        assert!((a - 0.5).abs() < 1e-12 && p > 0.99, "{a} {p}");
        // 200 draws each, failures shifted up by a quarter of the range: clearly separated
        let f: Vec<f64> = (0..200).map(|k| 0.25 + k as f64 / 200.0).collect();
        let s: Vec<f64> = (0..200).map(|k| k as f64 / 200.0).collect();
        let (a, p) = mann_whitney(&f, &s);
        assert!(a > 0.7 && p < 1e-10, "{a} {p}");
    }

    #[test]
    fn failures_at_both_ends_separate_by_their_distance_from_the_middle() {
        // an offset drawn on [−1, 1): the 200 runs within ±0.5 settle, the 200 beyond fail at both
        // ends. The shift test sees nothing (the failures' ranks straddle the settled ones': A = 1/2
        // exactly by symmetry), every failure lies farther from the median 0 than every settled run:
        // A_far = 1.
        let values: Vec<(f64, OutcomeClass)> = (0..400)
            .map(|k| {
                let x = -1.0 + (k as f64 + 0.5) / 200.0;
                (x, if x.abs() < 0.5 { OutcomeClass::Settled } else { OutcomeClass::LimitCycle })
            })
            .collect();
        let d = Draws { variant: "v".into(), param: "sensors.u_offset_a_v".into(), relative: false, values };
        let s = &separations(&[d])[0];
        assert!((s.a - 0.5).abs() < 1e-12 && s.p > 0.99, "shift: A = {} p = {}", s.a, s.p);
        assert!((s.a_far - 1.0).abs() < 1e-12 && s.p_far < 1e-30, "distance: A_far = {} p = {}", s.a_far, s.p_far);
        assert_eq!(s.how, Some(Side::Far));
        assert!(summary(std::slice::from_ref(s)).contains("yes, failures far from the middle"));
    }
}
