# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 23)
# one full solve after a small warm-up (either code, PYTHONPATH): seconds and minor page faults inside the stage chunks' builds
# usage: [PYTHONPATH=<checkout>] NUMBA_THREADING_LAYER=omp python docs/measure/chunk_in_solve.py <variant> <SOC points> <cycle>
import sys, time, functools, resource
import numba
numba.set_num_threads(2)
from phev_cosim.validation.validate import ValidationConfig, problem_for
from phev_cosim.dp.variants import VARIANTS
from phev_cosim.dp.problem import PHEVProblem
from ddp import solve
acc = {}
def wrap(name):
    f = getattr(PHEVProblem, name)
    @functools.wraps(f)
    def g(self, *a, **k):
        f0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
        t0 = time.perf_counter(); r = f(self, *a, **k); acc[name] = acc.get(name, 0.0) + time.perf_counter() - t0
        acc[name + " faults"] = acc.get(name + " faults", 0) + resource.getrusage(resource.RUSAGE_SELF).ru_minflt - f0
        return r
    setattr(PHEVProblem, name, g)
for n in (["_stage_chunk"] if hasattr(PHEVProblem, "_stage_chunk") else []) + ["_mechanical_unique", "_stage_fields", "_rise_max"]:
    wrap(n)
v, n, cyc = sys.argv[1], int(sys.argv[2]), sys.argv[3]
pb0 = problem_for(ValidationConfig(cycle="udds"), VARIANTS[v], 41)
solve(pb0, engine="numba", store_all_c2g=pb0.level_set, store_feasible=not pb0.level_set)
acc.clear()
pb = problem_for(ValidationConfig(cycle=cyc), VARIANTS[v], n)
t = time.perf_counter()
s = solve(pb, engine="numba", store_all_c2g=pb.level_set, store_feasible=not pb.level_set)
w = time.perf_counter() - t
m = s.meta
print(f"{v} {n} {cyc}: solve {w:.2f} model {m['seconds_stage']:.2f} kernel {m['seconds_kernel']:.2f}; " + ", ".join(f"{k} {x:.3f}" if isinstance(x, float) else f"{k} {x}" for k, x in acc.items()), flush=True)
