# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 22)
# the stage tables' fill, rows in static halves (A) against rows dealt in units of UNIT rows round-robin (B), one process, the same recorded calls
# usage: UNIT=1|2|4 ROUNDS=<n> NUMBA_THREADING_LAYER=omp python docs/measure/fill_ab.py <cycle> <variant>
import os, sys, time, inspect, textwrap
import numpy as np
import numba
numba.set_num_threads(2)
from phev_cosim.dp import pair_kernels as pk
from phev_cosim.validation.validate import ValidationConfig, problem_for
from phev_cosim.dp.variants import VARIANTS
from ddp import solve
from ddp.engines.numba_helpers import deal as _deal
cyc = sys.argv[1] if len(sys.argv) > 1 else "wltc_3b"
var = sys.argv[2] if len(sys.argv) > 2 else "recommended"
src = inspect.getsource(pk._make_fill)
assert "        for r in numba.prange(r0 + n_run):\n" in src
U = int(os.environ.get("UNIT", "1"))
srcB = src.replace("        for r in numba.prange(r0 + n_run):\n", f"        nb_ = (r0 + n_run + {U} - 1) // {U}\n        dl = _deal(nb_, numba.get_num_threads())\n        for jd in numba.prange(nb_ * {U}):\n            r = dl[jd // {U}] * {U} + jd % {U}\n            if r >= r0 + n_run:\n                continue\n")
ns = dict(vars(pk)); ns["_deal"] = _deal
exec(textwrap.dedent(srcB).replace("cache=True", "cache=False"), ns)
fillB = ns["_make_fill"](pk._SOURCE_TAG + "B")
fillA = pk._fill
rec = []
def hook(*args):
    rec.append(tuple(np.array(a) if isinstance(a, np.ndarray) else a for a in args))
    fillA(*args)
pk._fill = hook
pb = problem_for(ValidationConfig(cycle=cyc), VARIANTS[var], 221)
solve(pb, engine="numba", store_all_c2g=pb.level_set, store_feasible=not pb.level_set)
pk._fill = fillA
print(len(rec), "fill calls recorded", flush=True)
outs = {t: [(np.zeros_like(r[-2]), np.zeros_like(r[-1])) for r in rec] for t in "AB"}
fills = {"A": fillA, "B": fillB}
for t in "AB":
    fills[t](*(rec[0][:-2] + outs[t][0]))
for rnd in range(int(os.environ.get("ROUNDS", "4"))):
    per = {"A": 0.0, "B": 0.0}
    for i, r in enumerate(rec):
        for t in (("A", "B") if (i + rnd) % 2 == 0 else ("B", "A")):
            t0 = time.perf_counter(); fills[t](*(r[:-2] + outs[t][i])); per[t] += time.perf_counter() - t0
    same = all(np.array_equal(outs["A"][i][0], outs["B"][i][0], equal_nan=True) and np.array_equal(outs["A"][i][1], outs["B"][i][1]) for i in range(len(rec)))
    print(f"round {rnd}: A {per['A']:.3f} s  B {per['B']:.3f} s  B/A {per['B']/per['A']:.3f}  equal {same}", flush=True)
