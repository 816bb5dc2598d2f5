//! Axis ticks: numbers as tick labels, the ticks of a grid axis at its cells' centres labelled with
//! its values, and [`Keyed`], a linear axis whose ticks are exactly the given positions.

use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint, Ranged};
use std::ops::Range;

/// A number as a tick label: three significant digits, trailing zeros dropped; powers of ten
/// outside 1e-3 … 1e4.
pub fn tick(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return if v == 0.0 { "0".into() } else { format!("{v}") };
    }
    let mag = v.abs().log10().floor() as i32;
    if !(-3..4).contains(&mag) {
        let s = format!("{v:.2e}");
        let (m, e) = s.split_once('e').unwrap_or((&s, "0"));
        let m = if m.contains('.') { m.trim_end_matches('0').trim_end_matches('.') } else { m };
        return format!("{m}e{e}");
    }
    let decimals = (2 - mag).max(0) as usize;
    let s = format!("{v:.decimals$}");
    if s.contains('.') { s.trim_end_matches('0').trim_end_matches('.').to_string() } else { s }
}

/// The ticks of a grid axis: at the centres of its cells (cell i spans [i, i + 1]), labelled with
/// the axis values themselves; every k-th value when there are more than `max`.
pub fn grid_ticks(values: &[f64], max: usize) -> Vec<(f64, String)> {
    let step = values.len().div_ceil(max.max(1)).max(1);
    values.iter().enumerate().filter(|(i, _)| i % step == 0).map(|(i, v)| (i as f64 + 0.5, tick(*v))).collect()
}

/// Whether the values step by a constant factor (a logarithmic axis) rather than a constant difference.
pub fn is_geometric(values: &[f64]) -> bool {
    if values.len() < 3 || values.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
        return false;
    }
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-6 * a.abs().max(b.abs());
    let (r0, d0) = (values[1] / values[0], values[1] - values[0]);
    values.windows(2).all(|w| close(w[1] / w[0], r0)) && !values.windows(2).all(|w| close(w[1] - w[0], d0))
}

/// Round values over [lo, hi] on a logarithmic axis: the densest of the mantissa sets (1-2-5, then
/// 1-1.5-2-3-5-7, then every digit) with at most `max` ticks, each decade's 1 always among them (so a
/// ratio axis through 1 labels 1); only decades over more than two decades.
pub fn log_round_values(lo: f64, hi: f64, max: usize) -> Vec<f64> {
    let sets: [&[f64]; 4] =
        [&[1.0], &[1.0, 2.0, 5.0], &[1.0, 1.5, 2.0, 3.0, 5.0, 7.0], &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0]];
    let within = |set: &[f64]| -> Vec<f64> {
        let mut v = Vec::new();
        for d in (lo.log10().floor() as i32 - 1)..=(hi.log10().ceil() as i32) {
            for m in set {
                // m·10^d from its digits, so that 0.7 prints as 0.7
                let x: f64 = format!("{m}e{d}").parse().expect("a number");
                if x >= lo * (1.0 - 1e-9) && x <= hi * (1.0 + 1e-9) {
                    v.push(x);
                }
            }
        }
        v
    };
    let mut best = within(sets[0]);
    if (hi / lo).log10() <= 2.0 {
        for set in &sets[1..] {
            let v = within(set);
            if v.len() <= max.max(2) {
                best = v;
            }
        }
    }
    best
}

/// The ticks of a grid axis (cell i spans [i, i + 1], its value at the centre) at round values
/// that include the reference: 1-2-5 multiples on a linear axis ([`nice_ticks`]), round mantissas on
/// a logarithmic one ([`log_round_values`]: 1 on a ratio axis through 1), each placed between the
/// cells whose values bracket it (in the logarithm on a logarithmic axis). Ticks closer than 0.6 of
/// the mean spacing are thinned, the later one dropped (1 kept). Unordered or single values: [`grid_ticks`].
pub fn round_grid_ticks(values: &[f64], max: usize) -> Vec<(f64, String)> {
    let n = values.len();
    let increasing = values.windows(2).all(|w| w[1] > w[0]);
    if n < 2 || !increasing || values.iter().any(|v| !v.is_finite()) {
        return grid_ticks(values, max);
    }
    let log = is_geometric(values);
    let (lo, hi) = (values[0], values[n - 1]);
    let round: Vec<f64> =
        if log { log_round_values(lo, hi, max) } else { nice_ticks(lo, hi, max).into_iter().map(|t| t.0).collect() };
    let f = |x: f64| if log { x.ln() } else { x };
    let at = |t: f64| -> f64 {
        let i = values.windows(2).position(|w| t <= w[1] * (1.0 + 1e-12)).unwrap_or(n - 2);
        let frac = ((f(t) - f(values[i])) / (f(values[i + 1]) - f(values[i]))).clamp(0.0, 1.0);
        i as f64 + 0.5 + frac
    };
    let mut ticks: Vec<(f64, f64)> =
        round.iter().map(|&t| (at(t), if t.abs() < 1e-12 * hi.abs().max(1.0) { 0.0 } else { t })).collect();
    let min_gap = 0.6 * (n as f64 - 1.0) / (max.max(2) - 1) as f64;
    let keep = |t: f64| (t - 1.0).abs() < 1e-12;
    let mut out: Vec<(f64, f64)> = Vec::new();
    for t in ticks.drain(..) {
        match out.last() {
            Some(prev) if t.0 - prev.0 < min_gap => {
                if keep(t.1) && !keep(prev.1) {
                    out.pop();
                    out.push(t);
                }
            }
            _ => out.push(t),
        }
    }
    if out.len() < 2 {
        return grid_ticks(values, max);
    }
    out.into_iter().map(|(p, v)| (p, tick(v))).collect()
}

/// The label a tick position gets (empty off the ticks): what the chart prints there.
pub fn tick_label(ticks: &[(f64, String)], at: f64) -> String {
    ticks.iter().find(|(p, _)| (p - at).abs() < 1e-9).map(|(_, s)| s.clone()).unwrap_or_default()
}

/// "Nice" ticks over [lo, hi]: multiples of 1, 2 or 5 × 10^k, at most about `max` of them.
pub fn nice_ticks(lo: f64, hi: f64, max: usize) -> Vec<(f64, String)> {
    if hi.partial_cmp(&lo) != Some(std::cmp::Ordering::Greater) || !lo.is_finite() || !hi.is_finite() {
        return vec![(lo, tick(lo))];
    }
    let raw = (hi - lo) / max.max(2) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0].iter().map(|m| m * mag).find(|s| *s >= raw).unwrap_or(10.0 * mag);
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    // a tick's label from its multiple (no float noise: 0.30000000000000004 prints as 0.3)
    (first..=last).map(|k| k as f64 * step).map(|v| (v, tick(if v.abs() < step * 1e-9 { 0.0 } else { v }))).collect()
}

/// 1-2-5 ticks of each decade between lo and hi (log10 units), at most about eight.
pub fn decade_ticks(lo: f64, hi: f64) -> Vec<f64> {
    let steps: &[f64] = if hi - lo > 4.0 {
        &[1.0]
    } else if hi - lo > 2.0 {
        &[1.0, 3.0]
    } else {
        &[1.0, 2.0, 5.0]
    };
    let mut t = Vec::new();
    for d in (lo.floor() as i32)..=(hi.ceil() as i32) {
        for s in steps {
            let u = (s * 10f64.powi(d)).log10();
            if u >= lo - 1e-9 && u <= hi + 1e-9 {
                t.push(u);
            }
        }
    }
    t
}

/// A linear axis over `range` whose ticks (and mesh lines) are exactly `keys`.
pub struct Keyed {
    pub range: Range<f64>,
    pub keys: Vec<f64>,
}

impl Keyed {
    pub fn new(range: Range<f64>, ticks: &[(f64, String)]) -> Keyed {
        Keyed { range, keys: ticks.iter().map(|t| t.0).collect() }
    }
}

impl Ranged for Keyed {
    type FormatOption = DefaultFormatting;
    type ValueType = f64;

    fn map(&self, v: &f64, limit: (i32, i32)) -> i32 {
        let (lo, hi) = (self.range.start, self.range.end);
        if hi == lo {
            return (limit.0 + limit.1) / 2;
        }
        let t = (v - lo) / (hi - lo);
        limit.0 + ((limit.1 - limit.0) as f64 * t + 1e-3).floor() as i32
    }

    fn key_points<Hint: KeyPointHint>(&self, _hint: Hint) -> Vec<f64> {
        self.keys.clone()
    }

    fn range(&self) -> Range<f64> {
        self.range.clone()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_ticks_sit_at_the_cell_centres_and_read_the_axis_values() {
        let t = grid_ticks(&[0.0, 0.5, 1.0], 6);
        let at: Vec<String> = [0.5, 1.5, 2.5, 1.0].iter().map(|p| tick_label(&t, *p)).collect();
        assert_eq!(at, ["0", "0.5", "1", ""]);
        let t = grid_ticks(&[0.8, 1.0, 1.25], 6);
        assert_eq!(t.iter().map(|x| x.1.as_str()).collect::<Vec<_>>(), ["0.8", "1", "1.25"]);
        // more values than labels: every k-th, each at its own cell
        let v: Vec<f64> = (0..21).map(|k| k as f64 * 0.05).collect();
        let t = grid_ticks(&v, 6);
        assert_eq!(t.iter().map(|x| x.1.as_str()).collect::<Vec<_>>(), ["0", "0.2", "0.4", "0.6", "0.8", "1"]);
        assert_eq!(t[1].0, 4.5);
    }

    #[test]
    fn grid_ticks_sit_at_round_values_that_include_the_reference() {
        let log: Vec<f64> = (0..21).map(|k| 0.5 * 4f64.powf(k as f64 / 20.0)).collect();
        let t = round_grid_ticks(&log, 6);
        assert_eq!(t.iter().map(|x| x.1.as_str()).collect::<Vec<_>>(), ["0.5", "0.7", "1", "1.5", "2"]);
        // 1 is the centre of cell 10 (its value, 0.5·4^(10/20) = 1), the ends the ends' centres
        assert!((t[2].0 - 10.5).abs() < 1e-9 && (t[0].0 - 0.5).abs() < 1e-9 && (t[4].0 - 20.5).abs() < 1e-9);
        // 0.7 between cells 4 (0.659) and 5 (0.707), in the logarithm
        let want = 4.5 + (0.7f64 / log[4]).ln() / (log[5] / log[4]).ln();
        assert!((t[1].0 - want).abs() < 1e-9, "{} vs {want}", t[1].0);
        let seven: Vec<f64> = (0..7).map(|k| 0.5 * 4f64.powf(k as f64 / 6.0)).collect();
        assert_eq!(
            round_grid_ticks(&seven, 6).iter().map(|x| x.1.as_str()).collect::<Vec<_>>(),
            ["0.5", "0.7", "1", "1.5", "2"]
        );
        // a linear axis: 1-2-5 multiples, zero as "0" (never "-0")
        let lin: Vec<f64> = (0..13).map(|k| -1.5 + 0.25 * k as f64).collect();
        let t = round_grid_ticks(&lin, 6);
        assert_eq!(t.iter().map(|x| x.1.as_str()).collect::<Vec<_>>(), ["-1.5", "-1", "-0.5", "0", "0.5", "1", "1.5"]);
        // an axis dense near zero keeps its labels apart
        let dense = [-150.0, -100.0, -30.0, -20.0, -10.0, -5.0, 0.0, 5.0, 10.0, 20.0, 30.0, 100.0, 150.0];
        let t = round_grid_ticks(&dense, 6);
        assert!(t.windows(2).all(|w| w[1].0 - w[0].0 >= 0.6 * 12.0 / 5.0), "{t:?}");
        assert!(t.iter().any(|x| x.1 == "0"), "{t:?}");
    }

    #[test]
    fn nice_ticks_step_by_one_two_or_five() {
        let t: Vec<String> = nice_ticks(-0.03, 1.04, 6).into_iter().map(|t| t.1).collect();
        assert_eq!(t, ["0", "0.2", "0.4", "0.6", "0.8", "1"]);
        let t: Vec<String> = nice_ticks(-66.0, 424.0, 7).into_iter().map(|t| t.1).collect();
        assert_eq!(t, ["0", "100", "200", "300", "400"]);
    }

    #[test]
    fn tick_labels_keep_three_significant_digits() {
        let got: Vec<String> = [0.5946, 150.0, 12.34, 0.0896, 2.0, 1e-5, 25000.0].iter().map(|v| tick(*v)).collect();
        assert_eq!(got, ["0.595", "150", "12.3", "0.0896", "2", "1e-5", "2.5e4"]);
    }
}
