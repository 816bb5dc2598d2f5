//! The `mrasweep` command line: parse → validated plan → library call. Exit codes: 0 ok, 1 failure
//! while running or writing (or a failed verification), 2 bad input (nothing written), 3 no GPU
//! where one was demanded.

use anyhow::Context;
use clap::{Parser, Subcommand};
use mrasweep::bench::{BENCH_HEADER, bench_line, run_bench};
use mrasweep::engine::{Backend, EngineError, Job, engine_for, gpu};
use mrasweep::io::{check_out_folder, timestamp, write_atomic};
use mrasweep::model::Replay;
use mrasweep::params::{self, presets::PRESETS, spec::SPECS};
use mrasweep::progress::ProgressMode;
use mrasweep::report::style::FigureFormat;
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
    /// CPU worker threads (default: MRASWEEP_THREADS, else SLURM_CPUS_PER_TASK, else the CPUs this
    /// process may use).
    #[arg(long, global = true)]
    threads: Option<usize>,
    /// Figures as png, svg (the same drawing as vector graphics) or both.
    #[arg(long, global = true, value_enum, default_value_t = FigureFormat::Png)]
    figure_format: FigureFormat,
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
    Presets {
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
struct ReportArgs {
    /// Output folder (default runs/report-<UTC time>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Shrink every study (7 points per grid axis, 100 Monte Carlo samples): about a minute here.
    #[arg(long)]
    quick: bool,
    /// Engine for the studies (single instances always run on the f64 reference).
    #[arg(long, value_enum, default_value_t = Backend::Auto)]
    backend: Backend,
}

#[derive(clap::Args)]
struct RunArgs {
    /// Study file (TOML); without it the built-in default study.
    study: Option<PathBuf>,
    /// Engine: auto (GPU when an adapter exists, else CPU), gpu, cpu, cpu-f32.
    #[arg(long, value_enum, default_value_t = Backend::Auto)]
    backend: Backend,
    /// Output folder (default runs/<study>-<UTC time>); rerunning into it resumes.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Print what would run (instances, instance-steps, memory and time estimates, outputs) and stop.
    #[arg(long)]
    dry_run: bool,
    /// This process's shard `i/N` (default from SLURM_ARRAY_TASK_ID/COUNT or JOB_COMPLETION_INDEX).
    #[arg(long)]
    shard: Option<String>,
    /// Shard count for Kubernetes Indexed Jobs (with JOB_COMPLETION_INDEX).
    #[arg(long)]
    shard_count: Option<u32>,
    /// Instances per results batch (each batch is written atomically; resume granularity).
    #[arg(long, default_value_t = 4096, value_parser = clap::value_parser!(u64).range(1..=1_000_000))]
    batch_size: u64,
    /// Run studies above 1,000,000 instances.
    #[arg(long)]
    force: bool,
    /// Progress on stderr: auto (a bar on a terminal, else one JSON line per batch), bar, jsonl, none.
    #[arg(long, value_enum, default_value_t = ProgressMode::Auto)]
    progress: ProgressMode,
    /// Print the final summary (or the --dry-run plan) as JSON on stdout.
    #[arg(long)]
    json: bool,
}

#[derive(clap::Args)]
struct MergeArgs {
    /// Shard folders (each with manifest.json and results.csv).
    #[arg(required = true)]
    dirs: Vec<PathBuf>,
    /// Output folder (default runs/<study>-merged-<UTC time>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Print the summary as JSON.
    #[arg(long)]
    json: bool,
}

/// Where a run's instances come from.
#[derive(clap::Args)]
struct ConfigArgs {
    /// Starting configuration (paper-working, paper, experiment, table2, default); default: the file's
    /// `preset`, else paper-working.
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
    /// Run instance --id of this study file alone (with traces and figures).
    #[arg(long, requires = "id", conflicts_with_all = ["preset", "config", "sets", "results"])]
    study: Option<PathBuf>,
    /// Run instance --id of the study whose results folder this is (its manifest.json holds the study).
    #[arg(long, requires = "id", conflicts_with_all = ["preset", "config", "sets"])]
    results: Option<PathBuf>,
    /// The instance id (with --study or --results); its metrics equal the study's row on the same engine.
    #[arg(long)]
    id: Option<u64>,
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
    /// A study file: verify its first --instances instances.
    study: Option<PathBuf>,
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

/// One instance of a study (`sim --study FILE --id N` or `--results DIR --id N`), labelled
/// `<study>-<id>`, with the study's replay sequence when it has one.
fn study_instance(a: &SimArgs, id: u64) -> Result<(String, mrasweep::sim::Prepared), String> {
    let plan = match (&a.study, &a.results) {
        (Some(f), _) => mrasweep::study::plan_from_path(f, true).map_err(|e| e.to_string())?,
        (None, Some(dir)) => {
            let p = dir.join("manifest.json");
            let text = std::fs::read_to_string(&p).map_err(|e| format!("--results {}: {e}", p.display()))?;
            let m: mrasweep::study::run::Manifest =
                serde_json::from_str(&text).map_err(|e| format!("--results {}: {e}", p.display()))?;
            mrasweep::study::expand::plan(m.study, true).map_err(|e| e.to_string())?
        }
        (None, None) => unreachable!("called with --study or --results"),
    };
    if id >= plan.n_instances {
        return Err(format!("--id {id}: the study {} has instances 0..{}", plan.file.name, plan.n_instances));
    }
    let spec = plan.instance(id).map_err(|e| e.to_string())?;
    let label = format!("{}-{id}", mrasweep::study::check::folder_name(&plan.file.name));
    let replay = plan.replay_for(&spec.cfg).clone();
    Ok((label.clone(), mrasweep::sim::Prepared { label, cfg: spec.cfg, replay }))
}

fn sim(a: SimArgs) -> anyhow::Result<ExitCode> {
    if let Some(id) = a.id
        && (a.study.is_some() || a.results.is_some())
    {
        let (label, prepared) = match study_instance(&a, id) {
            Ok(p) => p,
            Err(e) => return Ok(bad_input(e)),
        };
        let out = a.out.clone().unwrap_or_else(|| PathBuf::from("runs").join(format!("sim-{label}-{}", timestamp())));
        return sim_prepared(&a, vec![prepared], Vec::new(), out);
    }
    if a.id.is_some() {
        return Ok(bad_input("--id needs --study FILE or --results DIR"));
    }
    let c = &a.config;
    let cfgs = match params::load(c.preset.as_deref(), c.config.as_deref(), &c.sets) {
        Ok(c) => c,
        Err(e) => return Ok(bad_input(e)),
    };
    let (prepared, notes) = match prepare(cfgs) {
        Ok(p) => p,
        Err(e) => return Ok(bad_input(e)),
    };
    let preset_name = c.preset.clone().unwrap_or_else(|| params::load::DEFAULT_PRESET.into());
    if c.preset.is_none() && c.config.is_none() {
        eprintln!(
            "note: preset {preset_name} is the paper's observer with a sensored start, exact neuron compensation and the \
             pole rule; --preset paper is the literal configuration, which diverges at start-up"
        );
    }
    let out = a.out.clone().unwrap_or_else(|| PathBuf::from("runs").join(format!("sim-{preset_name}-{}", timestamp())));
    sim_prepared(&a, prepared, notes, out)
}

fn sim_prepared(
    a: &SimArgs,
    prepared: Vec<mrasweep::sim::Prepared>,
    notes: Vec<String>,
    out: PathBuf,
) -> anyhow::Result<ExitCode> {
    if let Err(e) = check_out_folder(&out) {
        return Ok(bad_input(e));
    }
    for n in notes {
        eprintln!("note: {n}");
    }
    let mut engine = match engine_for(a.backend) {
        Ok(e) => e,
        Err(e) => return Ok(engine_error(e)),
    };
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
    let cfgs = if let Some(path) = &a.study {
        let plan = match mrasweep::study::plan_from_path(path, true) {
            Ok(p) => p,
            Err(e) => return Ok(bad_input(e)),
        };
        (0..(n as u64).min(plan.n_instances))
            .map(|id| plan.instance(id).map(|s| (s.cfg.clone(), plan.replay_for(&s.cfg).clone())))
            .collect::<Result<Vec<_>, _>>()?
    } else if custom {
        let loaded = match params::load(c.preset.as_deref(), c.config.as_deref(), &c.sets) {
            Ok(v) => v,
            Err(e) => return Ok(bad_input(e)),
        };
        let base = match prepare(loaded) {
            Ok(v) => v.0,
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

/// The shard: `--shard`, else Slurm job arrays, else Kubernetes Indexed Jobs, else the whole study.
fn resolve_shard(a: &RunArgs) -> Result<mrasweep::study::run::Shard, String> {
    use mrasweep::study::run::Shard;
    if let Some(s) = &a.shard {
        return Shard::parse(s);
    }
    let env = |k: &str| std::env::var(k).ok().filter(|v| !v.is_empty());
    if let (Some(id), Some(count)) = (env("SLURM_ARRAY_TASK_ID"), env("SLURM_ARRAY_TASK_COUNT")) {
        return slurm_shard(
            &id,
            &count,
            env("SLURM_ARRAY_TASK_MIN"),
            env("SLURM_ARRAY_TASK_MAX"),
            env("SLURM_ARRAY_TASK_STEP"),
        );
    }
    if let Some(idx) = env("JOB_COMPLETION_INDEX") {
        let n =
            a.shard_count.ok_or("JOB_COMPLETION_INDEX is set: give --shard-count N (the Indexed Job's completions)")?;
        return Shard::parse(&format!("{idx}/{n}"));
    }
    if a.shard_count.is_some() {
        return Err("--shard-count needs JOB_COMPLETION_INDEX (or use --shard i/N)".into());
    }
    Ok(Shard::WHOLE)
}

/// The shard of a Slurm array task: (ID − MIN)/STEP of COUNT, for ranges with or without a step
/// (`0-3`, `1-4`, `0-6:2`, throttled `0-3%2`). An irregular list (`1,4,9`) has no certain mapping and
/// is refused.
fn slurm_shard(
    id: &str,
    count: &str,
    min: Option<String>,
    max: Option<String>,
    step: Option<String>,
) -> Result<mrasweep::study::run::Shard, String> {
    use mrasweep::study::run::Shard;
    let num = |name: &str, v: &str| -> Result<u64, String> {
        v.trim().parse().map_err(|_| format!("{name} = {v} is not a number"))
    };
    let id = num("SLURM_ARRAY_TASK_ID", id)?;
    let count = num("SLURM_ARRAY_TASK_COUNT", count)?;
    let min = min.map_or(Ok(0), |m| num("SLURM_ARRAY_TASK_MIN", &m))?;
    let step = step.map_or(Ok(1), |s| num("SLURM_ARRAY_TASK_STEP", &s))?.max(1);
    let max = max.map_or(Ok(min + step * count.saturating_sub(1)), |m| num("SLURM_ARRAY_TASK_MAX", &m))?;
    let regular = max >= min && (max - min) % step == 0 && (max - min) / step + 1 == count;
    if !regular || id < min || (id - min) % step != 0 {
        return Err(format!(
            "this Slurm array ({count} tasks from {min} to {max}, step {step}) is not a range: the shard of task {id} is not certain; pass --shard i/N explicitly (i = the task's place in the list, N = {count})"
        ));
    }
    Shard::parse(&format!("{}/{count}", (id - min) / step))
}

fn run(a: RunArgs) -> anyhow::Result<ExitCode> {
    use mrasweep::report::study_report::report_study;
    use mrasweep::study::{
        self,
        run::{RunError, run_study},
    };
    let plan = match &a.study {
        Some(p) => study::plan_from_path(p, a.force),
        None => study::plan_from_str(study::DEFAULT_STUDY, "built-in default study (studies/default.toml)", a.force),
    };
    let plan = match plan {
        Ok(p) => p,
        Err(e) => return Ok(bad_input(e)),
    };
    let shard = match resolve_shard(&a) {
        Ok(s) => s,
        Err(e) => return Ok(bad_input(e)),
    };
    if let Some(out) = &a.out
        && let Err(e) = check_out_folder(out)
    {
        return Ok(bad_input(e));
    }
    for n in &plan.notes {
        eprintln!("note: {n}");
    }
    let out = a.out.clone().unwrap_or_else(|| {
        PathBuf::from("runs").join(format!("{}-{}", mrasweep::study::check::folder_name(&plan.file.name), timestamp()))
    });
    let (lo, hi) = shard.range(plan.n_instances);
    let steps: u64 = (lo..hi)
        .step_by(((hi - lo) / 64).max(1) as usize)
        .map(|id| plan.instance(id).map(|s| s.cfg.sim.n_steps()).unwrap_or(0))
        .max()
        .unwrap_or(0);
    if a.dry_run {
        let batch = a.batch_size.min(hi - lo);
        let gpu_bytes = batch
            * (std::mem::size_of::<mrasweep::engine::gpu::layout::GpuParams>()
                + 2 * std::mem::size_of::<mrasweep::engine::gpu::layout::GpuState>()) as u64;
        // time the f64 CPU engine (blocks included) on a sample of the shard's instances, shortened
        // to 1000 samples each, on this machine
        let probes: Vec<mrasweep::params::Config> = (0..if hi > lo { 256u64 } else { 0 })
            .map(|j| {
                let mut c = plan.instance(lo + j * (hi - lo) / 256)?.cfg;
                c.sim.t_end_s = (1000.0 * c.sim.t_s_s).max(10.0 * c.sim.t_s_s);
                c.metrics.startup_s = 0.0;
                c.metrics.ss_window_s = c.sim.t_end_s / 2.0;
                c.scenario.speed_changes.clear();
                c.scenario.load_changes.clear();
                Ok(c)
            })
            .collect::<Result<_, mrasweep::study::StudyError>>()?;
        let jobs: Vec<Job> = probes.iter().map(|cfg| Job { cfg, replay: plan.replay_for(cfg), trace: false }).collect();
        let mut cpu = mrasweep::engine::cpu::CpuEngine::<f64>::new();
        let t0 = std::time::Instant::now();
        mrasweep::engine::Engine::run(&mut cpu, &jobs, 0, &mut |_, _| {})?;
        let rate = mrasweep::engine::total_steps(&jobs) as f64 / t0.elapsed().as_secs_f64();
        let total = (hi - lo) * steps;
        let est_s = if total == 0 { 0.0 } else { total as f64 / rate };
        let cpu_name = mrasweep::engine::Engine::describe(&cpu);
        if a.json {
            let v = serde_json::json!({
                "study": plan.file.name,
                "file": a.study.as_ref().map(|p| p.display().to_string()),
                "fingerprint": plan.fingerprint,
                "instances_total": plan.n_instances,
                "shard": {"index": shard.index, "count": shard.count, "ids": [lo, hi]},
                "instance_steps": total,
                "steps_per_instance_max": steps,
                "gpu_bytes_per_batch": gpu_bytes,
                "batch_size": batch,
                "cpu_estimate_s": est_s,
                "cpu_rate_steps_per_s": rate,
                "cpu_engine": cpu_name,
                "out": out.display().to_string(),
                "outputs": ["results.csv", "results.parquet", "results.schema.json", "manifest.json", "figures/", "summary.md"],
            });
            println!("{}", serde_json::to_string_pretty(&v)?);
            return Ok(ExitCode::SUCCESS);
        }
        println!(
            "study {} ({}), fingerprint {}",
            plan.file.name,
            a.study.as_ref().map_or("built-in".into(), |p| p.display().to_string()),
            plan.fingerprint
        );
        println!(
            "instances: {} in the study, {} in shard {}/{} (ids {lo}..{hi})",
            plan.n_instances,
            hi - lo,
            shard.index,
            shard.count
        );
        println!("instance-steps: {total} ({steps} samples per instance at most)");
        println!(
            "memory: ≈ {:.1} MiB per batch of {batch} on the GPU, results stream to disk",
            gpu_bytes as f64 / 1048576.0
        );
        println!(
            "time on the f64 CPU engine: ≈ {est_s:.1} s at most, less where instances diverge and stop ({rate:.2e} instance-steps/s measured here on a sample, {cpu_name}); `mrasweep bench` gives GPU throughput"
        );
        println!(
            "outputs: {0}/results.csv, {0}/results.parquet, {0}/results.schema.json, {0}/manifest.json, {0}/figures/, {0}/summary.md (batches in {0}/batches/)",
            out.display()
        );
        return Ok(ExitCode::SUCCESS);
    }
    let mut engine = match engine_for(a.backend) {
        Ok(e) => e,
        Err(e) => return Ok(engine_error(e)),
    };
    let (threads, from) = mrasweep::threads::chosen();
    eprintln!(
        "{}: {} instances (shard {}/{}) on {} ({threads} CPU threads, from {from}) → {}",
        plan.file.name,
        hi - lo,
        shard.index,
        shard.count,
        engine.describe(),
        out.display()
    );
    let abort_after = std::env::var("MRASWEEP_ABORT_AFTER_BATCHES").ok().and_then(|v| v.parse().ok());
    let reporter = mrasweep::progress::Reporter::new(a.progress, "run", (hi - lo) * steps);
    let mut manifest =
        match run_study(&plan, shard, a.batch_size, &out, engine.as_mut(), &mut |p| reporter.update(&p), abort_after) {
            Ok(m) => m,
            Err(RunError::Refused(m)) => return Ok(bad_input(m)),
            Err(RunError::Study(e)) => return Ok(bad_input(e)),
            Err(RunError::Engine(e)) => return Ok(engine_error(e)),
            Err(e) => return Err(e.into()),
        };
    reporter.finish();
    let (table, figures) = report_study(&out, &mut manifest).map_err(anyhow::Error::msg)?;
    let t = &manifest.timings;
    let wall = t.expand_s + t.simulate_s + t.write_s + t.figures_s;
    if a.json {
        let diverged = table.col("diverged").map_or(0, |c| table.rows.iter().filter(|r| r[c] == "1").count());
        let v = serde_json::json!({
            "study": plan.file.name,
            "out": out.display().to_string(),
            "instances": table.rows.len(),
            "diverged": diverged,
            "engine": manifest.engine,
            "timings": manifest.timings,
            "wall_s": wall,
            "figures": figures.iter().map(|f| f.name.clone()).collect::<Vec<_>>(),
            "fingerprint": manifest.fingerprint,
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(ExitCode::SUCCESS);
    }
    println!(
        "{} instances in {wall:.2} s (simulate {:.2} s, figures {:.2} s): {}/results.csv (and .parquet), {} figures, {}/summary.md",
        table.rows.len(),
        t.simulate_s,
        t.figures_s,
        out.display(),
        figures.len(),
        out.display()
    );
    Ok(ExitCode::SUCCESS)
}

fn merge(a: MergeArgs) -> anyhow::Result<ExitCode> {
    use mrasweep::study::merge::merge;
    let merged = match merge(&a.dirs) {
        Ok(m) => m,
        Err(e) => return Ok(bad_input(e)),
    };
    let out = a.out.clone().unwrap_or_else(|| {
        PathBuf::from("runs").join(format!(
            "{}-merged-{}",
            mrasweep::study::check::folder_name(&merged.manifest.study.name),
            timestamp()
        ))
    });
    if let Err(e) = check_out_folder(&out) {
        return Ok(bad_input(e));
    }
    if out.exists() && std::fs::read_dir(&out).map(|mut d| d.next().is_some()).unwrap_or(false) {
        return Ok(bad_input(format!("--out {} exists and is not empty", out.display())));
    }
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let mut text = merged.header.clone();
    text.push('\n');
    for r in &merged.rows {
        text.push_str(r);
        text.push('\n');
    }
    mrasweep::study::dataset::write_results(&out, &text).map_err(anyhow::Error::msg)?;
    let mut manifest = merged.manifest;
    let (_, figures) = mrasweep::report::study_report::report_study(&out, &mut manifest).map_err(anyhow::Error::msg)?;
    if a.json {
        let v = serde_json::json!({
            "shards": a.dirs.len(),
            "instances": merged.rows.len(),
            "out": out.display().to_string(),
            "engine": manifest.engine,
            "figures": figures.iter().map(|f| f.name.clone()).collect::<Vec<_>>(),
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(ExitCode::SUCCESS);
    }
    println!(
        "merged {} shard folder(s), {} instances: {}/results.csv (and .parquet), {} figures",
        a.dirs.len(),
        merged.rows.len(),
        out.display(),
        figures.len()
    );
    Ok(ExitCode::SUCCESS)
}

fn report(a: ReportArgs) -> anyhow::Result<ExitCode> {
    let out = a.out.unwrap_or_else(|| PathBuf::from("runs").join(format!("report-{}", timestamp())));
    if let Err(e) = check_out_folder(&out) {
        return Ok(bad_input(e));
    }
    let mut engine = match engine_for(a.backend) {
        Ok(e) => e,
        Err(e) => return Ok(engine_error(e)),
    };
    let t0 = std::time::Instant::now();
    mrasweep::report::paper_report::write_paper_report(&out, a.quick, engine.as_mut()).map_err(anyhow::Error::msg)?;
    println!("wrote {}/report.md in {:.1} s", out.display(), t0.elapsed().as_secs_f64());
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

fn devices(json: bool) -> ExitCode {
    let list = gpu::list_adapters();
    let chosen = gpu::GpuEngine::new();
    if json {
        let info = |i: &wgpu::AdapterInfo| serde_json::json!({"name": i.name, "backend": format!("{:?}", i.backend), "device_type": format!("{:?}", i.device_type), "driver": i.driver, "driver_info": i.driver_info});
        let v = serde_json::json!({
            "adapters": list.iter().map(info).collect::<Vec<_>>(),
            "chosen": chosen.as_ref().ok().map(|g| info(g.adapter_info())),
            "error": chosen.as_ref().err().map(|e| e.to_string()),
        });
        println!("{}", serde_json::to_string_pretty(&v).expect("serialisable"));
        return if list.is_empty() { ExitCode::from(3) } else { ExitCode::SUCCESS };
    }
    if list.is_empty() {
        println!("no adapters (install a Vulkan driver, e.g. apt-get install mesa-vulkan-drivers libvulkan1)");
        return ExitCode::from(3);
    }
    for info in &list {
        println!("{}", gpu::describe_adapter(info));
    }
    match chosen {
        Ok(g) => println!("chosen: {}", gpu::describe_adapter(g.adapter_info())),
        Err(e) => println!("no usable adapter: {e}"),
    }
    ExitCode::SUCCESS
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    if let Err(e) = mrasweep::threads::init(cli.threads) {
        return bad_input(e);
    }
    mrasweep::report::style::set_figure_format(cli.figure_format);
    let command = cli.command.unwrap_or_else(|| Cli::parse_from(["mrasweep", "sim"]).command.expect("sim"));
    let result = match command {
        Command::Sim(a) => sim(a),
        Command::Params { json } => {
            list_params(json);
            Ok(ExitCode::SUCCESS)
        }
        Command::Presets { json } => {
            if json {
                let rows: Vec<_> =
                    PRESETS.iter().map(|(name, what)| serde_json::json!({"name": name, "what": what})).collect();
                println!("{}", serde_json::to_string_pretty(&rows).expect("serialisable"));
            } else {
                for (name, what) in PRESETS {
                    println!("{name:<12} {what}");
                }
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Devices { json } => Ok(devices(json)),
        Command::Verify(a) => verify(a),
        Command::Bench(a) => bench(a),
        Command::Run(a) => run(a),
        Command::Merge(a) => merge(a),
        Command::Report(a) => report(a),
        Command::Completions { shell } => {
            use clap::CommandFactory;
            clap_complete::generate(shell, &mut Cli::command(), "mrasweep", &mut std::io::stdout());
            Ok(ExitCode::SUCCESS)
        }
        Command::Man => {
            use clap::CommandFactory;
            match clap_mangen::Man::new(Cli::command()).render(&mut std::io::stdout()) {
                Ok(()) => Ok(ExitCode::SUCCESS),
                Err(e) => Err(e.into()),
            }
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
