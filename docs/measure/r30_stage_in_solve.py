# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 30)
# a solve's stage parts (seconds, minor page faults) inside solve and the same stages made alone, twice in one process
# usage: NUMBA_THREADING_LAYER=omp python docs/measure/r30_stage_in_solve.py <variant> <cycle> <SOC points>
import sys, time, numba
numba.set_num_threads(2)
from ddp import solve
from ddp.problem import Stage
import phev_cosim.dp.problem as P
from phev_cosim.validation.validate import ValidationConfig, problem_for
from phev_cosim.dp.variants import VARIANTS
from phev_cosim.dp.problem import MeshSpec
T = {}; F = {}; import resource
def wrap(cls, name):
    f = getattr(cls, name)
    def g(*a, **k):
        t = time.perf_counter(); f0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt; r = f(*a, **k); T[name] = T.get(name, 0) + time.perf_counter() - t; F[name] = F.get(name, 0) + resource.getrusage(resource.RUSAGE_SELF).ru_minflt - f0; return r
    setattr(cls, name, g)
for n in ("_mechanical_unique", "_stage_fields", "_rise_max", "stage"):
    wrap(P.PHEVProblem, n)
wrap(Stage, "check")
v = VARIANTS[sys.argv[1]]; cyc = sys.argv[2]; n = int(sys.argv[3])
pb = problem_for(ValidationConfig(cycle=cyc), v, n)
warm = v.problem(pb.params, pb.cycle.window(0, 3), MeshSpec(n_s=41))
solve(warm, engine="numba", store_feasible=True, store_all_c2g=warm.level_set)
for rep in range(2):
    T.clear(); F.clear()
    pb = problem_for(ValidationConfig(cycle=cyc), v, n)
    s = solve(pb, engine="numba", store_feasible=True, store_all_c2g=pb.level_set)
    m = s.meta
    print(f"solve {m['seconds_total']:.3f} stage {m['seconds_stage']:.3f} kernel {m['seconds_kernel']:.3f}", {k: round(x, 3) for k, x in T.items()}, F, flush=True)
    del s
    T.clear(); F.clear()
    n1, nu, n2 = len(pb.outer_grid), pb.n_inputs, len(pb.inner_grid)
    pb = problem_for(ValidationConfig(cycle=cyc), v, n)
    t = time.perf_counter()
    for k in range(pb.n_steps - 1, -1, -1):
        st = pb.stage(k); st.check(n1, nu, n1, n2); del st
    print(f"alone {time.perf_counter()-t:.3f}", {k: round(x, 3) for k, x in T.items()}, F, flush=True)
