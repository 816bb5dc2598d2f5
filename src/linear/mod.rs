//! The closed loop linearised at an operating point (docs/method.md §11): plant, sensors, controller,
//! observer, compensation and T_r law as they are simulated, one sample of the f64 reference
//! ([`crate::model::Instance::step`]) as the map. Its fixed point in the flux frame ([`coords`]) by
//! Newton from the simulated end state, the Jacobian by central differences ([`point`]), the
//! eigenvalues, the dominant mode and the non-smooth points near it ([`kinks`]); [`study`] does it
//! for every instance of a study (`[linearise]`).

pub mod coords;
pub mod kinks;
pub mod point;
pub mod study;

use crate::model::Instance;
use crate::params::{Config, ControlMode, InverterModel, Startup};
use nalgebra::{Complex, DMatrix, DVector};
use point::{Loop, REL_STEP, eigenvalues, eigenvector};
use serde::Serialize;

pub use crate::model::classify::LinClass;

/// |σ| below this (1/s: a time constant beyond 500 s) is neutral.
pub const NEUTRAL_SIGMA: f64 = 2e-3;
/// The loop is invariant under rotation when the map in two frames agrees to this (of the scales).
const ROTATION_TOL: f64 = 1e-9;
/// The Jacobian is smooth at the point when at two steps (REL_STEP, 10·REL_STEP) every entry, relative
/// to its states' scales, agrees to this (the truncation error at 10·REL_STEP is ~1e-10).
const SMOOTH_TOL: f64 = 1e-6;

/// One instance's linearisation.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Linearised {
    pub lin_class: Option<LinClass>,
    /// Spectral radius ρ = max |λ| of the one-sample map's Jacobian.
    pub lin_rho: f64,
    /// The dominant mode's growth rate ln ρ / T_s (1/s).
    pub lin_sigma_per_s: f64,
    /// Its frequency |arg λ| / (2π T_s) (Hz; 5000 at T_s = 100 µs: a sample-to-sample mode).
    pub lin_mode_hz: f64,
    /// The dominant mode's largest state parts, by name, with their share (relative to each state's scale).
    pub lin_mode_states: String,
    /// The nearest non-smooth point and its distance (fraction of its own scale); the active ones.
    pub lin_kink: String,
    pub lin_kink_margin: f64,
    pub lin_active: String,
    /// Newton's iterations, and where it started.
    pub lin_newton_iters: u32,
    pub lin_start: String,
    /// Why not linearised, or what else to know.
    pub lin_note: String,
    /// The states not part of this loop (dead or frozen), and the coordinates it has.
    pub lin_held: String,
    pub lin_states: usize,
    /// The fixed point (every coordinate), for continuation to a neighbour.
    #[serde(skip)]
    pub fixed_point: Option<Vec<f64>>,
    /// Every eigenvalue.
    #[serde(skip)]
    pub eigenvalues: Vec<Complex<f64>>,
}

impl Linearised {
    fn refused(class: LinClass, note: String) -> Self {
        Self {
            lin_class: Some(class),
            lin_rho: f64::NAN,
            lin_sigma_per_s: f64::NAN,
            lin_mode_hz: f64::NAN,
            lin_kink_margin: f64::NAN,
            lin_note: note,
            ..Default::default()
        }
    }
}

/// What in a configuration breaks rotation invariance: each part in words (for the note) with the
/// `--set` settings that remove it.
fn rotation_breakers(cfg: &Config) -> Vec<(&'static str, Vec<String>)> {
    let s = &cfg.sensors;
    let set = |pairs: &[(&str, f64)], neutral: f64| -> Vec<String> {
        pairs.iter().filter(|(_, x)| *x != neutral).map(|(p, _)| format!("sensors.{p}={neutral}")).collect()
    };
    let voltage = set(
        &[
            ("u_offset_alpha_v", s.u_offset_alpha_v),
            ("u_offset_beta_v", s.u_offset_beta_v),
            ("u_offset_a_v", s.u_offset_a_v),
            ("u_offset_b_v", s.u_offset_b_v),
            ("u_offset_c_v", s.u_offset_c_v),
        ],
        0.0,
    );
    let mut current = set(
        &[
            ("i_offset_alpha_a", s.i_offset_alpha_a),
            ("i_offset_beta_a", s.i_offset_beta_a),
            ("i_offset_a_a", s.i_offset_a_a),
            ("i_offset_b_a", s.i_offset_b_a),
            ("i_offset_c_a", s.i_offset_c_a),
        ],
        0.0,
    );
    current.extend(set(&[("i_gain_a", s.i_gain_a), ("i_gain_b", s.i_gain_b), ("i_gain_c", s.i_gain_c)], 1.0));
    let noise = set(&[("u_noise_std_v", s.u_noise_std_v), ("i_noise_std_a", s.i_noise_std_a)], 0.0);
    let mut why = vec![
        ("a voltage-sensor offset", voltage),
        ("a current-sensor offset or phase gain", current),
        ("sensor noise", noise),
    ];
    if cfg.inverter.model == InverterModel::Averaged {
        why.push((
            "the inverter's dead time (its error follows each phase current's sign)",
            vec!["inverter.model=ideal".into()],
        ));
    }
    if cfg.trid.method.injects() {
        why.push(("the T_r law's injection", vec!["trid.method=off".into()]));
    }
    why.retain(|(_, fixes)| !fixes.is_empty());
    why
}

/// The verdict on a loop that is not invariant under rotation, with the settings that would make it so.
fn not_invariant(cfg: &Config) -> Linearised {
    let parts = rotation_breakers(cfg);
    let words = if parts.is_empty() {
        "a rotation-variant part".to_string()
    } else {
        parts.iter().map(|p| p.0).collect::<Vec<_>>().join(", ")
    };
    let fixes: Vec<String> = parts.iter().flat_map(|p| p.1.iter().map(|f| format!("--set {f}"))).collect();
    let how =
        if fixes.is_empty() { String::new() } else { format!("; it becomes applicable with {}", fixes.join(" ")) };
    Linearised::refused(
        LinClass::NotApplicable,
        format!("not invariant under rotation ({words}): its steady state is periodic, not a fixed point{how}"),
    )
}

/// Linearises the loop of `cfg` about the state `end` it ended its run in; `starts` are further
/// starting points for Newton (fixed points of neighbouring instances: continuation).
pub fn linearise(cfg: &Config, end: &Instance<f64>, starts: &[(String, Vec<f64>)]) -> Linearised {
    if let Some(refused) = not_a_closed_loop(cfg, end) {
        return refused;
    }
    let mut lp = Loop::about(end.clone(), cfg);
    let z_end = lp.z0.clone();
    lp.prune_at(&z_end);
    let defect = lp.rotation_defect(&lp.start());
    if defect > ROTATION_TOL {
        return not_invariant(cfg);
    }
    let (found, why) = fixed_point(&mut lp, z_end, starts);
    let (dead, frozen) = lp.prune_at(&lp.z0.clone());
    let held = dead.iter().chain(&frozen).cloned().collect::<Vec<_>>().join(" ");
    let Some((zf, iters, start)) = found else {
        let mut l = Linearised::refused(LinClass::NoEquilibrium, format!("no fixed point found ({why})"));
        l.lin_held = held;
        return l;
    };
    // invariance once more at the fixed point (at a run's diverged end the map may not step at all)
    if lp.rotation_defect(&zf) > ROTATION_TOL {
        return not_invariant(cfg);
    }
    let j = lp.jacobian(&zf, REL_STEP);
    let j10 = lp.jacobian(&zf, 10.0 * REL_STEP);
    let jump = jacobian_jump(&lp, &j, &j10);
    let eig = eigenvalues(&j);
    let rho = eig.iter().map(|l| l.norm()).fold(0.0, f64::max);
    let dom = eig
        .iter()
        .copied()
        .filter(|l| l.norm() >= rho * (1.0 - 1e-12))
        .max_by(|a, b| a.im.total_cmp(&b.im))
        .unwrap_or(Complex::new(f64::NAN, 0.0));
    // the mode's parts relative to the scales at the fixed point (the base may be a run's tripped end)
    let mode_states = mode_states(&lp, &lp.scales_at(&lp.expand(&zf)), &eigenvector(&j, dom));
    let ks = kinks::kinks(&lp.instance_at_point(&zf));
    let (near, active) = kinks::nearest(&ks);
    let sigma = rho.ln() / lp.t_s;
    let margin = near.map_or(f64::INFINITY, |k| k.margin);
    let smooth = jump <= SMOOTH_TOL && margin > 10.0 * REL_STEP;
    let class = if !smooth {
        LinClass::NotSmooth
    } else if sigma.abs() < NEUTRAL_SIGMA {
        LinClass::Neutral
    } else if rho < 1.0 {
        LinClass::Stable
    } else {
        LinClass::Unstable
    };
    Linearised {
        lin_class: Some(class),
        lin_rho: rho,
        lin_sigma_per_s: sigma,
        lin_mode_hz: dom.arg().abs() / (2.0 * std::f64::consts::PI * lp.t_s),
        lin_mode_states: mode_states,
        lin_kink: near.map_or(String::new(), |k| k.name.to_string()),
        lin_kink_margin: margin,
        lin_active: active.join("; "),
        lin_newton_iters: iters,
        lin_start: start,
        lin_note: if smooth {
            String::new()
        } else {
            format!(
                "the Jacobian changes by {jump:.2e} (of the scales) between steps {REL_STEP:e} and 10×, the nearest non-smooth point at {margin:.2e}"
            )
        },
        lin_held: held,
        lin_states: lp.live.len(),
        fixed_point: Some(lp.expand(&zf)),
        eigenvalues: eig,
    }
}

/// Refused before any work: not a closed observer loop, or the start-up aid still runs it.
fn not_a_closed_loop(cfg: &Config, end: &Instance<f64>) -> Option<Linearised> {
    if !matches!(cfg.controller.mode, ControlMode::Sensorless | ControlMode::ObserverOnly) {
        return Some(Linearised::refused(
            LinClass::NotApplicable,
            "not a closed observer loop (V/Hz or replay): it applies to controller.mode = sensorless or observer_only"
                .into(),
        ));
    }
    let aid = &end.startup;
    if (aid.kind != Startup::None && cfg.controller.mode == ControlMode::Sensorless && aid.aided())
        || (aid.hold_start && aid.observer_held())
    {
        return Some(Linearised::refused(
            LinClass::NotApplicable,
            "the start-up aid still runs the loop (never handed over): linearise a run that hands over (see `sim`'s outcome), or set controller.startup=none".into(),
        ));
    }
    None
}

/// Newton from each start in turn (the end state first), the loop's live states found at the start
/// and again at the fixed point (a clamp active at one may not be at the other): the point, its
/// iterations and the start's name, or why every start failed.
fn fixed_point(
    lp: &mut Loop,
    z_end: Vec<f64>,
    starts: &[(String, Vec<f64>)],
) -> (Option<(Vec<f64>, u32, String)>, String) {
    let mut found = None;
    let mut why = String::new();
    let tries = std::iter::once(("end state".to_string(), z_end)).chain(starts.iter().cloned());
    for (name, full) in tries {
        lp.prune_at(&full);
        let attempt = lp.newton(&lp.start()).and_then(|(zf, it)| {
            let fixed = lp.expand(&zf);
            let before = lp.live.clone();
            lp.prune_at(&fixed);
            if lp.live == before { Ok((zf, it)) } else { lp.newton(&lp.start()).map(|(z, i)| (z, it + i)) }
        });
        match attempt {
            Ok((zf, it)) => {
                found = Some((zf, it, name));
                break;
            }
            Err(e) => why += &format!("{}{name}: {e}", if why.is_empty() { "" } else { "; " }),
        }
    }
    (found, why)
}

/// How much the Jacobian changes between the differencing steps, each entry relative to its states'
/// scales (ρ itself is no test: a repeated eigenvalue moves with the square root of any error).
fn jacobian_jump(lp: &Loop, j: &DMatrix<f64>, j10: &DMatrix<f64>) -> f64 {
    let scales: Vec<f64> = lp.live.iter().map(|&c| lp.scale[c]).collect();
    let mut jump = 0.0f64;
    for r in 0..j.nrows() {
        for c in 0..j.ncols() {
            jump = jump.max(((j[(r, c)] - j10[(r, c)]) * scales[c] / scales[r]).abs());
        }
    }
    jump
}

/// The dominant mode's parts, a vector's d and q together, relative to each state's scale (`scale`,
/// every coordinate's): the four largest, as "state share" relative to the largest.
fn mode_states(lp: &Loop, scale: &[f64], v: &DVector<Complex<f64>>) -> String {
    let mut parts: Vec<(String, f64)> = Vec::new();
    for (k, &c) in lp.live.iter().enumerate() {
        let name = lp.coords[c].name.trim_end_matches(".d").trim_end_matches(".q").to_string();
        let w = (v[k].norm() / scale[c]).powi(2);
        match parts.iter_mut().find(|p| p.0 == name) {
            Some(p) => p.1 += w,
            None => parts.push((name, w)),
        }
    }
    let top = parts.iter().map(|p| p.1.sqrt()).fold(0.0, f64::max);
    parts.sort_by(|a, b| b.1.total_cmp(&a.1));
    parts.iter().take(4).map(|(n, w)| format!("{n} {:.2}", w.sqrt() / top)).collect::<Vec<_>>().join(", ")
}

/// A start for Newton that does not depend on the observer holding the loop: the same run with the
/// observer's speed estimate set to the true speed after every sample (the speed loop, the field
/// orientation and the current model then run on the true speed; the plant reaches the operating
/// point and the voltage model follows it), its end state as coordinates. `None` for a loop not
/// closed on the estimate.
pub fn sensored_twin_start(cfg: &Config, replay: crate::model::Replay) -> Option<(String, Vec<f64>)> {
    if cfg.controller.mode != ControlMode::Sensorless {
        return None;
    }
    let mut end = Instance::<f64>::new(cfg, replay);
    loop {
        end.set_speed_estimate(end.plant.pole_pairs * end.x.w_m);
        if !end.step() {
            break;
        }
    }
    Some(("sensored twin".into(), coords::read(&mut end).0))
}

/// Simulates `cfg` to its end on the f64 reference and returns the instance as it ended.
pub fn simulate(cfg: &Config, replay: crate::model::Replay) -> Instance<f64> {
    let mut inst = Instance::<f64>::new(cfg, replay);
    while inst.step() {}
    inst
}

/// The mode check: a push of 1e-7 of the scales along the dominant mode, run through the full
/// nonlinear step, grows (or decays) at a rate measured against the linear prediction ln ρ / T_s.
/// Returns (predicted, measured) in 1/s, over enough samples for the mode to change by about e
/// (10 … 20 000).
pub fn mode_growth(cfg: &Config, end: &Instance<f64>, fixed_point: &[f64]) -> Option<(f64, f64)> {
    let mut lp = Loop::about(end.clone(), cfg);
    lp.prune_at(fixed_point);
    let zf = lp.restrict(fixed_point);
    let j = lp.jacobian(&zf, REL_STEP);
    let eig = eigenvalues(&j);
    let rho = eig.iter().map(|l| l.norm()).fold(0.0, f64::max);
    let dom = *eig.iter().filter(|l| l.norm() >= rho * (1.0 - 1e-12)).max_by(|a, b| a.im.total_cmp(&b.im))?;
    let mut v = eigenvector(&j, dom);
    // its largest part (relative to the scales) real and 1
    let scale: Vec<f64> = lp.live.iter().map(|&c| lp.scale[c]).collect();
    let k = (0..v.len()).max_by(|&a, &b| (v[a].norm() / scale[a]).total_cmp(&(v[b].norm() / scale[b])))?;
    let norm = v[k] / Complex::new(scale[k], 0.0);
    v /= norm;
    let predicted = rho.ln() / lp.t_s;
    let steps = ((1.0 / (predicted.abs() * lp.t_s)).round() as usize).clamp(10, 20_000);
    let eps = 1e-7;
    let z_start: Vec<f64> = zf.iter().zip(v.iter()).map(|(z, c)| z + eps * c.re).collect();
    let traj = lp.trajectory(&z_start, steps);
    let last = traj.get(steps - 1)?;
    // least squares of the displacement (scaled) on the mode's real and imaginary parts
    let d: Vec<f64> = last.iter().zip(&zf).zip(&scale).map(|((a, b), s)| (a - b) / s).collect();
    let re: Vec<f64> = v.iter().zip(&scale).map(|(c, s)| c.re / s).collect();
    let im: Vec<f64> = v.iter().zip(&scale).map(|(c, s)| c.im / s).collect();
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
    let (rr, ii, ri) = (dot(&re, &re), dot(&im, &im), dot(&re, &im));
    let amp = if ii < 1e-16 * rr {
        (dot(&d, &re) / rr).abs()
    } else {
        let (dr, di) = (dot(&d, &re), dot(&d, &im));
        let det = rr * ii - ri * ri;
        let (a, b) = ((dr * ii - di * ri) / det, (di * rr - dr * ri) / det);
        (a * a + b * b).sqrt()
    };
    let measured = (amp / eps).ln() / (steps as f64 * lp.t_s);
    Some((predicted, measured))
}
