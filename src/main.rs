//! The `mrasweep` command line: parse → validated plan → library call. Exit codes: 0 ok, 1 failure
//! while running or writing, 2 bad input (nothing written).

use anyhow::Context;
use clap::{Parser, Subcommand};
use mrasweep::io::{timestamp, write_atomic};
use mrasweep::params::{self, presets::PRESETS, spec::SPECS};
use mrasweep::report::table2::{table2_csv, table2_markdown, table2_rows};
use mrasweep::sim::{Precision, SimError, prepare, run_sim};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "mrasweep",
    version,
    about = "Where does a sensorless induction-motor MRAS speed observer hold, and where does it break?"
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand)]
enum Command {
    /// Simulate one instance (or a preset's few) and write trace.csv, metrics.json and figures.
    Sim(SimArgs),
    /// List every settable parameter path with unit, default and allowed range.
    Params {
        /// Print as JSON.
        #[arg(long)]
        json: bool,
    },
    /// List the presets.
    Presets,
}

#[derive(clap::Args)]
struct SimArgs {
    /// Starting configuration (paper, experiment, table2, default); default: the file's `preset`, else paper.
    #[arg(long)]
    preset: Option<String>,
    /// TOML file with the same keys as `mrasweep params` (and an optional top-level `preset`).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Override one parameter, e.g. `--set observer.integrator=pure` (repeatable, applied in order).
    #[arg(long = "set", value_name = "PATH=VALUE")]
    sets: Vec<String>,
    /// Output folder (default: runs/sim-<preset>-<UTC time>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Keep one trace row every N samples.
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u32).range(1..))]
    trace_every: u32,
    /// Float type of the model: f64 (reference) or f32 (the GPU's twin).
    #[arg(long, value_enum, default_value_t = Precision::F64)]
    precision: Precision,
}

fn bad_input(msg: impl std::fmt::Display) -> ExitCode {
    eprintln!("error: {msg}");
    ExitCode::from(2)
}

fn sim(a: SimArgs) -> anyhow::Result<ExitCode> {
    let cfgs = match params::load(a.preset.as_deref(), a.config.as_deref(), &a.sets) {
        Ok(c) => c,
        Err(e) => return Ok(bad_input(e)),
    };
    let prepared = match prepare(cfgs) {
        Ok(p) => p,
        Err(e) => return Ok(bad_input(e)),
    };
    let preset_name = a.preset.clone().unwrap_or_else(|| "paper".into());
    let out = a.out.unwrap_or_else(|| PathBuf::from("runs").join(format!("sim-{preset_name}-{}", timestamp())));
    let results = match run_sim(prepared, &out, a.trace_every, a.precision) {
        Ok(r) => r,
        Err(SimError::Input(m)) => return Ok(bad_input(m)),
        Err(e) => return Err(e.into()),
    };
    let rows = table2_rows(&results);
    if !rows.is_empty() {
        write_atomic(&out.join("table2.csv"), table2_csv(&rows).as_bytes()).context("writing table2.csv")?;
        let md = table2_markdown(&rows);
        write_atomic(&out.join("table2.md"), md.as_bytes()).context("writing table2.md")?;
        println!("{md}");
    }
    let wall: f64 = results.iter().map(|r| r.wall_s).sum();
    println!("wrote {} instance(s) to {} ({:.3} s of simulation wall time)", results.len(), out.display(), wall);
    Ok(ExitCode::SUCCESS)
}

fn list_params(json: bool) {
    let defaults = toml::Value::try_from(params::Config::default()).expect("serialisable");
    let default_of =
        |path: &str| path.split('.').try_fold(&defaults, |v, k| v.get(k)).map(|v| v.to_string()).unwrap_or_default();
    if json {
        let rows: Vec<_> = SPECS
            .iter()
            .map(|s| serde_json::json!({"path": s.path, "unit": s.unit, "default": default_of(s.path), "allowed": s.kind.describe(), "help": s.help}))
            .collect();
        println!("{}", serde_json::to_string_pretty(&rows).expect("serialisable"));
        return;
    }
    println!("{:<32} {:<16} {:<22} {:<28} meaning", "path", "unit", "default", "allowed");
    for s in SPECS {
        let mut d = default_of(s.path);
        if d.len() > 22 {
            d = "(see --json)".into();
        }
        println!("{:<32} {:<16} {:<22} {:<28} {}", s.path, s.unit, d, s.kind.describe(), s.help);
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let command = cli.command.unwrap_or_else(|| Cli::parse_from(["mrasweep", "sim"]).command.expect("sim"));
    let result = match command {
        Command::Sim(a) => sim(a),
        Command::Params { json } => {
            list_params(json);
            Ok(ExitCode::SUCCESS)
        }
        Command::Presets => {
            for (name, what) in PRESETS {
                println!("{name:<12} {what}");
            }
            Ok(ExitCode::SUCCESS)
        }
    };
    match result {
        Ok(c) => c,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
