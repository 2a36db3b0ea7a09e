# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 22)
# full solves on one and on two threads, alternately in one process: solve, kernel and stage seconds
# usage: NUMBA_THREADING_LAYER=omp python docs/measure/threads_ab.py <variant> <SOC points> <cycle>
# kernel time on 1 and 2 threads, alternately in one process
import os, sys, time
from phev_cosim.validation.validate import ValidationConfig, problem_for
from phev_cosim.dp.variants import VARIANTS
from ddp import solve
import numba
var, pts, cyc = sys.argv[1], int(sys.argv[2]), sys.argv[3]
pb0 = problem_for(ValidationConfig(cycle="udds"), VARIANTS[var], 41)
numba.set_num_threads(1); solve(pb0, engine="numba", store_all_c2g=pb0.level_set)
numba.set_num_threads(2); solve(pb0, engine="numba", store_all_c2g=pb0.level_set)
pb = problem_for(ValidationConfig(cycle=cyc), VARIANTS[var], pts)
for r in range(3):
    for thr in ((1, 2) if r % 2 == 0 else (2, 1)):
        numba.set_num_threads(thr)
        t = time.perf_counter()
        s = solve(pb, engine="numba", store_all_c2g=pb.level_set, store_feasible=not pb.level_set)
        w = time.perf_counter() - t
        print(f"thr {thr} wall {w:.2f} kernel {s.meta['seconds_kernel']:.2f} stage {s.meta['seconds_stage']:.2f}", flush=True)
