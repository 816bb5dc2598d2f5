//! Blocks (instances in SIMD lanes) compute bit for bit what each instance computes alone.

use mrasweep::engine::cpu::{CpuEngine, CpuFloat, LANES_AVX2, LANES_AVX512, LANES_F32_AVX2, LANES_F32_AVX512, Simd};
use mrasweep::engine::{Engine, Job};
use mrasweep::model::block::{block_key, gather};
use mrasweep::model::lanes::Portable;
use mrasweep::model::{Instance, Outcome, Real, Replay, run_instance};
use mrasweep::params::Config;
use mrasweep::verify::{replay_ramp, replays, verification_batch};
use std::collections::HashMap;

/// Every outcome field, NaN included, as text: equal text = equal bits (shortest round-trip printing).
fn text(o: &Outcome) -> String {
    format!("{o:?}")
}

/// The verification batch (every mode, integrator and T_r law, offsets 0–1 V, T̂_r/T_r 0.5–2, noise on
/// and off) shortened to 0.6 s, with a current bound that stops a third of the instances at
/// different samples, so blocks hold lanes that stop and lanes that run on.
fn batch() -> Vec<Config> {
    let mut v = verification_batch(256).expect("verification batch");
    for (i, c) in v.iter_mut().enumerate() {
        c.sim.t_end_s = 0.6;
        if i % 3 == 2 {
            c.metrics.div_current_a = 4.0 + (i % 7) as f64;
        }
    }
    v
}

/// The batch's instances grouped by block key, each group split into blocks of `N`.
fn blocks_of<T: Real<Mask = bool, Word = u32>, const N: usize>(cfgs: &[Config]) -> Vec<Vec<usize>> {
    let mut groups: HashMap<_, Vec<usize>> = HashMap::new();
    for (i, c) in cfgs.iter().enumerate() {
        if let Some(k) = block_key(&Instance::<T>::new(c, Replay::new())) {
            groups.entry(k).or_default().push(i);
        }
    }
    assert!(groups.len() >= 30, "only {} block keys", groups.len());
    groups.values().flat_map(|g| g.chunks(N).map(<[usize]>::to_vec).collect::<Vec<_>>()).collect()
}

/// Runs every block of `N` lanes and compares each lane with the instance run alone (`alone[i]`).
fn check_blocks<T: Real<Mask = bool, Word = u32>, const N: usize>(cfgs: &[Config], alone: &[Outcome]) {
    for idx in blocks_of::<T, N>(cfgs) {
        let xs: Vec<Instance<T>> = idx.iter().map(|&i| Instance::<T>::new(&cfgs[i], Replay::new())).collect();
        let refs: Vec<&Instance<T>> = xs.iter().collect();
        let mut b = gather::<T, N, Portable>(&refs);
        while b.step() {}
        for (lane, &i) in idx.iter().enumerate() {
            let in_block = b.lane_outcome(lane, &xs[lane].judging);
            assert_eq!(
                text(&in_block),
                text(&alone[i]),
                "instance {i}, lane {lane} of a block of {N} ({} used)",
                idx.len()
            );
        }
    }
}

/// The batch's outcomes one instance at a time in `T`, checked to hold lanes that stop early.
fn alone_in<T: Real<Mask = bool, Word = u32>>(cfgs: &[Config]) -> Vec<Outcome> {
    let alone: Vec<Outcome> = cfgs.iter().map(|c| run_instance::<T>(c, Replay::new(), 0).0).collect();
    let stopped = alone.iter().filter(|o| o.diverged).count();
    let ran_on = alone.len() - stopped;
    assert!(
        stopped >= 20 && ran_on >= 20,
        "the batch should stop some lanes early ({stopped} stopped, {ran_on} ran on)"
    );
    alone
}

#[test]
fn a_block_computes_bit_for_bit_what_its_instances_compute_alone() {
    let cfgs = batch();
    let alone = alone_in::<f64>(&cfgs);
    // both widths the CPU engine uses
    check_blocks::<f64, LANES_AVX512>(&cfgs, &alone);
    check_blocks::<f64, LANES_AVX2>(&cfgs, &alone);
}

/// The f32 engine (the shader's twin) in blocks: the same, in f32 lanes.
#[test]
fn an_f32_block_computes_bit_for_bit_what_its_f32_instances_compute_alone() {
    let cfgs = batch();
    let alone = alone_in::<f32>(&cfgs);
    check_blocks::<f32, LANES_F32_AVX512>(&cfgs, &alone);
    check_blocks::<f32, LANES_F32_AVX2>(&cfgs, &alone);
}

#[test]
fn the_cpu_engine_gives_the_same_results_with_and_without_blocks() {
    same_with_and_without_blocks::<f64>();
}

#[test]
fn the_f32_cpu_engine_gives_the_same_results_with_and_without_blocks() {
    same_with_and_without_blocks::<f32>();
}

fn same_with_and_without_blocks<T: CpuFloat>() {
    // the varied batch (small key groups: run one by one) and a sweep of one key (full blocks and a
    // remainder), some of both traced
    let mut cfgs = batch();
    for i in 0..(2 * LANES_AVX512 + LANES_AVX512 / 2 + 3) {
        let mut c = verification_batch(1).expect("batch").remove(0);
        c.sim.t_end_s = 0.6;
        c.sensors.u_offset_alpha_v = 0.02 * i as f64;
        c.nominal.t_r_hat0_s = 0.0896 * (0.5 + 0.03 * i as f64);
        c.sensors.u_noise_std_v = if i % 2 == 0 { 0.5 } else { 0.0 };
        c.sim.instance_id = 1000 + i as u32;
        if i % 5 == 0 {
            c.metrics.div_current_a = 6.0;
        }
        cfgs.push(c);
    }
    let replay: Vec<Replay> = cfgs.iter().map(|c| if replays(c) { replay_ramp(c) } else { Replay::new() }).collect();
    let jobs: Vec<Job> =
        cfgs.iter().zip(&replay).enumerate().map(|(i, (cfg, r))| Job { cfg, replay: r, trace: i % 37 == 0 }).collect();
    let run = |simd: Option<Simd>| {
        let mut e = CpuEngine::<T>::new();
        e.simd = simd;
        let mut last = (0, 0);
        let r = e.run(&jobs, 50, &mut |d, t| last = (d, t)).expect("cpu run");
        assert_eq!(last.0, last.1, "progress reaches the total");
        (r, e.last_plan)
    };
    let (alone, plan_alone) = run(None);
    assert_eq!(plan_alone, (0, jobs.len()));
    assert_eq!(alone.len(), jobs.len());
    // this machine's processor decides which levels run (AVX2 or better on x86-64)
    let levels: Vec<Simd> = [Simd::Avx512, Simd::Avx2, Simd::Native].into_iter().filter(|s| s.available()).collect();
    if levels.is_empty() {
        println!("SKIP block half: no AVX2 on this processor; blocks are compared lane by lane in the other test");
    }
    for level in levels {
        let (blocked, plan) = run(Some(level));
        assert!(plan.0 >= 3, "{level:?}: the one-key sweep should fill blocks: plan {plan:?}");
        for (i, (a, b)) in alone.iter().zip(&blocked).enumerate() {
            assert_eq!(text(&b.outcome), text(&a.outcome), "{level:?}: job {i}");
            assert_eq!(format!("{:?}", b.trace), format!("{:?}", a.trace), "{level:?}: job {i} trace");
            assert_eq!(a.trace.is_empty(), !jobs[i].trace, "job {i}: traced exactly when asked");
        }
    }
}

#[test]
fn the_cpu_engine_refuses_a_vector_level_the_processor_lacks() {
    let Some(missing) = [Simd::Avx512, Simd::Avx2, Simd::Native].into_iter().find(|s| !s.available()) else {
        unreachable!("no processor has both x86 and non-x86 vector levels")
    };
    let cfg = verification_batch(1).expect("batch").remove(0);
    let empty = Replay::new();
    let mut e = CpuEngine::<f64>::new();
    e.simd = Some(missing);
    let err = e.run(&[Job { cfg: &cfg, replay: &empty, trace: false }], 0, &mut |_, _| {});
    assert!(err.is_err(), "{missing:?} is not on this processor and must be refused");
}
