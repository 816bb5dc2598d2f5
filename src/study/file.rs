//! The study file (TOML): what varies, how it is sampled, what is plotted.
//!
//! ```toml
//! name = "default"
//! seed = 1
//! [base]                      # a preset plus parameter overrides (paths as `mrasweep params`)
//! preset = "paper"
//! set = { "sim.t_end_s" = 3.0 }
//! [[variant]]                 # a categorical axis of named override bundles
//! name = "paper"
//! set = { "observer.integrator" = "neuron", "trid.method" = "paper" }
//! [[axis]]                    # grid axes: values, linspace or logspace; or string values (categorical)
//! param = "tr_ratio"          # T̂_r0/T_r; also "t_r_actual_s", "u_offset_v" (α and β), any parameter path
//! linspace = [0.5, 2.0, 11]
//! [monte_carlo]
//! n = 1000
//! sampling = "lhs"            # or "random"
//! [[monte_carlo.param]]
//! param = "machine.r_s_ohm"
//! dist = "uniform"            # or "normal" (mean, std, optional min/max truncation), "lognormal"
//! min = 0.8
//! max = 1.2
//! relative = true             # the draw multiplies the base value
//! # or, instead of [monte_carlo], a variance-based sensitivity design (Sobol' indices):
//! # [sensitivity]
//! # n = 1024                  # base samples, a power of two: n·(k + 2) instances per variant
//! # metrics = ["ss_speed_err_max_pct"]   # analysed besides `diverged` (default: plot.metrics)
//! # [[sensitivity.param]]     # the same fields as [[monte_carlo.param]]
//! # adaptive refinement of where an observer breaks, over two grid axes (docs/method.md §10.1):
//! # [refine]
//! # x = "speed_step_rad_s"
//! # y = "scenario.load_final_nm"
//! # fails = ["runaway", "tripped", "limit_cycle", "no_handover"]  # or metric = "…" with above = 0.2
//! # finest_fraction = [0.00390625, 0.00390625]   # or finest_step = [dx, dy] in the axes' units
//! # budget = 20000
//! [plot]
//! metrics = ["ss_speed_err_max_pct"]
//! x = "tr_ratio"
//! y = "u_offset_v"
//! contour = 0.2
//! stator_lines = [0.0, 1.2, -1.2]   # ω_s = k·ω_c on speed × load maps (x speed, y load)
//! ```

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StudyFile {
    pub name: String,
    #[serde(default)]
    pub description: String,
    #[serde(default = "default_seed", deserialize_with = "seed_in_range")]
    pub seed: u32,
    #[serde(default)]
    pub base: Base,
    #[serde(default)]
    pub variant: Vec<Variant>,
    #[serde(default)]
    pub axis: Vec<Axis>,
    #[serde(default)]
    pub monte_carlo: Option<MonteCarlo>,
    /// A Saltelli design instead of Monte Carlo (absent from older studies' fingerprints).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sensitivity: Option<Sensitivity>,
    /// Adaptive refinement of where a criterion changes over two grid axes (absent from older
    /// studies' fingerprints).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub refine: Option<Refine>,
    /// Linearise every grid instance's closed loop at its end state (absent from older studies'
    /// fingerprints).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub linearise: Option<Linearise>,
    #[serde(default)]
    pub plot: Plot,
}

/// `[linearise]`: after the run, every grid instance's closed loop linearised at the state it ends
/// in (`linear.csv`, the ρ = 1 contour over the outcome map, the summary's comparison with the
/// simulated outcome; docs/method.md §11).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Linearise {
    /// On how many linearised instances (spread over the study) to run the mode check.
    #[serde(default = "default_mode_checks")]
    pub mode_checks: u32,
}

fn default_mode_checks() -> u32 {
    10
}

/// `[refine]`: after the grid, refine the cells of two of its axes where a criterion changes (the
/// edge where an observer stops working), down to a finest resolution or an instance budget.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Refine {
    /// The two grid axes (their `param`s) whose plane is refined.
    pub x: String,
    pub y: String,
    /// The criterion as outcome classes: an instance fails when its class is one of these.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fails: Option<Vec<String>>,
    /// Or (and) as a metric and a level: fails when the metric is above `above` (or below
    /// `below`), or missing (the run reached no steady state); with `fails` as well, either fails.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub metric: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub above: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub below: Option<f64>,
    /// The finest spacing per axis (x, y) as a fraction of the axis's range (of its logarithm on a
    /// logspace axis)…
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub finest_fraction: Option<(f64, f64)>,
    /// …or in the axes' own units (not for a logspace axis).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub finest_step: Option<(f64, f64)>,
    /// Also refine the cells next to each cell whose corners disagree (at every level): follows an
    /// edge through cells whose corners happen to agree — a strip thinner than a cell crossing its
    /// side — at about three times the instances.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub halo: bool,
    /// At most this many instances in all, the grid's included: refinement stops before a round
    /// that would exceed it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub budget: Option<u64>,
}

fn default_seed() -> u32 {
    1
}

/// The seed as a whole number in the range of the noise generator's 32-bit key, with a message
/// that says so (serde's own says "expected u32").
fn seed_in_range<'de, D: serde::Deserializer<'de>>(d: D) -> Result<u32, D::Error> {
    let v = toml::Value::deserialize(d)?;
    v.as_integer()
        .and_then(|i| u32::try_from(i).ok())
        .ok_or_else(|| serde::de::Error::custom(format!("seed = {v}: the seed is a whole number in [0, {}]", u32::MAX)))
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Base {
    #[serde(default)]
    pub preset: Option<String>,
    #[serde(default)]
    pub set: BTreeMap<String, toml::Value>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Variant {
    pub name: String,
    /// What figures call the variant (default: its name); presentation only, outside the
    /// fingerprint.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub label: Option<String>,
    #[serde(default)]
    pub set: BTreeMap<String, toml::Value>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Axis {
    pub param: String,
    #[serde(default)]
    pub values: Option<Vec<toml::Value>>,
    /// `[from, to, n]`
    #[serde(default)]
    pub linspace: Option<(f64, f64, u32)>,
    /// `[from, to, n]`, from and to > 0
    #[serde(default)]
    pub logspace: Option<(f64, f64, u32)>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Sampling {
    Random,
    Lhs,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MonteCarlo {
    pub n: u32,
    #[serde(default = "default_sampling")]
    pub sampling: Sampling,
    #[serde(default)]
    pub param: Vec<McParam>,
}

fn default_sampling() -> Sampling {
    Sampling::Lhs
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Dist {
    Uniform,
    Normal,
    Lognormal,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct McParam {
    pub param: String,
    pub dist: Dist,
    #[serde(default)]
    pub min: Option<f64>,
    #[serde(default)]
    pub max: Option<f64>,
    #[serde(default)]
    pub mean: Option<f64>,
    #[serde(default)]
    pub std: Option<f64>,
    /// The draw multiplies the base value instead of replacing it.
    #[serde(default)]
    pub relative: bool,
}

/// How the sensors' noise enters a sensitivity design.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum NoiseFactor {
    /// The noise realisation is one more factor (`noise_realisation`): its index says how much of
    /// the metric's variance the particular noise sequence explains.
    #[default]
    Factor,
    /// Every instance of a variant sees the same noise sequence (common random numbers): the
    /// indices are conditional on that one realisation.
    Common,
}

/// `[sensitivity]`: Saltelli's design over uncertain parameters, analysed into Sobol' indices.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sensitivity {
    /// Base samples (rows of A and B), a power of two.
    pub n: u32,
    #[serde(default)]
    pub param: Vec<McParam>,
    /// Metrics to analyse besides `diverged`; default `plot.metrics`.
    #[serde(default)]
    pub metrics: Option<Vec<String>>,
    /// The value a diverged instance's metric takes (and the most any instance's may take); by
    /// default the largest value among the variant's instances that did not diverge.
    #[serde(default)]
    pub cap: BTreeMap<String, f64>,
    #[serde(default)]
    pub noise: NoiseFactor,
    /// Bootstrap resamples for the confidence intervals.
    #[serde(default = "default_resamples")]
    pub resamples: u32,
    /// Confidence level of the intervals.
    #[serde(default = "default_confidence")]
    pub confidence: f64,
}

fn default_resamples() -> u32 {
    1000
}

fn default_confidence() -> f64 {
    0.95
}

impl Sensitivity {
    /// The analysed metrics: the given ones, else the plot's.
    pub fn metrics<'a>(&'a self, plot: &'a Plot) -> &'a [String] {
        self.metrics.as_deref().unwrap_or(&plot.metrics)
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Plot {
    #[serde(default = "default_metrics")]
    pub metrics: Vec<String>,
    #[serde(default)]
    pub x: Option<String>,
    #[serde(default)]
    pub y: Option<String>,
    /// Level of the accuracy/stability contour drawn on heatmaps, in the metric's unit.
    #[serde(default)]
    pub contour: Option<f64>,
    /// Lines of constant stator frequency `ω_s = k·ω_c` drawn on speed × load maps, one per k (0 is
    /// ω_s = 0; ω_c the corner of each variant's integrator): x must be the speed reference, y the load.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub stator_lines: Vec<f64>,
    /// What figure titles call the study (default: its name).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub title: Option<String>,
    /// The x and y axis labels of maps and profiles (default: the parameter and its unit).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub x_label: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub y_label: Option<String>,
    /// The variants' order in the maps' and profiles' panels (names; the ones left out follow in
    /// the file's order).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub panel_order: Vec<String>,
}

impl StudyFile {
    /// What figures call the variant `name`: its `label`, else its name.
    pub fn variant_label<'a>(&'a self, name: &'a str) -> &'a str {
        self.variant.iter().find(|v| v.name == name).and_then(|v| v.label.as_deref()).unwrap_or(name)
    }

    /// The study without its presentation keys (variant labels, plot title, axis labels, panel
    /// order): what its fingerprint is taken of, so that relabelling a finished study redraws it
    /// instead of being refused as another study.
    pub fn without_presentation(&self) -> StudyFile {
        let mut f = self.clone();
        for v in &mut f.variant {
            v.label = None;
        }
        f.plot.title = None;
        f.plot.x_label = None;
        f.plot.y_label = None;
        f.plot.panel_order.clear();
        f
    }

    /// What figure titles call the study: `plot.title`, else its name.
    pub fn title(&self) -> &str {
        self.plot.title.as_deref().unwrap_or(&self.name)
    }
}

fn default_metrics() -> Vec<String> {
    vec!["ss_speed_err_max_pct".into()]
}

impl Default for Plot {
    fn default() -> Self {
        Self {
            metrics: default_metrics(),
            x: None,
            y: None,
            contour: None,
            stator_lines: Vec::new(),
            title: None,
            x_label: None,
            y_label: None,
            panel_order: Vec::new(),
        }
    }
}
