//! The WGSL engine against the f64 reference, on whatever adapter exists (lavapipe in CI).
//! Without an adapter these tests print SKIP and return — unless REQUIRE_GPU is set, when they fail.

use crate::support::cfg;
use mrasweep::engine::cpu::CpuEngine;
use mrasweep::engine::gpu::GpuEngine;
use mrasweep::engine::{Engine, Job};
use mrasweep::model::sensors::{gauss_pair, noise_words};
use mrasweep::model::{Replay, TraceRow};
use mrasweep::params::Config;
use mrasweep::verify::{compare, replay_ramp, verification_batch};

/// The device engine, or None (with SKIP printed) where no adapter exists and REQUIRE_GPU is unset.
fn engine(test: &str) -> Option<GpuEngine> {
    match GpuEngine::new() {
        Ok(e) => Some(e),
        Err(e) if std::env::var_os("REQUIRE_GPU").is_none() => {
            println!("SKIP {test}: no GPU adapter ({e}); set REQUIRE_GPU=1 to make this a failure");
            None
        }
        Err(e) => panic!("REQUIRE_GPU is set but no GPU engine could be made: {e}"),
    }
}

#[test]
fn gpu_draws_the_same_noise_as_the_cpu() {
    let Some(g) = engine("gpu_draws_the_same_noise_as_the_cpu") else { return };
    let keys: Vec<[u32; 4]> = (0..4096u32).map(|n| [n % 7, n / 7, n * 13 + 1, n % 2]).collect();
    let dev = g.noise_on_device(&keys).unwrap();
    for (k, d) in keys.iter().zip(&dev) {
        assert_eq!(d.words, noise_words(k[0], k[1], k[2], k[3]), "key {k:?}: integer words differ");
        let c = gauss_pair::<f32>(k[0], k[1], k[2], k[3]);
        // the words are identical; the Gaussian goes through log/sqrt/sin/cos, accurate to ~1e-5 in f32
        assert!(
            (d.gauss.0 - c.a).abs() < 1e-4 * (1.0 + c.a.abs()) && (d.gauss.1 - c.b).abs() < 1e-4 * (1.0 + c.b.abs()),
            "key {k:?}: {:?} vs {c:?}",
            d.gauss
        );
    }
}

#[test]
fn gpu_agrees_with_the_f64_reference_on_256_varied_instances() {
    let Some(mut g) = engine("gpu_agrees_with_the_f64_reference_on_256_varied_instances") else { return };
    let cfgs = verification_batch(256).unwrap();
    let replay = replay_ramp(&cfgs[0]);
    let empty = Replay::new();
    let jobs: Vec<Job> = cfgs
        .iter()
        .map(|c| Job {
            cfg: c,
            replay: if c.controller.mode == mrasweep::params::ControlMode::Replay { &replay } else { &empty },
            trace: false,
        })
        .collect();
    let reference: Vec<_> =
        CpuEngine::<f64>::new().run(&jobs, 10, &mut |_, _| {}).unwrap().into_iter().map(|r| r.outcome).collect();
    // the f32 CPU twin against the same reference: where it too leaves the tolerance, f32 rounding
    // (not the shader) moves the instance, and it is judged by its divergence flag only
    let f32_cpu: Vec<_> =
        CpuEngine::<f32>::new().run(&jobs, 10, &mut |_, _| {}).unwrap().into_iter().map(|r| r.outcome).collect();
    // the specialised pipelines (one per kernel variant) and the generic one must both agree
    g.specialise_min_steps = u64::MAX;
    let generic: Vec<_> = g.run(&jobs, 10, &mut |_, _| {}).unwrap().into_iter().map(|r| r.outcome).collect();
    let generic_report = compare(&reference, &generic, Some(&f32_cpu));
    println!("generic pipeline:\n{}", generic_report.table());
    let windows = |o: &mrasweep::model::Outcome| {
        o.windows.iter().map(|w| format!("{:?}/{:?} ", w.verdict, w.reason)).collect::<String>()
    };
    for &n in &generic_report.outcome_mismatches {
        println!("class differs at {n}: {:?}", cfgs[n].observer.integrator);
        println!("   f64 {:?} {:?}: {}", reference[n].outcome, reference[n].stop, windows(&reference[n]));
        println!("   f32 {:?} {:?}: {}", f32_cpu[n].outcome, f32_cpu[n].stop, windows(&f32_cpu[n]));
        println!("   gpu {:?} {:?}: {}", generic[n].outcome, generic[n].stop, windows(&generic[n]));
        println!("   f64 windows {:?}", reference[n].windows);
        println!("   gpu windows {:?}", generic[n].windows);
    }
    g.specialise_min_steps = 0;
    let device: Vec<_> = g.run(&jobs, 10, &mut |_, _| {}).unwrap().into_iter().map(|r| r.outcome).collect();
    let report = compare(&reference, &device, Some(&f32_cpu));
    println!("specialised pipelines:");
    println!("{}\n{}", g.describe(), report.table());
    println!("cpu-f32 vs f64:\n{}", compare(&reference, &f32_cpu, None).table());
    println!("gpu vs cpu-f32:\n{}", compare(&f32_cpu, &device, None).table());
    // the exemptions stay exceptions: at most 1 instance in 20 each
    assert!(
        report.outcome_near_threshold.len() * 20 <= cfgs.len(),
        "{} classes differ near a rule's threshold: {:?}",
        report.outcome_near_threshold.len(),
        report.outcome_near_threshold
    );
    assert!(
        report.rounding_sensitive.len() * 20 <= cfgs.len(),
        "{} rounding-sensitive instances: {:?}",
        report.rounding_sensitive.len(),
        report.rounding_sensitive
    );
    for m in &report.metrics {
        for &w in &m.outside_instances {
            let c = &cfgs[w];
            println!(
                "worst {}: instance {w}: {:?} {:?} {:?} offset {} ratio {:.3}: f64 {:?}",
                m.metric,
                c.observer.integrator,
                c.trid.method,
                c.controller.mode,
                c.sensors.u_offset_alpha_v,
                c.nominal.t_r_hat0_s / 0.0896,
                reference[w]
            );
            println!("   gpu {:?}", device[w]);
            println!("   f32 {:?}", f32_cpu[w]);
        }
    }
    assert!(generic_report.pass, "generic GPU pipeline vs f64 CPU:\n{}", generic_report.table());
    let diverged = reference.iter().filter(|o| o.diverged).count();
    assert!(
        diverged > 0 && diverged < 256,
        "the batch should hold both healthy and diverging instances ({diverged} diverged)"
    );
    assert!(report.pass, "GPU vs f64 CPU:\n{}", report.table());
}

fn trace_of(e: &mut dyn Engine, c: &Config) -> Vec<TraceRow> {
    let empty = Replay::new();
    e.run(&[Job { cfg: c, replay: &empty, trace: true }], 50, &mut |_, _| {}).unwrap().remove(0).trace
}

#[test]
fn gpu_traces_match_the_f64_reference() {
    let Some(mut g) = engine("gpu_traces_match_the_f64_reference") else { return };
    // the third: paper-working's sensored start, whose compensation fades in at the corner until the
    // hand-over and by the fade rule after it (the `open` fade of both twins)
    for (preset, sets) in [
        (
            "paper",
            &["observer.integrator=pure", "sensors.u_offset_alpha_v=0", "sensors.u_offset_beta_v=0", "trid.method=off"]
                [..],
        ),
        ("paper", &["observer.neuron_corner_hz=0.5", "controller.mode=observer_only", "trid.method=off"][..]),
        (
            "paper-working",
            &["trid.method=off", "sim.t_end_s=1.5", "scenario.load_changes=[]", "scenario.speed_changes=[]"][..],
        ),
        // one sample of computation delay with its compensation (the pending command, the rotation)
        (
            "paper-working",
            &[
                "trid.method=off",
                "sim.t_end_s=1.5",
                "scenario.load_changes=[]",
                "scenario.speed_changes=[]",
                "inverter.delay_samples=1",
            ][..],
        ),
        // the real drive: the delay, a saturating machine (the Γ model's flux states) and the averaged
        // inverter with its band per carrier period
        (
            "paper-working",
            &[
                "trid.method=off",
                "sim.t_end_s=1.5",
                "scenario.load_changes=[]",
                "scenario.speed_changes=[]",
                "inverter.delay_samples=1",
                "machine.saturation=true",
                "inverter.model=averaged",
                "inverter.ripple_band=true",
            ][..],
        ),
        // the correlation T_r law with the drive's own saturation model on the saturating machine
        // (its injection model's operating point and incremental circuit), T̂_r0 20 % off
        (
            "paper-working-corr",
            &[
                "sim.t_end_s=2.0",
                "scenario.load_changes=[]",
                "scenario.speed_changes=[]",
                "machine.saturation=true",
                "nominal.saturation=true",
                "nominal.t_r_hat0_s=0.0717",
            ][..],
        ),
    ] {
        let c = cfg(preset, sets);
        let a = trace_of(&mut CpuEngine::<f64>::new(), &c);
        let b = trace_of(&mut g, &c);
        assert_eq!(a.len(), b.len(), "{sets:?}");
        // relative to each quantity's scale: 0.5 % of rated speed, 0.5 % of ψ_r*, 1 % of the current scale
        for (ra, rb) in a.iter().zip(&b) {
            assert!((ra.time_s - rb.time_s).abs() < 1e-9);
            for (x, y, scale, what) in [
                (ra.w_m_rad_s, rb.w_m_rad_s, 146.6, "ω_m"),
                (ra.w_m_hat_rad_s, rb.w_m_hat_rad_s, 146.6, "ω̂_m"),
                (ra.psi_r_mag_wb, rb.psi_r_mag_wb, 0.45, "|ψ_r|"),
                (ra.psi_v_mag_wb, rb.psi_v_mag_wb, 0.45, "|ψ_v|"),
                (ra.i_alpha_a, rb.i_alpha_a, 6.0, "i_α"),
                (ra.t_r_hat_s, rb.t_r_hat_s, 0.0896, "T̂_r"),
            ] {
                assert!(
                    (x - y).abs() <= 0.005 * scale * if what == "i_α" { 2.0 } else { 1.0 },
                    "{sets:?} t = {} s: {what} {x} (f64) vs {y} (gpu)",
                    ra.time_s
                );
            }
        }
    }
}

#[test]
fn a_batch_larger_than_one_dispatch_is_split_and_complete() {
    let Some(mut g) = engine("a_batch_larger_than_one_dispatch_is_split_and_complete") else { return };
    let c = cfg(
        "paper",
        &[
            "observer.integrator=pure",
            "sim.t_end_s=0.05",
            "metrics.startup_s=0.01",
            "metrics.ss_window_s=0.01",
            "scenario.speed_changes=[]",
            "scenario.load_changes=[]",
        ],
    );
    let empty = Replay::new();
    g.chunk_steps = 128; // several dispatches
    let n = 5000; // several workgroups and, with the override below, several batches
    g.max_batch_override = Some(1500);
    let jobs: Vec<Job> = (0..n).map(|_| Job { cfg: &c, replay: &empty, trace: false }).collect();
    let mut last = 0;
    let out = g
        .run(&jobs, 10, &mut |d, t| {
            assert!(d >= last && d <= t);
            last = d;
        })
        .unwrap();
    assert_eq!(out.len(), n);
    assert_eq!(last, n as u64 * c.sim.n_steps());
    let first = format!("{:?}", out[0].outcome);
    assert!(
        out.iter().all(|r| r.outcome.steps_run == c.sim.n_steps() && format!("{:?}", r.outcome) == first),
        "identical instances, identical outcomes"
    );
}

#[test]
fn packing_variant_groups_into_shared_passes_changes_no_result() {
    let Some(mut g) = engine("packing_variant_groups_into_shared_passes_changes_no_result") else { return };
    // three integrators × noisy or not: six kernel variants, traced and untraced ones
    let cfgs: Vec<Config> = (0..48)
        .map(|i| {
            let integrator = ["pure", "lpf", "neuron"][i % 3];
            let offset = (i / 3 % 4) as f64 * 0.25;
            let noise = if i % 2 == 1 { 0.5 } else { 0.0 };
            cfg(
                "paper",
                &[
                    &format!("observer.integrator={integrator}"),
                    &format!("sensors.u_offset_alpha_v={offset}"),
                    &format!("sensors.u_noise_std_v={noise}"),
                    &format!("sim.instance_id={i}"),
                    "sim.t_end_s=0.2",
                    "metrics.startup_s=0.05",
                    "metrics.ss_window_s=0.05",
                    "scenario.speed_changes=[]",
                    "scenario.load_changes=[]",
                ],
            )
        })
        .collect();
    let empty = Replay::new();
    let jobs: Vec<Job> =
        cfgs.iter().enumerate().map(|(i, c)| Job { cfg: c, replay: &empty, trace: i % 7 == 0 }).collect();
    g.specialise_min_steps = 0; // one group per variant: many small batches
    let whole: Vec<_> = g.run(&jobs, 50, &mut |_, _| {}).unwrap();
    // batches of at most 7 and waves of at most 7 instances: groups split and packed differently
    g.max_batch_override = Some(7);
    g.chunk_steps = 300;
    let mut last = 0;
    let packed: Vec<_> = g
        .run(&jobs, 50, &mut |d, t| {
            assert!(d >= last && d <= t, "progress {d} of {t} after {last}");
            last = d;
        })
        .unwrap();
    assert_eq!(last, jobs.iter().map(|j| j.cfg.sim.n_steps()).sum::<u64>());
    for (i, (a, b)) in whole.iter().zip(&packed).enumerate() {
        // Debug text: NaN fields (no divergence time) compare equal there
        assert_eq!(format!("{:?}", a.outcome), format!("{:?}", b.outcome), "instance {i}");
        assert_eq!(a.trace.len(), b.trace.len(), "instance {i}");
        assert!(
            a.trace.iter().zip(&b.trace).all(|(x, y)| format!("{x:?}") == format!("{y:?}")),
            "instance {i}: traces differ"
        );
        assert_eq!(a.trace.is_empty(), i % 7 != 0, "instance {i}");
    }
}

#[test]
fn verify_command_passes_on_this_adapter() {
    if engine("verify_command_passes_on_this_adapter").is_none() {
        return;
    }
    let st = std::process::Command::new(env!("CARGO_BIN_EXE_mrasweep"))
        .args(["verify", "--instances", "96"])
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&st.stdout);
    assert!(st.status.success(), "{out}\n{}", String::from_utf8_lossy(&st.stderr));
    assert!(out.lines().any(|l| l.starts_with("PASS: 96 instances")), "{out}");
}

/// The verification batch comes from the catalogue: in 256 instances every value of every discrete
/// choice appears at least 8 times and every pair of values of two choices at least once; among the
/// sensorless instances each integrator × start-up × neuron compensation appears.
#[test]
fn the_verification_batch_covers_every_discrete_choice_of_the_catalogue() {
    use mrasweep::verify::discrete_choices;
    let batch = verification_batch(256).unwrap();
    let trees: Vec<toml::Value> = batch.iter().map(|c| toml::Value::try_from(c).unwrap()).collect();
    let value = |t: &toml::Value, path: &str| {
        let v = path.split('.').try_fold(t, |v, k| v.get(k)).unwrap_or_else(|| panic!("{path}"));
        v.as_str().map(str::to_string).unwrap_or_else(|| v.to_string())
    };
    let choices = discrete_choices();
    assert!(choices.len() >= 10, "the catalogue's enumerations and switches: {choices:?}");
    for (path, values) in &choices {
        for v in values {
            let count = trees.iter().filter(|t| &value(t, path) == v).count();
            assert!(count >= 8, "{path} = {v}: {count} of 256");
        }
    }
    for (a, (pa, va)) in choices.iter().enumerate() {
        for (pb, vb) in &choices[a + 1..] {
            for x in va {
                for y in vb {
                    assert!(
                        trees.iter().any(|t| &value(t, pa) == x && &value(t, pb) == y),
                        "{pa} = {x} with {pb} = {y} never appears"
                    );
                }
            }
        }
    }
    // each observer beside the MRAS on at least 6 instances, each with the MRAS-only settings at "none"
    for kind in ["reduced_order", "full_order_kubota", "full_order_stabilised"] {
        let on: Vec<&toml::Value> = trees.iter().filter(|t| value(t, "observer.kind") == kind).collect();
        assert!(on.len() >= 6, "{} {kind} instances", on.len());
        for t in &on {
            for (path, none) in mrasweep::params::validate::MRAS_ONLY {
                assert_eq!(&value(t, path), none, "{kind}: {path}");
            }
        }
    }
    let sensorless: Vec<&toml::Value> = trees.iter().filter(|t| value(t, "controller.mode") == "sensorless").collect();
    for i in ["pure", "lpf", "neuron"] {
        for s in ["none", "sensored", "if"] {
            for c in ["off", "exact", "continuous"] {
                assert!(
                    sensorless.iter().any(|t| value(t, "observer.integrator") == i
                        && value(t, "controller.startup") == s
                        && value(t, "observer.neuron_comp") == c),
                    "sensorless {i} × {s} × {c}"
                );
            }
        }
    }
}

/// A refined study on the GPU: its rounds run as batches of the streaming pipeline (the grid, then
/// each level's new instances over the plane), and its edge lies where the f64 engine's does.
#[test]
fn a_refined_study_runs_its_rounds_on_the_gpu_and_finds_the_f64_edge() {
    if engine("a_refined_study_runs_its_rounds_on_the_gpu_and_finds_the_f64_edge").is_none() {
        return;
    }
    use crate::refine::{axes, median, study};
    let dir = crate::support::fresh_dir("gpu", "refine");
    let probe = dir.join("probe.toml");
    std::fs::write(&probe, study(&axes(5), "")).unwrap();
    crate::support::run_cpu(&probe, &dir.join("probe"), &[]);
    let level = median(&dir.join("probe/results.csv"), "speed_err_rms_rad_s");
    let refine = format!(
        "[refine]\nx = \"tr_ratio\"\ny = \"u_offset_v\"\nmetric = \"speed_err_rms_rad_s\"\nabove = {level}\nfinest_fraction = [0.03125, 0.03125]\n"
    );
    let s = dir.join("refined.toml");
    std::fs::write(&s, study(&axes(5), &refine)).unwrap();
    let mut edges = Vec::new();
    for backend in ["cpu", "gpu"] {
        let out = dir.join(backend);
        let st =
            crate::support::bin().arg("run").arg(&s).args(["--backend", backend, "--out"]).arg(&out).output().unwrap();
        assert!(st.status.success(), "{backend}: {}", String::from_utf8_lossy(&st.stderr));
        let m: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
        let rounds: Vec<u64> = m["refine"]["rounds"].as_array().unwrap().iter().map(|r| r.as_u64().unwrap()).collect();
        println!("{backend}: rounds of {rounds:?} instances, each one batch ({})", m["engine"]);
        assert_eq!(rounds.len(), 4, "{backend}: the grid and three levels");
        let b = mrasweep::study::results::Table::read(&out.join("boundary.csv"), &|_| true).unwrap();
        let (x, y) = (b.numbers("tr_ratio").unwrap(), b.numbers("u_offset_v").unwrap());
        edges.push(x.into_iter().zip(y).collect::<Vec<(f64, f64)>>());
    }
    // each GPU edge point within one finest spacing (1/32 of each range) of an f64 one
    let (dx, dy) = (0.7 / 32.0, 2.0 / 32.0);
    let near =
        |p: &(f64, f64)| edges[0].iter().any(|q| (p.0 - q.0).abs() <= dx + 1e-12 && (p.1 - q.1).abs() <= dy + 1e-12);
    let hits = edges[1].iter().filter(|p| near(p)).count();
    assert!(edges[1].len() > 10 && hits * 100 >= 95 * edges[1].len(), "{hits} of {} GPU edge points", edges[1].len());
    std::fs::remove_dir_all(&dir).unwrap();
}
