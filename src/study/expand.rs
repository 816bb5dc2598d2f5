//! A study file → a validated plan → per-instance configurations.
//!
//! Instance ids enumerate variant × grid axes (in file order, the last fastest) × Monte Carlo sample.
//! Overrides apply in order: preset, `base.set`, the variant's `set`, grid axes and Monte Carlo draws
//! on plain parameter paths, then the derived parameters (`u_offset_v`, `t_r_actual_s`, then
//! `tr_ratio`, which needs the actual T_r).

// `!(a < b)` on floats is meant: it also refuses NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use super::file::{Dist, McParam, Sampling, StudyFile};
use super::sample::{fnv1a_hex, lhs_permutation, mc_uniform, normal_cdf, normal_quantile};
use crate::params::spec::{Kind, find};
use crate::params::{Config, ConfigError, load, validate};
use thiserror::Error;

/// Parameters a study may vary that are not configuration fields.
pub const DERIVED: &[(&str, &str, f64, f64)] = &[
    ("tr_ratio", "T̂_r0/T_r: the observer's initial rotor time constant over the actual one", 0.05, 20.0),
    ("t_r_actual_s", "actual rotor time constant (s); sets machine.r_r_ohm = L_r/T_r", 1e-3, 100.0),
    ("u_offset_v", "DC offset on both measured u_α and u_β (V)", -100.0, 100.0),
    ("l_m_scale", "plant L_m × this, leakages kept (L_s, L_r move with L_m), as saturation does", 0.2, 5.0),
];

/// Above this many instances a study needs `--force`.
pub const MAX_INSTANCES_WITHOUT_FORCE: u64 = 1_000_000;

#[derive(Debug, Error)]
pub enum StudyError {
    #[error("{file}: {message}")]
    Parse { file: String, message: String },
    #[error("{field} = {value}: {why}")]
    Field { field: String, value: String, why: String },
    #[error("{context}: {source}")]
    Config { context: String, source: ConfigError },
    #[error("the study has {n} instances, more than {limit}; pass --force to run it anyway")]
    TooMany { n: u64, limit: u64 },
    #[error("cannot read {path}: {message}")]
    Io { path: String, message: String },
}

fn field(field: impl Into<String>, value: impl ToString, why: impl Into<String>) -> StudyError {
    StudyError::Field { field: field.into(), value: value.to_string(), why: why.into() }
}

/// A value an axis takes.
#[derive(Clone, Debug, PartialEq)]
pub enum AxisValue {
    Num(f64),
    Text(String),
}

impl AxisValue {
    pub fn as_f64(&self) -> Option<f64> {
        match self {
            AxisValue::Num(x) => Some(*x),
            AxisValue::Text(_) => None,
        }
    }
    fn to_toml(&self) -> toml::Value {
        match self {
            AxisValue::Num(x) => toml::Value::Float(*x),
            AxisValue::Text(s) => toml::Value::String(s.clone()),
        }
    }
}

impl std::fmt::Display for AxisValue {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            AxisValue::Num(x) => write!(f, "{x}"),
            AxisValue::Text(s) => write!(f, "{s}"),
        }
    }
}

#[derive(Clone, Debug)]
pub struct ResolvedAxis {
    pub param: String,
    pub values: Vec<AxisValue>,
    pub categorical: bool,
}

/// A validated study, ready to expand.
#[derive(Clone, Debug)]
pub struct Plan {
    pub file: StudyFile,
    /// Each variant's configuration before axes and draws (one unnamed variant when none is given).
    pub variants: Vec<(String, Config)>,
    pub axes: Vec<ResolvedAxis>,
    pub mc_n: u32,
    pub mc: Vec<McParam>,
    pub lhs: Vec<Vec<u32>>,
    pub n_instances: u64,
    /// Identifies the resolved study (with the tool version): shards and resumes must match it.
    pub fingerprint: String,
}

/// One expanded instance.
#[derive(Clone, Debug)]
pub struct InstanceSpec {
    pub id: u64,
    pub variant: String,
    /// (column name, value) of every varied input: axes, then Monte Carlo parameters.
    pub inputs: Vec<(String, AxisValue)>,
    pub cfg: Config,
}

fn is_derived(p: &str) -> bool {
    DERIVED.iter().any(|d| d.0 == p)
}

fn check_param(path: &str, field_name: &str) -> Result<Option<Kind>, StudyError> {
    if is_derived(path) {
        return Ok(None);
    }
    match find(path) {
        Some(s) => Ok(Some(s.kind)),
        None => Err(field(
            field_name,
            path,
            "unknown parameter path (see `mrasweep params`; derived: tr_ratio, t_r_actual_s, u_offset_v, l_m_scale)",
        )),
    }
}

fn num_range(path: &str) -> Option<(f64, f64)> {
    if let Some(d) = DERIVED.iter().find(|d| d.0 == path) {
        return Some((d.2, d.3));
    }
    match find(path)?.kind {
        Kind::Num { min, max, .. } => Some((min, max)),
        _ => None,
    }
}

/// Reads and validates a study file's text. `name` is used in messages (a path or "built-in default").
pub fn plan_from_str(text: &str, name: &str, force: bool) -> Result<Plan, StudyError> {
    let file: StudyFile = toml::from_str(text)
        .map_err(|e| StudyError::Parse { file: name.into(), message: e.to_string().trim().to_string() })?;
    plan(file, force)
}

pub fn plan_from_path(path: &std::path::Path, force: bool) -> Result<Plan, StudyError> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| StudyError::Io { path: path.display().to_string(), message: e.to_string() })?;
    plan_from_str(&text, &path.display().to_string(), force)
}

fn set_tree(
    sets: &std::collections::BTreeMap<String, toml::Value>,
    ctx: &str,
) -> Result<Vec<(String, toml::Value)>, StudyError> {
    sets.iter()
        .map(|(k, v)| {
            if find(k).is_none() {
                return Err(field(format!("{ctx}.set"), k, "unknown parameter path (see `mrasweep params`)"));
            }
            Ok((k.clone(), v.clone()))
        })
        .collect()
}

fn apply_sets(cfg: &Config, sets: &[(String, toml::Value)], ctx: &str) -> Result<Config, StudyError> {
    let mut tree = toml::Value::try_from(cfg).expect("a Config always serialises");
    for (path, v) in sets {
        set_leaf(&mut tree, path, v.clone());
    }
    tree.try_into::<Config>().map_err(|e| StudyError::Config {
        context: ctx.into(),
        source: ConfigError::Parse { source_name: ctx.into(), message: e.to_string().trim().to_string() },
    })
}

fn set_leaf(tree: &mut toml::Value, path: &str, v: toml::Value) {
    let mut node = tree;
    let parts: Vec<&str> = path.split('.').collect();
    for p in &parts[..parts.len() - 1] {
        node = node.get_mut(*p).expect("path checked against the catalogue");
    }
    if let Some(t) = node.as_table_mut() {
        t.insert(parts[parts.len() - 1].to_string(), v);
    }
}

/// Validates the study and resolves its axes; validates every instance it expands to.
pub fn plan(file: StudyFile, force: bool) -> Result<Plan, StudyError> {
    if file.name.trim().is_empty() {
        return Err(field("name", "\"\"", "a study needs a name"));
    }
    let preset = file.base.preset.clone().unwrap_or_else(|| "paper".into());
    let base_list =
        load(Some(&preset), None, &[]).map_err(|e| StudyError::Config { context: "base.preset".into(), source: e })?;
    if base_list.len() != 1 {
        return Err(field(
            "base.preset",
            &preset,
            "a study's base must be a single-instance preset (paper, experiment, default)",
        ));
    }
    let base = apply_sets(&base_list[0].1, &set_tree(&file.base.set, "base")?, "base.set")?;
    let mut variants = Vec::new();
    for (i, v) in file.variant.iter().enumerate() {
        if v.name.trim().is_empty() || v.name.contains([',', '"', '/']) {
            return Err(field(format!("variant[{i}].name"), &v.name, "must be non-empty, without , \" or /"));
        }
        if variants.iter().any(|(n, _): &(String, Config)| n == &v.name) {
            return Err(field(format!("variant[{i}].name"), &v.name, "names a variant twice"));
        }
        let c = apply_sets(&base, &set_tree(&v.set, &format!("variant[{i}]"))?, &format!("variant[{i}].set"))?;
        validate(&c).map_err(|e| StudyError::Config { context: format!("variant {}", v.name), source: e })?;
        variants.push((v.name.clone(), c));
    }
    if variants.is_empty() {
        validate(&base).map_err(|e| StudyError::Config { context: "base".into(), source: e })?;
        variants.push(("base".into(), base));
    }
    let mut axes = Vec::new();
    for (i, a) in file.axis.iter().enumerate() {
        let f = format!("axis[{i}]");
        let kind = check_param(&a.param, &format!("{f}.param"))?;
        if axes.iter().any(|x: &ResolvedAxis| x.param == a.param) {
            return Err(field(format!("{f}.param"), &a.param, "varies a parameter twice"));
        }
        let given = [a.values.is_some(), a.linspace.is_some(), a.logspace.is_some()].iter().filter(|x| **x).count();
        if given != 1 {
            return Err(field(&f, &a.param, "give exactly one of values, linspace, logspace"));
        }
        let categorical_kind = matches!(kind, Some(Kind::Enum(_)) | Some(Kind::Bool) | Some(Kind::Path));
        let values: Vec<AxisValue> = if let Some(vs) = &a.values {
            if vs.is_empty() {
                return Err(field(format!("{f}.values"), "[]", "empty list"));
            }
            vs.iter()
                .enumerate()
                .map(|(j, v)| match v {
                    toml::Value::String(s) if categorical_kind => {
                        if let Some(Kind::Enum(names)) = kind
                            && !names.contains(&s.as_str())
                        {
                            return Err(field(
                                format!("{f}.values[{j}]"),
                                s,
                                format!("not one of {}", names.join(", ")),
                            ));
                        }
                        Ok(AxisValue::Text(s.clone()))
                    }
                    toml::Value::Boolean(b) if matches!(kind, Some(Kind::Bool)) => Ok(AxisValue::Text(b.to_string())),
                    toml::Value::Float(x) if !categorical_kind => Ok(AxisValue::Num(*x)),
                    toml::Value::Integer(x) if !categorical_kind => Ok(AxisValue::Num(*x as f64)),
                    other => Err(field(
                        format!("{f}.values[{j}]"),
                        other,
                        if categorical_kind { "expected one of the parameter's names" } else { "expected a number" },
                    )),
                })
                .collect::<Result<_, _>>()?
        } else {
            if categorical_kind {
                return Err(field(&f, &a.param, "linspace/logspace on a categorical parameter; list its values"));
            }
            let (from, to, n, log) =
                a.linspace.map(|(a, b, n)| (a, b, n, false)).or(a.logspace.map(|(a, b, n)| (a, b, n, true))).unwrap();
            let which = if log { "logspace" } else { "linspace" };
            if !(2..=100_000).contains(&n) {
                return Err(field(format!("{f}.{which}"), n, "needs 2 to 100000 points"));
            }
            if !(from < to) || !from.is_finite() || !to.is_finite() {
                return Err(field(
                    format!("{f}.{which}"),
                    format!("[{from}, {to}, {n}]"),
                    "empty or reversed range (from must be below to)",
                ));
            }
            if log && from <= 0.0 {
                return Err(field(format!("{f}.logspace"), from, "logspace needs from > 0"));
            }
            (0..n)
                .map(|j| {
                    let f = j as f64 / (n - 1) as f64;
                    AxisValue::Num(if log {
                        (from.ln() + f * (to.ln() - from.ln())).exp()
                    } else {
                        from + f * (to - from)
                    })
                })
                .collect()
        };
        if let Some((lo, hi)) = num_range(&a.param) {
            for (j, v) in values.iter().enumerate() {
                if let Some(x) = v.as_f64()
                    && (x < lo || x > hi)
                {
                    return Err(field(format!("{f}.values[{j}]"), x, format!("{} allows [{lo}, {hi}]", a.param)));
                }
            }
        }
        axes.push(ResolvedAxis { param: a.param.clone(), values, categorical: categorical_kind });
    }
    let (mc_n, mc) = match &file.monte_carlo {
        None => (1, Vec::new()),
        Some(m) => {
            if m.n == 0 || m.n > 10_000_000 {
                return Err(field("monte_carlo.n", m.n, "needs 1 to 10000000 samples"));
            }
            for (j, p) in m.param.iter().enumerate() {
                let f = format!("monte_carlo.param[{j}]");
                let kind = check_param(&p.param, &format!("{f}.param"))?;
                if matches!(
                    kind,
                    Some(Kind::Enum(_)) | Some(Kind::Bool) | Some(Kind::Path) | Some(Kind::Changes { .. })
                ) {
                    return Err(field(
                        format!("{f}.dist"),
                        format!("{:?}", p.dist).to_lowercase(),
                        format!("{} is not a number: a distribution needs a numeric parameter", p.param),
                    ));
                }
                if axes.iter().any(|a| a.param == p.param) || m.param[..j].iter().any(|q| q.param == p.param) {
                    return Err(field(format!("{f}.param"), &p.param, "varied twice"));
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
                        let (Some(_), Some(sd)) = (p.mean, p.std) else {
                            return Err(field(&f, &p.param, "normal and lognormal need mean and std"));
                        };
                        if !(sd > 0.0) {
                            return Err(field(format!("{f}.std"), sd, "the standard deviation must be > 0"));
                        }
                        if let (Some(lo), Some(hi)) = (p.min, p.max)
                            && !(lo < hi)
                        {
                            return Err(field(
                                format!("{f}.min"),
                                lo,
                                format!("empty or reversed truncation (max = {hi})"),
                            ));
                        }
                    }
                }
            }
            (m.n, m.param.clone())
        }
    };
    let lhs = match &file.monte_carlo {
        Some(m) if m.sampling == Sampling::Lhs => {
            (0..mc.len() as u32).map(|j| lhs_permutation(file.seed, j, mc_n)).collect()
        }
        _ => Vec::new(),
    };
    let grid: u64 = axes.iter().map(|a| a.values.len() as u64).product();
    let n_instances = variants.len() as u64 * grid * mc_n as u64;
    if n_instances > MAX_INSTANCES_WITHOUT_FORCE && !force {
        return Err(StudyError::TooMany { n: n_instances, limit: MAX_INSTANCES_WITHOUT_FORCE });
    }
    if n_instances > u32::MAX as u64 {
        return Err(field("study", n_instances, "more than 2^32 instances"));
    }
    let canonical = serde_json::to_string(&file).expect("serialisable");
    let fingerprint = fnv1a_hex(format!("{}\n{canonical}", env!("CARGO_PKG_VERSION")).as_bytes());
    let plan = Plan { file, variants, axes, mc_n, mc, lhs, n_instances, fingerprint };
    plan.validate_all()?;
    Ok(plan)
}

impl Plan {
    /// Column names of the varied inputs, in results order.
    pub fn input_columns(&self) -> Vec<String> {
        self.axes.iter().map(|a| a.param.clone()).chain(self.mc.iter().map(|p| p.param.clone())).collect()
    }

    /// The Monte Carlo draw of parameter `j` for sample `s` of instance `id` (before `relative`).
    fn draw(&self, id: u64, s: u32, j: usize) -> f64 {
        let p = &self.mc[j];
        let u = mc_uniform(self.file.seed, id, j as u32);
        let u = if self.lhs.is_empty() { u } else { (self.lhs[j][s as usize] as f64 + u) / self.mc_n as f64 };
        match p.dist {
            Dist::Uniform => p.min.unwrap() + u * (p.max.unwrap() - p.min.unwrap()),
            Dist::Normal | Dist::Lognormal => {
                let (m, sd) = (p.mean.unwrap(), p.std.unwrap());
                // truncation by inverting the CDF on [Φ(a), Φ(b)]
                let (lo, hi) = (
                    p.min.map_or(0.0, |a| normal_cdf((if p.dist == Dist::Lognormal { a.ln() } else { a } - m) / sd)),
                    p.max.map_or(1.0, |b| normal_cdf((if p.dist == Dist::Lognormal { b.ln() } else { b } - m) / sd)),
                );
                let z = normal_quantile(lo + u * (hi - lo));
                if p.dist == Dist::Lognormal { (m + sd * z).exp() } else { m + sd * z }
            }
        }
    }

    /// The instance with this id (0 ≤ id < n_instances).
    pub fn instance(&self, id: u64) -> Result<InstanceSpec, StudyError> {
        let mut rest = id;
        let s = (rest % self.mc_n as u64) as u32;
        rest /= self.mc_n as u64;
        let mut picks = vec![0usize; self.axes.len()];
        for (k, a) in self.axes.iter().enumerate().rev() {
            picks[k] = (rest % a.values.len() as u64) as usize;
            rest /= a.values.len() as u64;
        }
        let (vname, vcfg) = &self.variants[rest as usize];
        let mut inputs: Vec<(String, AxisValue)> =
            self.axes.iter().zip(&picks).map(|(a, &p)| (a.param.clone(), a.values[p].clone())).collect();
        for j in 0..self.mc.len() {
            inputs.push((self.mc[j].param.clone(), AxisValue::Num(self.draw(id, s, j))));
        }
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
            } else {
                let v = match (v, relative) {
                    (AxisValue::Num(x), true) => toml::Value::Float(x * base_value(name)),
                    (AxisValue::Num(x), false)
                        if matches!(find(name).map(|s| s.kind), Some(Kind::Num { integer: true, .. })) =>
                    {
                        toml::Value::Integer(x.round() as i64)
                    }
                    _ => v.to_toml(),
                };
                plain.push((name.clone(), v));
            }
        }
        for (path, v) in plain {
            set_leaf(&mut tree, &path, v);
        }
        let mut cfg: Config = tree.try_into().map_err(|e: toml::de::Error| StudyError::Config {
            context: format!("instance {id}"),
            source: ConfigError::Parse { source_name: format!("instance {id}"), message: e.to_string() },
        })?;
        let rel_of = |name: &str| self.mc.iter().find(|p| p.param == name).is_some_and(|p| p.relative);
        for name in ["u_offset_v", "l_m_scale", "t_r_actual_s", "tr_ratio"] {
            if let Some((_, x)) = derived.iter().find(|d| d.0 == name) {
                let x = *x;
                match name {
                    "u_offset_v" => {
                        cfg.sensors.u_offset_alpha_v = x;
                        cfg.sensors.u_offset_beta_v = x;
                    }
                    "l_m_scale" => {
                        let m = &mut cfg.machine;
                        let (l_ls, l_lr) = (m.l_s_h - m.l_m_h, m.l_r_h - m.l_m_h);
                        m.l_m_h *= x;
                        m.l_s_h = l_ls + m.l_m_h;
                        m.l_r_h = l_lr + m.l_m_h;
                        // R_r is kept: the actual T_r = L_r/R_r moves with L_r
                    }
                    "t_r_actual_s" => {
                        let t_r = if rel_of(name) { x * cfg.machine.t_r_s() } else { x };
                        cfg.machine.r_r_ohm = cfg.machine.l_r_h / t_r;
                    }
                    _ => cfg.nominal.t_r_hat0_s = x * cfg.machine.t_r_s(),
                }
            }
        }
        cfg.sim.seed = self.file.seed;
        cfg.sim.instance_id = id as u32;
        Ok(InstanceSpec { id, variant: vname.clone(), inputs, cfg })
    }

    /// Expands and validates every instance (in parallel); the first bad one is reported.
    fn validate_all(&self) -> Result<(), StudyError> {
        use rayon::prelude::*;
        (0..self.n_instances).into_par_iter().try_for_each(|id| {
            let inst = self.instance(id)?;
            validate(&inst.cfg).map_err(|e| {
                let inputs: Vec<String> = inst.inputs.iter().map(|(n, v)| format!("{n} = {v}")).collect();
                StudyError::Config {
                    context: format!("instance {id} (variant {}, {})", inst.variant, inputs.join(", ")),
                    source: e,
                }
            })
        })
    }
}
