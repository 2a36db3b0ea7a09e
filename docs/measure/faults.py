# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 15)
# a full solve's model phases with their time and the minor page faults in each (three solves)
# usage: CYC=wltc_3b VAR=recommended python docs/measure/faults.py <SOC points>
import os, sys, time, collections, resource
import numba; numba.set_num_threads(2)
import numpy as np
import phev_cosim.dp.problem as P
import phev_cosim.dp.pair_kernels as PK
import ddp.problem as DP
from phev_cosim.validation.validate import ValidationConfig, problem_for
from phev_cosim.dp.variants import VARIANTS
from ddp import solve
acc = collections.Counter(); flt = collections.Counter()
def mf(): return resource.getrusage(resource.RUSAGE_SELF).ru_minflt
def wrap(obj, name, label):
    f = getattr(obj, name)
    def g(*a, **k):
        t = time.perf_counter(); m0 = mf(); r = f(*a, **k); acc[label] += time.perf_counter() - t; flt[label] += mf() - m0; return r
    setattr(obj, name, g)
n = int(sys.argv[1]); var = os.environ.get("VAR", "recommended")
pb = problem_for(ValidationConfig(cycle=os.environ.get("CYC", "wltc_3b")), VARIANTS[var], n)
solve(problem_for(ValidationConfig(cycle="udds"), VARIANTS[var], 41), engine="numba", store_all_c2g=True)
wrap(PK, "stage_tables", "tables")
for nm in ["_mechanical_unique", "_stage_fields", "_rise_max", "stage"]:
    wrap(P.PHEVProblem, nm, nm)
for r in range(3):
    acc.clear(); flt.clear()
    m0 = mf()
    t = time.perf_counter(); s = solve(pb, engine="numba", store_all_c2g=True); w = time.perf_counter() - t
    print(f"solve {w:.2f} stage_s {s.meta['seconds_stage']:.2f} kernel {s.meta['seconds_kernel']:.2f} minflt {mf()-m0}")
    for k, v in sorted(acc.items(), key=lambda x: -x[1]):
        print(f"  {k:25s} {v:6.3f}  faults {flt[k]}")
    del s
