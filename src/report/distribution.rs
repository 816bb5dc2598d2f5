//! Monte Carlo distributions: the empirical CDF of a metric.

/// The empirical CDF of the finite values: (sorted x, F(x)).
pub fn ecdf(values: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    v.sort_by(f64::total_cmp);
    let n = v.len() as f64;
    let f = (1..=v.len()).map(|i| i as f64 / n).collect();
    (v, f)
}

/// Above this many values an ECDF is drawn through this many of its order statistics.
pub const ECDF_POINTS: usize = 2000;

/// The ECDF of a group over all its `n` instances, drawn from the values of those that settled
/// (non-finite ones skipped), as the corners of its staircase: (x, the fraction of all n at or below
/// x), from 0 at the smallest value. An instance that did not settle never counts, so the curve ends
/// at the settled share.
pub fn ecdf_of_all(settled: &[f64], n: usize) -> (Vec<f64>, Vec<f64>) {
    let (v, _) = ecdf(settled);
    let n = n.max(1) as f64;
    if v.len() > ECDF_POINTS {
        // a large sample: the curve through ECDF_POINTS of its order statistics (a staircase of
        // millions of steps draws the same line)
        let k = ECDF_POINTS;
        let ranks = (0..k).map(|j| (j * (v.len() - 1)) / (k - 1));
        return ranks.map(|r| (v[r], (r + 1) as f64 / n)).unzip();
    }
    let mut x = Vec::with_capacity(2 * v.len());
    let mut f = Vec::with_capacity(2 * v.len());
    for (i, &xi) in v.iter().enumerate() {
        x.extend([xi, xi]);
        f.extend([i as f64 / n, (i + 1) as f64 / n]);
    }
    (x, f)
}

#[cfg(test)]
mod tests {
    #[test]
    fn an_ecdf_over_all_instances_ends_at_the_settled_share() {
        // 4 instances, 3 settled, one of them without a value: steps of 1/4 at 0.1 and 0.3
        let (x, f) = super::ecdf_of_all(&[0.3, f64::NAN, 0.1], 4);
        assert_eq!((x, f), (vec![0.1, 0.1, 0.3, 0.3], vec![0.0, 0.25, 0.25, 0.5]));
        // a large sample: ECDF_POINTS points, the first and the last order statistic among them
        let v: Vec<f64> = (0..10_000).map(|k| k as f64).collect();
        let (x, f) = super::ecdf_of_all(&v, 20_000);
        assert_eq!((x.len(), x[0], *x.last().unwrap(), *f.last().unwrap()), (super::ECDF_POINTS, 0.0, 9999.0, 0.5));
    }
}
