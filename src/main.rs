//! The `mrasweep` command line: parse → validated plan → library call. Exit codes: 0 ok, 1 failure
//! while running or writing (or a failed verification), 2 bad input (nothing written), 3 no GPU
//! where one was demanded.

use anyhow::Context;
use clap::{Parser, Subcommand};
use mrasweep::bench::{BENCH_HEADER, bench_line, run_bench};
use mrasweep::engine::{Backend, EngineError, Job, engine_for, gpu};
use mrasweep::io::{timestamp, write_atomic};
use mrasweep::model::Replay;
use mrasweep::params::{self, presets::PRESETS, spec::SPECS};
use mrasweep::report::table2::{table2_csv, table2_markdown, table2_rows};
use mrasweep::sim::{SimError, prepare, run_sim};
use mrasweep::verify::{compare, replay_ramp, replays, verification_batch};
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
    /// List the GPU adapters wgpu finds (WGPU_BACKEND and WGPU_ADAPTER_NAME select).
    Devices,
    /// Run the same instances on the f64 CPU engine and the GPU; compare every metric against its tolerance.
    Verify(VerifyArgs),
    /// Instance-steps per second of cpu, cpu-f32 and gpu, side by side.
    Bench(BenchArgs),
}

/// Where a run's instances come from.
#[derive(clap::Args)]
struct ConfigArgs {
    /// Starting configuration (paper, experiment, table2, default); default: the file's `preset`, else paper.
    #[arg(long)]
    preset: Option<String>,
    /// TOML file with the same keys as `mrasweep params` (and an optional top-level `preset`).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Override one parameter, e.g. `--set observer.integrator=pure` (repeatable, applied in order).
    #[arg(long = "set", value_name = "PATH=VALUE")]
    sets: Vec<String>,
}

#[derive(clap::Args)]
struct SimArgs {
    #[command(flatten)]
    config: ConfigArgs,
    /// Output folder (default: runs/sim-<preset>-<UTC time>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Keep one trace row every N samples.
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u32).range(1..))]
    trace_every: u32,
    /// Engine: cpu (f64 reference), cpu-f32 (the GPU's twin), gpu, or auto.
    #[arg(long, value_enum, default_value_t = Backend::Cpu)]
    backend: Backend,
}

#[derive(clap::Args)]
struct VerifyArgs {
    /// Instances from a preset, file and overrides instead of the built-in varied batch.
    #[command(flatten)]
    config: ConfigArgs,
    /// Number of instances (the varied batch, or copies of the given configuration with their own ids and noise).
    #[arg(long, default_value_t = 256, value_parser = clap::value_parser!(u64).range(1..=1_000_000))]
    instances: u64,
    /// Print the report as JSON.
    #[arg(long)]
    json: bool,
}

#[derive(clap::Args)]
struct BenchArgs {
    /// Instance counts, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "256,4096,65536")]
    sizes: Vec<usize>,
    /// Simulated time per instance (the paper scenario's first seconds).
    #[arg(long, default_value_t = 0.3)]
    t_end: f64,
    /// Engines to time, comma-separated.
    #[arg(long, value_delimiter = ',', value_enum, default_value = "cpu,cpu-f32,gpu")]
    backends: Vec<Backend>,
    /// Print rows as JSON.
    #[arg(long)]
    json: bool,
}

fn bad_input(msg: impl std::fmt::Display) -> ExitCode {
    eprintln!("error: {msg}");
    ExitCode::from(2)
}

fn engine_error(e: EngineError) -> ExitCode {
    eprintln!("error: {e}");
    ExitCode::from(if matches!(e, EngineError::NoAdapter | EngineError::Device { .. }) { 3 } else { 1 })
}

fn sim(a: SimArgs) -> anyhow::Result<ExitCode> {
    let c = &a.config;
    let cfgs = match params::load(c.preset.as_deref(), c.config.as_deref(), &c.sets) {
        Ok(c) => c,
        Err(e) => return Ok(bad_input(e)),
    };
    let prepared = match prepare(cfgs) {
        Ok(p) => p,
        Err(e) => return Ok(bad_input(e)),
    };
    let mut engine = match engine_for(a.backend) {
        Ok(e) => e,
        Err(e) => return Ok(engine_error(e)),
    };
    let preset_name = c.preset.clone().unwrap_or_else(|| "paper".into());
    let out = a.out.unwrap_or_else(|| PathBuf::from("runs").join(format!("sim-{preset_name}-{}", timestamp())));
    let (results, wall_s) = match run_sim(prepared, &out, a.trace_every, engine.as_mut()) {
        Ok(r) => r,
        Err(SimError::Input(m)) => return Ok(bad_input(m)),
        Err(SimError::Engine(e)) => return Ok(engine_error(e)),
        Err(e) => return Err(e.into()),
    };
    let rows = table2_rows(&results);
    if !rows.is_empty() {
        write_atomic(&out.join("table2.csv"), table2_csv(&rows).as_bytes()).context("writing table2.csv")?;
        let md = table2_markdown(&rows);
        write_atomic(&out.join("table2.md"), md.as_bytes()).context("writing table2.md")?;
        println!("{md}");
    }
    println!("wrote {} instance(s) to {} ({:.3} s on {})", results.len(), out.display(), wall_s, engine.describe());
    Ok(ExitCode::SUCCESS)
}

fn verify(a: VerifyArgs) -> anyhow::Result<ExitCode> {
    let n = a.instances as usize;
    let c = &a.config;
    let custom = c.preset.is_some() || c.config.is_some() || !c.sets.is_empty();
    let cfgs = if custom {
        let loaded = match params::load(c.preset.as_deref(), c.config.as_deref(), &c.sets) {
            Ok(v) => v,
            Err(e) => return Ok(bad_input(e)),
        };
        let base = match prepare(loaded) {
            Ok(v) => v,
            Err(e) => return Ok(bad_input(e)),
        };
        (0..n)
            .map(|i| {
                let p = &base[i % base.len()];
                let mut cfg = p.cfg.clone();
                cfg.sim.instance_id = i as u32;
                (cfg, p.replay.clone())
            })
            .collect::<Vec<_>>()
    } else {
        let batch = verification_batch(n).context("building the verification batch")?;
        let ramp = replay_ramp(&batch[0]);
        batch
            .into_iter()
            .map(|cfg| {
                let r = if replays(&cfg) { ramp.clone() } else { Replay::new() };
                (cfg, r)
            })
            .collect()
    };
    let jobs: Vec<Job> = cfgs.iter().map(|(cfg, r)| Job { cfg, replay: r, trace: false }).collect();
    let mut gpu = match gpu::GpuEngine::new() {
        Ok(g) => g,
        Err(e) => return Ok(engine_error(e)),
    };
    use mrasweep::engine::Engine;
    eprintln!("reference: cpu (f64); under test: {}", gpu.describe());
    let total = mrasweep::engine::total_steps(&jobs);
    let bar = mrasweep::progress::steps_bar("cpu", total);
    let reference: Vec<_> = mrasweep::engine::cpu::CpuEngine::<f64>::new()
        .run(&jobs, 0, &mut |d, _| bar.set_position(d))?
        .into_iter()
        .map(|r| r.outcome)
        .collect();
    bar.finish_and_clear();
    let bar = mrasweep::progress::steps_bar("gpu", total);
    let tested = match gpu.run(&jobs, 0, &mut |d, _| bar.set_position(d)) {
        Ok(r) => r.into_iter().map(|r| r.outcome).collect::<Vec<_>>(),
        Err(e) => return Ok(engine_error(e)),
    };
    bar.finish_and_clear();
    let report = compare(&reference, &tested);
    if a.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        println!("{}", gpu.describe());
        print!("{}", report.table());
    }
    Ok(if report.pass { ExitCode::SUCCESS } else { ExitCode::FAILURE })
}

fn bench(a: BenchArgs) -> anyhow::Result<ExitCode> {
    if !(a.t_end > 0.0 && a.t_end <= 60.0) {
        return Ok(bad_input(format!("--t-end {} is outside (0, 60] s", a.t_end)));
    }
    if a.sizes.is_empty() || a.sizes.iter().any(|&n| n == 0 || n > 16_777_216) {
        return Ok(bad_input(format!("--sizes {:?}: each must be in [1, 16777216]", a.sizes)));
    }
    if !a.json {
        println!(
            "paper scenario, LPF integrator, 0.5 V offsets, T_r law with injection, sensor noise; {} s per instance",
            a.t_end
        );
        println!("{BENCH_HEADER}");
    }
    let json = a.json;
    let rows = match run_bench(&a.backends, &a.sizes, a.t_end, &mut |r| {
        if !json {
            println!("{}", bench_line(r));
        }
    }) {
        Ok(r) => r,
        Err(e) => return Ok(engine_error(e)),
    };
    if json {
        println!("{}", serde_json::to_string_pretty(&rows)?);
    } else if let Some(d) = rows.iter().find(|r| r.backend == "gpu") {
        println!("gpu = {}", d.device);
    }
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

fn devices() -> ExitCode {
    let list = gpu::list_adapters();
    if list.is_empty() {
        println!("no adapters (install a Vulkan driver, e.g. apt-get install mesa-vulkan-drivers libvulkan1)");
        return ExitCode::from(3);
    }
    for info in &list {
        println!("{}", gpu::describe_adapter(info));
    }
    match gpu::GpuEngine::new() {
        Ok(g) => println!("chosen: {}", gpu::describe_adapter(g.adapter_info())),
        Err(e) => println!("no usable adapter: {e}"),
    }
    ExitCode::SUCCESS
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
        Command::Devices => Ok(devices()),
        Command::Verify(a) => verify(a),
        Command::Bench(a) => bench(a),
    };
    match result {
        Ok(c) => c,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
