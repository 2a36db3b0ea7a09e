# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 21)
# the minor page faults of one full solve in a fresh process, after a small warm-up (4 KB each, unless 2 MB pages)
# usage: python docs/measure/faults_solve.py <variant> <SOC points> <cycle>
import sys, time, resource
import numba
numba.set_num_threads(2)
from phev_cosim.validation.validate import ValidationConfig, problem_for
from phev_cosim.dp.variants import VARIANTS
from ddp import solve
v, n, cyc = sys.argv[1], int(sys.argv[2]), sys.argv[3]
pb0 = problem_for(ValidationConfig(cycle="udds"), VARIANTS[v], 41)
solve(pb0, engine="numba", store_all_c2g=pb0.level_set, store_feasible=not pb0.level_set)
pb = problem_for(ValidationConfig(cycle=cyc), VARIANTS[v], n)
f0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
t = time.perf_counter()
s = solve(pb, engine="numba", store_all_c2g=pb.level_set, store_feasible=not pb.level_set)
w = time.perf_counter() - t
f1 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
m = s.meta
print(f"{v} {n} {cyc}: solve {w:.2f} model {m['seconds_stage']:.2f} kernel {m['seconds_kernel']:.2f}; minor faults {f1-f0} = {(f1-f0)*4/1024:.0f} MB of 4K pages; n_states {pb.grid.n_states if hasattr(pb,'grid') else '?'}", flush=True)
