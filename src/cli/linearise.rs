//! `mrasweep linearise`: one configuration's (or a study instance's) closed loop linearised at the
//! state its run ends in.

use super::CliError;
use super::args::LineariseArgs;
use crate::linear::{LinClass, linearise as lin, mode_growth, sensored_twin_start, simulate};
use crate::params;
use crate::sim::prepare;

pub fn linearise(a: LineariseArgs) -> Result<(), CliError> {
    let prepared = match (a.results.as_deref(), a.id) {
        (Some(dir), Some(id)) => vec![super::sim::study_instance(None, Some(dir), id)?],
        _ => {
            let c = &a.config;
            let cfgs = params::load(c.preset.as_deref(), c.config.as_deref(), &c.sets).map_err(CliError::bad)?;
            prepare(cfgs)?.0
        }
    };
    let mut all = Vec::new();
    for p in prepared {
        let end = simulate(&p.cfg, p.replay.clone());
        let starts: Vec<_> = sensored_twin_start(&p.cfg, p.replay.clone()).into_iter().collect();
        let l = lin(&p.cfg, &end, &starts);
        let check = match (&l.fixed_point, a.mode_check) {
            (Some(z), true) => mode_growth(&p.cfg, &end, z),
            _ => None,
        };
        if a.json {
            let mut v = serde_json::to_value(&l).expect("serialisable");
            v["label"] = p.label.clone().into();
            v["eigenvalues"] = l.eigenvalues.iter().map(|e| serde_json::json!([e.re, e.im])).collect();
            if let Some((pr, me)) = check {
                v["mode_check"] = serde_json::json!({ "predicted_sigma_per_s": pr, "measured_sigma_per_s": me });
            }
            all.push(v);
            continue;
        }
        let class = l.lin_class.map_or("?", LinClass::name);
        println!("{}: {class}", p.label);
        if !l.lin_note.is_empty() {
            println!("  {}", l.lin_note);
        }
        if l.fixed_point.is_some() {
            println!(
                "  ρ = {:.9}, σ = {:+.4} 1/s, mode {:.2} Hz; {} states, Newton {} iterations from the {}",
                l.lin_rho, l.lin_sigma_per_s, l.lin_mode_hz, l.lin_states, l.lin_newton_iters, l.lin_start
            );
            println!("  dominant mode: {}", l.lin_mode_states);
            println!(
                "  nearest non-smooth point: {} at {:.3e} of its scale{}",
                l.lin_kink,
                l.lin_kink_margin,
                if l.lin_active.is_empty() { String::new() } else { format!("; active: {}", l.lin_active) }
            );
            if !l.lin_held.is_empty() {
                println!("  held (not part of this loop): {}", l.lin_held);
            }
            let mut eig = l.eigenvalues.clone();
            eig.sort_by(|x, y| y.norm().total_cmp(&x.norm()));
            let show: Vec<String> =
                eig.iter().take(8).map(|e| format!("{:.6}{:+.6}j (|λ| {:.7})", e.re, e.im, e.norm())).collect();
            println!("  largest eigenvalues: {}", show.join(", "));
        }
        if let Some((pr, me)) = check {
            println!(
                "  mode check: predicted σ = {pr:+.5} 1/s, measured through the nonlinear step {me:+.5} 1/s ({:+.3} %)",
                100.0 * (me - pr) / pr
            );
        }
    }
    if a.json {
        println!("{}", serde_json::to_string_pretty(&all).expect("serialisable"));
    }
    Ok(())
}
