# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 25)
# kc.py with the thread count from NT (default 2)
# usage: NT=<threads> NUMBA_THREADING_LAYER=omp python docs/measure/r25_kc_threads.py <variant> <SOC points> <cycle>
import os, sys, time, hashlib
import numpy as np
from phev_cosim.validation.validate import ValidationConfig, problem_for
from phev_cosim.dp.variants import VARIANTS
from ddp import solve
import ddp.engines.numba_engine as NE
NE._compile_in_child = lambda k, s: False
import numba
numba.set_num_threads(int(os.environ.get("NT","2")))
pb0 = problem_for(ValidationConfig(cycle="udds"), VARIANTS[sys.argv[1]], 41)
t = time.perf_counter(); solve(pb0, engine="numba", store_all_c2g=pb0.level_set); print(f"first solve (compiles) {time.perf_counter()-t:.1f} s", flush=True)
pb = problem_for(ValidationConfig(cycle=sys.argv[3]), VARIANTS[sys.argv[1]], int(sys.argv[2]))
for r in range(2):
    t = time.perf_counter(); s = solve(pb, engine="numba", store_all_c2g=pb.level_set, store_feasible=not pb.level_set); w = time.perf_counter() - t
    h = hashlib.sha256()
    for a in (s.c2g, s.policy, getattr(s, "level", None)):
        if a is not None: h.update(np.ascontiguousarray(a).tobytes())
    print(f"evals {s.meta['pairs_evaluated']/1e6:.0f}M solve {w:.2f} kernel {s.meta['seconds_kernel']:.2f} stage {s.meta['seconds_stage']:.2f} hash {h.hexdigest()[:12]}", flush=True)
