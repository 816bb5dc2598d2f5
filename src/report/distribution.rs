//! Monte Carlo distributions: histogram and empirical CDF of a metric, one curve per variant.

use super::lines::{Image, Series, line_chart};

/// The empirical CDF of the finite values: (sorted x, F(x)).
pub fn ecdf(values: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    v.sort_by(f64::total_cmp);
    let n = v.len() as f64;
    let f = (1..=v.len()).map(|i| i as f64 / n).collect();
    (v, f)
}

/// Histogram counts over `bins` equal bins of [lo, hi]: (bin centres, fraction of samples).
pub fn histogram(values: &[f64], lo: f64, hi: f64, bins: usize) -> (Vec<f64>, Vec<f64>) {
    let w = (hi - lo) / bins as f64;
    let mut counts = vec![0usize; bins];
    let finite: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    for &x in &finite {
        let b = (((x - lo) / w) as isize).clamp(0, bins as isize - 1) as usize;
        counts[b] += 1;
    }
    let n = finite.len().max(1) as f64;
    ((0..bins).map(|b| lo + (b as f64 + 0.5) * w).collect(), counts.iter().map(|&c| c as f64 / n).collect())
}

/// ECDF and histogram figures of one metric for several variants.
pub fn distribution_figures(
    metric: &str,
    unit: &str,
    per_variant: &[(&str, &[f64])],
) -> Result<(Image, Image), String> {
    let ecdfs: Vec<(Vec<f64>, Vec<f64>)> = per_variant.iter().map(|(_, v)| ecdf(v)).collect();
    let series: Vec<Series> =
        per_variant.iter().zip(&ecdfs).map(|(&(name, _), (x, y))| Series { name, x, y, dashed: false }).collect();
    let xl = format!("{metric} ({unit})");
    let e = line_chart(&format!("Empirical CDF of {metric}"), &xl, "fraction of instances ≤ x", &series)?;
    let all: Vec<f64> = per_variant.iter().flat_map(|(_, v)| v.iter().copied()).filter(|x| x.is_finite()).collect();
    let lo = all.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = all.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let (lo, hi) = if lo.is_finite() && hi > lo { (lo, hi) } else { (0.0, 1.0) };
    let hists: Vec<(Vec<f64>, Vec<f64>)> = per_variant.iter().map(|(_, v)| histogram(v, lo, hi, 40)).collect();
    let series: Vec<Series> =
        per_variant.iter().zip(&hists).map(|(&(name, _), (x, y))| Series { name, x, y, dashed: false }).collect();
    let h = line_chart(&format!("Distribution of {metric}"), &xl, "fraction of instances per bin", &series)?;
    Ok((h, e))
}
