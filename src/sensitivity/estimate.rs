//! First-order and total Sobol' indices from the outputs of a Saltelli design.
//!
//! With f_A, f_B, f_AB^(i) the outputs at the rows of A, B and A_B^(i), and V the variance of the
//! outputs of A and B together:
//!
//! - first order (Saltelli et al. 2010, their eq. (b) of Table 2): S_i = mean(f_B·(f_AB^(i) − f_A)) / V
//! - total effect (Jansen 1999): S_Ti = mean((f_A − f_AB^(i))²) / (2V)
//!
//! Outputs are centred on their mean first (as SALib does: the first-order estimator is not
//! shift-invariant at finite n). Confidence intervals: rows resampled with replacement (the same
//! rows in A, B and every A_B^(i)), `resamples` times, from a seeded counter-based stream; the half
//! width is z_{(1+c)/2} times the standard deviation of the resampled estimates — SALib's `S1_conf`
//! and `ST_conf`.

use super::design::Saltelli;
use crate::sample::{bootstrap_uniform, normal_quantile};

/// One factor's indices and their confidence half widths.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Indices {
    pub s1: f64,
    pub s1_conf: f64,
    pub st: f64,
    pub st_conf: f64,
}

/// How the confidence intervals are computed.
#[derive(Clone, Copy, Debug)]
pub struct Options {
    pub resamples: u32,
    /// Confidence level in (0, 1), e.g. 0.95.
    pub confidence: f64,
    pub seed: u32,
}

/// The outputs split by matrix: `a[j]`, `b[j]`, `ab[i][j]`.
struct Split {
    a: Vec<f64>,
    b: Vec<f64>,
    ab: Vec<Vec<f64>>,
}

fn split(y: &[f64], d: &Saltelli) -> Split {
    let (n, k) = (d.n as usize, d.k as usize);
    let step = k + 2;
    let mean = y.iter().sum::<f64>() / y.len() as f64;
    let at = |j: usize, c: usize| y[j * step + c] - mean;
    Split {
        a: (0..n).map(|j| at(j, 0)).collect(),
        b: (0..n).map(|j| at(j, k + 1)).collect(),
        ab: (0..k).map(|i| (0..n).map(|j| at(j, 1 + i)).collect()).collect(),
    }
}

/// (S_i, S_Ti) of every factor over the rows `rows` (the identity for the point estimate).
fn point(s: &Split, rows: &[usize]) -> Vec<(f64, f64)> {
    let m = rows.len() as f64;
    let (mut sum, mut sq) = (0.0, 0.0);
    for &j in rows {
        sum += s.a[j] + s.b[j];
        sq += s.a[j] * s.a[j] + s.b[j] * s.b[j];
    }
    let mean = sum / (2.0 * m);
    let mean_sq = sq / (2.0 * m);
    // a variance at the rounding level of the mean square is none: A and B hold one value (rare
    // outcomes, e.g. two diverged instances of 14336, may all fall in the A_B rows)
    let var = mean_sq - mean * mean;
    let var = if var > 1e-9 * mean_sq { var } else { 0.0 };
    s.ab.iter()
        .map(|ab| {
            let (mut first, mut total) = (0.0, 0.0);
            for &j in rows {
                first += s.b[j] * (ab[j] - s.a[j]);
                total += (s.a[j] - ab[j]).powi(2);
            }
            if var > 0.0 { (first / m / var, total / m / (2.0 * var)) } else { (f64::NAN, f64::NAN) }
        })
        .collect()
}

/// Sample standard deviation (n − 1) of the finite values.
fn std_dev(v: &[f64]) -> f64 {
    let f: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    if f.len() < 2 {
        return f64::NAN;
    }
    let mean = f.iter().sum::<f64>() / f.len() as f64;
    (f.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (f.len() - 1) as f64).sqrt()
}

/// The indices of each of the design's k factors from its n·(k + 2) outputs `y` (design order).
/// A constant output has no variance to apportion: its indices are NaN.
pub fn sobol_indices(y: &[f64], d: &Saltelli, opt: &Options) -> Vec<Indices> {
    assert_eq!(y.len() as u64, d.points(), "one output per design point");
    let s = split(y, d);
    let n = d.n as usize;
    let all: Vec<usize> = (0..n).collect();
    let est = point(&s, &all);
    let k = d.k as usize;
    let mut boot: Vec<(Vec<f64>, Vec<f64>)> = vec![(Vec::new(), Vec::new()); k];
    let mut rows = vec![0usize; n];
    for b in 0..opt.resamples {
        for (j, r) in rows.iter_mut().enumerate() {
            *r = ((bootstrap_uniform(opt.seed, b as u64, j as u32) * n as f64) as usize).min(n - 1);
        }
        for (i, (s1, st)) in point(&s, &rows).into_iter().enumerate() {
            boot[i].0.push(s1);
            boot[i].1.push(st);
        }
    }
    let z = normal_quantile(0.5 + opt.confidence / 2.0);
    est.iter()
        .zip(&boot)
        .map(|(&(s1, st), (b1, bt))| Indices { s1, s1_conf: z * std_dev(b1), st, st_conf: z * std_dev(bt) })
        .collect()
}
