# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 12)
# where a level-set solve's "other" time goes (beyond stage and kernel): StepStore.put per kind
# usage: CYC=wltc_3b VAR=recommended python docs/measure/prof_other.py <SOC points>
import os, sys, time, collections
import numba; numba.set_num_threads(int(os.environ.get("THR", "2")))
import numpy as np
import ddp.steps as DS
from phev_cosim.validation.validate import ValidationConfig, problem_for
from phev_cosim.dp.variants import VARIANTS
from ddp import solve
acc = collections.Counter()
f = DS.StepStore.put
def put(self, k, v):
    t = time.perf_counter(); f(self, k, v); acc["put " + self.kind] += time.perf_counter() - t
DS.StepStore.put = put
pb = problem_for(ValidationConfig(cycle=os.environ.get("CYC", "wltc_3b")), VARIANTS[os.environ.get("VAR", "recommended")], int(sys.argv[1]))
solve(problem_for(ValidationConfig(cycle="udds"), VARIANTS["recommended"], 41), engine="numba", store_all_c2g=True)
for r in range(2):
    acc.clear()
    t = time.perf_counter(); s = solve(pb, engine="numba", store_all_c2g=True); w = time.perf_counter() - t
    m = s.meta
    print(f"solve {w:.2f} stage {m['seconds_stage']:.2f} kernel {m['seconds_kernel']:.2f} other {w - m['seconds_stage'] - m['seconds_kernel']:.2f}", dict((k, round(v, 3)) for k, v in acc.items()))
print([l for l in open("/proc/self/smaps_rollup") if "AnonHuge" in l or l.startswith("Rss")])
