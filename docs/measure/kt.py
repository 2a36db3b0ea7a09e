# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 12)
# warm solve timing: kernel seconds and an output hash (PYTHONPATH picks the code version)
# usage: CYC=udds THR=2 REPS=2 python docs/measure/kt.py recommended|thesis <SOC points>
import os, sys, time, hashlib
import numba; numba.set_num_threads(int(os.environ.get("THR", "1")))
import numpy as np
from phev_cosim.validation.validate import ValidationConfig, problem_for
from phev_cosim.dp.variants import RECOMMENDED, THESIS
from ddp import solve
import ddp
v = {"recommended": RECOMMENDED, "thesis": THESIS}[sys.argv[1]]
n = int(sys.argv[2])
pb = problem_for(ValidationConfig(cycle=os.environ.get("CYC", "udds")), v, n)
solve(problem_for(ValidationConfig(cycle="udds"), v, 41), engine="numba", store_all_c2g=True)
best = None
for _ in range(int(os.environ.get("REPS", "2"))):
    t = time.perf_counter(); s = solve(pb, engine="numba", store_all_c2g=pb.level_set, store_feasible=not pb.level_set); w = time.perf_counter() - t
    k = s.meta["seconds_kernel"]
    best = min(best or (9e9, 0), (w, k))
h = hashlib.sha256()
for a in (s.c2g, s.policy, getattr(s, "level", None)):
    if a is not None: h.update(np.ascontiguousarray(a).tobytes())
print(f"evals {s.meta['pairs_evaluated']/1e6:.0f}M THR={os.environ.get('THR','1')} {os.environ.get('CYC','udds')} {ddp.__file__.split('/')[2]:6s} {sys.argv[1]} {n}: solve {best[0]:.2f} s kernel {best[1]:.2f} s  hash {h.hexdigest()[:12]}")
