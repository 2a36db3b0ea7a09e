# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 25)
# two warm solves: solve, kernel and stage seconds, and the seconds of the per-step stores (StepStore.put by kind)
# usage: NUMBA_THREADING_LAYER=omp python docs/measure/r25_stores.py <variant> <cycle> <SOC points>
import os, sys, time, numpy as np, numba
numba.set_num_threads(2)
from phev_cosim.validation.validate import ValidationConfig, problem_for
from phev_cosim.dp.variants import VARIANTS
from ddp import solve
import ddp.steps as S, ddp.solver as SV
import ddp.engines.numba_engine as NE
NE._compile_in_child = lambda k, s: False
T = {}
def wrap(obj, name, key):
    f = getattr(obj, name)
    def g(*a, **k):
        t = time.perf_counter(); r = f(*a, **k); T[key] = T.get(key, 0) + time.perf_counter() - t; return r
    setattr(obj, name, g)
orig_put = S.StepStore.put
def put(self, k, v):
    t = time.perf_counter(); orig_put(self, k, v); T[self.kind] = T.get(self.kind, 0) + time.perf_counter() - t
S.StepStore.put = put
pb = problem_for(ValidationConfig(cycle=sys.argv[2]), VARIANTS[sys.argv[1]], int(sys.argv[3]))
solve(pb, engine="numba", store_all_c2g=pb.level_set)
for r in range(2):
    T.clear()
    t = time.perf_counter(); s = solve(pb, engine="numba", store_all_c2g=pb.level_set, store_feasible=not pb.level_set); w = time.perf_counter() - t
    print(f"solve {w:.2f} kernel {s.meta['seconds_kernel']:.2f} stage {s.meta['seconds_stage']:.2f}", {k: round(v, 3) for k, v in T.items()}, flush=True)
