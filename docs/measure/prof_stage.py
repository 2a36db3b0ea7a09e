# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 12)
# attribute the steered DDP's stage (model) time: per phase, summed over a full solve
# usage: CYC=udds VAR=recommended python docs/measure/prof_stage.py <SOC points>
import os, sys, time, collections
import numba; numba.set_num_threads(int(os.environ.get("THR", "2")))
import numpy as np
import phev_cosim.dp.problem as P
import phev_cosim.dp.pair_kernels as PK
import ddp.problem as DP
from phev_cosim.validation.validate import ValidationConfig, problem_for
from phev_cosim.dp.variants import VARIANTS
from ddp import solve
acc = collections.Counter()
def wrap(obj, name, label):
    f = getattr(obj, name)
    def g(*a, **k):
        t = time.perf_counter(); r = f(*a, **k); acc[label] += time.perf_counter() - t; return r
    setattr(obj, name, g)
n = int(sys.argv[1]); var = os.environ.get("VAR", "recommended")
pb = problem_for(ValidationConfig(cycle=os.environ.get("CYC", "udds")), VARIANTS[var], n)
solve(problem_for(ValidationConfig(cycle="udds"), VARIANTS[var], 41), engine="numba", store_all_c2g=True)
wrap(PK, "stage_tables", "compiled stage_tables")
for nm, lab in [("_mechanical_unique", "mechanical_unique (incl tables)"), ("_stage_fields", "stage_fields"),
                ("_rise_max", "rise_max"), ("outer_next", "outer_next (in fields)"), ("stage", "stage() total")]:
    wrap(P.PHEVProblem, nm, lab)
wrap(DP.Stage, "check", "Stage.check")
for r in range(2):
    acc.clear()
    t = time.perf_counter(); s = solve(pb, engine="numba", store_all_c2g=True); w = time.perf_counter() - t
    print(f"solve {w:.2f} stage_s {s.meta['seconds_stage']:.2f} kernel {s.meta['seconds_kernel']:.2f}")
    for k, v in sorted(acc.items(), key=lambda x: -x[1]):
        print(f"  {k:35s} {v:6.3f}")
