//! The engines' commands: `verify` (GPU or cpu-f32 against the f64 reference), `bench` (throughput) and
//! `devices` (the adapters wgpu finds).

use super::CliError;
use super::args::{BenchArgs, VerifyArgs, VerifyEngine};
use crate::bench::{BENCH_HEADER, bench_line, run_bench};
use crate::engine::{Engine, Job, gpu};
use crate::model::Replay;
use crate::params;
use crate::sim::prepare;
use crate::verify::{compare, replay_ramp, replays, verification_batch};
use anyhow::Context;

/// `n` of the ids `0 … total − 1`, evenly spread and in order: `⌊k·total/n⌋` for k < n, every id
/// when `n ≥ total`.
fn spread_ids(n: u64, total: u64) -> impl Iterator<Item = u64> {
    let n = n.min(total);
    (0..n).map(move |k| ((k as u128 * total as u128) / n as u128) as u64)
}

pub fn verify(a: VerifyArgs) -> Result<(), CliError> {
    let n = a.instances as usize;
    let c = &a.config;
    let custom = c.preset.is_some() || c.config.is_some() || !c.sets.is_empty();
    let cfgs: Vec<(params::Config, Replay)> = if let Some(path) = &a.study {
        let plan = crate::study::plan_from_path(path, true)?;
        // n ids spread evenly over the study (every id when n covers it), so that every variant is in
        spread_ids(n as u64, plan.n_instances)
            .map(|id| plan.instance(id).map(|s| (s.cfg.clone(), plan.replay_for(&s.cfg).clone())))
            .collect::<Result<_, _>>()?
    } else if custom {
        let loaded = params::load(c.preset.as_deref(), c.config.as_deref(), &c.sets).map_err(CliError::bad)?;
        let base = prepare(loaded)?.0;
        (0..n)
            .map(|i| {
                let p = &base[i % base.len()];
                let mut cfg = p.cfg.clone();
                cfg.sim.instance_id = i as u32;
                (cfg, p.replay.clone())
            })
            .collect()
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
    let mut engine: Box<dyn Engine> = match a.engine {
        VerifyEngine::Gpu => Box::new(gpu::GpuEngine::new()?),
        VerifyEngine::CpuF32 => {
            let e = crate::engine::cpu::CpuEngine::<f32>::new();
            if e.simd.is_none() {
                eprintln!("note: no SIMD level here: cpu-f32 runs one instance at a time, as its twin does");
            }
            Box::new(e)
        }
    };
    eprintln!("reference: cpu (f64); under test: {}", engine.describe());
    let total = crate::engine::total_steps(&jobs);
    let outcomes = |engine: &mut dyn Engine, label: &str| -> Result<Vec<crate::model::Outcome>, CliError> {
        let bar = crate::progress::steps_bar(label, total);
        let out = engine.run(&jobs, 0, &mut |d, _| bar.set_position(d))?.into_iter().map(|r| r.outcome).collect();
        bar.finish_and_clear();
        Ok(out)
    };
    let reference = outcomes(&mut crate::engine::cpu::CpuEngine::<f64>::new(), "cpu")?;
    // the f32 arithmetic one instance at a time: where it too leaves a tolerance, f32 rounding moves
    // the instance
    let mut alone = crate::engine::cpu::CpuEngine::<f32>::new();
    alone.simd = None;
    let twin = outcomes(&mut alone, "cpu-f32 alone")?;
    let label = match a.engine {
        VerifyEngine::Gpu => "gpu",
        VerifyEngine::CpuF32 => "cpu-f32",
    };
    let tested = outcomes(engine.as_mut(), label)?;
    let report = compare(&reference, &tested, Some(&twin));
    if a.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        println!("{}", engine.describe());
        print!("{}", report.table());
    }
    if report.pass {
        Ok(())
    } else {
        Err(CliError::failure(format!("{label} does not reproduce the f64 reference within tolerance")))
    }
}

pub fn bench(a: BenchArgs) -> Result<(), CliError> {
    if !(a.t_end > 0.0 && a.t_end <= 60.0) {
        return Err(CliError::bad(format!("--t-end {} is outside (0, 60] s", a.t_end)));
    }
    if a.sizes.is_empty() || a.sizes.iter().any(|&n| n == 0 || n > 16_777_216) {
        return Err(CliError::bad(format!("--sizes {:?}: each must be in [1, 16777216]", a.sizes)));
    }
    if !a.json {
        println!(
            "paper scenario, LPF integrator, 0.5 V offsets, T_r law with injection, sensor noise; {} s per instance",
            a.t_end
        );
        println!("{BENCH_HEADER}");
    }
    let json = a.json;
    let rows = run_bench(&a.backends, &a.sizes, a.t_end, &mut |r| {
        if !json {
            println!("{}", bench_line(r));
        }
    })?;
    if json {
        println!("{}", serde_json::to_string_pretty(&rows)?);
    } else if let Some(d) = rows.iter().find(|r| r.backend == "gpu") {
        println!("gpu = {}", d.device);
    }
    Ok(())
}

pub fn devices(json: bool) -> Result<(), CliError> {
    let list = gpu::list_adapters();
    let chosen = gpu::GpuEngine::new();
    let none = "no adapters (install a Vulkan driver, e.g. apt-get install mesa-vulkan-drivers libvulkan1)";
    if json {
        let info = |i: &wgpu::AdapterInfo| serde_json::json!({"name": i.name, "backend": format!("{:?}", i.backend), "device_type": format!("{:?}", i.device_type), "driver": i.driver, "driver_info": i.driver_info});
        let v = serde_json::json!({
            "adapters": list.iter().map(info).collect::<Vec<_>>(),
            "chosen": chosen.as_ref().ok().map(|g| info(g.adapter_info())),
            "error": chosen.as_ref().err().map(|e| e.to_string()),
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
        return if list.is_empty() { Err(CliError::NoAdapter(none.into())) } else { Ok(()) };
    }
    if list.is_empty() {
        return Err(CliError::NoAdapter(none.into()));
    }
    for info in &list {
        println!("{}", gpu::describe_adapter(info));
    }
    match chosen {
        Ok(g) => println!("chosen: {}", gpu::describe_adapter(g.adapter_info())),
        Err(e) => println!("no usable adapter: {e}"),
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    #[test]
    fn spread_ids_cover_the_study_evenly_and_all_of_a_small_one() {
        assert_eq!(super::spread_ids(4, 10).collect::<Vec<_>>(), [0, 2, 5, 7]);
        assert_eq!(super::spread_ids(20, 3).collect::<Vec<_>>(), [0, 1, 2]);
        // the last variant of 8 equal ones is reached with 8 ids or more
        let ids: Vec<u64> = super::spread_ids(8, 8 * 297).collect();
        assert_eq!(ids.last().map(|id| id / 297), Some(7));
    }
}
