//! `mrasweep report`: the seed paper's figure set and Table 2, redone, with the robustness maps and
//! Monte Carlo distributions the paper could not show, and a table of its claims against what this tool
//! measures. Single instances run on the f64 reference; the studies on the chosen engine.

use super::axis::tick;
use super::draw_error::DrawError;
use super::lines::{Image, Series, line_chart};
use super::numbers::percentile;
use super::study_report::report_study;
use super::table2::{table2_csv, table2_markdown, table2_rows};
use crate::engine::Engine;
use crate::io::{trace_csv, write_atomic};
use crate::model::{Outcome, TraceRow, run_instance};
use crate::params::{Config, load, presets};
use crate::sim::SimResult;
use crate::study::file::StudyFile;
use crate::study::plan;
use crate::study::results::Table;
use crate::study::run::{Shard, run_study};

const PAPER_TR_DC: &str = include_str!("../../studies/paper-tr-dc.toml");
const TR_LAW_GAINS: &str = include_str!("../../studies/tr-law-gains.toml");
const FOUR_QUADRANT: &str = include_str!("../../studies/four-quadrant.toml");
const TR_LAW_LM: &str = include_str!("../../studies/tr-law-lm.toml");
use std::path::Path;

/// Every file the report writes, relative to its folder (the test checks them).
pub const REPORT_FIGURES: &[&str] = &[
    "fig06_flux_pure.png",
    "fig07_flux_neuron.png",
    "fig08_paper_config.png",
    "fig08_working.png",
    "fig08_reference.png",
    "fig09_startup_error.png",
    "fig10_wrong_tr.png",
    "fig11_tr_identified.png",
    "fig11_correlation.png",
    "fig11_t_r_laws.png",
    "fig12_speed_change_error.png",
    "fig13_steady_error.png",
];

fn cfg(preset: &str, sets: &[&str]) -> Result<Config, String> {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    load(Some(preset), None, &sets).map(|mut v| v.remove(0).1).map_err(|e| e.to_string())
}

fn traced(c: &Config) -> (Outcome, Vec<TraceRow>) {
    run_instance::<f64>(c, Vec::new(), 10)
}

/// The trace rows from `from` to `to` in scenario time (from the end of the start sequence, so the
/// paper's times line up whatever the start; the start sequence is negative time).
fn window(t: &[TraceRow], from: f64, to: f64) -> Vec<&TraceRow> {
    t.iter().filter(|r| r.t_scenario_s >= from && r.t_scenario_s <= to).collect()
}

/// A curve of a time chart: legend name, the trace column, dashed?
type Curve<'a> = (&'a str, fn(&TraceRow) -> f64, bool);

fn chart(title: &str, y_label: &str, rows: &[&TraceRow], curves: &[Curve]) -> Result<Image, DrawError> {
    let x: Vec<f64> = rows.iter().map(|r| r.t_scenario_s).collect();
    let ys: Vec<Vec<f64>> = curves.iter().map(|c| rows.iter().map(|r| (c.1)(r)).collect()).collect();
    let series: Vec<Series> =
        curves.iter().zip(&ys).map(|(c, y)| Series { name: c.0, x: &x, y, dashed: c.2 }).collect();
    line_chart(title, "scenario time (s; the start sequence before 0)", y_label, &series)
}

fn pct(x: f64) -> String {
    if x.is_finite() { format!("{x:.3} %") } else { "—".into() }
}

fn windows_text(o: &Outcome) -> String {
    if o.diverged {
        return o.headline();
    }
    let w: Vec<String> =
        o.windows.iter().map(|w| format!("{} / {}", pct(w.speed_err_pct), pct(w.est_err_pct))).collect();
    format!("speed / estimation error in the windows before 1, 2 and 3 s: {}", w.join("; "))
}

/// A study file shrunk for `--quick`: at most 7 points per grid axis (a numeric value list keeps 7
/// of its values, evenly spread over its positions, both ends among them), 100 Monte Carlo samples.
fn shrink(mut f: StudyFile) -> StudyFile {
    const MAX: usize = 7;
    for a in &mut f.axis {
        if let Some(v) = a.values.as_mut().filter(|v| v.len() > MAX && v.iter().all(|x| x.is_float() || x.is_integer()))
        {
            let n = v.len();
            *v = (0..MAX).map(|k| v[(k * (n - 1) + (MAX - 1) / 2) / (MAX - 1)].clone()).collect();
        }
        if let Some(l) = &mut a.linspace {
            l.2 = l.2.min(MAX as u32);
        }
        if let Some(l) = &mut a.logspace {
            l.2 = l.2.min(MAX as u32);
        }
    }
    if let Some(m) = &mut f.monte_carlo {
        m.n = m.n.min(100);
    }
    f
}

/// Runs a study into `dir` and draws its figures; returns its results table.
fn run_and_draw(
    file: StudyFile,
    dir: &Path,
    engine: &mut dyn Engine,
) -> Result<(Table, Vec<super::study_report::Figure>), String> {
    let p = plan(file, false).map_err(|e| e.to_string())?;
    if dir.exists() {
        std::fs::remove_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    }
    let bar = crate::progress::steps_bar(
        &p.file.name,
        p.n_instances * p.variants.iter().map(|v| crate::model::start_sequence::run_steps(&v.1)).max().unwrap_or(0),
    );
    let (mut m, _lock) = run_study(
        &p,
        Shard::WHOLE,
        (4096, "the paper report's"),
        dir,
        engine,
        &mut |p| bar.set_position(p.steps_done),
        None,
    )
    .map_err(|e| e.to_string())?;
    bar.finish_and_clear();
    let figs = report_study(dir, &mut m)?.figures;
    // the report's claims read columns the study's own report does not keep: the whole table
    let table = Table::read(&dir.join("results.csv"), &|_| true)?;
    Ok((table, figs))
}

/// Writes the report into `out`; returns report.md's text.
pub fn write_paper_report(out: &Path, quick: bool, engine: &mut dyn Engine) -> Result<String, String> {
    std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
    // a figure of the report: written, and its Markdown link gathered for the section that shows it
    // (each name written once here, and in REPORT_FIGURES, the list the report promises)
    let save = |name: &str, img: Image| -> Result<String, String> {
        debug_assert!(REPORT_FIGURES.contains(&name), "{name} is not in REPORT_FIGURES");
        img.write(out, name)?;
        Ok(format!("![]({name})\n\n"))
    };
    let mut shown = String::new();
    let mut md = String::from("# The seed paper, redone\n\n");
    md += "Che, Li, Huo & Wu, *Speed Measurement of Induction Motor Based on On-Line Correction of Rotor Time Constant*, \
           Electric Machines & Control Application 2019(1):101–107 — the corrected seed machine (inductances in H, 2 pole pairs), \
           T_s = 100 µs, assumptions as in docs/guide.md (Assumptions). Single instances: f64 CPU reference. ";
    md += &format!("Studies: {}{}.\n\n", engine.describe(), if quick { ", shrunk by --quick" } else { "" });

    // the paper's figures, Table 2 (after the claims and the map of where each observer breaks)
    let mut body = String::new();
    // Fig. 6: the pure integrator with 0.5 V offset, loop closed on the true speed so that the voltage
    // model's own drift shows. Fig. 7: the neuron chain at the working point, sensorless, same offset.
    let f6 = cfg("paper", &["observer.integrator=pure", "trid.method=off", "controller.mode=observer_only"])?;
    let f7 = cfg("paper-working", &["trid.method=off"])?;
    let (o6, t6) = traced(&f6);
    let (o7, t7) = traced(&f7);
    let psi_s = [
        ("ψ_sα (voltage model)", (|r: &TraceRow| r.psi_s_vm_alpha_wb) as fn(&TraceRow) -> f64, false),
        ("ψ_sβ (voltage model)", |r| r.psi_s_vm_beta_wb, false),
    ];
    shown += &save(
        "fig06_flux_pure.png",
        chart("Fig. 6 — stator flux, pure integrator, 0.5 V offset", "flux (Wb)", &window(&t6, 0.0, 3.0), &psi_s)?,
    )?;
    shown += &save(
        "fig07_flux_neuron.png",
        chart(
            "Fig. 7 — stator flux, compensated neuron chain (working point), 0.5 V offset",
            "flux (Wb)",
            &window(&t7, 0.0, 3.0),
            &psi_s,
        )?,
    )?;
    let late7 = window(&t7, 2.0, 3.0);
    let mean7 = late7.iter().map(|r| r.psi_s_vm_alpha_wb).sum::<f64>() / late7.len().max(1) as f64;
    let max7 = late7.iter().map(|r| r.psi_v_mag_wb).fold(0.0, f64::max);
    let drift6 = {
        let w = window(&t6, 0.5, o6.diverged_at_s.min(3.0));
        let (a, b) = (w.first().unwrap(), w.last().unwrap());
        ((b.psi_s_vm_beta_wb - b.psi_s_beta_wb) - (a.psi_s_vm_beta_wb - a.psi_s_beta_wb))
            / (b.t_scenario_s - a.t_scenario_s)
    };
    body += "## Fig. 6/7 — voltage-model flux with a 0.5 V DC offset\n\n";
    body += &std::mem::take(&mut shown);
    body += &format!(
        "*Fig. 6: speed loop closed on the true speed (observer alongside), so the pure integrator is seen alone: the stator-flux \
         error grows at {drift6:.3} Wb/s (U_0 = 0.5 V) until the flux bound at {:.2} s. Fig. 7: the paper's neuron chain at the working \
         point — premagnetised and ramped, scenario from t0 = {:.1} s, sensored start handed over at {:.2} s (scenario time {:+.2} s), exact compensation of both neurons at ω̂_f, speed-adaptation pole {} rad/s from the \
         compensation-loop rule — sensorless: bounded (max |ψ_r| {max7:.3} Wb over 2–3 s), mean ψ_sα {mean7:.4} Wb — no DC drift, as the \
         paper's Fig. 7 shows; {}.*\n\n",
        o6.diverged_at_s,
        o7.scenario_t0_s,
        o7.handover_at_s,
        o7.handover_at_s - o7.scenario_t0_s,
        crate::model::speed_mras::speed_pole(&f7),
        windows_text(&o7)
    );

    // Fig. 8/9: the paper's scenario: the literal configuration, the working point, a reference
    let paper = cfg("paper", &[])?;
    let working = cfg("paper-working", &[])?;
    let reference =
        cfg("paper", &["observer.integrator=pure", "sensors.u_offset_alpha_v=0", "sensors.u_offset_beta_v=0"])?;
    let (o8p, t8p) = traced(&paper);
    let (o8w, t8w) = traced(&working);
    let (o8r, t8r) = traced(&reference);
    let speeds = [
        ("reference ω*", (|r: &TraceRow| r.w_ref_rad_s) as fn(&TraceRow) -> f64, true),
        ("true ω_m", |r| r.w_m_rad_s, false),
        ("estimated ω_m,est", |r| r.w_m_hat_rad_s, false),
    ];
    shown += &save(
        "fig08_paper_config.png",
        chart(
            "Fig. 8 — the literal paper (neuron, 0.5 V, T_r law): diverges",
            "speed (rad/s, mech.)",
            &window(&t8p, 0.0, 3.0),
            &speeds,
        )?,
    )?;
    shown += &save(
        "fig08_working.png",
        chart(
            "Fig. 8 — working point (sensored start, compensation, pole rule; 0.5 V, T_r law)",
            "speed (rad/s, mech.)",
            &window(&t8w, -o8w.scenario_t0_s, 3.0),
            &speeds,
        )?,
    )?;
    shown += &save(
        "fig08_reference.png",
        chart(
            "Fig. 8 — pure integrator, no offset, T_r law",
            "speed (rad/s, mech.)",
            &window(&t8r, 0.0, 3.0),
            &speeds,
        )?,
    )?;
    let errs = [
        ("estimation ω_m,est − ω_m", (|r: &TraceRow| r.w_m_hat_rad_s - r.w_m_rad_s) as fn(&TraceRow) -> f64, false),
        ("tracking ω_m − ω*", |r| r.w_m_rad_s - r.w_ref_rad_s, false),
    ];
    shown += &save(
        "fig09_startup_error.png",
        chart(
            "Fig. 9 — start-up errors, working point (premagnetised, ramped)",
            "error (rad/s, mech.)",
            &window(&t8w, -o8w.scenario_t0_s, 0.8),
            &errs,
        )?,
    )?;
    let after_handover = |t: &[TraceRow], from: f64| {
        t.iter()
            .filter(|r| r.time_s >= from && r.time_s <= from + 0.5)
            .map(|r| (r.w_m_hat_rad_s - r.w_m_rad_s).abs())
            .fold(0.0, f64::max)
    };
    body += "## Fig. 8/9 — the paper's scenario\n\n";
    body += &std::mem::take(&mut shown);
    body += &format!(
        "*80 rad/s from standstill, 100 rad/s from 1 s, rated load (2.52 N·m) from 2 s, 0.5 V offset, the paper's T_r law (21). \
         The literal paper: {}: the neurons (corner 12.7 Hz at T_s = 100 µs) remove the DC flux of the standstill start and the \
         sensorless loop runs away. At the working point (the three additions, each named in Fig. 7's caption; premagnetised for \
         4·T̂_r0 and ramped at T_N/(2J), the scenario's times counted from the end of that): {}, handed over \
         at {:.2} s once the estimate agreed; the largest |estimation error| in the 0.5 s after the hand-over is {:.3} rad/s. The remaining error under load \
         is the T_r law's: it drifts T̂_r to {:.4} s ({:+.1} %), see the T_r sections. Pure integrator without offset: {}.*\n\n",
        windows_text(&o8p),
        windows_text(&o8w),
        o8w.handover_at_s,
        after_handover(&t8w, o8w.handover_at_s),
        o8w.t_r_hat_final_s,
        o8w.t_r_err_pct,
        windows_text(&o8r),
    );

    // Fig. 10/11: wrong T_r without identification, and with the paper's law
    let wrong = [
        "observer.integrator=pure",
        "sensors.u_offset_alpha_v=0",
        "sensors.u_offset_beta_v=0",
        "machine.r_r_ohm=2.512",
        "nominal.t_r_hat0_s=0.0896",
        "trid.inj_amp_a=0.1",
    ];
    let mut s10 = wrong.to_vec();
    s10.push("trid.method=off");
    let mut s11 = wrong.to_vec();
    s11.push("trid.method=paper");
    let (o10, t10) = traced(&cfg("paper", &s10)?);
    let (o11, t11) = traced(&cfg("paper", &s11)?);
    shown += &save(
        "fig10_wrong_tr.png",
        chart(
            "Fig. 10 — actual T_r 0.127 s, estimate fixed at 0.0896 s",
            "speed (rad/s, mech.)",
            &window(&t10, 0.0, 3.0),
            &speeds,
        )?,
    )?;
    shown += &save(
        "fig11_tr_identified.png",
        chart(
            "Fig. 11 — actual T_r 0.127 s, paper's T_r law",
            "speed (rad/s, mech.)",
            &window(&t11, 0.0, 3.0),
            &speeds,
        )?,
    )?;
    body += "## Fig. 10/11 — a wrong rotor time constant, without and with identification\n\n";
    body += &std::mem::take(&mut shown);
    body += &format!(
        "*Actual T_r = 0.127 s (R_r = 2.512 Ω), T̂_r0 = 0.0896 s, pure integrator, no offset, 0.1 A at 20 Hz on i_sM*. Without \
         identification: {}. With the paper's law: {}; final T̂_r = {:.4} s ({:+.1} % of the actual).*\n\n",
        windows_text(&o10),
        windows_text(&o11),
        o11.t_r_hat_final_s,
        o11.t_r_err_pct
    );

    // Fig. 11 redone at the working point: law (21) and the correlation law, T̂_r(t) beside the speed
    let at_127 = ["machine.r_r_ohm=2.512"];
    let (o11p, t11p) = traced(&cfg("paper-working-corr", &[at_127[0], "trid.method=paper"])?);
    let (o11c, t11c) = traced(&cfg("paper-working-corr", &[at_127[0], "trid.method=correlation"])?);
    shown += &save(
        "fig11_correlation.png",
        chart(
            "Fig. 11 (working point) — actual T_r 0.127 s, correlation T_r law",
            "speed (rad/s, mech.)",
            &window(&t11c, 0.0, 3.0),
            &speeds,
        )?,
    )?;
    {
        let (xp, xc): (Vec<f64>, Vec<f64>) =
            (t11p.iter().map(|r| r.t_scenario_s).collect(), t11c.iter().map(|r| r.t_scenario_s).collect());
        let yp: Vec<f64> = t11p.iter().map(|r| r.t_r_hat_s).collect();
        let yc: Vec<f64> = t11c.iter().map(|r| r.t_r_hat_s).collect();
        let ya: Vec<f64> = t11c.iter().map(|r| r.t_r_s).collect();
        let series = [
            Series { name: "actual T_r", x: &xc, y: &ya, dashed: true },
            Series { name: "estimate, law (21)", x: &xp, y: &yp, dashed: false },
            Series { name: "estimate, correlation law", x: &xc, y: &yc, dashed: false },
        ];
        shown += &save(
            "fig11_t_r_laws.png",
            line_chart(
                "Estimated T_r, working point: law (21) and the correlation law",
                "scenario time (s; the start sequence before 0)",
                "rotor time constant (s)",
                &series,
            )?,
        )?;
    }
    body += "### Fig. 11 at the working point — law (21) against the correlation law\n\n";
    body += &std::mem::take(&mut shown);
    body += &format!(
        "*Working point (neuron integrator, 0.5 V, sensored start, exact compensation, pole rule), actual T_r = 0.127 s, \
         T̂_r0 = 0.0896 s, 0.1 A at 10 Hz on i_sM*. Law (21): final T̂_r {:.4} s ({:+.1} %), moved only by the start-up and the \
         steps; {}. The correlation law (not the paper's, docs/method.md §3.5): final T̂_r {:.4} s ({:+.1} %), held while the speed \
         loop settles after each step; {}.*\n\n",
        o11p.t_r_hat_final_s,
        o11p.t_r_err_pct,
        windows_text(&o11p),
        o11c.t_r_hat_final_s,
        o11c.t_r_err_pct,
        windows_text(&o11c)
    );

    // Fig. 12/13: speed error around the speed change and in steady state, at the working point with
    // T_r known (the T_r law's own drift is the subject of the T_r sections)
    let w12 = cfg("paper-working", &["trid.method=off"])?;
    let (o12, t12) = traced(&w12);
    shown += &save(
        "fig12_speed_change_error.png",
        chart(
            "Fig. 12 — errors around the speed change (working point, T_r known)",
            "error (rad/s, mech.)",
            &window(&t12, 0.9, 1.4),
            &errs,
        )?,
    )?;
    shown += &save(
        "fig13_steady_error.png",
        chart(
            "Fig. 13 — errors in steady state, rated load (working point, T_r known)",
            "error (rad/s, mech.)",
            &window(&t12, 2.5, 3.0),
            &errs,
        )?,
    )?;
    let ss13 = window(&t12, 2.7, 3.0);
    let max13 = ss13.iter().map(|r| (r.w_m_hat_rad_s - r.w_m_rad_s).abs()).fold(0.0, f64::max);
    body += "## Fig. 12/13 — speed error at the speed change and in steady state\n\n";
    body += &std::mem::take(&mut shown);
    body += &format!(
        "*Working point (sensored start, exact neuron compensation, pole rule), 0.5 V offset, T_r known: {}. Largest |estimation \
         error| within 0.4 s after the change: {:.3} rad/s; in the last 0.3 s under rated load: {max13:.4} rad/s ({:.4} % of 100 rad/s).*\n\n",
        windows_text(&o12),
        window(&t12, 1.0, 1.4).iter().map(|r| (r.w_m_hat_rad_s - r.w_m_rad_s).abs()).fold(0.0, f64::max),
        max13
    );
    write_atomic(&out.join("trace_reference.csv"), trace_csv(&t8r).as_bytes()).map_err(|e| e.to_string())?;
    write_atomic(&out.join("trace_working.csv"), trace_csv(&t12).as_bytes()).map_err(|e| e.to_string())?;

    // Table 2
    let t2: Vec<SimResult> = presets::table2()
        .into_iter()
        .map(|(label, c)| {
            let (outcome, _) = run_instance::<f64>(&c, Vec::new(), 0);
            SimResult { label, cfg: c, outcome, dir: out.to_path_buf() }
        })
        .collect();
    let rows = table2_rows(&t2);
    write_atomic(&out.join("table2.csv"), table2_csv(&rows).as_bytes()).map_err(|e| e.to_string())?;
    body += "## Table 2 — identified rotor time constant\n\n";
    body += &table2_markdown(&rows);
    body += "\n*Final T̂_r after 3 s of the paper scenario at the working point (neuron integrator, 0.5 V offset, sensored start, exact \
           compensation, pole rule), T̂_r0 = 0.0896 s, every law with the same 0.1 A at 10 Hz on i_sM*, laws on from 0.5 s. `coupled` and \
           `paper` (law (21)) cannot see T_r in steady state (docs/method.md §3.5): what they end at is what the start-up and the steps \
           left. `correlation` is this tool's filter-matched MIT-rule law, not the paper's. The last two columns are printed in the \
           paper, not measured here.*\n\n";

    // the robustness studies: each study's answer to "where does it break" inline, the rest of its
    // figures linked in the appendix (and shown in its own summary.md)
    let mut robust = String::new();
    let mut appendix = String::from(
        "## Appendix — every figure of the studies\n\nEach study folder's `summary.md` shows these with their captions; listed here by the question each answers.\n\n",
    );
    let mut inline = |dir: &str, figs: &[super::study_report::Figure], shown: &[&str]| -> String {
        let mut md = String::new();
        appendix += &format!("**`studies/{dir}`** ([summary](studies/{dir}/summary.md))\n\n");
        for f in figs {
            let link = format!("studies/{dir}/figures/{}", f.name);
            appendix += &format!("- [{}]({link})\n", f.question);
            if shown.contains(&f.name.as_str()) {
                md += &format!("*{}*\n\n![]({link})\n\n", f.question);
                if !f.caption.is_empty() {
                    md += &format!("*{}.*\n\n", f.caption);
                }
            }
        }
        appendix += "\n";
        md
    };
    let grid: StudyFile = toml::from_str(PAPER_TR_DC).map_err(|e| e.to_string())?;
    let grid = if quick { shrink(grid) } else { grid };
    let (dt, dfigs) = run_and_draw(grid, &out.join("studies/paper-tr-dc"), engine)?;
    robust += "## Robustness maps — T̂_r0/T_r × DC offset, every observer × T_r identification\n\n";
    robust += "*A row per observer, a column per T_r law. The outcome map says where each settles and how it fails elsewhere; the error map \
               shows the median steady-state error (worst of the three windows) where it settles, the red line the 0.2 % of the paper's claim. \
               Summary: `studies/paper-tr-dc/summary.md`.*\n\n";
    robust += &inline("paper-tr-dc", &dfigs, &["outcome.png", "map_ss_speed_err_max_pct.png"]);
    let mc_text = include_str!("../../studies/monte-carlo.toml");
    let mc: StudyFile = toml::from_str(mc_text).map_err(|e| e.to_string())?;
    let mc = if quick { shrink(mc) } else { mc };
    let (mt, mfigs) = run_and_draw(mc, &out.join("studies/monte-carlo"), engine)?;
    robust += "## Monte Carlo — plant parameters, load, per-phase offsets, noise\n\n*See `studies/monte-carlo/summary.md` for the counts per outcome class.*\n\n";
    robust += &inline("monte-carlo", &mfigs, &["ecdf.png"]);
    let fq: StudyFile = toml::from_str(FOUR_QUADRANT).map_err(|e| e.to_string())?;
    let fq = if quick { shrink(fq) } else { fq };
    let (_, qfigs) = run_and_draw(fq, &out.join("studies/four-quadrant"), engine)?;
    robust += "## Four quadrants — speed × load, motoring and regenerating

*Each observer started at 100 rad/s in the target's \
               direction, loaded there and then run to the speed (T_r known, no offset). Black: stator frequency ω_s = 0; blue and purple: \
               ω_s = ±1.2·ω_c and ±1.5·ω_c of the integrator's corner. From `studies/four-quadrant/summary.md`; maps: the appendix (the report \
               keeps 15 figures inline); docs/method.md §8.1 says where each breaks and why.*\n\n";
    // the study summary's own statement, per variant
    let fq_md = std::fs::read_to_string(out.join("studies/four-quadrant/summary.md")).map_err(|e| e.to_string())?;
    if let Some(at) = fq_md.find("## Four quadrants") {
        let section = &fq_md[at + "## Four quadrants".len()..];
        let end = section.find("\n## ").unwrap_or(section.len());
        robust += section[..end].trim();
        robust += "\n\n";
    }
    robust += &inline("four-quadrant", &qfigs, &[]);

    // what the T_r law's gain and excitation decide
    let gains: StudyFile = toml::from_str(TR_LAW_GAINS).map_err(|e| e.to_string())?;
    let gains = if quick { shrink(gains) } else { gains };
    let (gt, gfigs) = run_and_draw(gains, &out.join("studies/tr-law-gains"), engine)?;
    let gerr = gt.numbers("t_r_abs_err_pct").unwrap_or_default();
    let g_ok = gerr.iter().filter(|e| **e <= 5.0).count();
    let gki = gt.numbers("trid.paper_ki").unwrap_or_default();
    let min_ki = gerr.iter().zip(&gki).filter(|(e, _)| **e <= 5.0).map(|(_, k)| *k).fold(f64::INFINITY, f64::min);
    robust += "## The T_r law's gain and excitation\n\n";
    robust += &format!(
        "*Actual T_r = 0.127 s, T̂_r0 = 0.0896 s, sensorless, pure integrator, no offset: law (21)'s integral gain against the i_sM* injection amplitude. \
         {g_ok} of {} cells end within 5 % of the actual T_r, none with K_i below {} Wb; at the default K_i = {} Wb (not tuned) the law ends at {:+.1} % (Fig. 11). \
         Maps: the appendix.*\n\n",
        gt.len(),
        if min_ki.is_finite() { format!("{min_ki:.3}") } else { "—".into() },
        f6.trid.paper_ki,
        o11.t_r_err_pct
    );
    robust += &inline("tr-law-gains", &gfigs, &[]);

    // what the correlation law identifies when L_m (saturation) and R_s are wrong
    let lm: StudyFile = toml::from_str(TR_LAW_LM).map_err(|e| e.to_string())?;
    let lm = if quick { shrink(lm) } else { lm };
    let (lt, lfigs) = run_and_draw(lm.clone(), &out.join("studies/tr-law-lm"), engine)?;
    robust += &super::tr_law_lm::section(&lt, &lm)?;
    robust += &inline("tr-law-lm", &lfigs, &[]);

    // claims against measurements
    // rows of a results table whose columns hold the given values
    let select = |t: &Table, keys: &[(&str, &str)]| -> Vec<usize> {
        (0..t.len()).filter(|&n| keys.iter().all(|(c, v)| t.col(c).is_some_and(|c| t.cell(n, c) == *v))).collect()
    };
    let diverged_of =
        |t: &Table, rows: &[usize]| rows.iter().filter(|&&n| t.is_true(n, t.col("diverged").unwrap())).count();
    let within = |t: &Table, rows: &[usize], level: f64| {
        let m = t.col("ss_speed_err_max_pct").unwrap();
        rows.iter().filter(|&&n| t.num(n, m) <= level).count()
    };
    let literal = select(&dt, &[("variant", "paper"), ("trid.method", "paper")]);
    let (pd, pn) = (diverged_of(&dt, &literal), literal.len());
    let working_off = select(&dt, &[("variant", "working"), ("trid.method", "off")]);
    let (wd, wn, ww) = (diverged_of(&dt, &working_off), working_off.len(), within(&dt, &working_off, 0.2));
    let mc_literal = select(&mt, &[("variant", "paper")]);
    let (md_, mn) = (diverged_of(&mt, &mc_literal), mc_literal.len());
    let mc_working = select(&mt, &[("variant", "working+paper")]);
    let (mwd, mwn) = (diverged_of(&mt, &mc_working), mc_working.len());
    let pure_paper = select(&dt, &[("variant", "pure"), ("trid.method", "paper")]);
    let pw = within(&dt, &pure_paper, 0.2);
    let any_within = within(&dt, &(0..dt.len()).collect::<Vec<_>>(), 0.2);
    let final_of =
        |r: &super::table2::Table2Row, m: crate::params::TrIdMethod| r.law(m).map_or(f64::NAN, |l| l.t_r_hat_s);
    let t2_paper: Vec<String> =
        rows.iter().map(|r| format!("{:.4}", final_of(r, crate::params::TrIdMethod::Paper))).collect();
    let corr_err: Vec<f64> = rows
        .iter()
        .map(|r| 100.0 * (final_of(r, crate::params::TrIdMethod::Correlation) / r.t_r_actual_s - 1.0))
        .collect();
    let t2_printed: Vec<String> = rows.iter().map(|r| format!("{:.3}", r.paper_printed_proposed_s)).collect();
    let med_err = percentile(
        &rows
            .iter()
            .map(|r| (100.0 * (final_of(r, crate::params::TrIdMethod::Paper) - r.t_r_actual_s) / r.t_r_actual_s).abs())
            .collect::<Vec<_>>(),
        50.0,
    );
    let mut claims = String::new();
    claims += "## The paper's claims against these measurements\n\n";
    claims += "*\"With the additions\" means the working point: a sensored start handed over once the observer agrees, exact compensation of \
           both neurons at the estimated synchronous frequency, and the speed-adaptation pole from the compensation-loop rule, after a \
           drive's start sequence (premagnetisation, ramp; the scenario's times count from its end). None of these is in the paper.*\n\n| claim | measured here | verdict |\n|---|---|---|\n";
    claims += &format!(
        "| steady-state speed error < 0.2 % (Sect. 3) | literal paper: {}; with the additions, T_r known: {}; with the additions and the paper's T_r law: {} | only with the additions, and only with T_r known or identified: the literal configuration does not start |\n",
        windows_text(&o8p),
        windows_text(&o12),
        windows_text(&o8w)
    );
    claims += &format!(
        "| Table 2: the proposed law finds T_r (0.083 / 0.095 / 0.119 / 0.153 s) | paper law at the default gains: {} (printed {}); median absolute error {med_err:.1} %; gain map: {g_ok} of {} cells within 5 % for T_r = 0.127 s | not at all at the default gains; {} |\n",
        t2_paper.join(" / "),
        t2_printed.join(" / "),
        gt.len(),
        if g_ok > 0 {
            format!(
                "the law's T̂_r lands within 5 % with K_i ≥ {min_ki:.3} Wb, {:.0}× the default (gain map; carried by transients)",
                min_ki / f6.trid.paper_ki
            )
        } else {
            "no gain on the map finds it".into()
        }
    );
    claims += &format!(
        "| T_r identified (Table 2) | law (21): blind in steady state (ε → 0 for any T̂_r once the speed MRAS has aligned the fluxes); \
         the correlation law (not the paper's: filter-matched MIT rule on a 0.1 A, 10 Hz injection): {} % | by law (21): no; by the \
         correlation law: {} |\n",
        corr_err.iter().map(|e| format!("{e:+.1}")).collect::<Vec<_>>().join(" / "),
        if corr_err.iter().all(|e| e.abs() <= 2.0) {
            "within ±2 % at all four T_r"
        } else {
            "not within ±2 % at every T_r"
        }
    );
    claims += &format!(
        "| the neuron integrator is immune to DC drift (Fig. 7) | flux bounded, no drift (mean ψ_sα {mean7:.4} Wb); literal: diverges in {pd} of {pn} grid cells and {md_} of {mn} Monte Carlo samples; with the additions: {wd} of {wn} grid cells and {mwd} of {mwn} Monte Carlo samples diverge | holds: the chain removes the drift with or without the additions, but only with them does the observer run |\n"
    );
    claims += &format!(
        "| the observer is not affected by T_r change (Fig. 10/11) | T_r 0.127 s vs 0.0896 s: without ID {}; with the law {} | {} |\n",
        windows_text(&o10),
        windows_text(&o11),
        if o11.ss_speed_err_max_pct < 0.2 { "holds" } else { "not at all: the law leaves the error" }
    );
    claims += &format!(
        "| (not claimed) where each meets 0.2 % | with the additions, T_r law off: {ww} of {wn} grid cells (near T̂_r0 = T_r, any offset); pure integrator with the paper's law: {pw} of {} cells; all variants: {any_within} of {} | with the additions the offset no longer matters; the T_r mismatch does |\n",
        pure_paper.len(),
        dt.len()
    );
    // the order a reader wants: the verdicts, where each observer breaks, then the evidence
    md += &claims;
    md += "\n";
    md += &where_each_breaks(&dt);
    md += &body;
    md += &robust;
    md += &appendix;
    debug_assert!(shown.is_empty(), "figures saved but not shown: {shown}");
    // with SVG only, the links name the .svg files
    if super::style::figure_format() == super::style::FigureFormat::Svg {
        md = md.replace(".png)", ".svg)");
    }
    let p = out.join("report.md");
    write_atomic(&p, md.as_bytes()).map_err(|e| format!("{}: {e}", p.display()))?;
    Ok(md)
}

/// The runs of consecutive grid values where `ok` holds, as "a–b" ranges ("nowhere" when none).
fn runs(xs: &[f64], ok: &[bool]) -> String {
    let mut parts = Vec::new();
    let mut start = None;
    for k in 0..=xs.len() {
        match (start, ok.get(k).copied().unwrap_or(false)) {
            (None, true) => start = Some(k),
            (Some(a), false) => {
                let b = k - 1;
                parts.push(if a == b { tick(xs[a]) } else { format!("{}–{}", tick(xs[a]), tick(xs[b])) });
                start = None;
            }
            _ => {}
        }
    }
    if parts.is_empty() { "nowhere".into() } else { parts.join(", ") }
}

/// "Where each observer breaks", from the T̂_r0/T_r × offset grid: per observer and T_r law, the
/// cells that settle and that meet the paper's 0.2 %, and along the T_r-mismatch axis at the smallest
/// and the largest offset the ranges where they do.
fn where_each_breaks(dt: &Table) -> String {
    let (Some(v), Some(l), Some(x), Some(y), Some(o), Some(m)) = (
        dt.col("variant"),
        dt.col("trid.method"),
        dt.col("tr_ratio"),
        dt.col("u_offset_v"),
        dt.col("outcome"),
        dt.col("ss_speed_err_max_pct"),
    ) else {
        return String::new();
    };
    let sorted = |c: usize| {
        let mut v: Vec<f64> = (0..dt.len()).map(|n| dt.num(n, c)).filter(|x| x.is_finite()).collect();
        v.sort_by(f64::total_cmp);
        v.dedup();
        v
    };
    let (xs, ys) = (sorted(x), sorted(y));
    let (Some(&y0), Some(&y1)) = (ys.first(), ys.last()) else { return String::new() };
    let mut cases: Vec<(String, String)> = Vec::new();
    for n in 0..dt.len() {
        let key = (dt.cell(n, v).into_owned(), dt.cell(n, l).into_owned());
        if !cases.contains(&key) {
            cases.push(key);
        }
    }
    let mut md = String::from("## Where each observer breaks\n\n");
    md += &format!(
        "*From the T̂_r0/T_r × DC-offset grid below ({} × {} cells): per observer and T_r law, the cells where it settles and where it \
         meets the paper's 0.2 %, and along T̂_r0/T_r the ranges where it does at {} V and at {} V offset.*\n\n",
        xs.len(),
        ys.len(),
        tick(y0),
        tick(y1)
    );
    md += &format!(
        "| observer | T_r law | settles (cells) | ≤ 0.2 % (cells) | settles at {0} V | at {1} V | ≤ 0.2 % at {0} V | at {1} V | final T̂_r error, settled at {0} V |\n|---|---|---|---|---|---|---|---|---|\n",
        tick(y0),
        tick(y1)
    );
    let te = dt.col("t_r_err_pct");
    let mut best: Option<(usize, String)> = None;
    let mut never = Vec::new();
    for (variant, law) in &cases {
        let rows: Vec<usize> = (0..dt.len()).filter(|&n| dt.cell(n, v) == *variant && dt.cell(n, l) == *law).collect();
        let settled = |n: usize| dt.cell(n, o) == "settled";
        let within = |n: usize| settled(n) && dt.num(n, m) <= 0.2;
        let along = |yv: f64, f: &dyn Fn(usize) -> bool| -> Vec<bool> {
            xs.iter().map(|&xv| rows.iter().any(|&n| dt.num(n, x) == xv && dt.num(n, y) == yv && f(n))).collect()
        };
        let (ns, nw) = (rows.iter().filter(|&&n| settled(n)).count(), rows.iter().filter(|&&n| within(n)).count());
        // where the law left T̂_r, over the settled cells at the smallest offset
        let t_r_err: Vec<f64> = te
            .map(|c| rows.iter().filter(|&&n| dt.num(n, y) == y0 && settled(n)).map(|&n| dt.num(n, c)).collect())
            .unwrap_or_default();
        let t_r_range = match (law.as_str(), t_r_err.is_empty()) {
            ("off", _) | (_, true) => "—".to_string(),
            _ => format!("{:+.1} … {:+.1} %", percentile(&t_r_err, 0.0), percentile(&t_r_err, 100.0)),
        };
        md += &format!(
            "| {variant} | {law} | {ns} of {} | {nw} | {} | {} | {} | {} | {t_r_range} |\n",
            rows.len(),
            runs(&xs, &along(y0, &settled)),
            runs(&xs, &along(y1, &settled)),
            runs(&xs, &along(y0, &within)),
            runs(&xs, &along(y1, &within)),
        );
        if ns == 0 {
            never.push(format!("{variant} ({law})"));
        }
        if best.as_ref().is_none_or(|b| nw > b.0) {
            best = Some((nw, format!("{variant} with the T_r law {law}")));
        }
    }
    md += "\n";
    if let Some((nw, who)) = best {
        md += &format!("Most cells within 0.2 %: {who}, {nw} of {}. ", xs.len() * ys.len());
    }
    if !never.is_empty() {
        md += &format!("Settles nowhere on the grid: {}. ", never.join(", "));
    }
    md += "The outcome map in the robustness section shows each failure's class. With a T_r law on, a cell's error is where the law \
           left T̂_r (the last column): law (21) and its variants are blind in steady state (docs/method.md §3.5) and end where the start \
           and the steps leave them — with T̂_r0 = T_r they move it away — so their cells within 0.2 % are where that happened to land \
           near T_r, not a range the law holds (rerun a cell with `sim --results studies/paper-tr-dc --id N` to see its T̂_r).\n\n";
    md
}

#[cfg(test)]
mod tests {
    #[test]
    fn runs_name_the_ranges_where_a_condition_holds() {
        let xs = [0.5, 1.0, 2.0];
        assert_eq!(super::runs(&xs, &[true, true, false]), "0.5–1");
        assert_eq!(super::runs(&xs, &[false, true, false]), "1");
        assert_eq!(super::runs(&xs, &[true, false, true]), "0.5, 2");
        assert_eq!(super::runs(&xs, &[false; 3]), "nowhere");
    }
}
