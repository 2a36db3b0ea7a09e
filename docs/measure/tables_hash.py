# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 17)
# the compiled stage tables of a whole cycle's distinct steps, five times in one process, and a hash of the last
# usage: CYC=wltc_3b VAR=recommended THR=2 NUMBA_THREADING_LAYER=omp [PYTHONPATH=<worktree>] python docs/measure/tables_hash.py
import os, sys, time
import numba; numba.set_num_threads(int(os.environ.get("THR", "2")))
import numpy as np
import phev_cosim.dp.pair_kernels as PK
from phev_cosim.validation.validate import ValidationConfig, problem_for
from phev_cosim.dp.variants import VARIANTS
cyc = os.environ.get("CYC", "wltc_3b"); var = os.environ.get("VAR", "recommended")
pb = problem_for(ValidationConfig(cycle=cyc), VARIANTS[var], 221)
ks = np.arange(pb.n_steps if hasattr(pb,'n_steps') else len(pb.cycle.speed)-1)
cap = {}
orig = PK.stage_tables
def wrap(*a, **k):
    cap['args'] = a; return orig(*a, **k)
PK.stage_tables = wrap
t=time.perf_counter(); out, inv = pb._mechanical_unique(ks); print("unique", time.perf_counter()-t, out["P_batt"].shape)
a = cap['args']
for r in range(5):
    t=time.perf_counter(); o = orig(*a); print("tables %.3f" % (time.perf_counter()-t))
f = o["feasible"]; h=o["hard_feasible"]
print("pairs", f.size, "feasible frac", f.mean(), "hard", h.mean())
import hashlib
h = hashlib.sha256()
for k in sorted(o): h.update(np.ascontiguousarray(o[k]).tobytes())
print("hash", h.hexdigest()[:16])
