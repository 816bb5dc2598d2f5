#!/usr/bin/env python3
"""Cross-checks a sensitivity study's sensitivity.csv with SALib (pip install SALib pandas).

    python3 examples/salib-check.py RUN_FOLDER [VARIANT]

Reads RUN_FOLDER/results.csv (ids in design order, SALib's: A, A_B^(1) ... A_B^(k), B per row),
forms each output as mrasweep does (diverged as 0/1; a metric with diverged instances at the cap:
the largest value that did not diverge, unless the study states sensitivity.cap), runs
SALib.analyze.sobol.analyze(calc_second_order=False) and prints both estimates side by side. The
point estimates agree to rounding; the intervals differ by bootstrap noise only.
"""
import sys

import numpy as np
import pandas as pd
from SALib.analyze import sobol

folder = sys.argv[1]
ours = pd.read_csv(f"{folder}/sensitivity.csv")
results = pd.read_csv(f"{folder}/results.csv")
variants = [sys.argv[2]] if len(sys.argv) > 2 else list(ours.variant.unique())
for variant in variants:
    r = results[results.variant == variant].sort_values("id")
    mine = ours[ours.variant == variant]
    names = list(mine.parameter.unique())
    problem = {"num_vars": len(names), "names": names, "bounds": [[0, 1]] * len(names)}
    for metric in mine.metric.unique():
        m = mine[mine.metric == metric]
        if m.S1.isna().all():
            print(f"{variant} {metric}: not analysed by mrasweep")
            continue
        diverged = r.diverged.astype(bool).values
        if metric == "diverged":
            y = diverged.astype(float)
        else:
            v = r[metric].values.astype(float)
            cap = np.nanmax(v[~diverged])  # the default cap; a stated cap would replace it
            y = np.where(diverged, cap, np.minimum(v, cap))
        s = sobol.analyze(problem, y, calc_second_order=False, seed=1)
        for i, p in enumerate(names):
            o = m[m.parameter == p].iloc[0]
            print(
                f"{variant:20s} {metric:22s} {p:26s} S1 {o.S1:+.4f} SALib {s['S1'][i]:+.4f}"
                f"  ST {o.ST:+.4f} SALib {s['ST'][i]:+.4f}"
                f"  conf {o.S1_conf:.3f}/{o.ST_conf:.3f} SALib {s['S1_conf'][i]:.3f}/{s['ST_conf'][i]:.3f}"
            )
