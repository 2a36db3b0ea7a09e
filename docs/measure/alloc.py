# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 15)
# what 27 small allocations per outer node cost a kernel shaped like UDDS at 221 points (1369 calls)
# usage: python docs/measure/alloc.py
import time, numba, numpy as np
import ddp  # threading layer
numba.set_num_threads(2)
@numba.njit(parallel=True)
def k(n1, n2, out):
    for i in numba.prange(n1):
        s = 0.0
        for q in range(9):
            a = np.zeros(n2); b = np.full(n2, np.inf); c = np.empty(n2, np.int64)
            a[0] = i; b[1] = i; c[2] = i
            s += a[0] + b[1] + c[2]
        out[i] = s
@numba.njit(parallel=True)
def k0(n1, n2, out):
    for i in numba.prange(n1):
        out[i] = i
out = np.zeros(51)
k(51, 221, out); k0(51, 221, out)
for rep in range(3):
    t = time.perf_counter()
    for _ in range(1369): k(51, 221, out)
    t1 = time.perf_counter()
    for _ in range(1369): k0(51, 221, out)
    t2 = time.perf_counter()
    print(f"27 allocs/iter: {t1-t:.4f} s  empty: {t2-t1:.4f} s")
