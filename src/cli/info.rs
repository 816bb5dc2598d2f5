//! What the tool knows, printed: parameter paths, presets, shell completions and the manual page.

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
            println!("{name:<12} {what}");
        }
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
