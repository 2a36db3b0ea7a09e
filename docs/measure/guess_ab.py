# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 23)
# the level-set kernel on recorded steps, seeded with the step after's choice (A, as solved) and with the step's own result (B: a perfect guess)
# usage: NUMBA_THREADING_LAYER=omp python docs/measure/guess_ab.py <cycle> <SOC points> <every k-th step> <rounds>
import sys, time
import numpy as np
import numba
numba.set_num_threads(2)
import ddp.engines.numba_engine as ne
from phev_cosim.validation.validate import ValidationConfig, problem_for
from phev_cosim.dp.variants import VARIANTS
from ddp import solve
cyc, n_s = sys.argv[1], int(sys.argv[2]); every = int(sys.argv[3]); rounds = int(sys.argv[4])
pb = problem_for(ValidationConfig(cycle=cyc), VARIANTS["recommended"], n_s)
rec = []; step = [0]; _call0 = ne._call
def call(kernel, args):
    _call0(kernel, args)
    if len(args) == 26:
        if step[0] % every == 0:
            rec.append((kernel, tuple(np.array(a) if isinstance(a, np.ndarray) else a for a in args)))
        step[0] += 1
ne._call = call
solve(pb, engine="numba", store_all_c2g=True)
ne._call = _call0
print(len(rec), "steps")
outs = {t: [tuple(np.empty_like(a) for a in r[22:26]) for _, r in rec] for t in "AB"}
def args(t, i):
    k, r = rec[i]
    seed = r[20] if t == "A" else r[24].astype(r[20].dtype)
    return r[:20] + (seed, True) + outs[t][i]
for rnd in range(rounds):
    per = {"A": 0.0, "B": 0.0}
    for i in range(len(rec)):
        for t in (("A", "B") if (i + rnd) % 2 == 0 else ("B", "A")):
            a = args(t, i); k = rec[i][0]
            t0 = time.perf_counter(); k(*a); per[t] += time.perf_counter() - t0
    same = all(all(np.array_equal(a, b) for a, b in zip(outs["A"][i][:3], outs["B"][i][:3])) for i in range(len(rec)))
    ev = [sum(int(o[3].sum()) for o in outs[t]) for t in "AB"]
    print(f"round {rnd}: A {per['A']:.3f} B {per['B']:.3f} B/A {per['B']/per['A']:.3f} equal {same} evals {ev[0]/1e6:.1f}M {ev[1]/1e6:.1f}M", flush=True)
