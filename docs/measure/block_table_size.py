# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 21)
# the level-set kernel's block table per outer node (entries: next rows x shifts x blocks), estimated from every 30th stage
# usage: python docs/measure/block_table_size.py
import numpy as np, math
from phev_cosim.validation.validate import ValidationConfig, problem_for
from phev_cosim.dp.variants import VARIANTS
pb = problem_for(ValidationConfig(cycle="wltc_3b"), VARIANTS["recommended"], 221)
g = pb.inner_grid; inv_dx = 1.0 / g.dx; n2 = g.values.size; ncol = (n2 + 31) // 32
tot = []; nus = []
for k in range(0, pb.n_steps, 30):
    st = pb.stage(k)
    n1, nu = st.cost.shape
    w = st.next1_w if st.next1_w is not None else np.zeros((n1, nu))
    for i1 in range(n1):
        sel = st.valid[i1] & st.feasible[i1] & (w[i1] == 0.0)
        if not sel.any():
            tot.append(0); continue
        K = np.floor(st.rise2[i1][sel] * inv_dx + 1e-8 + 1e-9)
        nK = int(K.max() - K.min() + 2); nr = len(np.unique(st.next1[i1][sel]))
        tot.append(nr * nK * ncol); nus.append(sel.sum())
tot = np.array(tot)
print("entries per node: mean", tot.mean(), "median", np.median(tot), "max", tot.max(), "bytes mean", tot.mean() * 8, "phase0-ish inputs mean", np.mean(nus))
print("per solve (1800 steps x n1):", tot.mean() * 8 * 1800 * n1 / 1e9, "GB of NaN fill")
