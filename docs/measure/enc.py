# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 14)
# the level coder in a solve's pattern (a fresh store written step by step), on numba's threads and on one
# usage: python docs/measure/enc.py <steps> <SOC points>   (e.g. 1370 221, 1801 1621)
import sys, time, numpy as np, numba
import ddp.steps as S
row = numba.njit(inline="always", cache=False)(S._encode_row_py)
@numba.njit
def ser(v, n1, n2, out, sn, sp):
    for r in range(n1):
        row(v, n2, r, out, sn, sp)
par = S._encode_level16()
N, n1, n2 = int(sys.argv[1]), 50, int(sys.argv[2])
v = np.random.default_rng(0).standard_normal(n1 * n2)
x = np.empty(n1 * n2, np.uint16); sn = np.ones(n1); sp = np.ones(n1)
ser(v, n1, n2, x, sn, sp); par(v, n1, n2, x, sn, sp)
for rep in range(2):
    for name, f in (("par", par), ("ser", ser)):
        st = S.StepStore(N, n1, n2, "level16")
        t = time.perf_counter()
        for k in range(N):
            f(v, n1, n2, st.codes[k], st.scale[k], st.scale2[k])
        t1 = time.perf_counter() - t
        t = time.perf_counter()
        for k in range(N):
            f(v, n1, n2, st.codes[k], st.scale[k], st.scale2[k])
        print(name, n2, f"fresh {t1:.3f} s, again {time.perf_counter() - t:.3f} s", flush=True)
        del st
