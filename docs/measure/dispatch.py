# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 15)
# the kernel's calls against the Python wrapper around them, over a full solve
# usage: CYC=udds VAR=interp|thesis python docs/measure/dispatch.py <SOC points>
import os, sys, time, collections
import numba; numba.set_num_threads(2)
import numpy as np
import ddp.engines.numba_engine as NE
import ddp.solver as SV
from phev_cosim.validation.validate import ValidationConfig, problem_for
from phev_cosim.dp.variants import VARIANTS
from ddp import solve
acc = collections.Counter()
orig_call = NE._call
def call(kernel, args):
    t = time.perf_counter(); orig_call(kernel, args); acc["kernel call"] += time.perf_counter() - t
NE._call = call
for nm in ["step_numba_level", "step_numba"]:
    f = getattr(NE, nm)
    def mk(f, nm):
        def g(*a, **k):
            t = time.perf_counter(); r = f(*a, **k); acc[nm] += time.perf_counter() - t; return r
        return g
    setattr(NE, nm, mk(f, nm))
var = os.environ.get("VAR", "interp"); n = int(sys.argv[1]) if len(sys.argv) > 1 else 221
pb = problem_for(ValidationConfig(cycle=os.environ.get("CYC", "udds")), VARIANTS[var], n)
solve(problem_for(ValidationConfig(cycle="udds"), VARIANTS[var], 41), engine="numba", store_all_c2g=True)
# empty-work dispatch: a 1-state kernel call timing
for r in range(3):
    acc.clear()
    t = time.perf_counter(); s = solve(pb, engine="numba", store_all_c2g=True); w = time.perf_counter() - t
    m = s.meta
    print(f"solve {w:.3f} stage {m['seconds_stage']:.3f} kernel {m['seconds_kernel']:.3f}", {k: round(v, 3) for k, v in acc.items()})
