# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 22)
# the recommended DDP's (engine-speed row, input) pairs: valid, hard-feasible at some step, and hard-feasible per step on average
# usage: python docs/measure/static_count.py <cycle>
import sys, numpy as np
from phev_cosim.validation.validate import ValidationConfig, problem_for
from phev_cosim.dp.variants import VARIANTS
cyc = sys.argv[1]
pb = problem_for(ValidationConfig(cycle=cyc), VARIANTS["recommended"], 221)
ks = np.arange(pb.n_steps)
ever = None; n = 0; hard = 0; valid = pb.input_valid
for c0 in range(0, pb.n_steps, 64):
    t, inv = pb._mechanical_unique(ks[c0:c0 + 64])
    h = t["hard_feasible"][inv]
    e = h.any(0)
    ever = e if ever is None else (ever | e)
    n += h.shape[0]; hard += h.sum()
tot = valid.sum()
print(f"{cyc}: valid (row, input) {tot} of {valid.size}; ever hard-feasible {ever.sum()} ({ever.sum()/tot:.1%} of valid); per step hard-feasible {hard/n:.0f} of {tot} ({hard/n/tot:.1%})")
