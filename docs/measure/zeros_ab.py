# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 22)
# usage: NUMBA_THREADING_LAYER=omp python docs/measure/zeros_ab.py <variant> <SOC points> <cycle>
# the stage tables' output rows zeroed whole (A, as now) against empty with the off row's unwritten slots zeroed (B): the stage loop alone, alternately in one process
import os, sys, time
import numpy as np
import numba
numba.set_num_threads(2)
from phev_cosim.dp import pair_kernels as pk
from phev_cosim.validation.validate import ValidationConfig, problem_for
from phev_cosim.dp.variants import VARIANTS
from ddp import solve
var, n, cyc = sys.argv[1], int(sys.argv[2]), sys.argv[3]
pb0 = problem_for(ValidationConfig(cycle="udds"), VARIANTS[var], 41)
solve(pb0, engine="numba", store_all_c2g=pb0.level_set, store_feasible=not pb0.level_set)
zeros0 = np.zeros
class NP:   # np as stage_tables sees it, with zeros -> empty for the two output arrays, the off row's tail zeroed
    def __getattr__(self, k): return getattr(np, k)
def stage_B(model, v, a, cos_g, sin_g, w_on, with_off, torque, w_target):
    n_t, rows, nu = len(v), int(with_off) + len(w_on), len(torque)
    out_f = np.empty((len(pk._FLOAT_FIELDS), n_t, rows, nu))
    out_b = np.empty((len(pk._BOOL_FIELDS), n_t, rows, nu), dtype=np.bool_)
    if with_off:
        out_f[:, :, 0, 2:] = 0.0
        out_b[:, :, 0, 2:] = False
    f64 = lambda x: np.require(x, float, ("C", "W"))
    args = (model.par, model.flags, model.tab, f64(v), f64(a), f64(cos_g), f64(sin_g), bool(with_off), f64(w_on), f64(torque), f64(w_target))
    pk._fill(*args, numba.get_num_threads(), out_f, out_b)
    out = {name: out_f[i] for i, name in enumerate(pk._FLOAT_FIELDS)}
    out.update({name: out_b[i] for i, name in enumerate(pk._BOOL_FIELDS)})
    return out
import phev_cosim.dp.problem as P
stA = P.stage_tables if hasattr(P, "stage_tables") else None
pb = problem_for(ValidationConfig(cycle=cyc), VARIANTS[var], n)
def run(tag):
    pb._chunk = None
    t = time.perf_counter()
    outs = []
    for k in range(pb.n_steps - 1, -1, -1):
        st = pb.stage(k)
        if k % 97 == 0: outs.append((st.cost.copy(), st.aux.copy(), st.feasible.copy(), st.next1.copy()))
    return time.perf_counter() - t, outs
import importlib
mod = pk
name = "stage_tables"
orig = getattr(mod, name, None)
print("stage_tables bound in", pb.__class__.__module__, orig is not None, flush=True)
for r in range(4):
    res = {}
    for tag in (("A", "B") if r % 2 == 0 else ("B", "A")):
        if orig is not None: setattr(mod, name, orig if tag == "A" else stage_B)
        res[tag] = run(tag)
    same = all(all(np.array_equal(x, y) for x, y in zip(a, b)) for a, b in zip(res["A"][1], res["B"][1]))
    print(f"round {r}: A {res['A'][0]:.3f} s  B {res['B'][0]:.3f} s  B/A {res['B'][0]/res['A'][0]:.3f}  equal {same}", flush=True)
