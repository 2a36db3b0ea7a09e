# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 30)
# the cost of 200 MB of fresh memory first written, then two full solves after a warm-up: seconds and minor page faults
# usage: NUMBA_THREADING_LAYER=omp python docs/measure/r30_faults.py <variant> <cycle> <SOC points>
import sys, time, resource, numba, numpy as np
numba.set_num_threads(2)
from ddp import solve
from phev_cosim.validation.validate import ValidationConfig, problem_for
from phev_cosim.dp.variants import VARIANTS
from phev_cosim.dp.problem import MeshSpec
v = VARIANTS[sys.argv[1]]; cyc = sys.argv[2]; n = int(sys.argv[3])
pb = problem_for(ValidationConfig(cycle=cyc), v, n)
warm = v.problem(pb.params, pb.cycle.window(0, 3), MeshSpec(n_s=41))
solve(warm, engine="numba", store_feasible=True, store_all_c2g=warm.level_set)
# cost of a fault: fresh 200 MB touched
t = time.perf_counter(); f0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
a = np.empty(200 << 20, np.uint8); a[::4096] = 1
print("touch 200MB", time.perf_counter() - t, resource.getrusage(resource.RUSAGE_SELF).ru_minflt - f0); del a
for rep in range(2):
    pb = problem_for(ValidationConfig(cycle=cyc), v, n)
    f0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    s = solve(pb, engine="numba", store_feasible=True, store_all_c2g=pb.level_set)
    m = s.meta
    print(f"solve {m['seconds_total']:.3f} stage {m['seconds_stage']:.3f} kernel {m['seconds_kernel']:.3f} faults {resource.getrusage(resource.RUSAGE_SELF).ru_minflt - f0}", flush=True)
    del s
