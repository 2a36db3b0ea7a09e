# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 25)
# distinct (speed, acceleration[, grade]) steps of a cycle: over the whole cycle, and summed over the stage chunks
# of 64 steps the model evaluates at once
# usage: python docs/measure/r25_distinct_steps.py
import numpy as np
from phev_cosim.validation.validate import ValidationConfig, problem_for
from phev_cosim.dp.variants import VARIANTS
for cyc in ("udds", "wltc_3b"):
    pb = problem_for(ValidationConfig(cycle=cyc), VARIANTS["recommended"], 221)
    N = pb.n_steps
    cols = [pb.cycle.speed[:N], pb._accel[:N]] + ([] if pb._grade is None else [pb._grade[:N]])
    X = np.stack(cols, 1)
    tot = len(np.unique(X, axis=0))
    per = sum(len(np.unique(X[c:c + 64], axis=0)) for c in range(0, N, 64))
    print(cyc, N, "distinct whole", tot, "sum per chunk", per)
