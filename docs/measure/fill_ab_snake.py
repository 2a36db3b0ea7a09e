# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 22)
# usage: ROUNDS=<n> NUMBA_THREADING_LAYER=omp python docs/measure/fill_ab_snake.py <cycle> <variant>
# the stage tables' fill as committed (rows dealt in a snake, A) against the same fill in static halves (B), one process, the same recorded calls
import os, sys, time, inspect, textwrap
import numpy as np
import numba
numba.set_num_threads(2)
from phev_cosim.dp import pair_kernels as pk
from phev_cosim.validation.validate import ValidationConfig, problem_for
from phev_cosim.dp.variants import VARIANTS
from ddp import solve
cyc, var = sys.argv[1], sys.argv[2]
src = inspect.getsource(pk._make_fill)
assert "        rows = _deal(r0 + n_run, nt)\n" in src
srcB = src.replace("        rows = _deal(r0 + n_run, nt)\n", "        rows = np.arange(r0 + n_run)\n")
ns = dict(vars(pk))
exec(textwrap.dedent(srcB).replace("cache=True", "cache=False"), ns)
fillB = ns["_make_fill"](pk._SOURCE_TAG + "halves")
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
for rnd in range(int(os.environ.get("ROUNDS", "6"))):
    per = {"A": 0.0, "B": 0.0}
    for i, r in enumerate(rec):
        for t in (("A", "B") if (i + rnd) % 2 == 0 else ("B", "A")):
            t0 = time.perf_counter(); fills[t](*(r[:-2] + outs[t][i])); per[t] += time.perf_counter() - t0
    same = all(np.array_equal(outs["A"][i][0], outs["B"][i][0], equal_nan=True) and np.array_equal(outs["A"][i][1], outs["B"][i][1]) for i in range(len(rec)))
    print(f"round {rnd}: A (snake) {per['A']:.3f} s  B (halves) {per['B']:.3f} s  A/B {per['A']/per['B']:.3f}  equal {same}", flush=True)
