# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 19)
# where a solve's time beyond the model and the kernel goes (cProfile of one full solve in a fresh process)
# usage: PYTHONPATH=<checkout> python prof_other.py <variant> <SOC points> <cycle>
import sys, time, cProfile, pstats
import numba
numba.set_num_threads(2)
from phev_cosim.validation.validate import ValidationConfig, problem_for
from phev_cosim.dp.variants import VARIANTS
from ddp import solve
v, n, cyc = sys.argv[1], int(sys.argv[2]), sys.argv[3]
pb0 = problem_for(ValidationConfig(cycle="udds"), VARIANTS[v], 41)
solve(pb0, engine="numba", store_all_c2g=pb0.level_set, store_feasible=not pb0.level_set)
pb = problem_for(ValidationConfig(cycle=cyc), VARIANTS[v], n)
pr = cProfile.Profile(); pr.enable()
s = solve(pb, engine="numba", store_all_c2g=pb.level_set, store_feasible=not pb.level_set)
pr.disable()
m = s.meta
print(f"solve {m['seconds_total']:.2f} model {m['seconds_stage']:.2f} kernel {m['seconds_kernel']:.2f}")
pstats.Stats(pr).sort_stats("tottime").print_stats(14)
