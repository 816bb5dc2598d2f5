//! Comparing two engines' outcomes metric by metric, each against its stated tolerance.
//!
//! A metric agrees when `|a − b| ≤ abs + rel·|b|` (b the reference, the f64 CPU). NaN equals NaN
//! (a window neither instance reached). Divergence flags must be equal unless the reference instance
//! came within `DIVERGENCE_MARGIN` of a bound: there f32 rounding may decide which side it falls.
//!
//! An instance that diverges runs away: from the moment it leaves the operating region, rounding
//! differences grow exponentially, and two correct implementations reach the bound at different times
//! with different RMS and maximum errors on the way. For instances that diverge on both engines only
//! the steady-state windows completed before divergence, and settled on the reference, are held to
//! the tolerance (a window already in a limit cycle is on the chaotic part of the way: a saturated
//! pure-integrator run at the current limit, whose f32 and f64 estimates part by 1 rad/s within
//! 0.6 s, is the case that showed it); their divergence
//! times and run-away accumulators are reported (largest difference) but not judged.
//!
//! The same holds for an instance on which the observer has failed without crossing a bound (a class
//! other than settled, or a steady-state error above `FAILED_LEVEL_PCT` on the reference: the
//! estimate wanders, often chaotically, and the f32 CPU twin departs from f64 as much as the GPU
//! does). Such an instance is judged by its class only: the engine under test must not settle with an
//! error below half that level.
//!
//! More generally, where the f32 CPU twin (the GPU's arithmetic, in Rust) itself leaves a tolerance
//! against f64, no f32 implementation can be held to it: such a rounding-sensitive instance (a poorly
//! damped limit cycle, a run-away's last windows) is judged by its divergence flag only, and listed.
//!
//! The outcome class (settled, limit_cycle, runaway, tripped, no_handover, start_failed) must be
//! the reference's exactly, except where the f32 twin itself gives another class (listed: f32
//! rounding decides there, e.g. a ripple at the level) or the divergence flags may differ near a bound.

use crate::model::{Outcome, OutcomeClass, Replay};
use crate::params::{self, Config, ConfigError, ControlMode};
use serde::Serialize;

/// One metric's tolerance.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Tolerance {
    pub metric: &'static str,
    pub unit: &'static str,
    pub abs: f64,
    pub rel: f64,
    /// Judged also for instances that diverge (the windows completed before divergence).
    pub judged_when_diverged: bool,
}

/// The tolerances of the f32 engines (cpu-f32, gpu) against the f64 reference, as the results column
/// table states them (`study::results`: each column's `tol`, and the per-window families). Steady-state
/// errors: 0.02 percentage points plus 5 % of the value — below 0.4 % error that is 0.02 points; instances
/// with errors of several % run through limit cycles, and a window's mean then depends on the cycle's
/// phase at the window's edges, which f32 rounding shifts (measured: 3.10 % vs 3.00 % in one window); T̂_r within 0.5 %; RMS and maxima within 2 %
/// plus a floor of 0.02 rad/s; flux errors within 2 % plus 1 mWb; divergence time within 50 ms plus 5 %;
/// the hand-over time within 2 ms (an I-f release, or the |ω̂| threshold, may fall a few samples apart
/// in f32).
pub fn tolerances() -> Vec<Tolerance> {
    use crate::study::results::{END_COLUMNS, METRIC_COLUMNS, WINDOW_METRICS};
    let windows = WINDOW_METRICS.iter().map(|w| Tolerance {
        metric: w.name,
        unit: if w.of == "mean |ω*|" { "%" } else { "% of rated speed" },
        abs: w.tol.abs,
        rel: w.tol.rel,
        judged_when_diverged: w.tol.judged_when_diverged,
    });
    let columns = METRIC_COLUMNS.iter().chain(END_COLUMNS).filter_map(|c| {
        c.tol.map(|t| Tolerance {
            metric: c.name,
            unit: c.unit,
            abs: t.abs,
            rel: t.rel,
            judged_when_diverged: t.judged_when_diverged,
        })
    });
    windows.chain(columns).collect()
}

/// A steady-state error (speed or estimation, worst window) above which the observer has failed:
/// 25× the paper's 0.2 % claim. Such instances sit in limit cycles or wander; their f32 runs depart from
/// f64 by the cycle's phase (measured: a 9.7 % instance whose error maximum differed by 1 rad/s).
pub const FAILED_LEVEL_PCT: f64 = 5.0;

/// Worst steady-state error of an outcome (NaN-free max of speed and estimation errors).
fn worst_ss(o: &Outcome) -> f64 {
    [o.ss_speed_err_max_pct, o.ss_est_err_max_pct].into_iter().filter(|x| x.is_finite()).fold(0.0, f64::max)
}

/// A reference instance whose peak bound ratio lies within this fraction of 1 may diverge on one
/// engine and not on the other.
pub const DIVERGENCE_MARGIN: f64 = 0.02;

/// The values of a metric in an outcome: one per steady-state window for a window family, else the
/// results column's own value (the same function that writes results.csv).
fn values(o: &Outcome, metric: &str) -> Vec<f64> {
    use crate::study::results::{Cell, END_COLUMNS, METRIC_COLUMNS, Value, WINDOW_METRICS};
    if let Some(w) = WINDOW_METRICS.iter().find(|w| w.name == metric) {
        return o.windows.iter().map(w.value).collect();
    }
    match METRIC_COLUMNS.iter().chain(END_COLUMNS).find(|c| c.name == metric).map(|c| &c.value) {
        Some(Value::Outcome(f)) => match f(o) {
            Cell::Float(x) => vec![x],
            Cell::Int(i) => vec![i as f64],
            Cell::Bool(b) => vec![b as u8 as f64],
            Cell::Text(_) => Vec::new(),
        },
        _ => Vec::new(),
    }
}

/// The per-metric summary of a comparison.
#[derive(Clone, Debug, Serialize)]
pub struct MetricReport {
    pub metric: &'static str,
    pub unit: &'static str,
    pub abs_tol: f64,
    pub rel_tol: f64,
    /// Largest |a − b| over the compared instances.
    pub max_diff: f64,
    /// Instances with at least one value outside the tolerance.
    pub outside: usize,
    /// Instance index of the largest difference.
    pub worst_instance: Option<usize>,
    /// The first instances outside the tolerance (at most 8).
    pub outside_instances: Vec<usize>,
    /// Largest difference among diverged or failed instances, where this metric is reported, not judged.
    pub max_diff_diverged_unjudged: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct VerifyReport {
    pub instances: usize,
    /// The reference's outcome classes: (class, instances).
    pub classes: Vec<(&'static str, usize)>,
    /// Instances compared metric by metric (both diverged or both not).
    pub compared: usize,
    pub metrics: Vec<MetricReport>,
    /// Divergence flags that differ although the reference was not near a bound.
    pub divergence_mismatches: Vec<usize>,
    /// Flags that differ with the reference within the margin of a bound (allowed).
    pub divergence_near_bound: Vec<usize>,
    /// Instances where the observer failed on the reference (error > FAILED_LEVEL_PCT), judged by class.
    pub failed_on_reference: usize,
    /// Of those, instances where the engine under test did not fail (error ≤ half the level).
    pub failure_class_mismatches: Vec<usize>,
    /// Instances on which the f32 CPU twin itself leaves the tolerance (judged by divergence only).
    pub rounding_sensitive: Vec<usize>,
    /// Instances whose outcome class differs from the reference's (where the twin's does not).
    pub outcome_mismatches: Vec<usize>,
    /// Instances whose class differs where the f32 twin's too differs from the reference's (allowed).
    pub outcome_twin_differs: Vec<usize>,
    /// Classes that differ only in windows whose verdict lay within `DIVERGENCE_MARGIN` of a class
    /// rule's threshold on either engine (`classify::threshold_margin`): allowed, as a bound's.
    pub outcome_near_threshold: Vec<usize>,
    pub pass: bool,
}

/// One metric of one instance against the reference: (outside the tolerance, largest difference).
/// NaN equals NaN (a window neither reached); for a diverged instance a window only one engine
/// reached is skipped.
fn judge(r: &Outcome, t: &Outcome, tol: &Tolerance) -> (bool, f64) {
    let (rv, tv) = (values(r, tol.metric), values(t, tol.metric));
    let mut bad = rv.len() != tv.len();
    let mut worst: f64 = 0.0;
    // a diverged run's window is held to the tolerance only where the reference settled in it: a
    // window already in a limit cycle or running away is on the chaotic part of the way
    let window = crate::study::results::WINDOW_METRICS.iter().any(|w| w.name == tol.metric);
    let unsettled = |w: usize| window && r.windows.get(w).is_some_and(|x| x.verdict != Some(OutcomeClass::Settled));
    for (w, (a, b)) in tv.iter().zip(&rv).enumerate() {
        if (a.is_nan() && b.is_nan()) || (r.diverged && (a.is_nan() || b.is_nan() || unsettled(w))) {
            continue;
        }
        let d = (a - b).abs();
        if d.is_nan() || d > tol.abs + tol.rel * b.abs() {
            bad = true;
        }
        worst = worst.max(if d.is_nan() { f64::INFINITY } else { d });
    }
    (bad, worst)
}

/// Whether the f32 CPU twin itself leaves the tolerance on instance (r, twin): then f32 arithmetic
/// cannot meet it there, whatever the shader does.
fn rounding_sensitive(r: &Outcome, twin: &Outcome, tolerances: &[Tolerance]) -> bool {
    r.diverged != twin.diverged
        || tolerances.iter().filter(|t| !r.diverged || t.judged_when_diverged).any(|t| judge(r, twin, t).0)
}

/// Both engines failed, and the f32 CPU twin's own failure came at another time than the reference's
/// (outside the divergence-time tolerance): f32 rounding decides how the failure runs, and the class
/// it ends in (a trip or a run-away, say) is not the shader's to match. (A pure integrator on a
/// saturating machine in the batch: f32 and f64 part by 1 rad/s in ω̂ at 1.03 s; the twin trips at
/// 1.74 s, the reference at 1.97 s, the GPU runs away.)
fn failure_timed_by_rounding(r: &Outcome, t: &Outcome, twin: &Outcome, tolerances: &[Tolerance]) -> bool {
    let failed = |o: &Outcome| o.outcome != OutcomeClass::Settled;
    failed(r)
        && failed(t)
        && r.diverged
        && twin.diverged
        && tolerances.iter().find(|x| x.metric == "diverged_at_s").is_some_and(|tol| judge(r, twin, tol).0)
}

/// Compares `test` against `reference`, instance by instance. With `twin` (the f32 CPU engine on
/// the same instances), an instance on which the twin itself leaves the tolerance is rounding-sensitive:
/// it is judged by its divergence flag only, and counted.
pub fn compare(reference: &[Outcome], test: &[Outcome], twin: Option<&[Outcome]>) -> VerifyReport {
    let tolerances = tolerances();
    let mut metrics: Vec<MetricReport> = tolerances
        .iter()
        .map(|t| MetricReport {
            metric: t.metric,
            unit: t.unit,
            abs_tol: t.abs,
            rel_tol: t.rel,
            max_diff: 0.0,
            outside: 0,
            worst_instance: None,
            outside_instances: Vec::new(),
            max_diff_diverged_unjudged: 0.0,
        })
        .collect();
    let (mut mismatch, mut near, mut compared) = (Vec::new(), Vec::new(), 0);
    let (mut failed, mut class_mismatch, mut sensitive) = (0, Vec::new(), Vec::new());
    let (mut outcome_mismatch, mut outcome_twin, mut outcome_near) = (Vec::new(), Vec::new(), Vec::new());
    for (n, (r, t)) in reference.iter().zip(test).enumerate() {
        let near_bound = (r.peak_bound_ratio - 1.0).abs() <= DIVERGENCE_MARGIN
            || (t.peak_bound_ratio - 1.0).abs() <= DIVERGENCE_MARGIN;
        let near_rule = near_threshold(r, t);
        if r.outcome != t.outcome {
            if twin.is_some_and(|tw| tw[n].outcome != r.outcome || failure_timed_by_rounding(r, t, &tw[n], &tolerances))
            {
                outcome_twin.push(n);
            } else if near_rule {
                outcome_near.push(n);
            } else if !(near_bound && r.diverged != t.diverged) {
                outcome_mismatch.push(n);
            }
        }
        if r.diverged != t.diverged {
            if near_bound || near_rule {
                near.push(n);
            } else {
                mismatch.push(n);
            }
            continue;
        }
        compared += 1;
        let failed_here = !r.diverged && (r.outcome != OutcomeClass::Settled || worst_ss(r) > FAILED_LEVEL_PCT);
        if failed_here {
            failed += 1;
            if t.outcome == OutcomeClass::Settled && worst_ss(t) <= FAILED_LEVEL_PCT / 2.0 {
                class_mismatch.push(n);
            }
        }
        let sensitive_here = !failed_here && twin.is_some_and(|tw| rounding_sensitive(r, &tw[n], &tolerances));
        if sensitive_here {
            sensitive.push(n);
        }
        for (m, tol) in metrics.iter_mut().zip(&tolerances) {
            let (bad, d) = judge(r, t, tol);
            if failed_here || sensitive_here || (r.diverged && !tol.judged_when_diverged) {
                if d.is_finite() {
                    m.max_diff_diverged_unjudged = m.max_diff_diverged_unjudged.max(d);
                }
                continue;
            }
            if d > m.max_diff || m.worst_instance.is_none() && d > 0.0 {
                m.max_diff = m.max_diff.max(d);
                m.worst_instance = Some(n);
            }
            if bad {
                m.outside += 1;
                if m.outside_instances.len() < 8 {
                    m.outside_instances.push(n);
                }
            }
        }
    }
    let pass = mismatch.is_empty()
        && class_mismatch.is_empty()
        && outcome_mismatch.is_empty()
        && metrics.iter().all(|m| m.outside == 0);
    let classes =
        OutcomeClass::ALL.iter().map(|c| (c.name(), reference.iter().filter(|o| o.outcome == *c).count())).collect();
    VerifyReport {
        instances: reference.len(),
        classes,
        compared,
        metrics,
        divergence_mismatches: mismatch,
        divergence_near_bound: near,
        failed_on_reference: failed,
        failure_class_mismatches: class_mismatch,
        rounding_sensitive: sensitive,
        outcome_mismatches: outcome_mismatch,
        outcome_twin_differs: outcome_twin,
        outcome_near_threshold: outcome_near,
        pass,
    }
}

/// The two runs stopped alike and every window whose verdict differs lay within `DIVERGENCE_MARGIN`
/// of a class rule's threshold on one of them: which side it falls rounding may decide.
fn near_threshold(r: &Outcome, t: &Outcome) -> bool {
    if r.stop != t.stop || r.windows.len() != t.windows.len() {
        return false;
    }
    let differing: Vec<(&crate::model::WindowMetrics, &crate::model::WindowMetrics)> =
        r.windows.iter().zip(&t.windows).filter(|(a, b)| a.verdict != b.verdict).collect();
    !differing.is_empty() && differing.iter().all(|(a, b)| a.margin.min(b.margin) <= DIVERGENCE_MARGIN)
}

impl VerifyReport {
    /// The human-readable table `mrasweep verify` prints.
    pub fn table(&self) -> String {
        let mut s = format!(
            "{:<22} {:>12} {:>20} {:>8} {:>22}\n",
            "metric", "max |Δ|", "tolerance", "outside", "diverged/failed (not judged)"
        );
        for m in &self.metrics {
            let unjudged = if m.max_diff_diverged_unjudged > 0.0 {
                format!("{:.4e}", m.max_diff_diverged_unjudged)
            } else {
                "—".into()
            };
            s += &format!(
                "{:<22} {:>12.4e} {:>20} {:>8} {:>22}\n",
                m.metric,
                m.max_diff,
                format!("{} {} + {} %", m.abs_tol, m.unit, m.rel_tol * 100.0),
                m.outside,
                unjudged
            );
        }
        s += &format!(
            "divergence flags: {} differ away from a bound, {} differ within {} % of a bound (allowed)\n",
            self.divergence_mismatches.len(),
            self.divergence_near_bound.len(),
            DIVERGENCE_MARGIN * 100.0
        );
        s += &format!(
            "failed observers (error > {FAILED_LEVEL_PCT} % on the reference, judged by class): {}, of which {} not failed under test\n",
            self.failed_on_reference,
            self.failure_class_mismatches.len()
        );
        s += &format!(
            "rounding-sensitive (the f32 CPU twin too leaves the tolerance; judged by divergence only): {} {:?}\n",
            self.rounding_sensitive.len(),
            self.rounding_sensitive
        );
        let counts: Vec<String> = self.classes.iter().map(|(c, n)| format!("{c} {n}")).collect();
        s += &format!(
            "outcome classes on the reference: {}; {} differ from the reference {:?}; {} differ where the f32 CPU twin's class or its failure's time differs too (allowed) {:?}; {} differ where a window's quantity lay within {} % of a rule's threshold (allowed) {:?}\n",
            counts.join(", "),
            self.outcome_mismatches.len(),
            self.outcome_mismatches,
            self.outcome_twin_differs.len(),
            self.outcome_twin_differs,
            self.outcome_near_threshold.len(),
            DIVERGENCE_MARGIN * 100.0,
            self.outcome_near_threshold
        );
        s += &format!(
            "{}: {} instances, {} compared metric by metric\n",
            if self.pass { "PASS" } else { "FAIL" },
            self.instances,
            self.compared
        );
        s
    }
}

/// Discrete choices the verification batch holds fixed, and why.
pub const PINNED: &[(&str, &str, &str)] = &[(
    "observer.speed_pole_auto",
    "true",
    "the pole rule keeps compensated integrators stable (docs/method.md §3.4); without it most compensated instances diverge and little is compared",
)];

/// Every discrete choice the parameter catalogue lists — each enumeration's names and each switch's
/// true/false — but the [`PINNED`] ones. A new integrator, compensation, T_r law, start-up aid,
/// controller mode or switch enters the verification batch by being in the catalogue.
pub fn discrete_choices() -> Vec<(&'static str, Vec<String>)> {
    use crate::params::spec::{Kind, SPECS};
    SPECS
        .iter()
        .filter(|s| !PINNED.iter().any(|p| p.0 == s.path) && s.path != OBSERVER_KIND)
        .filter_map(|s| match s.kind {
            Kind::Enum(names) => Some((s.path, names.iter().map(|n| n.to_string()).collect())),
            Kind::Bool => Some((s.path, vec!["true".into(), "false".into()])),
            _ => None,
        })
        .collect()
}

/// The observer is not a covering-array choice: the rows are the MRAS's, and the other observers
/// take every third instance after the first pass, in turn ([`verification_batch`]).
const OBSERVER_KIND: &str = "observer.kind";

/// The observers beside the MRAS, in the order the batch gives them instances.
const OTHER_OBSERVERS: [&str; 3] = ["reduced_order", "full_order_kubota", "full_order_stabilised"];

/// The sensorless combinations every batch holds whole (a strength-3 core): each integrator × start-up
/// aid × neuron compensation with `controller.mode = sensorless`.
const CORE: [&str; 4] = ["controller.mode", "observer.integrator", "controller.startup", "observer.neuron_comp"];

/// A covering array of strength 2 over choices of `sizes` values: rows of value indices such that
/// every pair of values of two choices appears in some row. Greedy and deterministic (AETG-like):
/// the `seeds` (partial rows) come first; then each new row starts from the first pair not yet
/// covered. Every open entry takes the value that covers the most uncovered pairs with the entries
/// fixed so far (ties: the lowest index).
pub fn covering_rows(sizes: &[usize], seeds: &[Vec<Option<usize>>]) -> Vec<Vec<usize>> {
    let k = sizes.len();
    let mut uncovered: std::collections::BTreeSet<(usize, usize, usize, usize)> = std::collections::BTreeSet::new();
    for a in 0..k {
        for b in a + 1..k {
            for x in 0..sizes[a] {
                for y in 0..sizes[b] {
                    uncovered.insert((a, x, b, y));
                }
            }
        }
    }
    let mut rows = Vec::new();
    let mut seeds = seeds.iter();
    loop {
        let mut row: Vec<Option<usize>> = match seeds.next() {
            Some(s) => s.clone(),
            None => {
                let Some(&(a, x, b, y)) = uncovered.iter().next() else { break };
                let mut r = vec![None; k];
                r[a] = Some(x);
                r[b] = Some(y);
                r
            }
        };
        for c in 0..k {
            if row[c].is_some() {
                continue;
            }
            let gain = |v: usize| {
                (0..k)
                    .filter_map(|d| row[d].map(|w| (d, w)))
                    .filter(|&(d, w)| {
                        let key = if d < c { (d, w, c, v) } else { (c, v, d, w) };
                        uncovered.contains(&key)
                    })
                    .count()
            };
            let best = (0..sizes[c]).max_by_key(|&v| (gain(v), std::cmp::Reverse(v))).expect("a choice has values");
            row[c] = Some(best);
        }
        let row: Vec<usize> = row.into_iter().map(|v| v.expect("filled")).collect();
        for a in 0..k {
            for b in a + 1..k {
                uncovered.remove(&(a, row[a], b, row[b]));
            }
        }
        rows.push(row);
    }
    rows
}

/// The verification batch: `n` instances of the paper scenario over every discrete choice of the
/// catalogue ([`discrete_choices`]): instance i takes row i mod R of a covering array
/// ([`covering_rows`]) whose first rows are the sensorless integrator × start-up × compensation
/// core, so every value and every pair of values of two choices appears; DC offsets 0–1 V (none on a
/// reconstructed voltage), T̂_r0/T_r 0.5–2, a quarter with sensor noise, a quarter with per-phase
/// current-sensor errors, a sixth with the rotor at 100 °C, a fifth with one sample of computation
/// delay. (Switches such as `machine.saturation` and `inverter.ripple_band` are catalogue choices:
/// the covering array takes both of their values.)
pub fn verification_batch(n: usize) -> Result<Vec<Config>, ConfigError> {
    let choices = discrete_choices();
    let sizes: Vec<usize> = choices.iter().map(|c| c.1.len()).collect();
    let at = |path: &str| choices.iter().position(|c| c.0 == path);
    let value = |path: &str, v: &str| at(path).and_then(|j| choices[j].1.iter().position(|x| x == v));
    // the core: every combination of the last three CORE choices, sensorless
    let mut seeds: Vec<Vec<Option<usize>>> = vec![vec![None; choices.len()]];
    if let (Some(mode), Some(sensorless)) = (at(CORE[0]), value(CORE[0], "sensorless")) {
        seeds[0][mode] = Some(sensorless);
    }
    for path in &CORE[1..] {
        let Some(j) = at(path) else { continue };
        seeds = seeds
            .into_iter()
            .flat_map(|s| {
                (0..sizes[j]).map(move |v| {
                    let mut s = s.clone();
                    s[j] = Some(v);
                    s
                })
            })
            .collect();
    }
    let rows = covering_rows(&sizes, &seeds);
    let offsets = [0.0, 0.25, 0.5, 1.0];
    let ratios = [0.5, 0.8, 1.0, 1.25, 2.0];
    (0..n)
        .map(|i| {
            let offset = offsets[(i / 48) % 4];
            let noisy = i % 4 == 1;
            let row = &rows[i % rows.len()];
            let mut sets: Vec<String> =
                choices.iter().zip(row).map(|((path, values), &v)| format!("{path}={}", values[v])).collect();
            sets.extend(PINNED.iter().map(|(path, value, _)| format!("{path}={value}")));
            // the first pass through the rows is the MRAS's (it holds every pair of its settings);
            // after it every third instance runs the reduced-order observer on the row's settings,
            // its MRAS-only ones at their "none" (it has no T_r law, integrator chain or second flux)
            let other = i >= rows.len() && i % 3 == 1;
            let kind = if other { OTHER_OBSERVERS[(i / 3) % OTHER_OBSERVERS.len()] } else { "mras" };
            sets.push(format!("observer.kind={kind}"));
            if other {
                for s in sets.iter_mut() {
                    for (path, none) in params::validate::MRAS_ONLY {
                        if s.starts_with(&format!("{path}=")) {
                            *s = format!("{path}={none}");
                        }
                    }
                }
            }
            // a reconstructed voltage has no voltage sensors, so none of their errors
            let sensed = !sets.iter().any(|s| s == "sensors.voltage=reconstructed");
            let (offset, u_noisy) = if sensed { (offset, noisy) } else { (0.0, false) };
            // every fourth instance has per-phase current-sensor errors, every sixth a hot rotor, every
            // fifth one sample of computation delay
            if i % 4 == 3 {
                sets.extend(["sensors.i_offset_a_a=0.05".into(), "sensors.i_gain_b=1.02".into()]);
            }
            if i % 6 == 2 {
                sets.push("machine.rotor_temp_c=100".into());
            }
            if i % 5 == 1 {
                sets.push("inverter.delay_samples=1".into());
            }
            sets.extend([
                format!("sensors.u_offset_alpha_v={offset}"),
                format!("sensors.u_offset_beta_v={}", offset * 0.5),
                format!("nominal.t_r_hat0_s={}", 0.0896 * ratios[i % 5]),
                "trid.inj_amp_a=0.1".into(),
                "trid.literal_amp_wb=0.02".into(),
                format!("sensors.u_noise_std_v={}", if u_noisy { 0.5 } else { 0.0 }),
                format!("sensors.i_noise_std_a={}", if noisy { 0.005 } else { 0.0 }),
                format!("sim.instance_id={i}"),
                "controller.replay_csv=(built-in ramp)".into(),
            ]);
            Ok(params::load(Some("paper"), None, &sets)?.remove(0).1)
        })
        .collect()
}

/// The replayed voltage of the verification batch's replay instances: a rotating vector ramping from
/// 10 V, 0 Hz to 120 V, 30 Hz over the run, one row per sample.
pub fn replay_ramp(c: &Config) -> Replay {
    let n = crate::model::start_sequence::run_steps(c) as u32;
    let t_s = c.sim.t_s_s;
    let mut angle = 0.0f64;
    (0..n)
        .map(|k| {
            let frac = k as f64 / n as f64;
            let (amp, w) = (10.0 + 110.0 * frac, 2.0 * std::f64::consts::PI * 30.0 * frac);
            angle += w * t_s;
            (k, amp * angle.cos(), amp * angle.sin())
        })
        .collect()
}

/// Whether a configuration replays a voltage sequence.
pub fn replays(c: &Config) -> bool {
    c.controller.mode == ControlMode::Replay
}

#[cfg(test)]
mod tests {
    use super::covering_rows;

    #[test]
    fn covering_rows_cover_every_pair_and_keep_the_seeds() {
        let sizes = [3, 2, 4, 2, 5];
        let seeds = vec![vec![Some(2), None, Some(3), None, None], vec![None, Some(1), None, None, Some(4)]];
        let rows = covering_rows(&sizes, &seeds);
        assert_eq!((rows[0][0], rows[0][2]), (2, 3));
        assert_eq!((rows[1][1], rows[1][4]), (1, 4));
        for a in 0..sizes.len() {
            for b in a + 1..sizes.len() {
                for x in 0..sizes[a] {
                    for y in 0..sizes[b] {
                        assert!(rows.iter().any(|r| r[a] == x && r[b] == y), "({a}={x}, {b}={y}) missing");
                    }
                }
            }
        }
        // a product of the two largest (5 × 4) is the least any covering array needs; greedy stays near it
        assert!(rows.len() >= 20 && rows.len() <= 30, "{} rows", rows.len());
        assert!(rows.iter().all(|r| r.iter().zip(&sizes).all(|(v, n)| v < n)));
    }
}
