//! The command line's grammar (clap): the commands and their arguments.

use crate::engine::Backend;
use crate::progress::ProgressMode;
use crate::report::style::FigureFormat;
use clap::{Parser, Subcommand};
use std::path::PathBuf;

#[derive(Parser)]
#[command(
    name = "mrasweep",
    version,
    about = "Where does a sensorless induction-motor MRAS speed observer hold, and where does it break?"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Option<Command>,
    /// CPU worker threads (default: MRASWEEP_THREADS, else SLURM_CPUS_PER_TASK, else the CPUs this
    /// process may use).
    #[arg(long, global = true)]
    pub threads: Option<usize>,
    /// Figures as png, svg (the same drawing as vector graphics) or both.
    #[arg(long, global = true, value_enum, default_value_t = FigureFormat::Png)]
    pub figure_format: FigureFormat,
}

#[derive(Subcommand)]
pub enum Command {
    /// Simulate one instance (or a preset's few) and write trace.csv, metrics.json and figures.
    Sim(SimArgs),
    /// List every settable parameter path with unit, default and allowed range.
    Params {
        /// Print as JSON.
        #[arg(long)]
        json: bool,
    },
    /// List the presets.
    Presets {
        /// Print as JSON.
        #[arg(long)]
        json: bool,
    },
    /// List the shipped studies (`mrasweep run NAME` runs one), one line each.
    Studies {
        /// Print as JSON.
        #[arg(long)]
        json: bool,
    },
    /// List the metric columns (what `[plot] metrics` may name) with unit and meaning.
    Metrics {
        /// Print as JSON.
        #[arg(long)]
        json: bool,
    },
    /// List the GPU adapters wgpu finds (WGPU_BACKEND and WGPU_ADAPTER_NAME select).
    Devices {
        /// Print as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Run the same instances on the f64 CPU engine and the GPU; compare every metric against its tolerance.
    Verify(VerifyArgs),
    /// Instance-steps per second of cpu, cpu-f32 and gpu, side by side.
    Bench(BenchArgs),
    /// Run a study (default: the built-in studies/default.toml): results.csv, manifest.json, figures, summary.md.
    Run(RunArgs),
    /// Merge the shard folders of one study into one results table with figures and summary.
    Merge(MergeArgs),
    /// Compare a refined study's edge ([refine]) with a uniform grid's over the same plane at the refined resolution.
    EdgeCheck {
        /// The refined study's folder.
        refined: PathBuf,
        /// The uniform grid's folder (the same variants and further axes; the refined axes at (n − 1)·2^level + 1 values).
        grid: PathBuf,
        /// Print as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Linearise the closed loop at the state one configuration (or a study's --id) ends in: its
    /// fixed point in the flux frame, eigenvalues, dominant mode, the non-smooth points near it.
    Linearise(LineariseArgs),
    /// The seed paper's figure set and Table 2 redone, robustness maps, Monte Carlo, claims vs measurements.
    Report(ReportArgs),
    /// Print a shell completion script (e.g. `mrasweep completions bash > /etc/bash_completion.d/mrasweep`).
    Completions {
        #[arg(value_enum)]
        shell: clap_complete::Shell,
    },
    /// Print the manual page (roff; `mrasweep man | man -l -`).
    Man,
}

#[derive(clap::Args)]
pub struct ReportArgs {
    /// Output folder (default runs/report-<UTC time>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Shrink every study (7 points per grid axis, 100 Monte Carlo samples): about a minute here.
    #[arg(long)]
    pub quick: bool,
    /// Engine for the studies (single instances always run on the f64 reference).
    #[arg(long, value_enum, default_value_t = Backend::Auto)]
    pub backend: Backend,
}

#[derive(clap::Args)]
pub struct RunArgs {
    /// Study file (TOML), or a shipped study's name (`mrasweep studies` lists them); without it the
    /// built-in default study.
    pub study: Option<PathBuf>,
    /// Engine: auto (GPU when an adapter exists, else CPU), gpu, cpu, cpu-f32.
    #[arg(long, value_enum, default_value_t = Backend::Auto)]
    pub backend: Backend,
    /// Output folder (default runs/<study>-<UTC time>); rerunning into it resumes.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print what would run (instances, instance-steps, memory and time estimates, outputs) and stop.
    #[arg(long)]
    pub dry_run: bool,
    /// This process's shard `i/N` (default from SLURM_ARRAY_TASK_ID/COUNT or JOB_COMPLETION_INDEX).
    #[arg(long)]
    pub shard: Option<String>,
    /// Shard count for Kubernetes Indexed Jobs (with JOB_COMPLETION_INDEX).
    #[arg(long)]
    pub shard_count: Option<u32>,
    /// Instances per results batch (each batch is made durable before the manifest counts it: resume
    /// granularity). Default: the engine's (the CPU from its threads and lanes, a GPU 2^18), or the
    /// folder's when resuming.
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=1_000_000))]
    pub batch_size: Option<u64>,
    /// Run a study estimated to take more than an hour on the chosen engine.
    #[arg(long)]
    pub force: bool,
    /// Progress on stderr: auto (a bar on a terminal, else one JSON line per batch), bar, jsonl, none.
    #[arg(long, value_enum, default_value_t = ProgressMode::Auto)]
    pub progress: ProgressMode,
    /// Print the final summary (or the --dry-run plan) as JSON on stdout.
    #[arg(long)]
    pub json: bool,
}

#[derive(clap::Args)]
pub struct MergeArgs {
    /// Shard folders (each with manifest.json and results.csv).
    #[arg(required = true)]
    pub dirs: Vec<PathBuf>,
    /// Output folder (default runs/<study>-merged-<UTC time>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
}

/// Where a run's instances come from.
#[derive(clap::Args)]
pub struct ConfigArgs {
    /// Starting configuration (paper-working, paper, experiment, table2, default); default: the file's
    /// `preset`, else paper-working.
    #[arg(long)]
    pub preset: Option<String>,
    /// TOML file with the same keys as `mrasweep params` (and an optional top-level `preset`).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Override one parameter, e.g. `--set observer.integrator=pure` (repeatable, applied in order).
    #[arg(long = "set", value_name = "PATH=VALUE")]
    pub sets: Vec<String>,
}

#[derive(clap::Args)]
pub struct SimArgs {
    #[command(flatten)]
    pub config: ConfigArgs,
    /// Run instance --id of this study file alone (with traces and figures).
    #[arg(long, requires = "id", conflicts_with_all = ["preset", "config", "sets", "results"])]
    pub study: Option<PathBuf>,
    /// Run instance --id of the study whose results folder this is (its manifest.json holds the study).
    #[arg(long, requires = "id", conflicts_with_all = ["preset", "config", "sets"])]
    pub results: Option<PathBuf>,
    /// The instance id (with --study or --results); its metrics equal the study's row on the same engine.
    #[arg(long)]
    pub id: Option<u64>,
    /// Output folder (default: runs/sim-<preset>-<UTC time>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Keep one trace row every N samples.
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u32).range(1..))]
    pub trace_every: u32,
    /// Engine: cpu (f64 reference), cpu-f32 (the GPU's twin), gpu, or auto.
    #[arg(long, value_enum, default_value_t = Backend::Cpu)]
    pub backend: Backend,
}

#[derive(clap::Args)]
pub struct LineariseArgs {
    #[command(flatten)]
    pub config: ConfigArgs,
    /// Linearise instance --id of the study whose results folder this is.
    #[arg(long, requires = "id", conflicts_with_all = ["preset", "config", "sets"])]
    pub results: Option<PathBuf>,
    /// The instance id (with --results).
    #[arg(long, requires = "results")]
    pub id: Option<u64>,
    /// Also push the dominant mode through the nonlinear step and compare its growth with ln ρ / T_s.
    #[arg(long)]
    pub mode_check: bool,
    /// Print as JSON.
    #[arg(long)]
    pub json: bool,
}

#[derive(clap::Args)]
pub struct VerifyArgs {
    /// A study file: verify --instances of its instances, spread evenly over its ids (all when it has fewer).
    pub study: Option<PathBuf>,
    /// Instances from a preset, file and overrides instead of the built-in varied batch.
    #[command(flatten)]
    pub config: ConfigArgs,
    /// Number of instances (the varied batch, or copies of the given configuration with their own ids and noise).
    #[arg(long, default_value_t = 256, value_parser = clap::value_parser!(u64).range(1..=1_000_000))]
    pub instances: u64,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
    /// The engine under test: gpu, or cpu-f32 (its blocks); either against the f64 reference, with
    /// the f32 CPU engine one instance at a time as the twin that says where f32 rounding decides.
    #[arg(long, value_enum, default_value_t = VerifyEngine::Gpu)]
    pub engine: VerifyEngine,
}

/// The engines `verify` tests.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum VerifyEngine {
    Gpu,
    CpuF32,
}

#[derive(clap::Args)]
pub struct BenchArgs {
    /// Instance counts, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "256,4096,65536")]
    pub sizes: Vec<usize>,
    /// Simulated time per instance (the paper scenario's first seconds).
    #[arg(long, default_value_t = 0.3)]
    pub t_end: f64,
    /// Engines to time, comma-separated.
    #[arg(long, value_delimiter = ',', value_enum, default_value = "cpu,cpu-f32,gpu")]
    pub backends: Vec<Backend>,
    /// Print rows as JSON.
    #[arg(long)]
    pub json: bool,
}
