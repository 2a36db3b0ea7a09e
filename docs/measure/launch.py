# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 14)
# the cost of starting one (nearly empty) parallel loop, back to back and with Python work between
# usage: NUMBA_THREADING_LAYER=tbb|omp python docs/measure/launch.py
import os, time, numpy as np, numba
numba.set_num_threads(2)
@numba.njit(parallel=True)
def empty(x):
    for i in numba.prange(x.shape[0]):
        x[i] += 1.0
x = np.zeros(50); y = np.random.rand(20000)
empty(x)
for gap in (0, 1):
    ts = []
    for _ in range(2000):
        if gap:
            for _ in range(3): y.sort()   # ~python-side work between launches
        t = time.perf_counter(); empty(x); ts.append(time.perf_counter() - t)
    print(numba.threading_layer(), os.environ.get("OMP_WAIT_POLICY", "-"), "gap" if gap else "tight", f"median {np.median(ts)*1e6:.1f} us mean {np.mean(ts)*1e6:.1f} us")
