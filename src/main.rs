//! The `mrasweep` command line: parse, then one library call per command (`mrasweep::cli`).
//! Exit codes (decided by `CliError`): 0 ok, 1 failure while running or writing (or a failed
//! verification), 2 bad input (nothing written), 3 no GPU where one was demanded.

use clap::Parser;
use mrasweep::cli::{self, Cli, CliError, Command};
use std::process::ExitCode;

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = mrasweep::threads::init(cli.threads).map_err(CliError::bad).and_then(|_| {
        mrasweep::report::style::set_figure_format(cli.figure_format);
        match cli.command.unwrap_or_else(|| Cli::parse_from(["mrasweep", "sim"]).command.expect("sim")) {
            Command::Sim(a) => cli::sim::sim(a),
            Command::Params { json } => cli::info::params(json),
            Command::Presets { json } => cli::info::presets(json),
            Command::Studies { json } => cli::info::studies(json),
            Command::Metrics { json } => cli::info::metrics(json),
            Command::Devices { json } => cli::engines::devices(json),
            Command::Verify(a) => cli::engines::verify(a),
            Command::Bench(a) => cli::engines::bench(a),
            Command::Run(a) => cli::study::run(a),
            Command::Merge(a) => cli::study::merge(a),
            Command::Report(a) => cli::study::report(a),
            Command::Linearise(a) => cli::linearise::linearise(a),
            Command::EdgeCheck { refined, grid, json } => cli::study::edge_check(&refined, &grid, json),
            Command::Completions { shell } => cli::info::completions(shell),
            Command::Man => cli::info::man(),
        }
    });
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}
