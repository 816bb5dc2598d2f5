//! The sampled parameters: each Monte Carlo or sensitivity parameter's distribution, checked where
//! it is read, its (truncated) quantile, and a sensitivity study's design.

// `!(a < b)` on floats is meant: it also refuses NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use super::axes::{ResolvedAxis, check_param};
use super::check::{check_metrics, finite, relative_refused};
use super::error::{StudyError, field};
use super::file::{Dist, McParam, NoiseFactor, StudyFile};
use crate::params::spec::Kind;
use crate::sample::{normal_cdf, normal_quantile};
use crate::sensitivity::Saltelli;
use crate::sensitivity::design::{MAX_FACTORS, MAX_N};

/// A sensitivity study's design: Saltelli's over its parameters and, when the noise is a factor,
/// the noise realisation as the last factor.
#[derive(Clone, Debug)]
pub struct SensitivityPlan {
    pub design: Saltelli,
    /// The factors' names, in design order: the parameters' paths, then `noise_realisation`.
    pub factors: Vec<String>,
    pub noise_factor: bool,
}

/// The name of the noise-realisation factor in sensitivity results.
pub const NOISE_FACTOR: &str = "noise_realisation";

/// The probability interval a (truncated) normal draw inverts, on the side of the mean where it is
/// accurate: `(p_lo, p_hi, mirrored)`; mirrored draws negate z. `None` when the truncation holds no
/// probability mass in f64.
fn truncation(z_lo: f64, z_hi: f64) -> Option<(f64, f64, bool)> {
    // both bounds above the mean: invert the upper tail through Φ(−z), which keeps its digits
    let (p_lo, p_hi, mirrored) = if z_lo > 0.0 {
        (normal_cdf(-z_hi), normal_cdf(-z_lo), true)
    } else {
        (normal_cdf(z_lo), normal_cdf(z_hi), false)
    };
    (p_hi > p_lo && p_hi - p_lo > 1e-300).then_some((p_lo, p_hi, mirrored))
}

/// One Monte Carlo parameter's fields, each checked where it is read.
pub(super) fn check_mc_param(
    section: &str,
    j: usize,
    p: &McParam,
    axes: &[ResolvedAxis],
    earlier: &[McParam],
) -> Result<(), StudyError> {
    let f = format!("{section}.param[{j}]");
    let kind = check_param(&p.param, &format!("{f}.param"))?;
    match kind {
        Some(Kind::Changes { .. }) => {
            return Err(field(
                format!("{f}.param"),
                &p.param,
                "is a list of changes and cannot be drawn: give each whole list in a [[variant]]'s set",
            ));
        }
        Some(Kind::Enum(_)) | Some(Kind::Bool) | Some(Kind::Path) => {
            return Err(field(
                format!("{f}.dist"),
                format!("{:?}", p.dist).to_lowercase(),
                format!(
                    "{} is not a number: a distribution needs a numeric parameter (use an axis with values)",
                    p.param
                ),
            ));
        }
        Some(Kind::Num { integer: true, .. }) => {
            return Err(field(
                format!("{f}.param"),
                &p.param,
                "is an integer and a distribution draws real numbers: give it an axis with values",
            ));
        }
        _ => {}
    }
    if axes.iter().any(|a| a.param == p.param) || earlier.iter().any(|q| q.param == p.param) {
        return Err(field(format!("{f}.param"), &p.param, "varied twice"));
    }
    if p.relative
        && let Some(why) = relative_refused(&p.param)
    {
        return Err(field(format!("{f}.relative"), "true", why));
    }
    for (k, x) in [("min", p.min), ("max", p.max), ("mean", p.mean), ("std", p.std)] {
        if let Some(x) = x {
            finite(&format!("{f}.{k}"), x)?;
        }
    }
    match p.dist {
        Dist::Uniform => {
            let (Some(lo), Some(hi)) = (p.min, p.max) else {
                return Err(field(&f, &p.param, "uniform needs min and max"));
            };
            if !(lo < hi) {
                return Err(field(format!("{f}.min"), lo, format!("empty or reversed range (max = {hi})")));
            }
        }
        Dist::Normal | Dist::Lognormal => {
            let (Some(m), Some(sd)) = (p.mean, p.std) else {
                return Err(field(&f, &p.param, "normal and lognormal need mean and std"));
            };
            if !(sd > 0.0) {
                return Err(field(format!("{f}.std"), sd, "the standard deviation must be > 0"));
            }
            if let (Some(lo), Some(hi)) = (p.min, p.max)
                && !(lo < hi)
            {
                return Err(field(format!("{f}.min"), lo, format!("empty or reversed truncation (max = {hi})")));
            }
            let log = p.dist == Dist::Lognormal;
            for (k, b) in [("min", p.min), ("max", p.max)] {
                if let Some(b) = b
                    && log
                    && b <= 0.0
                {
                    return Err(field(
                        format!("{f}.{k}"),
                        b,
                        "a lognormal draw is > 0: its truncation bounds must be > 0 (or left out)",
                    ));
                }
            }
            let z = |b: f64| ((if log { b.ln() } else { b }) - m) / sd;
            let (z_lo, z_hi) = (p.min.map_or(f64::NEG_INFINITY, z), p.max.map_or(f64::INFINITY, z));
            if truncation(z_lo, z_hi).is_none() {
                return Err(field(
                    format!("{f}.{}", if p.min.is_some() { "min" } else { "max" }),
                    p.min.or(p.max).unwrap_or(f64::NAN),
                    format!(
                        "the truncation lies {:.0} standard deviations from the mean and holds no probability mass in f64: move it or the mean",
                        z_lo.abs().min(z_hi.abs())
                    ),
                ));
            }
        }
    }
    Ok(())
}

/// The value of a checked distribution at probability `u` in (0, 1): its (truncated) quantile.
/// Monte Carlo draws and sensitivity designs both map their unit numbers through it.
pub fn quantile(p: &McParam, u: f64) -> f64 {
    let x = match p.dist {
        Dist::Uniform => p.min.unwrap() + u * (p.max.unwrap() - p.min.unwrap()),
        Dist::Normal | Dist::Lognormal => {
            let log = p.dist == Dist::Lognormal;
            let (m, sd) = (p.mean.unwrap(), p.std.unwrap());
            let z = |b: f64| ((if log { b.ln() } else { b }) - m) / sd;
            let (z_lo, z_hi) = (p.min.map_or(f64::NEG_INFINITY, z), p.max.map_or(f64::INFINITY, z));
            // truncation by inverting the CDF on [Φ(a), Φ(b)] (checked to hold mass at planning)
            let (p_lo, p_hi, mirrored) = truncation(z_lo, z_hi).expect("truncation checked in plan");
            let z = normal_quantile(p_lo + u * (p_hi - p_lo));
            let z = if mirrored { -z } else { z }.clamp(z_lo, z_hi);
            if log { (m + sd * z).exp() } else { m + sd * z }
        }
    };
    // the quantile's last digits must not carry a draw past its bounds
    x.clamp(p.min.unwrap_or(f64::NEG_INFINITY), p.max.unwrap_or(f64::INFINITY))
}

/// `[sensitivity]`'s fields, each checked where it is read; its design.
pub(super) fn check_sensitivity(
    file: &StudyFile,
    axes: &[ResolvedAxis],
) -> Result<Option<SensitivityPlan>, StudyError> {
    let Some(sa) = &file.sensitivity else { return Ok(None) };
    if file.monte_carlo.is_some() {
        return Err(field(
            "sensitivity",
            "[sensitivity] and [monte_carlo]",
            "a study has one sampling design: keep one of them",
        ));
    }
    if let Some(a) = axes.first() {
        return Err(field(
            "axis[0].param",
            &a.param,
            "a sensitivity study has no grid axes (indices are estimated per variant): give the cases as [[variant]]s",
        ));
    }
    if !(4..=MAX_N).contains(&sa.n) || !sa.n.is_power_of_two() {
        return Err(field("sensitivity.n", sa.n, format!("base samples are a power of two from 4 to {MAX_N}")));
    }
    let most = MAX_FACTORS as usize - (sa.noise == NoiseFactor::Factor) as usize;
    if sa.param.is_empty() || sa.param.len() > most {
        return Err(field(
            "sensitivity.param",
            format!("{} parameters", sa.param.len()),
            format!("a design needs 1 to {most} parameters"),
        ));
    }
    for (j, p) in sa.param.iter().enumerate() {
        check_mc_param("sensitivity", j, p, axes, &sa.param[..j])?;
    }
    let metrics = sa.metrics(&file.plot);
    check_metrics(if sa.metrics.is_some() { "sensitivity.metrics" } else { "plot.metrics" }, metrics)?;
    for (m, &c) in &sa.cap {
        let key = format!("sensitivity.cap.{m}");
        if !metrics.contains(m) {
            return Err(field(key, m, format!("is not an analysed metric ({})", metrics.join(", "))));
        }
        finite(&key, c)?;
    }
    if !(10..=100_000).contains(&sa.resamples) {
        return Err(field("sensitivity.resamples", sa.resamples, "needs 10 to 100000 bootstrap resamples"));
    }
    if !(sa.confidence > 0.0 && sa.confidence < 1.0) {
        return Err(field("sensitivity.confidence", sa.confidence, "a confidence level lies in (0, 1), e.g. 0.95"));
    }
    Ok(SensitivityPlan::of(file))
}

impl SensitivityPlan {
    /// The design a study's `[sensitivity]` describes (None without one); the fields are checked
    /// by [`plan`].
    pub fn of(file: &StudyFile) -> Option<Self> {
        let sa = file.sensitivity.as_ref()?;
        let noise_factor = sa.noise == NoiseFactor::Factor;
        let mut factors: Vec<String> = sa.param.iter().map(|p| p.param.clone()).collect();
        if noise_factor {
            factors.push(NOISE_FACTOR.into());
        }
        let design = Saltelli { n: sa.n, k: factors.len() as u32, seed: file.seed };
        Some(SensitivityPlan { design, factors, noise_factor })
    }
}
