# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 15)
# warm solves of interp with interpolation=soc+omega: the least solve and kernel time, evaluations, an output hash
# (PYTHONPATH and the working folder pick the code version; run from an old worktree and from here alternately)
# usage: CYC=udds THR=2 REPS=2 python docs/measure/so_ab.py <SOC points>
import os, sys, time, hashlib
import numba; numba.set_num_threads(int(os.environ.get("THR", "2")))
import numpy as np
from phev_cosim.validation.validate import ValidationConfig, problem_for
from phev_cosim.dp.variants import INTERP
from ddp import solve
v = INTERP.with_switches(interpolation="soc+omega")
n = int(sys.argv[1])
pb = problem_for(ValidationConfig(cycle=os.environ.get("CYC", "udds")), v, n)
solve(problem_for(ValidationConfig(cycle="udds"), v, 41), engine="numba", store_all_c2g=True)
best = None
for _ in range(int(os.environ.get("REPS", "2"))):
    t = time.perf_counter(); s = solve(pb, engine="numba", store_all_c2g=True); w = time.perf_counter() - t
    best = min(best or (9e9, 0), (w, s.meta["seconds_kernel"]))
h = hashlib.sha256()
for a in (s.c2g, s.policy, np.asarray(s.level)):
    h.update(np.ascontiguousarray(a).tobytes())
print(f"evals {s.meta['pairs_evaluated']/1e6:.0f}M {os.getcwd().split('/')[-1]:6s} soc+omega {n}: solve {best[0]:.2f} s kernel {best[1]:.2f} s hash {h.hexdigest()[:12]}")
