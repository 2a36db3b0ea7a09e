# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 25)
# the stage of every step of a cycle, as a solve asks for it, three times in one process: seconds in the table fill
# (_mechanical_unique), the stage fields, the rise bound, the whole stage() and Stage.check
# usage: NUMBA_THREADING_LAYER=omp python docs/measure/r25_stage_parts.py <variant> <cycle> <SOC points>
import time, sys, numpy as np, numba
numba.set_num_threads(2)
from phev_cosim.validation.validate import ValidationConfig, problem_for
from phev_cosim.dp.variants import VARIANTS
import phev_cosim.dp.problem as P
T = {}
def wrap(cls, name):
    f = getattr(cls, name)
    def g(*a, **k):
        t = time.perf_counter(); r = f(*a, **k); T[name] = T.get(name, 0) + time.perf_counter() - t; return r
    setattr(cls, name, g)
for n in ("_mechanical_unique", "_stage_fields", "_rise_max", "stage"):
    wrap(P.PHEVProblem, n)
from ddp.problem import Stage
wrap(Stage, "check")
for rep in range(3):
    pb = problem_for(ValidationConfig(cycle=sys.argv[2]), VARIANTS[sys.argv[1]], int(sys.argv[3]))
    T.clear()
    n1, nu, n2 = len(pb.outer_grid), pb.n_inputs, len(pb.inner_grid)
    t = time.perf_counter()
    for k in range(pb.n_steps - 1, -1, -1):
        s = pb.stage(k); s.check(n1, nu, n1, n2)
    print(f"total {time.perf_counter()-t:.3f}", {k: round(v, 3) for k, v in T.items()})
