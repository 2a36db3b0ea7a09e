# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 16)
# a UDDS prediction's 1,369 one-row fills: the serial fill against the parallel one on one thread (and on two);
# it needs the serial fill, pair_kernels._fill_row: run it on commit 0b799d8
import time, numpy as np, numba
from phev_cosim import load_cycle, load_params
from phev_cosim.dp.problem import MeshSpec
from phev_cosim.dp.variants import VARIANTS
from phev_cosim.dp import pair_kernels as pk
p = load_params(); u = load_cycle("udds")
prob = VARIANTS["recommended"].problem(p, u, MeshSpec(n_s=221))
calls = []
orig_fill_row = pk._fill_row
def rec(*a):
    calls.append(a); return orig_fill_row(*a)
pk._fill_row = rec
for k in range(0, 1369):
    prob.mechanical_row(k, 250.0, True)
pk._fill_row = orig_fill_row
print(len(calls))
def run(f, one_thread):
    t = time.perf_counter()
    for a in calls:
        if one_thread:
            old = numba.get_num_threads(); numba.set_num_threads(1); f(*a); numba.set_num_threads(old)
        else:
            f(*a)
    return time.perf_counter() - t
# bit identity
outs = []
for f, ot in ((pk._fill_row, False), (pk._fill, True)):
    res = []
    for a in calls[:300]:
        a2 = list(a); a2[-2] = np.zeros_like(a[-2]); a2[-1] = np.zeros_like(a[-1]); f(*a2, ) if not ot else None
        if ot:
            old = numba.get_num_threads(); numba.set_num_threads(1); f(*a2); numba.set_num_threads(old)
        res.append((a2[-2].copy(), a2[-1].copy()))
    outs.append(res)
print("identical", all(np.array_equal(x[0], y[0]) and np.array_equal(x[1], y[1]) for x, y in zip(*outs)))
for rep in range(3):
    print(f"serial {run(pk._fill_row, False):.4f}  parallel@1 {run(pk._fill, True):.4f}  parallel@2 {run(pk._fill, False):.4f}")
