//! The notes a plan gives before its run: what the user should know of the study it is about to
//! run (starts under load, the refinement's rounds, a one-value plot axis, a name that folder names
//! spell otherwise).

use super::check::folder_name;
use super::expand::Plan;

impl Plan {
    /// What the user should know before the run: starts under load, the refinement's rounds, a
    /// one-value plot axis, a name folders spell otherwise.
    pub(super) fn add_notes(&mut self) {
        self.notes.extend(self.load_at_start_notes());
        if let Some(r) = &self.refine {
            self.notes.push(format!(
                "[refine]: after the grid's {} instances, up to {} rounds refine the cells of {} × {} where {} changes (to 1/{} of a cell{}); each round's size depends on the edge",
                self.n_instances,
                r.levels,
                self.axes[r.kx].param,
                self.axes[r.ky].param,
                r.criterion.describe(),
                1u64 << r.levels,
                if r.budget == u64::MAX { String::new() } else { format!(", at most {} instances in all", r.budget) }
            ));
        }
        for (key, p) in [("plot.x", &self.file.plot.x), ("plot.y", &self.file.plot.y)] {
            if let Some(a) = p.as_ref().and_then(|p| self.axes.iter().find(|a| &a.param == p))
                && a.values.len() == 1
            {
                self.notes.push(format!(
                    "{key} = {} has one value: its heatmaps are a single row or column (give the axis more points, or plot other axes)",
                    a.param
                ));
            }
        }
        if folder_name(&self.file.name) != self.file.name {
            self.notes.push(format!(
                "the study's name `{}` is written `{}` in folder names",
                self.file.name,
                folder_name(&self.file.name)
            ));
        }
    }

    /// One note per variant that applies an active load from t = 0 (`scenario.load_initial_nm`, set or
    /// varied): its start is a start under load, which a drive meets only with a holding brake and
    /// premagnetisation.
    fn load_at_start_notes(&self) -> Vec<String> {
        let varied = self.axes.iter().any(|a| a.param == "scenario.load_initial_nm")
            || self.mc.iter().any(|p| p.param == "scenario.load_initial_nm");
        self.variants
            .iter()
            .filter(|(_, c)| varied || c.scenario.load_initial_nm != 0.0)
            .map(|(name, c)| {
                let how = if crate::model::start_sequence::start_plan(c).is_some() {
                    if c.controller.brake {
                        "premagnetised with the holding brake on, the load pulls from its release"
                    } else {
                        "premagnetised without a brake: the load turns the rotor while it premagnetises"
                    }
                } else {
                    "an immediate start: the load pulls at standstill before any flux exists"
                };
                format!("variant `{name}` starts under load (scenario.load_initial_nm from t = 0; {how})")
            })
            .collect()
    }
}
