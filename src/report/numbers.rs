//! Numbers as the reports print them: the nearest-rank percentile and the tables' number format.

/// Nearest-rank percentile of the finite values (NaN when none).
pub fn percentile(values: &[f64], p: f64) -> f64 {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let rank = ((p / 100.0) * v.len() as f64).ceil().max(1.0) as usize;
    v[rank.min(v.len()) - 1]
}

/// A number as the report's tables print it: 4 decimals, scientific beyond [0.001, 1000), — for NaN.
pub fn fmt(x: f64) -> String {
    if x.is_nan() {
        "—".into()
    } else if x.abs() >= 1000.0 || (x != 0.0 && x.abs() < 0.001) {
        format!("{x:.3e}")
    } else {
        format!("{x:.4}")
    }
}
