# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 21)
# full solves with the stage's rise bound (the kernel's local and block bounds) and without it, alternately in one process
# usage: python docs/measure/no_local.py <variant> <SOC points> <cycle>
import sys, time, hashlib, dataclasses
import numpy as np, numba
numba.set_num_threads(2)
from phev_cosim.validation.validate import ValidationConfig, problem_for
from phev_cosim.dp.variants import VARIANTS
from ddp import solve
import ddp.engines.numba_engine as ne
v, n, cyc = sys.argv[1], int(sys.argv[2]), sys.argv[3]
pb = problem_for(ValidationConfig(cycle=cyc), VARIANTS[v], n)
orig = ne.step_numba_level
mode = {"drop": False}
def wrap(stage, *a, **k):
    if mode["drop"]:
        stage = dataclasses.replace(stage, rise2=None, rise2_band=None)
    return orig(stage, *a, **k)
ne.step_numba_level = wrap
def h(s):
    m = hashlib.sha256()
    for a in (s.policy,):
        m.update(np.ascontiguousarray(np.asarray(a)).tobytes())
    return m.hexdigest()[:12]
for r in range(4):
    for d in (False, True):
        mode["drop"] = d
        t = time.perf_counter()
        s = solve(pb, engine="numba", store_all_c2g=True)
        print("drop" if d else "keep", f"solve {time.perf_counter()-t:.2f} kernel {s.meta['seconds_kernel']:.2f} evals {s.meta.get('pairs_evaluated', s.meta.get('evaluated', '?'))}", h(s), flush=True)
