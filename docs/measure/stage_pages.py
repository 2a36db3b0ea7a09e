# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 22)
# the stage tables alone (every step's problem.stage, as a solve asks for them), three times in one process: seconds, minor faults, resident 2 MB pages; NOHP=1: numpy's huge-page advice off
# usage: [NOHP=1] NUMBA_THREADING_LAYER=omp python docs/measure/stage_pages.py <variant> <SOC points> <cycle>
import sys, time, resource
import numba, os
import numpy as np
if os.environ.get("NOHP"): np._core.multiarray._set_madvise_hugepage(False)
numba.set_num_threads(2)
from phev_cosim.validation.validate import ValidationConfig, problem_for
from phev_cosim.dp.variants import VARIANTS
from ddp import solve
v, n, cyc = sys.argv[1], int(sys.argv[2]), sys.argv[3]
pb0 = problem_for(ValidationConfig(cycle="udds"), VARIANTS[v], 41)
solve(pb0, engine="numba", store_all_c2g=pb0.level_set, store_feasible=not pb0.level_set)
pb = problem_for(ValidationConfig(cycle=cyc), VARIANTS[v], n)
def thp():
    for l in open('/proc/self/smaps_rollup'):
        if l.startswith('AnonHugePages'): return l.split()[1]
for rep in range(3):
    pb._chunk = None
    f0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    t = time.perf_counter()
    for k in range(pb.n_steps - 1, -1, -1):
        st = pb.stage(k)
    w = time.perf_counter() - t
    f1 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    print(f"stages alone: {w:.2f} s, minor faults {f1-f0}, AnonHugePages {thp()} kB", flush=True)
