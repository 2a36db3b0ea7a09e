# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 14)
# full solves as the benchmark's child runs them (store_feasible, J and L for level-set variants), each variant
# warmed on a 3-step window first; the threading layer from the environment, alternated by the caller:
# usage: for i in 1 2 3 4; do for L in tbb omp; do NUMBA_THREADING_LAYER=$L python docs/measure/layer_ab.py udds 221 thesis,interp,steer 2; done; done
# (CHUNK=n: numba.set_parallel_chunksize(n) first, numba's dynamic schedule of n iterations at a time)
import os, sys, time
from ddp import solve
import numba
from phev_cosim.dp.variants import INTERP, THESIS, STEER
from phev_cosim.dp.problem import MeshSpec
from phev_cosim.model.params import load_params
from phev_cosim.model.cycles import load_cycle
import os
if os.environ.get("CHUNK"): numba.set_parallel_chunksize(int(os.environ["CHUNK"]))
cyc, n, vs, reps = sys.argv[1], int(sys.argv[2]), sys.argv[3].split(","), int(sys.argv[4])
params = load_params(); cycle = load_cycle(cyc)
V = {"thesis": THESIS, "interp": INTERP, "steer": STEER}
for name in vs:
    v = V[name]
    warm = v.problem(params, cycle.window(0, 3), MeshSpec(n_s=41))
    solve(warm, engine="numba", store_feasible=True, store_all_c2g=warm.level_set)
for r in range(reps):
    for name in vs:
        v = V[name]
        prob = v.problem(params, cycle, MeshSpec(n_s=n))
        t0 = time.perf_counter()
        sol = solve(prob, engine="numba", store_feasible=True, store_all_c2g=prob.level_set)
        w = time.perf_counter() - t0; m = sol.meta
        print(f"{numba.threading_layer()} {cyc} {n} {name} rep{r} solve {w:.3f} stage {m['seconds_stage']:.3f} kernel {m['seconds_kernel']:.3f}", flush=True)
        del sol, prob
