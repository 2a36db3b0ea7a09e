# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 21)
# the level16 coder on one UDDS step's worth of values at 221 points (50 x 221): parallel (as used), serial, and an empty parallel region
# usage: NUMBA_THREADING_LAYER=omp python docs/measure/encode_call.py
import time, numpy as np, numba
numba.set_num_threads(2)
from ddp.steps import _encode_level16, _encode_row_py
enc = _encode_level16()
row = numba.njit(inline="always")(_encode_row_py)
@numba.njit
def enc_serial(v, n1, n2, out, sn, sp):
    for r in range(n1):
        row(v, n2, r, out, sn, sp)
@numba.njit(parallel=True)
def empty_par(n1, out):
    for r in numba.prange(n1):
        out[r] = r
n1, n2 = 50, 221
rng = np.random.default_rng(0)
v = rng.normal(size=n1 * n2); v[::7] = np.inf
out = np.empty(n1 * n2, np.uint16); sn = np.ones(n1); sp = np.ones(n1)
o2 = out.copy(); s2 = sn.copy(); p2 = sp.copy()
enc(v, n1, n2, out, sn, sp); enc_serial(v, n1, n2, o2, s2, p2); empty_par(n1, sn.copy())
assert (out == o2).all()
for name, f, args in [("parallel", enc, (v, n1, n2, out, sn, sp)), ("serial", enc_serial, (v, n1, n2, o2, s2, p2)), ("empty parallel region", empty_par, (n1, s2.copy()))]:
    for rep in range(3):
        t = time.perf_counter()
        for _ in range(2000): f(*args)
        print(name, f"{(time.perf_counter() - t) / 2000 * 1e6:.1f} us per call")
