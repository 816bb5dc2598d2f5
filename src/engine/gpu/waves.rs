//! How a GPU run's instances are packed (pure planning, no adapter): grouped by kernel variant,
//! groups with too little work to repay a pipeline compilation moved to the generic kernel, split
//! into batches the device can hold, and the batches packed into waves that share each chunk's
//! compute pass.

use super::variant::Variant;
use std::collections::BTreeMap;

/// Batches that run side by side: (kernel variant, instance indices).
pub type Wave = Vec<(Variant, Vec<usize>)>;

/// Plans the waves of instances `kernels[i] = (its specialised variant, its samples)`: a group's
/// profile bound is the most changes in it; a group with fewer than `specialise_min_steps`
/// instance-steps runs on the generic kernel; batches hold at most `max_batch` instances, and so
/// does a wave. Every instance lands in exactly one batch, in index order within it.
pub fn plan_waves(kernels: &[(Variant, u64)], specialise_min_steps: u64, max_batch: usize) -> Vec<Wave> {
    assert!(max_batch > 0, "a batch holds at least one instance");
    let mut groups: BTreeMap<Variant, (u32, u64, Vec<usize>)> = BTreeMap::new();
    for (i, (v, steps)) in kernels.iter().enumerate() {
        let g = groups.entry(Variant { profile_changes: 0, ..*v }).or_default();
        g.0 = g.0.max(v.profile_changes);
        g.1 += steps;
        g.2.push(i);
    }
    let mut runs: BTreeMap<Variant, Vec<usize>> = BTreeMap::new();
    for (key, (profile_changes, work, idx)) in groups {
        let v = if work >= specialise_min_steps {
            Variant { profile_changes, ..key }
        } else {
            Variant::generic(key.tracing)
        };
        runs.entry(v).or_default().extend(idx);
    }
    let mut waves: Vec<Wave> = Vec::new();
    let mut wave_size = 0;
    for (v, mut idx) in runs {
        idx.sort_unstable();
        for batch in idx.chunks(max_batch) {
            if waves.is_empty() || wave_size + batch.len() > max_batch {
                waves.push(Vec::new());
                wave_size = 0;
            }
            wave_size += batch.len();
            waves.last_mut().expect("a wave was started").push((v, batch.to_vec()));
        }
    }
    waves
}

#[cfg(test)]
mod tests {
    use super::*;

    fn variant(integrator_kind: u32, profile_changes: u32, tracing: bool) -> Variant {
        Variant { integrator_kind, profile_changes, tracing, ..Variant::generic(tracing) }
    }

    /// Every instance exactly once, batches and waves within the limit.
    fn check_packing(waves: &[Wave], n: usize, max_batch: usize) {
        let mut seen = vec![0; n];
        for w in waves {
            assert!(w.iter().map(|b| b.1.len()).sum::<usize>() <= max_batch, "a wave over the limit");
            for (_, idx) in w {
                assert!(!idx.is_empty() && idx.len() <= max_batch && idx.windows(2).all(|p| p[0] < p[1]));
                for &i in idx {
                    seen[i] += 1;
                }
            }
        }
        assert!(seen.iter().all(|&c| c == 1), "{seen:?}");
    }

    #[test]
    fn groups_with_enough_work_get_their_kernel_and_the_most_changes() {
        // two integrators, interleaved; profile bounds 1 and 3 within the first
        let kernels: Vec<(Variant, u64)> =
            (0..10).map(|i| (variant(i % 2, if i == 4 { 3 } else { 1 }, false), 1000)).collect();
        let waves = plan_waves(&kernels, 5000, 4);
        check_packing(&waves, 10, 4);
        let kinds: Vec<(u32, u32)> =
            waves.iter().flatten().map(|(v, _)| (v.integrator_kind, v.profile_changes)).collect();
        assert!(kinds.iter().all(|k| *k == (0, 3) || *k == (1, 1)), "{kinds:?}");
        let evens: Vec<usize> =
            waves.iter().flatten().filter(|(v, _)| v.integrator_kind == 0).flat_map(|(_, i)| i.clone()).collect();
        assert_eq!(evens, vec![0, 2, 4, 6, 8]);
    }

    #[test]
    fn small_groups_share_the_generic_kernel() {
        // 5000 instance-steps each: the second group (2 instances) stays below 6000
        let mut kernels: Vec<(Variant, u64)> = (0..6).map(|_| (variant(2, 1, false), 5000)).collect();
        kernels.push((variant(1, 1, false), 2500));
        kernels.push((variant(0, 1, false), 2500));
        kernels.push((variant(0, 1, true), 2500));
        let waves = plan_waves(&kernels, 6000, 100);
        check_packing(&waves, 9, 100);
        let batches: Vec<&(Variant, Vec<usize>)> = waves.iter().flatten().collect();
        assert_eq!(waves.len(), 1, "9 instances fit one wave");
        let generic = batches.iter().find(|(v, _)| *v == Variant::generic(false)).expect("a generic batch");
        assert_eq!(generic.1, vec![6, 7], "the small untraced groups merged into one generic batch");
        assert!(batches.iter().any(|(v, i)| *v == Variant::generic(true) && i == &vec![8]), "tracing stays apart");
        assert!(batches.iter().any(|(v, i)| v.integrator_kind == 2 && i.len() == 6));
    }

    #[test]
    fn batches_split_at_the_limit_and_waves_never_exceed_it() {
        let kernels: Vec<(Variant, u64)> = (0..23).map(|i| (variant(i % 3, 0, false), 1 << 20)).collect();
        for max_batch in [1, 2, 5, 7, 23, 64] {
            check_packing(&plan_waves(&kernels, 0, max_batch), 23, max_batch);
        }
        assert_eq!(plan_waves(&kernels, 0, 5).len(), 6, "batches of 5 + 3, 5 + 3, 5 + 2: no two fit one wave of 5");
    }
}
