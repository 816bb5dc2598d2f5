//! What the tool knows, printed: parameter paths, presets, shipped studies, metric columns, shell
//! completions and the manual page.

use super::CliError;
use super::args::Cli;
use crate::params::{self, presets::PRESETS, spec::SPECS};

pub fn params(json: bool) -> Result<(), CliError> {
    let defaults = toml::Value::try_from(params::Config::default()).expect("serialisable");
    let default_of =
        |path: &str| path.split('.').try_fold(&defaults, |v, k| v.get(k)).map(|v| v.to_string()).unwrap_or_default();
    if json {
        let rows: Vec<_> = SPECS
            .iter()
            .map(|s| serde_json::json!({"path": s.path, "unit": s.unit, "default": default_of(s.path), "allowed": s.kind.describe(), "help": s.help}))
            .collect();
        println!("{}", serde_json::to_string_pretty(&rows)?);
        return Ok(());
    }
    println!("{:<32} {:<16} {:<22} {:<28} meaning", "path", "unit", "default", "allowed");
    for s in SPECS {
        let mut d = default_of(s.path);
        if d.len() > 22 {
            d = "(see --json)".into();
        }
        println!("{:<32} {:<16} {:<22} {:<28} {}", s.path, s.unit, d, s.kind.describe(), s.help);
    }
    Ok(())
}

pub fn presets(json: bool) -> Result<(), CliError> {
    if json {
        let rows: Vec<_> = PRESETS.iter().map(|(name, what)| serde_json::json!({"name": name, "what": what})).collect();
        println!("{}", serde_json::to_string_pretty(&rows)?);
    } else {
        for (name, what) in PRESETS {
            println!(
                "{name:<20} {what}{}",
                if *name == crate::params::load::DEFAULT_PRESET { " [the default]" } else { "" }
            );
        }
    }
    Ok(())
}

/// The shipped studies, one line each: the name `mrasweep run NAME` takes and the question it asks.
pub fn studies(json: bool) -> Result<(), CliError> {
    use crate::study::shipped::{SHIPPED, summary};
    if json {
        let rows: Vec<_> =
            SHIPPED.iter().map(|(n, t)| serde_json::json!({"name": n, "question": summary(t)})).collect();
        println!("{}", serde_json::to_string_pretty(&rows)?);
        return Ok(());
    }
    let w = SHIPPED.iter().map(|s| s.0.len()).max().unwrap_or(0);
    for (n, t) in SHIPPED {
        println!("{n:<w$}  {}", summary(t));
    }
    println!("\n`mrasweep run NAME` runs one (`--dry-run` first says what it costs); its file is studies/NAME.toml.");
    Ok(())
}

/// The metric columns of results.csv/.parquet that `[plot] metrics` (and `[sensitivity] metrics`,
/// `[refine] metric`) may name, with unit and meaning.
pub fn metrics(json: bool) -> Result<(), CliError> {
    use crate::study::results::{END_COLUMNS, METRIC_COLUMNS, meaning_text};
    let windows = crate::params::validate::MAX_WINDOWS;
    if json {
        let rows: Vec<_> = METRIC_COLUMNS
            .iter()
            .map(|m| (m, true))
            .chain(END_COLUMNS.iter().map(|m| (m, false)))
            .map(|(m, plot)| serde_json::json!({"name": m.name, "unit": m.unit, "meaning": meaning_text(m.meaning), "plottable": plot}))
            .collect();
        println!("{}", serde_json::to_string_pretty(&rows)?);
        return Ok(());
    }
    let w = METRIC_COLUMNS.iter().map(|m| m.name.len()).max().unwrap_or(0);
    for m in METRIC_COLUMNS {
        let unit = if m.unit.is_empty() { "—" } else { m.unit };
        println!("{:<w$}  {unit:<8}  {}", m.name, meaning_text(m.meaning));
    }
    println!(
        "{:<w$}  {:<8}  steady-state window k's mean speed error / estimate error, k = 1 … {windows}, empty unless the run settled",
        "w<k>_speed_err_pct, w<k>_est_err_pct", "%"
    );
    println!(
        "\nFurther columns of results.csv/.parquet (not plotted as maps; the inputs come first, results.schema.json has all):"
    );
    for m in END_COLUMNS {
        let unit = if m.unit.is_empty() { "—" } else { m.unit };
        println!("{:<w$}  {unit:<8}  {}", m.name, meaning_text(m.meaning));
    }
    Ok(())
}

pub fn completions(shell: clap_complete::Shell) -> Result<(), CliError> {
    use clap::CommandFactory;
    clap_complete::generate(shell, &mut Cli::command(), "mrasweep", &mut std::io::stdout());
    Ok(())
}

pub fn man() -> Result<(), CliError> {
    use clap::CommandFactory;
    Ok(clap_mangen::Man::new(Cli::command()).render(&mut std::io::stdout())?)
}
