//! Counter-based draws for Monte Carlo: every number is a function of (study seed, instance id,
//! parameter index), so a result never depends on batching, backend order or sharding.

use crate::model::sensors::noise_words;

/// Stream number of Monte Carlo draws (0 and 1 are the sensors' noise).
const STREAM_MC: u32 = 2;
/// Stream of the Latin-hypercube permutations.
const STREAM_LHS: u32 = 3;
/// Stream of the sub-cell jitter of Sobol' points (sensitivity designs).
const STREAM_SOBOL_JITTER: u32 = 4;
/// Stream of the bootstrap resamples of sensitivity estimates.
const STREAM_BOOTSTRAP: u32 = 5;

/// A uniform number in (0, 1) from 53 random bits.
pub fn uniform01(seed: u32, id: u64, j: u32, stream: u32) -> f64 {
    // the 64-bit id is folded into the 32-bit instance and step words
    let (a, b) =
        noise_words(seed, (id & 0xFFFF_FFFF) as u32 ^ j.wrapping_mul(0x9E37_79B9), (id >> 32) as u32 ^ j, stream);
    let bits = ((a as u64) << 21) ^ (b as u64 >> 11);
    ((bits & ((1u64 << 53) - 1)) as f64 + 0.5) / (1u64 << 53) as f64
}

pub fn mc_uniform(seed: u32, id: u64, j: u32) -> f64 {
    uniform01(seed, id, j, STREAM_MC)
}

/// The jitter that fills a Sobol' coordinate's last 2^-23 (the sequence's f32 resolution).
pub fn sobol_jitter(seed: u32, index: u64, dim: u32) -> f64 {
    uniform01(seed, index, dim, STREAM_SOBOL_JITTER)
}

/// Draw `k` of bootstrap resample `b` (a uniform number in (0, 1)).
pub fn bootstrap_uniform(seed: u32, b: u64, k: u32) -> f64 {
    uniform01(seed, b, k, STREAM_BOOTSTRAP)
}

/// The Latin-hypercube permutation of `n` strata for parameter `j` (Fisher–Yates on counter draws).
pub fn lhs_permutation(seed: u32, j: u32, n: u32) -> Vec<u32> {
    let mut p: Vec<u32> = (0..n).collect();
    for i in (1..n as usize).rev() {
        let r = (uniform01(seed, i as u64, j, STREAM_LHS) * (i + 1) as f64) as usize;
        p.swap(i, r.min(i));
    }
    p
}

/// Standard normal CDF Φ(x), via erfc (W. J. Cody's rational form as in Numerical Recipes' `erfcc`,
/// fractional error < 1.2e-7).
pub fn normal_cdf(x: f64) -> f64 {
    let z = (x / std::f64::consts::SQRT_2).abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    let poly = -z * z - 1.26551223
        + t * (1.00002368
            + t * (0.37409196
                + t * (0.09678418
                    + t * (-0.18628806
                        + t * (0.27886807
                            + t * (-1.13520398 + t * (1.48851587 + t * (-0.82215223 + t * 0.17087277))))))));
    let erfc = t * poly.exp();
    if x >= 0.0 { 1.0 - 0.5 * erfc } else { 0.5 * erfc }
}

/// Inverse standard normal CDF (P. J. Acklam's rational approximation, relative error < 1.15e-9).
/// The coefficients are the published ones, digit for digit.
#[allow(clippy::excessive_precision)]
pub fn normal_quantile(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969683028665376e1,
        2.209460984245205e2,
        -2.759285104469687e2,
        1.383577518672690e2,
        -3.066479806614716e1,
        2.506628277459239,
    ];
    const B: [f64; 5] =
        [-5.447609879822406e1, 1.615858368580409e2, -1.556989798598866e2, 6.680131188771972e1, -1.328068155288572e1];
    const C: [f64; 6] = [
        -7.784894002430293e-3,
        -3.223964580411365e-1,
        -2.400758277161838,
        -2.549732539343734,
        4.374664141464968,
        2.938163982698783,
    ];
    const D: [f64; 4] = [7.784695709041462e-3, 3.224671290700398e-1, 2.445134137142996, 3.754408661907416];
    let p = p.clamp(1e-300, 1.0 - 1e-16);
    let lo = 0.02425;
    if p < lo {
        let q = (-2.0 * p.ln()).sqrt();
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    } else if p <= 1.0 - lo {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    } else {
        let q = (-2.0 * (1.0 - p).ln()).sqrt();
        -(((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    }
}

/// 64-bit FNV-1a of bytes, as hex (a fingerprint, not a security hash).
pub fn fnv1a_hex(bytes: &[u8]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("{h:016x}")
}
