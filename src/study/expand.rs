//! A study file → a validated plan → per-instance configurations. The plan's parts live beside it:
//! the base and variants with their templates (`variants`), the axes (`axes`), the sampled
//! parameters (`draws`), the derived parameters (`derived`), the replay files (`replays`) and the
//! notes before a run (`notes`).
//!
//! Instance ids enumerate variant × grid axes (in file order, the last fastest) × Monte Carlo sample.
//! Overrides apply in order: preset, `base.set`, the variant's `set`, grid axes and Monte Carlo draws
//! on plain parameter paths, then the derived parameters (`u_offset_v`, `t_r_actual_s`, then
//! `tr_ratio`, which needs the actual T_r).

// `!(a < b)` on floats is meant: it also refuses NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use super::axes::{AxisValue, ResolvedAxis};
use super::axes::{describe_range, in_range, num_range, resolve_axis};
use super::check::{check_name, check_plot};
use super::derived::{DERIVED, is_derived};
use super::draws::{SensitivityPlan, quantile};
use super::draws::{check_mc_param, check_sensitivity};
use super::error::StudyError;
use super::error::field;
use super::file::{McParam, Sampling, StudyFile};
use super::refine_plan::{RefinePlan, check_refine};
use super::variants::{build_templates, categorical_combos, check_panel_order, resolve_variants, set_leaf};
use crate::model::Replay;
use crate::model::check::validate_runnable;
use crate::params::fields::{NumField, num_field};
use crate::params::spec::{Kind, find};
use crate::params::{Config, ControlMode, toml_error_line};
use crate::sample::{fnv1a_hex, lhs_permutation, mc_uniform};

/// What a plan asks once it knows the study's size and before it validates every instance: whether
/// the study may run (`mrasweep run` checks its estimated time on the chosen engine, see
/// [`super::estimate::cost_check`]).
pub type Gate<'a> = &'a mut dyn FnMut(&Plan) -> Result<(), StudyError>;

/// A validated study, ready to expand.
#[derive(Clone, Debug)]
pub struct Plan {
    pub file: StudyFile,
    /// Each variant's configuration before axes and draws (one unnamed variant when none is given).
    pub variants: Vec<(String, Config)>,
    pub axes: Vec<ResolvedAxis>,
    /// Samples per grid cell: Monte Carlo samples, or a sensitivity design's points.
    pub mc_n: u32,
    /// The drawn parameters: `[monte_carlo]`'s or `[sensitivity]`'s.
    pub mc: Vec<McParam>,
    pub lhs: Vec<Vec<u32>>,
    /// The sensitivity design, when the study has `[sensitivity]`.
    pub sensitivity: Option<SensitivityPlan>,
    pub n_instances: u64,
    /// Identifies the resolved study (with the tool version): shards and resumes must match it.
    pub fingerprint: String,
    /// The replayed voltage sequences the instances name, each file read once: (file, T_s, rows).
    pub replays: Vec<(ReplayKey, Replay)>,
    /// Things the user should know before the run (printed by `mrasweep run`).
    pub notes: Vec<String>,
    /// The axes of categorical values (names, booleans, paths), in axis order.
    cat_axes: Vec<usize>,
    /// How many combinations of their values there are.
    cat_combos: usize,
    /// Per variant, per combination of categorical values: the configuration an instance starts from.
    templates: Vec<Config>,
    /// Per input (axes, then draws): the typed field a numeric, non-derived input sets.
    input_fields: Vec<Option<NumField>>,
    /// The study's `[refine]`, checked against its grid.
    pub refine: Option<RefinePlan>,
}

/// A replay sequence is read per file and sample time (rows are mapped to sample indices).
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub struct ReplayKey {
    pub path: String,
    pub t_s_bits: u64,
}

impl ReplayKey {
    pub fn of(cfg: &Config) -> Option<Self> {
        (cfg.controller.mode == ControlMode::Replay)
            .then(|| Self { path: cfg.controller.replay_csv.clone(), t_s_bits: cfg.sim.t_s_s.to_bits() })
    }
}

/// One expanded instance.
#[derive(Clone, Debug)]
pub struct InstanceSpec {
    pub id: u64,
    pub variant: String,
    /// (column name, value) of every varied input: axes, then Monte Carlo parameters.
    pub inputs: Vec<(String, AxisValue)>,
    pub cfg: Config,
    /// The refinement level it was added at, in a study with `[refine]` (0: a grid node).
    pub level: Option<u32>,
}

/// Up to this many instances a study is validated instance by instance before its cost is checked.
const VALIDATE_FIRST_MAX: u64 = 1 << 22;

/// Reads and validates a study file's text. `name` is used in messages (a path or "built-in default").
pub fn plan_from_str_gated(text: &str, name: &str, gate: Gate) -> Result<Plan, StudyError> {
    let file: StudyFile = toml::from_str(text)
        .map_err(|e| StudyError::Parse { file: name.into(), message: toml_error_line(text, &e) })?;
    plan_gated(file, gate)
}

/// The study at `path`, or the shipped study of that name ([`super::shipped::read`]).
pub fn plan_from_path_gated(path: &std::path::Path, gate: Gate) -> Result<Plan, StudyError> {
    let (text, name) = super::shipped::read(path)?;
    plan_from_str_gated(&text, &name, gate)
}

/// Validates the study and resolves its axes; asks `gate` (the cost check of
/// [`super::estimate::cost_check`], or nothing) once the study's size is known; validates every
/// instance it expands to. Nothing is created: every check a run could fail on later runs here.
pub fn plan_gated(file: StudyFile, gate: Gate) -> Result<Plan, StudyError> {
    plan_checked(file, gate, true)
}

/// A finished study's plan for its report: its variants, axes and draws, without validating every
/// instance again (the run did) nor reading replay files.
pub fn plan_unvalidated(file: StudyFile) -> Result<Plan, StudyError> {
    plan_checked(file, &mut |_| Ok(()), false)
}

fn plan_checked(file: StudyFile, gate: Gate, validate_instances: bool) -> Result<Plan, StudyError> {
    check_name("name", &file.name)?;
    let variants = resolve_variants(&file)?;
    let mut axes: Vec<ResolvedAxis> = Vec::new();
    for (i, a) in file.axis.iter().enumerate() {
        if axes.iter().any(|x| x.param == a.param) {
            return Err(field(format!("axis[{i}].param"), &a.param, "varies a parameter twice"));
        }
        axes.push(resolve_axis(i, a)?);
    }
    let (mc_n, mc, sensitivity) = resolve_draws(&file, &axes)?;
    let names = |cat: bool| axes.iter().filter(|a| a.categorical == cat).map(|a| a.param.clone()).collect::<Vec<_>>();
    check_plot(&file.plot, &names(false), &names(true), &mc.iter().map(|p| p.param.clone()).collect::<Vec<_>>())?;
    check_panel_order(&file, &variants)?;
    let n_instances = count_instances(variants.len(), &axes, mc_n)?;
    let refine = check_refine(&file, &axes, variants.len(), n_instances)?;
    let lhs = match &file.monte_carlo {
        Some(m) if m.sampling == Sampling::Lhs => {
            (0..mc.len() as u32).map(|j| lhs_permutation(file.seed, j, mc_n)).collect()
        }
        _ => Vec::new(),
    };
    let (cat_axes, cat_combos) = categorical_combos(&axes, variants.len())?;
    let templates = build_templates(&variants, &axes, &cat_axes, cat_combos)?;
    let input_fields = axes
        .iter()
        .map(|a| &a.param)
        .chain(mc.iter().map(|p| &p.param))
        .map(|p| if is_derived(p) { None } else { num_field(p) })
        .collect();
    let canonical = serde_json::to_string(&file.without_presentation()).expect("serialisable");
    let fingerprint = fnv1a_hex(format!("{}\n{canonical}", env!("CARGO_PKG_VERSION")).as_bytes());
    let mut plan = Plan {
        file,
        variants,
        axes,
        mc_n,
        mc,
        lhs,
        sensitivity,
        n_instances,
        fingerprint,
        replays: Vec::new(),
        notes: Vec::new(),
        cat_axes,
        cat_combos,
        templates,
        input_fields,
        refine,
    };
    // a study whose instances are invalid is refused for that, naming the field, before its cost is
    // measured; beyond VALIDATE_FIRST_MAX instances validating them all takes long, and the gate first
    // refuses a study too large to run
    let validate_first = validate_instances && plan.n_instances <= VALIDATE_FIRST_MAX;
    let replay_keys = if validate_first { Some(plan.validate_all()?) } else { None };
    gate(&plan)?;
    if !validate_instances {
        return Ok(plan);
    }
    let replay_keys = match replay_keys {
        Some(k) => k,
        None => plan.validate_all()?,
    };
    plan.read_replays(replay_keys)?;
    plan.add_notes();
    Ok(plan)
}

/// The drawn parameters: `[monte_carlo]`'s samples, or `[sensitivity]`'s design (its points per
/// grid cell), each parameter checked.
fn resolve_draws(
    file: &StudyFile,
    axes: &[ResolvedAxis],
) -> Result<(u32, Vec<McParam>, Option<SensitivityPlan>), StudyError> {
    let (mc_n, mc) = match &file.monte_carlo {
        None => (1, Vec::new()),
        Some(m) => {
            if m.n == 0 || m.n > 10_000_000 {
                return Err(field("monte_carlo.n", m.n, "needs 1 to 10000000 samples"));
            }
            for (j, p) in m.param.iter().enumerate() {
                check_mc_param("monte_carlo", j, p, axes, &m.param[..j])?;
            }
            (m.n, m.param.clone())
        }
    };
    let sensitivity = check_sensitivity(file, axes)?;
    let (mc_n, mc) = match (&sensitivity, &file.sensitivity) {
        (Some(sp), Some(sa)) => (sp.design.points() as u32, sa.param.clone()),
        _ => (mc_n, mc),
    };
    Ok((mc_n, mc, sensitivity))
}

/// The instance count, without overflow: variants × grid × samples, at most 2^32.
fn count_instances(n_variants: usize, axes: &[ResolvedAxis], mc_n: u32) -> Result<u64, StudyError> {
    // the instance count, without overflow: variants × grid × samples
    let n_instances = axes
        .iter()
        .try_fold(n_variants as u64, |n, a| n.checked_mul(a.values.len() as u64))
        .and_then(|n| n.checked_mul(mc_n as u64));
    let Some(n_instances) = n_instances else {
        return Err(field(
            "study",
            "variants × axis lengths × monte_carlo.n",
            "more than 2^64 instances: shrink the axes or the samples",
        ));
    };
    if n_instances > u32::MAX as u64 {
        return Err(field(
            "study",
            n_instances,
            "more than 2^32 instances (instance ids key the noise as 32-bit words): shrink the axes or the samples",
        ));
    }
    Ok(n_instances)
}

impl Plan {
    /// Column names of the varied inputs, in results order. A relative draw is a factor on the
    /// variant's value, and its column says so: `machine.r_s_ohm_factor`.
    pub fn input_columns(&self) -> Vec<String> {
        self.axes
            .iter()
            .map(|a| a.param.clone())
            .chain(self.mc.iter().map(|p| if p.relative { format!("{}_factor", p.param) } else { p.param.clone() }))
            .collect()
    }

    /// The Monte Carlo draw of parameter `j` for sample `s` of instance `id` (before `relative`);
    /// always within the parameter's `[min, max]` when given.
    fn draw(&self, id: u64, s: u32, j: usize) -> f64 {
        let u = match &self.sensitivity {
            Some(sp) => sp.design.unit(s as u64, j as u32),
            None => {
                let u = mc_uniform(self.file.seed, id, j as u32);
                if self.lhs.is_empty() { u } else { (self.lhs[j][s as usize] as f64 + u) / self.mc_n as f64 }
            }
        };
        quantile(&self.mc[j], u)
    }

    /// The name of the section the drawn parameters come from.
    fn draw_section(&self) -> &'static str {
        if self.sensitivity.is_some() { "sensitivity" } else { "monte_carlo" }
    }

    /// The field a varied input came from, as the user wrote it.
    fn input_field(&self, n: usize) -> String {
        if n < self.axes.len() {
            format!("axis[{n}] ({})", self.axes[n].param)
        } else {
            format!("{}.param[{}] ({})", self.draw_section(), n - self.axes.len(), self.mc[n - self.axes.len()].param)
        }
    }

    /// Which variant, which value of each axis and which sample instance `id` is.
    fn decompose(&self, id: u64) -> (usize, Vec<usize>, u32) {
        let mut rest = id;
        let s = (rest % self.mc_n as u64) as u32;
        rest /= self.mc_n as u64;
        let mut picks = vec![0usize; self.axes.len()];
        for (k, a) in self.axes.iter().enumerate().rev() {
            picks[k] = (rest % a.values.len() as u64) as usize;
            rest /= a.values.len() as u64;
        }
        (rest as usize, picks, s)
    }

    /// Which variant, which value of each axis (a refined instance: its plane's, the refined axes'
    /// values in between) and which sample instance `id` is, with its inputs.
    /// A grid id's variant, picked axis values (their indices) and Monte Carlo sample.
    pub fn grid_position(&self, id: u64) -> (usize, Vec<usize>, u32) {
        self.decompose(id)
    }

    fn locate(&self, id: u64) -> (usize, Vec<usize>, u32, Vec<(String, AxisValue)>) {
        match self.refine.as_ref().and_then(|r| r.locate(id).map(|at| (r, at))) {
            None => {
                let (v, picks, s) = self.decompose(id);
                let inputs = self.inputs_of(id, &picks, s);
                (v, picks, s, inputs)
            }
            Some((r, (plane, pos))) => {
                let (v, picks, s) = self.decompose(r.id(&self.axes, plane, (0, 0)));
                let mut inputs = self.inputs_of(id, &picks, s);
                inputs[r.kx].1 = AxisValue::Num(r.value(&self.axes[r.kx], pos.0));
                inputs[r.ky].1 = AxisValue::Num(r.value(&self.axes[r.ky], pos.1));
                (v, picks, s, inputs)
            }
        }
    }

    /// (column, value) of every varied input: the axes' picked values, then the draws.
    fn inputs_of(&self, id: u64, picks: &[usize], s: u32) -> Vec<(String, AxisValue)> {
        let mut inputs: Vec<(String, AxisValue)> =
            self.axes.iter().zip(picks).map(|(a, &p)| (a.param.clone(), a.values[p].clone())).collect();
        for j in 0..self.mc.len() {
            inputs.push((self.mc[j].param.clone(), AxisValue::Num(self.draw(id, s, j))));
        }
        inputs
    }

    /// The template an instance starts from: its variant with its categorical axes' values set.
    fn template_index(&self, variant: usize, picks: &[usize]) -> usize {
        let combo = self.cat_axes.iter().fold(0, |c, &k| c * self.axes[k].values.len() + picks[k]);
        variant * self.cat_combos + combo
    }

    /// The instance with this id (0 ≤ id < n_instances): a copy of its template (variant and
    /// categorical values, built once by the plan), each numeric input set through its typed field,
    /// then the derived parameters. The same configuration as [`Plan::instance_via_toml`], without a
    /// TOML tree per instance.
    pub fn instance(&self, id: u64) -> Result<InstanceSpec, StudyError> {
        let (v, picks, s, inputs) = self.locate(id);
        let (vname, vcfg) = &self.variants[v];
        let mut cfg = self.templates[self.template_index(v, &picks)].clone();
        let mut derived: Vec<(String, f64)> = Vec::new();
        for (n, (name, v)) in inputs.iter().enumerate() {
            let relative = n >= self.axes.len() && self.mc[n - self.axes.len()].relative;
            if is_derived(name) {
                derived.push((name.clone(), v.as_f64().unwrap()));
                continue;
            }
            let AxisValue::Num(x) = *v else { continue }; // a categorical value: in the template
            let f = self.input_fields[n].expect("a numeric input names a numeric field (checked by the plan)");
            let r = num_range(name);
            let applied = if relative { x * (f.get)(vcfg) } else { x };
            if let Some(r) = r
                && !in_range(applied, r)
            {
                let value = if relative { format!("{x} × base {} = {applied}", (f.get)(vcfg)) } else { x.to_string() };
                return Err(field(
                    self.input_field(n),
                    value,
                    format!(
                        "instance {id}'s draw lies outside {name}'s allowed {}: bound the distribution (min/max)",
                        describe_range(name, r)
                    ),
                ));
            }
            (f.set)(&mut cfg, applied);
        }
        self.check_derived(id, &inputs, &derived)?;
        self.apply_derived(&mut cfg, vcfg, &inputs, &derived)?;
        self.finish(id, s, vname, inputs, cfg)
    }

    /// The instance with this id built as a TOML tree (the variant's, every input set as a leaf, read
    /// back), as the study file reads: the reference [`Plan::instance`] is tested against.
    #[doc(hidden)]
    pub fn instance_via_toml(&self, id: u64) -> Result<InstanceSpec, StudyError> {
        let (v, _, s, inputs) = self.locate(id);
        let (vname, vcfg) = &self.variants[v];
        // plain paths first, derived ones after (in a fixed order)
        let mut tree = toml::Value::try_from(vcfg).expect("serialisable");
        let base_value = |path: &str| -> f64 {
            path.split('.')
                .try_fold(&tree, |v, k| v.get(k))
                .and_then(|v| v.as_float().or(v.as_integer().map(|i| i as f64)))
                .unwrap_or(f64::NAN)
        };
        let mut plain: Vec<(String, toml::Value)> = Vec::new();
        let mut derived: Vec<(String, f64)> = Vec::new();
        for (n, (name, v)) in inputs.iter().enumerate() {
            let relative = n >= self.axes.len() && self.mc[n - self.axes.len()].relative;
            if is_derived(name) {
                derived.push((name.clone(), v.as_f64().unwrap()));
                continue;
            }
            let v = match (v, relative) {
                (AxisValue::Num(x), true) => {
                    let applied = x * base_value(name);
                    if let Some(r) = num_range(name)
                        && !in_range(applied, r)
                    {
                        return Err(field(
                            self.input_field(n),
                            format!("{x} × base {} = {applied}", base_value(name)),
                            format!(
                                "instance {id}'s draw lies outside {name}'s allowed {}: bound the distribution (min/max)",
                                describe_range(name, r)
                            ),
                        ));
                    }
                    toml::Value::Float(applied)
                }
                (AxisValue::Num(x), false) => {
                    if let Some(r) = num_range(name)
                        && !in_range(*x, r)
                    {
                        return Err(field(
                            self.input_field(n),
                            x,
                            format!(
                                "instance {id}'s draw lies outside {name}'s allowed {}: bound the distribution (min/max)",
                                describe_range(name, r)
                            ),
                        ));
                    }
                    if num_range(name).is_some_and(|r| r.3) {
                        toml::Value::Integer(*x as i64) // whole (checked above)
                    } else {
                        toml::Value::Float(*x)
                    }
                }
                (AxisValue::Text(t), _) if matches!(find(name).map(|s| s.kind), Some(Kind::Bool)) => {
                    toml::Value::Boolean(t == "true")
                }
                _ => v.to_toml(),
            };
            plain.push((name.clone(), v));
        }
        self.check_derived(id, &inputs, &derived)?;
        for (path, v) in plain {
            set_leaf(&mut tree, &path, v);
        }
        let mut cfg: Config = tree.try_into().map_err(|e: toml::de::Error| {
            field(format!("instance {id}"), "…", e.message().split_whitespace().collect::<Vec<_>>().join(" "))
        })?;
        self.apply_derived(&mut cfg, vcfg, &inputs, &derived)?;
        self.finish(id, s, vname, inputs, cfg)
    }

    /// Each derived input within its range (a relative draw is checked where it applies).
    fn check_derived(
        &self,
        id: u64,
        inputs: &[(String, AxisValue)],
        derived: &[(String, f64)],
    ) -> Result<(), StudyError> {
        for (n, (name, x)) in derived.iter().enumerate() {
            let r = num_range(name).expect("derived parameters are ranged");
            let rel = self.mc.iter().find(|p| &p.param == name).is_some_and(|p| p.relative);
            if !rel && !in_range(*x, r) {
                let at = inputs.iter().position(|i| &i.0 == name).unwrap_or(n);
                return Err(field(
                    self.input_field(at),
                    x,
                    format!(
                        "instance {id}'s draw lies outside {name}'s allowed {}: bound the distribution (min/max)",
                        describe_range(name, r)
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Sets the derived parameters, in [`DERIVED`]'s order.
    fn apply_derived(
        &self,
        cfg: &mut Config,
        vcfg: &Config,
        inputs: &[(String, AxisValue)],
        derived: &[(String, f64)],
    ) -> Result<(), StudyError> {
        for d in DERIVED {
            if let Some((_, x)) = derived.iter().find(|(n, _)| n == d.name) {
                let relative = self.mc.iter().find(|p| p.param == d.name).is_some_and(|p| p.relative);
                (d.apply)(cfg, *x, vcfg, relative).map_err(|why| {
                    let at = inputs.iter().position(|i| i.0 == d.name).unwrap_or(0);
                    field(self.input_field(at), x, why)
                })?;
            }
        }
        Ok(())
    }

    /// The noise keys, and the spec.
    fn finish(
        &self,
        id: u64,
        s: u32,
        vname: &str,
        inputs: Vec<(String, AxisValue)>,
        mut cfg: Config,
    ) -> Result<InstanceSpec, StudyError> {
        cfg.sim.seed = self.file.seed;
        // the noise stream's key: the instance, or in a sensitivity design the realisation its row
        // of A or B names (one shared realisation when the noise is common)
        cfg.sim.instance_id = match &self.sensitivity {
            None => id as u32,
            Some(sp) if sp.noise_factor => sp.design.realisation(s as u64, sp.design.k - 1),
            Some(_) => 0,
        };
        let level = self.refine.as_ref().map(|r| match r.locate(id) {
            Some((_, pos)) => r.level_of(pos),
            None => 0,
        });
        Ok(InstanceSpec { id, variant: vname.to_string(), inputs, cfg, level })
    }

    /// Expands and validates every instance (in parallel); the first bad one is reported. Returns
    /// the replay sequences the instances name.
    fn validate_all(&self) -> Result<Vec<ReplayKey>, StudyError> {
        use rayon::prelude::*;
        let check = |id: u64| -> Result<Option<ReplayKey>, StudyError> {
            let inst = self.instance(id)?;
            validate_runnable(&inst.cfg).map_err(|e| {
                let inputs: Vec<String> =
                    self.input_columns().iter().zip(&inst.inputs).map(|(n, (_, v))| format!("{n} = {v}")).collect();
                let inputs = if inputs.is_empty() { String::new() } else { format!(", {}", inputs.join(", ")) };
                StudyError::Config { context: format!("instance {id} (variant {}{inputs})", inst.variant), source: e }
            })?;
            Ok(ReplayKey::of(&inst.cfg))
        };
        let keys = (0..self.n_instances)
            .into_par_iter()
            .map(|id| check(id).map(|k| k.into_iter().collect::<std::collections::BTreeSet<_>>()))
            .try_reduce(std::collections::BTreeSet::new, |mut a, b| {
                a.extend(b);
                Ok(a)
            });
        match keys {
            Ok(k) => Ok(k.into_iter().collect()),
            // the same message on every run: the lowest bad id's
            Err(_) => Err((0..self.n_instances)
                .into_par_iter()
                .find_first(|&id| check(id).is_err())
                .and_then(|id| check(id).err())
                .expect("an instance failed")),
        }
    }
}
