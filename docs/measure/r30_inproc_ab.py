# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 30)
# in one process: solves alternately with the chunk memory reused (new) and made afresh (as before)
# usage: NUMBA_THREADING_LAYER=omp python docs/measure/r30_inproc_ab.py <variant> <cycle> <SOC points> <pairs>
import sys, time, resource, numba, numpy as np
numba.set_num_threads(2)
from ddp import solve
from phev_cosim.validation.validate import ValidationConfig, problem_for
from phev_cosim.dp.variants import VARIANTS
from phev_cosim.dp.problem import MeshSpec
from phev_cosim.dp.chunk_buffers import ChunkBuffers
class Fresh(ChunkBuffers):
    def take(self, name, shape, dtype, steps_axis=0):
        return np.empty(shape, dtype)
v = VARIANTS[sys.argv[1]]; cyc = sys.argv[2]; n = int(sys.argv[3]); reps = int(sys.argv[4])
pb = problem_for(ValidationConfig(cycle=cyc), v, n)
warm = v.problem(pb.params, pb.cycle.window(0, 3), MeshSpec(n_s=41))
solve(warm, engine="numba", store_feasible=True, store_all_c2g=warm.level_set)
res = {"fresh": [], "reused": []}
for rep in range(reps):
    for mode in (("fresh", "reused") if rep % 2 == 0 else ("reused", "fresh")):
        pb = problem_for(ValidationConfig(cycle=cyc), v, n)
        if mode == "fresh":
            pb.__dict__["_buffers"] = Fresh(64)
        f0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
        s = solve(pb, engine="numba", store_feasible=True, store_all_c2g=pb.level_set)
        m = s.meta
        res[mode].append((m["seconds_stage"], m["seconds_total"]))
        print(f"{mode:7s} solve {m['seconds_total']:.3f} stage {m['seconds_stage']:.3f} kernel {m['seconds_kernel']:.3f} faults {resource.getrusage(resource.RUSAGE_SELF).ru_minflt - f0}", flush=True)
        del s, pb
for k, x in res.items():
    x = np.array(x)
    print(k, "stage median %.3f mean %.3f; solve median %.3f" % (np.median(x[:, 0]), x[:, 0].mean(), np.median(x[:, 1])))
