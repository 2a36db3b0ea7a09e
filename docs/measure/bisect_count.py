# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 22)
# the recommended DDP's stage-table pairs that end on the pack's discharge limit (where the M/G2 bisection ran and the pair stayed feasible)
# usage: python docs/measure/bisect_count.py <cycle>
import sys, numpy as np
from phev_cosim.validation.validate import ValidationConfig, problem_for
from phev_cosim.dp.variants import VARIANTS
from phev_cosim.model import pair
cyc = sys.argv[1]
pb = problem_for(ValidationConfig(cycle=cyc), VARIANTS["recommended"], 221)
m = pb._compiled_model
pmax = m.par[pair._B_PMAX]
ks = np.arange(pb.n_steps)
tot = hard = near = 0
for c0 in range(0, pb.n_steps, 64):
    t, inv = pb._mechanical_unique(ks[c0:c0 + 64])
    P = t["P_batt"][inv]; h = t["hard_feasible"][inv]
    tot += P.size; hard += h.sum()
    near += ((P > pmax * (1 - 1e-5)) & (P <= pmax)).sum()
print(f"{cyc}: pairs {tot/1e6:.2f} M, hard-feasible {hard/1e6:.2f} M, at the pack's discharge limit (within 1e-5) {near/1e6:.3f} M ({near/tot:.1%} of all, {near/max(hard,1):.1%} of hard-feasible); PMAX {pmax:.0f} W")
