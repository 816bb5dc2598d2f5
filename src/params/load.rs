//! Turns a preset, a TOML file and `--set` overrides into validated configurations.
//!
//! Order: preset (from `--preset`, else the file's top-level `preset` key, else [`DEFAULT_PRESET`]) → file →
//! `--set` in the order given. The file is first parsed on its own against [`Config`], so unknown keys
//! and wrong types are reported with TOML's line and column.

use super::config::Config;
use super::error::ConfigError;
use super::presets::preset;
use super::validate::validate;
use std::path::Path;

/// The preset a configuration starts from when neither `--preset` nor the file names one: the
/// paper's observer at its working point (`paper` is the literal configuration, which diverges).
pub const DEFAULT_PRESET: &str = "paper-working";

/// Merges `over` into `base`, refusing keys that `base` does not have.
fn merge(base: &mut toml::Value, over: &toml::Value, prefix: &str) -> Result<(), ConfigError> {
    match (base, over) {
        (toml::Value::Table(b), toml::Value::Table(o)) => {
            for (k, v) in o {
                let path = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
                let slot = b.get_mut(k).ok_or_else(|| ConfigError::unknown_path(&path))?;
                if slot.is_table() {
                    merge(slot, v, &path)?;
                } else {
                    *slot = v.clone();
                }
            }
            Ok(())
        }
        (b, o) => {
            *b = o.clone();
            Ok(())
        }
    }
}

/// Parses one `--set PATH=VALUE`. VALUE is read as TOML (number, bool, array, inline table) and,
/// failing that, as a bare string (`observer.integrator=pure`).
pub fn parse_set(arg: &str) -> Result<(String, toml::Value), ConfigError> {
    let (path, raw) = arg.split_once('=').ok_or_else(|| ConfigError::BadSet { arg: arg.into() })?;
    let path = path.trim();
    if path.is_empty() {
        return Err(ConfigError::BadSet { arg: arg.into() });
    }
    let raw = raw.trim();
    let value = match toml::from_str::<toml::Table>(&format!("v = {raw}")) {
        Ok(mut t) => t.remove("v").expect("parsed key"),
        Err(_) => toml::Value::String(raw.to_string()),
    };
    Ok((path.to_string(), value))
}

fn nest(path: &str, value: toml::Value) -> toml::Value {
    path.rsplit('.').fold(value, |v, k| {
        let mut t = toml::Table::new();
        t.insert(k.to_string(), v);
        toml::Value::Table(t)
    })
}

/// Applies `over` (a partial tree) to `cfg`, then re-reads it as a [`Config`].
pub fn apply(cfg: &Config, over: &toml::Value, source_name: &str) -> Result<Config, ConfigError> {
    let mut tree = toml::Value::try_from(cfg).expect("a Config always serialises");
    merge(&mut tree, over, "")?;
    tree.try_into::<Config>().map_err(|e| ConfigError::Parse {
        source_name: source_name.into(),
        message: e.message().split_whitespace().collect::<Vec<_>>().join(" "),
    })
}

/// Reads the configuration file, if any: (preset named in it, its override tree).
pub fn read_file(path: &Path) -> Result<(Option<String>, toml::Value), ConfigError> {
    let name = path.display().to_string();
    let text =
        std::fs::read_to_string(path).map_err(|e| ConfigError::Io { path: name.clone(), message: e.to_string() })?;
    let parse_err = |e: toml::de::Error| ConfigError::Parse {
        source_name: name.clone(),
        message: super::error::toml_error_line(&text, &e),
    };
    let mut tree: toml::Table = toml::from_str(&text).map_err(parse_err)?;
    let preset = match tree.remove("preset") {
        None => None,
        Some(toml::Value::String(s)) => Some(s),
        Some(v) => {
            return Err(ConfigError::Inconsistent {
                path: "preset".into(),
                value: v.to_string(),
                why: "must be a preset name (a string)".into(),
            });
        }
    };
    // Parse once more as a Config for line/column on unknown keys and wrong types.
    let stripped = strip_preset(&text);
    let _: Config = toml::from_str(&stripped).map_err(|e| ConfigError::Parse {
        source_name: name.clone(),
        message: super::error::toml_error_line(&stripped, &e),
    })?;
    Ok((preset, toml::Value::Table(tree)))
}

/// Blanks a top-level `preset = ...` line, keeping line numbers.
fn strip_preset(text: &str) -> String {
    let mut in_table = false;
    text.lines()
        .map(|l| {
            let t = l.trim_start();
            if t.starts_with('[') {
                in_table = true;
            }
            if !in_table && t.starts_with("preset") && t[6..].trim_start().starts_with('=') { "" } else { l }
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// The configurations to run, each labelled, all validated. Nothing is written by this function.
pub fn load(
    preset_name: Option<&str>,
    file: Option<&Path>,
    sets: &[String],
) -> Result<Vec<(String, Config)>, ConfigError> {
    let (file_preset, file_tree) = match file {
        Some(p) => {
            let (pr, t) = read_file(p)?;
            (pr, Some((p.display().to_string(), t)))
        }
        None => (None, None),
    };
    let name = preset_name.map(str::to_string).or(file_preset).unwrap_or_else(|| DEFAULT_PRESET.into());
    let mut overrides = Vec::new();
    for s in sets {
        let (path, value) = parse_set(s)?;
        if super::spec::find(&path).is_none() {
            return Err(ConfigError::unknown_path(&path));
        }
        overrides.push((s.clone(), nest(&path, value)));
    }
    let mut out = Vec::new();
    for (label, mut cfg) in preset(&name)? {
        if let Some((fname, tree)) = &file_tree {
            cfg = apply(&cfg, tree, fname)?;
        }
        for (arg, tree) in &overrides {
            cfg = apply(&cfg, tree, &format!("--set {arg}"))?;
        }
        validate(&cfg)?;
        out.push((label, cfg));
    }
    Ok(out)
}
