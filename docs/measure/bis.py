# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 12)
# time the compiled stage tables of a whole cycle (the unique steps per chunk), BISECTIONS patched
# usage: BIS=24 CYC=udds THR=2 NUMBA_CACHE_DIR=<folder per BIS> python docs/measure/bis.py
import os, sys, time
B = int(os.environ.get("BIS", "24"))
import phev_cosim.model.powertrain as PT
PT.BISECTIONS = B
import phev_cosim.model.pair as pair
pair.BISECTIONS = B
import numba; numba.set_num_threads(int(os.environ.get("THR", "2")))
import numpy as np
from phev_cosim.validation.validate import ValidationConfig, problem_for
from phev_cosim.dp.variants import VARIANTS
pb = problem_for(ValidationConfig(cycle=os.environ.get("CYC", "udds")), VARIANTS["recommended"], 221)
chunks = [np.arange(c0, min(c0 + 64, pb.n_steps)) for c0 in range(0, pb.n_steps, 64)]
pb._mechanical_unique(chunks[0])
best = 1e9
for r in range(3):
    t = time.perf_counter(); nb = 0; npairs = 0
    for ks in chunks:
        out, inv = pb._mechanical_unique(ks)
        P = out["P_batt"]; npairs += P.size
        nb += int(np.count_nonzero(np.abs(P - pb.params.battery.P_max) < 1e-3 * abs(pb.params.battery.P_max)))
    best = min(best, time.perf_counter() - t)
print(f"BIS={B} tables {best:.3f} s  pairs {npairs/1e6:.1f}M  near P_max {nb/1e6:.2f}M ({nb/npairs:.1%})")
