//! The paper's single runs on the f64 reference: its Figs. 6–13, each section's figures and caption,
//! and Table 2. What the claims need of them is kept in [`Facts`].

use super::Shown;
use super::{PaperError, file_err};
use crate::io::{trace_csv, write_atomic};
use crate::model::{Outcome, TraceRow, run_instance};
use crate::params::{Config, TrIdMethod, load, presets};
use crate::report::draw_error::DrawError;
use crate::report::lines::{Image, Series, line_chart};
use crate::report::table2::{Table2Row, table2_csv, table2_markdown, table2_rows};
use std::path::Path;

fn cfg(preset: &str, sets: &[&str]) -> Result<Config, crate::params::ConfigError> {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    load(Some(preset), None, &sets).map(|mut v| v.remove(0).1)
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

pub(super) fn windows_text(o: &Outcome) -> String {
    if o.diverged {
        return o.headline();
    }
    let w: Vec<String> =
        o.windows.iter().map(|w| format!("{} / {}", pct(w.speed_err_pct), pct(w.est_err_pct))).collect();
    format!("speed / estimation error in the windows before 1, 2 and 3 s: {}", w.join("; "))
}

/// The speeds of a time chart: reference, true and estimated.
fn speeds() -> [Curve<'static>; 3] {
    [
        ("reference ω*", (|r: &TraceRow| r.w_ref_rad_s) as fn(&TraceRow) -> f64, true),
        ("true ω_m", |r| r.w_m_rad_s, false),
        ("estimated ω_m,est", |r| r.w_m_hat_rad_s, false),
    ]
}

/// The errors of a time chart: estimation and tracking.
fn errs() -> [Curve<'static>; 2] {
    [
        ("estimation ω_m,est − ω_m", (|r: &TraceRow| r.w_m_hat_rad_s - r.w_m_rad_s) as fn(&TraceRow) -> f64, false),
        ("tracking ω_m − ω*", |r| r.w_m_rad_s - r.w_ref_rad_s, false),
    ]
}

/// What the claims and the robustness sections take from the single runs.
pub struct Facts {
    /// Fig. 8's literal paper and working point, Fig. 12's working point with T_r known.
    pub paper: Outcome,
    pub working: Outcome,
    pub working_tr_known: Outcome,
    /// Fig. 10/11: the wrong T_r without and with the paper's law.
    pub wrong_tr: Outcome,
    pub wrong_tr_law: Outcome,
    /// Fig. 7's mean ψ_sα over 2–3 s (Wb).
    pub mean_psi_alpha_wb: f64,
    /// The paper law's default integral gain (Wb).
    pub paper_ki: f64,
}

/// The single runs' sections, in order, and their facts; writes trace_reference.csv and
/// trace_working.csv.
pub fn single_runs(out: &Path, shown: &mut Shown) -> Result<(String, Facts), PaperError> {
    let (mut body, mean7, paper_ki) = flux(shown)?;
    let (md, o8p, o8w, t8r) = paper_scenario(shown)?;
    body += &md;
    let (md, o10, o11) = wrong_tr(shown)?;
    body += &md;
    body += &laws_at_the_working_point(shown)?;
    let (md, o12, t12) = speed_error(shown)?;
    body += &md;
    write_atomic(&out.join("trace_reference.csv"), trace_csv(&t8r).as_bytes())
        .map_err(file_err(&out.join("trace_reference.csv")))?;
    write_atomic(&out.join("trace_working.csv"), trace_csv(&t12).as_bytes())
        .map_err(file_err(&out.join("trace_working.csv")))?;

    let facts = Facts {
        paper: o8p,
        working: o8w,
        working_tr_known: o12,
        wrong_tr: o10,
        wrong_tr_law: o11,
        mean_psi_alpha_wb: mean7,
        paper_ki,
    };
    Ok((body, facts))
}

/// Fig. 6/7: the voltage model's flux with a 0.5 V DC offset; returns the section, Fig. 7's mean
/// ψ_sα and the paper law's default gain.
fn flux(shown: &mut Shown) -> Result<(String, f64, f64), PaperError> {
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
    shown.save(
        "fig06_flux_pure.png",
        chart("Fig. 6 — stator flux, pure integrator, 0.5 V offset", "flux (Wb)", &window(&t6, 0.0, 3.0), &psi_s)?,
    )?;
    shown.save(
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
    body += &shown.take();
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

    Ok((body, mean7, f6.trid.paper_ki))
}

/// Fig. 8/9: the paper's scenario: the literal configuration, the working point, a reference.
fn paper_scenario(shown: &mut Shown) -> Result<(String, Outcome, Outcome, Vec<TraceRow>), PaperError> {
    let mut body = String::new();
    let paper = cfg("paper", &[])?;
    let working = cfg("paper-working", &[])?;
    let reference =
        cfg("paper", &["observer.integrator=pure", "sensors.u_offset_alpha_v=0", "sensors.u_offset_beta_v=0"])?;
    let (o8p, t8p) = traced(&paper);
    let (o8w, t8w) = traced(&working);
    let (o8r, t8r) = traced(&reference);
    let speeds = speeds();
    shown.save(
        "fig08_paper_config.png",
        chart(
            "Fig. 8 — the literal paper (neuron, 0.5 V, T_r law): diverges",
            "speed (rad/s, mech.)",
            &window(&t8p, 0.0, 3.0),
            &speeds,
        )?,
    )?;
    shown.save(
        "fig08_working.png",
        chart(
            "Fig. 8 — working point (sensored start, compensation, pole rule; 0.5 V, T_r law)",
            "speed (rad/s, mech.)",
            &window(&t8w, -o8w.scenario_t0_s, 3.0),
            &speeds,
        )?,
    )?;
    shown.save(
        "fig08_reference.png",
        chart(
            "Fig. 8 — pure integrator, no offset, T_r law",
            "speed (rad/s, mech.)",
            &window(&t8r, 0.0, 3.0),
            &speeds,
        )?,
    )?;
    let errs = errs();
    shown.save(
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
    body += &shown.take();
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

    Ok((body, o8p, o8w, t8r))
}

/// Fig. 10/11: wrong T_r without identification, and with the paper's law.
fn wrong_tr(shown: &mut Shown) -> Result<(String, Outcome, Outcome), PaperError> {
    let mut body = String::new();
    let speeds = speeds();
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
    shown.save(
        "fig10_wrong_tr.png",
        chart(
            "Fig. 10 — actual T_r 0.127 s, estimate fixed at 0.0896 s",
            "speed (rad/s, mech.)",
            &window(&t10, 0.0, 3.0),
            &speeds,
        )?,
    )?;
    shown.save(
        "fig11_tr_identified.png",
        chart(
            "Fig. 11 — actual T_r 0.127 s, paper's T_r law",
            "speed (rad/s, mech.)",
            &window(&t11, 0.0, 3.0),
            &speeds,
        )?,
    )?;
    body += "## Fig. 10/11 — a wrong rotor time constant, without and with identification\n\n";
    body += &shown.take();
    body += &format!(
        "*Actual T_r = 0.127 s (R_r = 2.512 Ω), T̂_r0 = 0.0896 s, pure integrator, no offset, 0.1 A at 20 Hz on i_sM*. Without \
         identification: {}. With the paper's law: {}; final T̂_r = {:.4} s ({:+.1} % of the actual).*\n\n",
        windows_text(&o10),
        windows_text(&o11),
        o11.t_r_hat_final_s,
        o11.t_r_err_pct
    );

    Ok((body, o10, o11))
}

/// Fig. 11 redone at the working point: law (21) and the correlation law, T̂_r(t) beside the speed.
fn laws_at_the_working_point(shown: &mut Shown) -> Result<String, PaperError> {
    let mut body = String::new();
    let speeds = speeds();
    let at_127 = ["machine.r_r_ohm=2.512"];
    let (o11p, t11p) = traced(&cfg("paper-working-corr", &[at_127[0], "trid.method=paper"])?);
    let (o11c, t11c) = traced(&cfg("paper-working-corr", &[at_127[0], "trid.method=correlation"])?);
    shown.save(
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
        shown.save(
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
    body += &shown.take();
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

    Ok(body)
}

/// Fig. 12/13: speed error around the speed change and in steady state, at the working point with
/// T_r known (the T_r law's own drift is the subject of the T_r sections).
fn speed_error(shown: &mut Shown) -> Result<(String, Outcome, Vec<TraceRow>), PaperError> {
    let mut body = String::new();
    let errs = errs();
    let w12 = cfg("paper-working", &["trid.method=off"])?;
    let (o12, t12) = traced(&w12);
    shown.save(
        "fig12_speed_change_error.png",
        chart(
            "Fig. 12 — errors around the speed change (working point, T_r known)",
            "error (rad/s, mech.)",
            &window(&t12, 0.9, 1.4),
            &errs,
        )?,
    )?;
    shown.save(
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
    body += &shown.take();
    body += &format!(
        "*Working point (sensored start, exact neuron compensation, pole rule), 0.5 V offset, T_r known: {}. Largest |estimation \
         error| within 0.4 s after the change: {:.3} rad/s; in the last 0.3 s under rated load: {max13:.4} rad/s ({:.4} % of 100 rad/s).*\n\n",
        windows_text(&o12),
        window(&t12, 1.0, 1.4).iter().map(|r| (r.w_m_hat_rad_s - r.w_m_rad_s).abs()).fold(0.0, f64::max),
        max13
    );
    Ok((body, o12, t12))
}

/// Table 2: every law's final T̂_r per actual T_r; writes table2.csv.
pub fn table2(out: &Path) -> Result<(String, Vec<Table2Row>), PaperError> {
    let mut body = String::new();
    let t2: Vec<(TrIdMethod, Outcome)> =
        presets::table2().into_iter().map(|(_, c)| (c.trid.method, run_instance::<f64>(&c, Vec::new(), 0).0)).collect();
    let rows = table2_rows(&t2.iter().map(|(m, o)| (*m, o)).collect::<Vec<_>>());
    write_atomic(&out.join("table2.csv"), table2_csv(&rows).as_bytes()).map_err(file_err(&out.join("table2.csv")))?;
    body += "## Table 2 — identified rotor time constant\n\n";
    body += &table2_markdown(&rows);
    body += "\n*Final T̂_r after 3 s of the paper scenario at the working point (neuron integrator, 0.5 V offset, sensored start, exact \
           compensation, pole rule), T̂_r0 = 0.0896 s, every law with the same 0.1 A at 10 Hz on i_sM*, laws on from 0.5 s. `coupled` and \
           `paper` (law (21)) cannot see T_r in steady state (docs/method.md §3.5): what they end at is what the start-up and the steps \
           left. `correlation` is this tool's filter-matched MIT-rule law, not the paper's. The last two columns are printed in the \
           paper, not measured here.*\n\n";

    Ok((body, rows))
}
