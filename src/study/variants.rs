//! A study's configurations before its grid: the base preset with `base.set`, each variant's `set`
//! (checked value by value), and one template per variant × combination of categorical axis values,
//! from which every instance starts.

use super::axes::num_range;
use super::axes::{AxisValue, ResolvedAxis};
use super::check::{check_name, check_set_value, file_stem, flatten_sets, not_managed};
use super::error::{StudyError, field};
use super::file::StudyFile;
use crate::model::check::validate_runnable;
use crate::params::spec::{Kind, find};
use crate::params::{Config, load};

/// A `set` table checked value by value: known paths, not set by the study itself, values of the
/// parameter's kind. Field names as the user wrote them: `variant[0].set."sim.t_end_s"`.
fn set_tree(
    sets: &std::collections::BTreeMap<String, toml::Value>,
    ctx: &str,
) -> Result<Vec<(String, toml::Value)>, StudyError> {
    let mut flat = flatten_sets(sets, ctx)?;
    for (k, v) in &mut flat {
        let key = format!("{ctx}.set.\"{k}\"");
        not_managed(&key, k)?;
        check_set_value(&key, k, v)?;
        // a whole float for an integer parameter (2.0 for 2) is that integer
        if let (Some((.., true)), toml::Value::Float(x)) = (num_range(k), &*v) {
            *v = toml::Value::Integer(*x as i64);
        }
    }
    Ok(flat)
}

fn apply_sets(cfg: &Config, sets: &[(String, toml::Value)], ctx: &str) -> Result<Config, StudyError> {
    let mut tree = toml::Value::try_from(cfg).expect("a Config always serialises");
    for (path, v) in sets {
        set_leaf(&mut tree, path, v.clone());
    }
    tree.try_into::<Config>().map_err(|e| field(ctx, "…", e.message().split_whitespace().collect::<Vec<_>>().join(" ")))
}

pub(super) fn set_leaf(tree: &mut toml::Value, path: &str, v: toml::Value) {
    let mut node = tree;
    let parts: Vec<&str> = path.split('.').collect();
    for p in &parts[..parts.len() - 1] {
        node = node.get_mut(*p).expect("path checked against the catalogue");
    }
    if let Some(t) = node.as_table_mut() {
        t.insert(parts[parts.len() - 1].to_string(), v);
    }
}

/// The base and the variants' configurations (one variant `base` when the study names none), each
/// name checked; a variant nothing varies is validated as it is.
pub(super) fn resolve_variants(file: &StudyFile) -> Result<Vec<(String, Config)>, StudyError> {
    let preset = file.base.preset.clone().unwrap_or_else(|| "paper".into());
    let base_list =
        load(Some(&preset), None, &[]).map_err(|e| StudyError::Config { context: "base.preset".into(), source: e })?;
    if base_list.len() != 1 {
        return Err(field(
            "base.preset",
            &preset,
            "a study's base must be a single-instance preset (paper, paper-working, experiment, bare, …; `mrasweep presets`)",
        ));
    }
    let base = apply_sets(&base_list[0].1, &set_tree(&file.base.set, "base")?, "base.set")?;
    let mut variants = Vec::new();
    let mut stems: Vec<(String, String)> = Vec::new();
    for (i, v) in file.variant.iter().enumerate() {
        let key = format!("variant[{i}].name");
        check_name(&key, &v.name)?;
        if variants.iter().any(|(n, _): &(String, Config)| n == &v.name) {
            return Err(field(key, &v.name, "names a variant twice"));
        }
        let stem = file_stem(&v.name);
        if let Some((other, _)) = stems.iter().find(|(_, s)| *s == stem) {
            return Err(field(
                key,
                &v.name,
                format!("and variant `{other}` have the same file name `{stem}` (only A-Z a-z 0-9 - . are kept)"),
            ));
        }
        stems.push((v.name.clone(), stem));
        let ctx = format!("variant[{i}]");
        let c = apply_sets(&base, &set_tree(&v.set, &ctx)?, &format!("{ctx}.set"))?;
        variants.push((v.name.clone(), c));
    }
    if variants.is_empty() {
        variants.push(("base".into(), base));
    }
    // a variant nothing varies is checked as such; otherwise its instances are (an axis may supply
    // what the variant lacks, e.g. the replay file)
    if file.axis.is_empty() && file.monte_carlo.is_none() {
        for (name, c) in &variants {
            let context = if file.variant.is_empty() { "base".into() } else { format!("variant {name}") };
            validate_runnable(c).map_err(|e| StudyError::Config { context, source: e })?;
        }
    }
    Ok(variants)
}

/// `plot.panel_order` names variants of the study.
pub(super) fn check_panel_order(file: &StudyFile, variants: &[(String, Config)]) -> Result<(), StudyError> {
    for (i, name) in file.plot.panel_order.iter().enumerate() {
        if !variants.iter().any(|(n, _)| n == name) {
            let known: Vec<&str> = variants.iter().map(|(n, _)| n.as_str()).collect();
            return Err(field(
                format!("plot.panel_order[{i}]"),
                name,
                format!(
                    "is not a variant of this study (its variants: {}){}",
                    known.join(", "),
                    crate::suggest::did_you_mean(name, known.iter().copied())
                ),
            ));
        }
    }
    Ok(())
}

/// The axes of categorical values (names, booleans, paths) and how many combinations of their
/// values there are (at most [`MAX_CATEGORICAL_COMBOS`] with the variants).
pub(super) fn categorical_combos(axes: &[ResolvedAxis], n_variants: usize) -> Result<(Vec<usize>, usize), StudyError> {
    let cat_axes: Vec<usize> =
        (0..axes.len()).filter(|&k| axes[k].values.iter().any(|v| matches!(v, AxisValue::Text(_)))).collect();
    let cat_combos = cat_axes
        .iter()
        .try_fold(1usize, |n, &k| n.checked_mul(axes[k].values.len()))
        .filter(|&n| n.saturating_mul(n_variants) <= MAX_CATEGORICAL_COMBOS);
    let Some(cat_combos) = cat_combos else {
        return Err(field(
            "study",
            "variants × categorical axis lengths",
            format!("more than {MAX_CATEGORICAL_COMBOS} combinations of variants and categorical values"),
        ));
    };
    Ok((cat_axes, cat_combos))
}

/// At most this many combinations of categorical axis values (each is a configuration the plan builds).
const MAX_CATEGORICAL_COMBOS: usize = 1 << 16;

/// The configuration each variant × combination of categorical axis values starts from, built the way
/// the study file reads (a TOML tree, each value set as a leaf).
pub(super) fn build_templates(
    variants: &[(String, Config)],
    axes: &[ResolvedAxis],
    cat_axes: &[usize],
    combos: usize,
) -> Result<Vec<Config>, StudyError> {
    let mut out = Vec::with_capacity(variants.len() * combos);
    for (vname, vcfg) in variants {
        for combo in 0..combos {
            let mut tree = toml::Value::try_from(vcfg).expect("serialisable");
            let mut rest = combo;
            let mut what = Vec::new();
            for &k in cat_axes.iter().rev() {
                let a = &axes[k];
                let v = &a.values[rest % a.values.len()];
                rest /= a.values.len();
                let leaf = match v {
                    AxisValue::Text(t) if matches!(find(&a.param).map(|s| s.kind), Some(Kind::Bool)) => {
                        toml::Value::Boolean(t == "true")
                    }
                    _ => v.to_toml(),
                };
                set_leaf(&mut tree, &a.param, leaf);
                what.push(format!("{} = {v}", a.param));
            }
            let cfg: Config = tree.try_into().map_err(|e: toml::de::Error| {
                field(
                    format!("variant {vname} with {}", what.join(", ")),
                    "…",
                    e.message().split_whitespace().collect::<Vec<_>>().join(" "),
                )
            })?;
            out.push(cfg);
        }
    }
    Ok(out)
}
