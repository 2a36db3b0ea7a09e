# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 32)
# the level16 coder over 1,800 steps of 51 outer rows of random values: one call per step against one call for all
# steps (the same codes), and the float32 puts of the same values
# usage: NUMBA_THREADING_LAYER=omp python docs/measure/r32_coder_launches.py <inner nodes, e.g. 621>
import time, numpy as np, numba
numba.set_num_threads(2)
from ddp.steps import _encode_level16, StepStore
enc = _encode_level16()
n1, n2, N = 51, int(__import__("sys").argv[1]), 1800
rng = np.random.default_rng(0)
v = rng.standard_normal((N, n1 * n2)); v[:, ::7] = np.inf
out = np.empty((N, n1 * n2), np.uint16); out2 = np.empty_like(out)
sn = np.ones((N, n1)); sp = np.ones((N, n1)); sn2 = np.ones((N, n1)); sp2 = np.ones((N, n1))
enc(v[0], n1, n2, out[0], sn[0], sp[0])
flat = v.reshape(-1)
for rep in range(3):
    t = time.perf_counter()
    for k in range(N):
        enc(v[k], n1, n2, out[k], sn[k], sp[k])
    t1 = time.perf_counter()
    enc(flat, n1 * N, n2, out2.reshape(-1), sn2.reshape(-1), sp2.reshape(-1))
    t2 = time.perf_counter()
    # f32 put
    f = np.empty((N, n1 * n2), np.float32)
    f[:] = 0
    t3 = time.perf_counter()
    for k in range(N):
        f[k] = v[k]
    t4 = time.perf_counter()
    print(f"per step {t1-t:.3f}  one call {t2-t1:.3f}  equal {np.array_equal(out, out2) and np.array_equal(sn, sn2)}  f32 puts {t4-t3:.3f}")
