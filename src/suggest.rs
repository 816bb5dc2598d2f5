//! "Did you mean …?": the known names nearest to a mistyped one, by edit distance.
//!
//! A name is suggested when its Levenshtein distance to what was typed is at most a third of the
//! longer one's length (at least 2), or when one ends in the other's last dotted segment
//! (`speed_pole_rads` → `observer.speed_pole_rad_s`); the closest few, nearest first, none more than
//! twice as far as the nearest.

/// The edit distance (insertions, deletions, substitutions; one each) between `a` and `b`.
pub fn levenshtein(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut diag = row[0];
        row[0] = i + 1;
        for (j, cb) in b.iter().enumerate() {
            let up = row[j + 1];
            row[j + 1] = (diag + usize::from(ca != *cb)).min(row[j] + 1).min(up + 1);
            diag = up;
        }
    }
    row[b.len()]
}

/// The known names nearest to `typed` (at most three, nearest first; none when nothing is near).
pub fn nearest<'a>(typed: &str, known: impl IntoIterator<Item = &'a str>) -> Vec<&'a str> {
    let t = typed.to_lowercase();
    let last = |s: &str| s.rsplit('.').next().unwrap_or(s).to_string();
    let mut scored: Vec<(usize, &str)> = known
        .into_iter()
        .filter_map(|k| {
            let kl = k.to_lowercase();
            let whole = levenshtein(&t, &kl);
            // the last segments compared on their own: a right field in a wrong (or missing) section
            let tail = levenshtein(&last(&t), &last(&kl));
            let limit = |x: usize, y: usize| (x.max(y) / 3).max(2);
            let d = if whole <= limit(t.chars().count(), kl.chars().count()) {
                Some(whole)
            } else if tail <= limit(last(&t).chars().count(), last(&kl).chars().count()) / 2 + 1 {
                Some(tail + 1)
            } else {
                None
            };
            d.map(|d| (d, k))
        })
        .collect();
    scored.sort();
    scored.dedup_by(|a, b| a.1 == b.1);
    // only those about as near as the nearest: one typo away does not also suggest six away
    let best = scored.first().map_or(0, |s| s.0);
    scored.into_iter().filter(|s| s.0 <= 2 * best.max(1)).take(3).map(|(_, k)| k).collect()
}

/// "; did you mean `a` or `b`?" for the names nearest to `typed`, or "" when none is near.
pub fn did_you_mean<'a>(typed: &str, known: impl IntoIterator<Item = &'a str>) -> String {
    let near = nearest(typed, known);
    match near.as_slice() {
        [] => String::new(),
        [one] => format!("; did you mean `{one}`?"),
        [init @ .., last] => format!(
            "; did you mean {} or `{last}`?",
            init.iter().map(|n| format!("`{n}`")).collect::<Vec<_>>().join(", ")
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_edit_distance_counts_single_edits() {
        assert_eq!(levenshtein("kitten", "sitting"), 3);
        assert_eq!(levenshtein("", "abc"), 3);
        assert_eq!(levenshtein("same", "same"), 0);
        assert_eq!(levenshtein("ab", "ba"), 2);
    }

    #[test]
    fn near_names_are_suggested_and_far_ones_are_not() {
        let known = ["observer.speed_pole_rad_s", "observer.flux_pole_rad_s", "sim.t_end_s"];
        assert_eq!(nearest("observer.speed_pole_rads", known), ["observer.speed_pole_rad_s"]);
        // the right field in a missing section
        assert_eq!(nearest("t_end_s", known), ["sim.t_end_s"]);
        assert!(nearest("machine.inertia", known).is_empty());
        assert_eq!(did_you_mean("papr", ["paper", "experiment"]), "; did you mean `paper`?");
        assert_eq!(did_you_mean("zzz", ["paper"]), "");
    }
}
