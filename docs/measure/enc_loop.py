# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 14)
# the level coder called again and again on one output row set, on numba's threads and on one
# usage: python docs/measure/enc_loop.py
import time, numpy as np, numba
numba.set_num_threads(2)
from ddp.steps import _encode_level16, _encode_row_py
row = numba.njit(inline="always")(_encode_row_py)
@numba.njit
def enc_serial(v, n1, n2, out, sn, sp):
    for r in range(n1):
        row(v, n2, r, out, sn, sp)
par = _encode_level16()
for n2 in (221, 621, 1621):
    n1 = 50
    v = np.random.default_rng(0).standard_normal(n1*n2); out = np.empty(n1*n2, np.uint16); sn = np.ones(n1); sp = np.ones(n1)
    for f, name in ((par, "par"), (enc_serial, "ser")):
        f(v, n1, n2, out, sn, sp)
        t = time.perf_counter()
        for _ in range(2000): f(v, n1, n2, out, sn, sp)
        print(n2, name, f"{(time.perf_counter()-t)/2000*1e6:.1f} us")
