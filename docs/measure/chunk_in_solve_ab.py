# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 23)
# with r23_fused_fill.patch applied: full solves in which every stage chunk is built both ways (A: the code before, B: PHEVProblem._stage_chunk), in alternating order; the solve goes on with B's
# usage: NUMBA_THREADING_LAYER=omp python docs/measure/chunk_in_solve_ab.py <variant> <SOC points> <cycle> [solves]
import sys, time
import numpy as np
import numba
numba.set_num_threads(2)
from phev_cosim.validation.validate import ValidationConfig, problem_for
from phev_cosim.dp.variants import VARIANTS
from phev_cosim.dp.problem import PHEVProblem
import phev_cosim.dp.problem as P_
from ddp import solve
B0 = PHEVProblem._stage_chunk
def A(self, ks):
    tables, inv = self._mechanical_unique(ks)
    f = self._stage_fields(tables, self.input_case, self.input_valid)
    n_b = len(self._rise_extremes[0]) if self.level_set else 0
    whole = self.level_set and f["aux"][..., 0].size * n_b * 8 <= P_.RISE_CHUNK_BYTES
    return f, inv, self._rise_max(f["aux"]) if whole else None
acc = {"A": 0.0, "B": 0.0}; cnt = [0]
def both(self, ks):
    order = ("A", "B") if cnt[0] % 2 == 0 else ("B", "A")
    cnt[0] += 1
    out = {}
    for t in order:
        t0 = time.perf_counter(); out[t] = (A if t == "A" else B0)(self, ks); acc[t] += time.perf_counter() - t0
    return out["B"]
v, n, cyc = sys.argv[1], int(sys.argv[2]), sys.argv[3]
pb0 = problem_for(ValidationConfig(cycle="udds"), VARIANTS[v], 41)
PHEVProblem._stage_chunk = both
solve(pb0, engine="numba", store_all_c2g=pb0.level_set, store_feasible=not pb0.level_set)
for rep in range(int(sys.argv[4]) if len(sys.argv) > 4 else 2):
    acc.update(A=0.0, B=0.0)
    pb = problem_for(ValidationConfig(cycle=cyc), VARIANTS[v], n)
    s = solve(pb, engine="numba", store_all_c2g=pb.level_set, store_feasible=not pb.level_set)
    print(f"{v} {n} {cyc}: chunks A {acc['A']:.3f} s  B {acc['B']:.3f} s  B/A {acc['B']/acc['A']:.3f}", flush=True)
