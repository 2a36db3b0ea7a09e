# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 26)
# the recommended DDP's stage parts timed stand-alone (every step's stage as a solve asks for it) and inside a full
# solve, alternately in one process: seconds per part
# usage: NUMBA_THREADING_LAYER=omp python docs/measure/r26_stage_in_solve.py <variant> <cycle> <SOC points> <rounds>
import time, sys, numpy as np, numba
numba.set_num_threads(2)
from phev_cosim.validation.validate import ValidationConfig, problem_for
from phev_cosim.dp.variants import VARIANTS
import phev_cosim.dp.problem as P
from ddp.solver import solve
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
mk = lambda: problem_for(ValidationConfig(cycle=sys.argv[2]), VARIANTS[sys.argv[1]], int(sys.argv[3]))
solve(mk(), store_all_c2g=True, store_feasible=True)
for rep in range(int(sys.argv[4])):
    pb = mk(); T.clear()
    n1, nu, n2 = len(pb.outer_grid), pb.n_inputs, len(pb.inner_grid)
    t = time.perf_counter()
    for k in range(pb.n_steps - 1, -1, -1):
        s = pb.stage(k); s.check(n1, nu, n1, n2)
    print(f"alone total {time.perf_counter()-t:.3f}", {k: round(v, 3) for k, v in T.items()}, flush=True)
    pb = mk(); T.clear()
    sol = solve(pb, store_all_c2g=True, store_feasible=True)
    m = sol.meta
    print(f"solve total {m['seconds_total']:.3f} stage {m['seconds_stage']:.3f} kernel {m['seconds_kernel']:.3f}",
          {k: round(v, 3) for k, v in T.items()}, flush=True)
    del sol
