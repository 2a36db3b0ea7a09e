# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 12)
# hashes of J, L and the policy of full solves (for exactness across code versions)
# usage: python docs/measure/hash.py udds:recommended:221 wltc_3b:recommended:1621 ...
import os, sys, hashlib, time
import numpy as np
from phev_cosim.validation.validate import ValidationConfig, problem_for
from phev_cosim.dp.variants import VARIANTS
from ddp import solve
for spec in sys.argv[1:]:
    cyc, var, n = spec.split(":")
    pb = problem_for(ValidationConfig(cycle=cyc), VARIANTS[var], int(n))
    t = time.perf_counter(); s = solve(pb, engine="numba", store_all_c2g=True); w = time.perf_counter() - t
    h = hashlib.sha256()
    for a in (s.c2g, s.policy, s.level):
        if a is not None:
            h.update(np.ascontiguousarray(a).tobytes())
    print(f"{spec:28s} {h.hexdigest()[:16]}  solve {w:6.2f} stage {s.meta['seconds_stage']:5.2f} kernel {s.meta['seconds_kernel']:5.2f}", flush=True)
