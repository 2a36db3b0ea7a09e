# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 17)
# the uniform mesh's interpolation weights as they are and without the conversion back to float: time and equality
# usage: python docs/measure/weights_conv.py
import time, math, numpy as np, numba
from ddp.engines.numba_helpers import weights_uniform as old_wu
from ddp.interp import SNAP_EPS

@numba.njit(inline="always")
def new_wu(x, x0, dx, n):
    u = (x - x0) / dx
    u = u if u > 0.0 else 0.0
    u = u if u <= n - 1.0 else n - 1.0
    r = math.floor(u + 0.5)
    u = r if abs(u - r) <= SNAP_EPS else u
    fl = math.floor(u)
    fl = fl if fl <= n - 2.0 else n - 2.0
    return np.int64(np.int32(fl)), u - fl

def make(f):
    @numba.njit(error_model="numpy")
    def run(reps, x2n, x0, dx, n2, jj, tw):
        for r in range(reps):
            for i2 in range(x2n.shape[0]):
                jj[i2], tw[i2] = f(x2n[i2], x0, dx, n2)
        return jj[0]
    return run
n2 = 221; x0 = 0.25; dx = 0.0025
rng = np.random.default_rng(1)
x2n = np.concatenate([rng.uniform(0.2, 0.86, 100000), x0 + dx * rng.integers(0, n2, 1000) * (1 + 1e-15), [np.nan, np.inf, -np.inf, 0.25, 0.8, 0.2, 0.9]])
res = {}
for name, f in (("old", old_wu), ("new", new_wu)):
    run = make(f); jj = np.zeros(x2n.size, np.int64); tw = np.zeros(x2n.size)
    run(1, x2n, x0, dx, n2, jj, tw); res[name] = (jj.copy(), tw.copy())
    t = time.perf_counter(); run(200, x2n, x0, dx, n2, jj, tw); w = time.perf_counter() - t
    print(name, f"{w / (200 * x2n.size) * 1e9:.2f} ns per node")
print("equal jj", np.array_equal(res["old"][0], res["new"][0]), "equal tw bits", np.array_equal(res["old"][1].view(np.int64), res["new"][1].view(np.int64)))
for n in (1, 2):
    print(n, old_wu(0.3, 0.3, 0.1, n), new_wu(0.3, 0.3, 0.1, n))
