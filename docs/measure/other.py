# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 15)
# a full solve's time beyond the model and the kernel, and the StepStore writes in it
# usage: CYC=udds VAR=interp|thesis python docs/measure/other.py <SOC points>
import os, sys, time, collections
import numba; numba.set_num_threads(2)
import numpy as np
import ddp.steps as ST
import ddp.solver as SV
from phev_cosim.validation.validate import ValidationConfig, problem_for
from phev_cosim.dp.variants import VARIANTS
from ddp import solve
acc = collections.Counter()
def wrap(obj, name, label):
    f = getattr(obj, name)
    def g(self, *a, **k):
        t = time.perf_counter(); r = f(self, *a, **k); acc[label + ":" + self.kind] += time.perf_counter() - t; return r
    setattr(obj, name, g)
var = os.environ.get("VAR", "interp"); n = int(sys.argv[1]) if len(sys.argv) > 1 else 221
pb = problem_for(ValidationConfig(cycle=os.environ.get("CYC", "udds")), VARIANTS[var], n)
solve(problem_for(ValidationConfig(cycle="udds"), VARIANTS[var], 41), engine="numba", store_all_c2g=True)
wrap(ST.StepStore, "put", "put")
for r in range(3):
    acc.clear()
    t = time.perf_counter(); s = solve(pb, engine="numba", store_all_c2g=True); w = time.perf_counter() - t
    m = s.meta
    print(f"solve {w:.3f} stage {m['seconds_stage']:.3f} kernel {m['seconds_kernel']:.3f} other {w - m['seconds_stage'] - m['seconds_kernel']:.3f}",
          {k: round(v, 3) for k, v in acc.items()})
    del s
