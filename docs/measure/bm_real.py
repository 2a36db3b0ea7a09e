# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 12)
# the block table entry of a code version (PYTHONPATH), through a compiled driver: ns per entry
# usage: PYTHONPATH=<code> python docs/measure/bm_real.py <label>
import time, sys
import numpy as np, numba
from ddp.engines.numba_helpers import block_min
rng = np.random.default_rng(0)
J = rng.random(4000); J[rng.random(4000) < 0.01] = np.inf
pJ = np.minimum.accumulate(np.where(np.isfinite(J), J, np.inf)); bj = rng.random(2000); bl = np.where(rng.random(2000) < 0.01, 1.0, -1.0)
@numba.njit
def drive(J, pJ, bj, bl, reps):
    s = 0.0
    for r in range(reps):
        for b in range(0, 1600, 32):
            s += block_min(J, pJ, bj, bl, (r * 7) % 300, b, 32)
    return s
drive(J, pJ, bj, bl, 10)
best = 9e9
for _ in range(5):
    t = time.perf_counter(); x = drive(J, pJ, bj, bl, 20000); best = min(best, time.perf_counter() - t)
print(f"{block_min.py_func.__module__} {sys.argv[1:]} ns/entry {best / (20000 * 50) * 1e9:.1f} sum {x}")
