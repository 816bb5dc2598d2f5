//! The non-smooth points of the loop near an operating point (docs/method.md §11.3): where a clamp,
//! a limiter or the compensation's fade changes its slope. The Jacobian by central differences holds
//! only within the nearest one; a clamp already active has slope 0 there (its loop is open).

use crate::model::Instance;
use crate::model::compensation::CompKind;

/// One non-smooth point: its name, its distance from the operating point as a fraction of its own
/// scale, and whether the operating point is past it (the clamp active, inside the fade).
#[derive(Clone, Debug)]
pub struct Kink {
    pub name: &'static str,
    pub margin: f64,
    pub active: bool,
}

/// The non-smooth points of `inst` one sample on (its state the operating point's).
pub fn kinks(inst: &Instance<f64>) -> Vec<Kink> {
    let mut i = inst.clone();
    let before = i.clone();
    i.step();
    let mut out = Vec::new();
    let ctl = &i.ctl;
    // the speed PI's output before its clamp (its integral is the one the step kept)
    let pi = &ctl.speed_pi;
    let e = i.w_ref - i.w_m_hat();
    let demand = (pi.kp * e + pi.integral).abs();
    out.push(Kink {
        name: "speed PI limit (i_sT*)",
        margin: (pi.limit - demand).abs() / pi.limit,
        active: demand > pi.limit,
    });
    // the voltage the current PIs ask for before the limit: the same sample without it (the loops
    // linearised have the ideal inverter, which applies the controller's voltage as it is)
    let mut free = before.clone();
    free.ctl.u_max_v = f64::INFINITY;
    free.step();
    let (u, um) = (free.u_applied.norm(), ctl.u_max_v);
    out.push(Kink { name: "voltage limit", margin: (um - u).abs() / um, active: u > um });
    let c = &before.vm.comp;
    if c.kind != CompKind::Off {
        let w = c.flux_frequency(before.mras.w_e_hat, before.trid.t_r_hat_s, before.cm.psi_r, before.i_meas_prev).abs();
        let (w0, w1) = (c.w_fade, 1.5 * c.w_fade);
        let margin = (w - w0).abs().min((w - w1).abs()) / w0;
        out.push(Kink { name: "compensation fade (ω_0, 1.5·ω_0)", margin, active: w > w0 && w < w1 });
    }
    let floor = 0.1 * ctl.psi_ref_wb;
    let psi = before.observer_flux().norm();
    out.push(Kink { name: "slip's flux floor", margin: (psi - floor).abs() / floor, active: psi <= floor });
    out
}

/// The nearest non-smooth point, and the names of the active ones.
pub fn nearest(kinks: &[Kink]) -> (Option<&Kink>, Vec<&'static str>) {
    let near = kinks.iter().min_by(|a, b| a.margin.total_cmp(&b.margin));
    (near, kinks.iter().filter(|k| k.active).map(|k| k.name).collect())
}
