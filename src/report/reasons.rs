//! summary.md's "Why" section: per group, each failure class with its reasons (how many, over which
//! scenario times, an instance to rerun), the flags of the settled runs, and the warnings the
//! configurations drew.

use super::aggregate::{Aggregates, Tally};
use crate::model::classify::{Flag, Reason};

/// The scenario-time range of a tally, "0.70–2.30 s" (or one time, or nothing).
fn times(t: &Tally) -> String {
    if !t.t_min.is_finite() {
        String::new()
    } else if (t.t_max - t.t_min).abs() < 5e-4 {
        format!("{:.2} s", t.t_min)
    } else {
        format!("{:.2}–{:.2} s", t.t_min, t.t_max)
    }
}

/// The section (empty when every run settled without a flag and no configuration drew a warning).
pub fn markdown(agg: &Aggregates) -> String {
    let mut md = String::new();
    if !agg.reasons.is_empty() {
        md += "\n## Why the runs that did not settle did not\n\n";
        md += "Scenario time is when the class was decided (the stop, or the end of the deciding window), from the end of the start sequence; `mrasweep sim --results DIR --id N` reruns the example with traces.\n\n";
        md += "| group | class | reason | instances | scenario time | example id |\n|---|---|---|---|---|---|\n";
        for ((g, class, reason), t) in &agg.reasons {
            let words = Reason::from_name(reason).map_or(reason.as_str(), |r| r.words());
            md += &format!(
                "| {} | {} | {} | {} | {} | {} |\n",
                agg.groups[*g].name,
                class.name(),
                if words.is_empty() { "—" } else { words },
                t.count,
                times(t),
                t.example_id
            );
        }
    }
    if !agg.flags.is_empty() {
        md += "\n**Settled, with flags** (a deviation below its class's level; column `outcome_flags`):\n\n";
        md += "| group | flag | instances | example id |\n|---|---|---|---|\n";
        for ((g, flag), t) in &agg.flags {
            let words = Flag::from_name(flag).map_or(flag.as_str(), |f| f.words());
            md += &format!("| {} | {} | {} | {} |\n", agg.groups[*g].name, words, t.count, t.example_id);
        }
    }
    if !agg.warnings.is_empty() {
        md += "\n**Warnings** (column `warnings`; `mrasweep sim --results DIR --id N` prints each in full):\n\n";
        for (kind, t) in &agg.warnings {
            let words = crate::model::warnings::Kind::from_name(kind).map_or(kind.as_str(), |k| k.words());
            md += &format!("- {words} (`{kind}`): {} instances, e.g. id {}\n", t.count, t.example_id);
        }
    }
    md
}
