# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 17)
# the level-set kernel's per-node pass alone (cell_min and mask), mask inlined by numba or called, in a serial and a parallel function
# usage: python docs/measure/visit_pass.py
import time, numpy as np, numba
from ddp.engines.numba_helpers import cell_min as _cell_min, mask as _mask, _mask_py
_mask_ir = numba.njit(inline="always")(_mask_py)
_mask_ll = numba.njit()(_mask_py)

def make(variant, par):
    @numba.njit(error_model="numpy", parallel=par)
    def visit(reps, J, pJ, off, tK, c, mJ, ll, lj, rowf, u, bl0, bj0, arg0, floor2, lvb, x2vals, n, out):
        one = np.uint64(1)
        for jd in numba.prange(2):
            bl = bl0.copy(); bj = bj0.copy(); arg = arg0.copy()
            rm = np.zeros(n, np.bool_); om = np.zeros(n, np.bool_)
            tot = 0
            for r in range(reps):
                nrow = 0
                for ii in range(np.uint64(0), np.uint64(n)):
                    q = off + ii
                    bnd = c + (_cell_min(J[q], J[q + one], tK, pJ[q]) - mJ)
                    if variant == 0:
                        nrow += _mask_ir(ii, ll, lj, rowf, u, bnd, bl, bj, arg, floor2, lvb, x2vals, rm, om)
                    else:
                        nrow += _mask_ll(ii, ll, lj, rowf, u, bnd, bl, bj, arg, floor2, lvb, x2vals, rm, om)
                tot += nrow + rm[r % n]
            out[jd] = tot
        return out
    return visit

n = 32
rng = np.random.default_rng(0)
J = rng.random(2000); pJ = np.minimum.accumulate(J)
bl = np.where(rng.random(n) < 0.2, 0.5, -0.1); bj = rng.random(n) + 0.3; arg = rng.integers(0, 251, n)
floor2 = np.full(n, -np.inf); x2vals = np.linspace(0.3, 0.8, n)
numba.set_num_threads(1)
for par in (False, True):
  for variant in (0, 1):
    args = (J, pJ, np.uint64(100), 0.3, 0.01, 1e-13, 0.0, 0.5, True, 100, bl, bj, arg, floor2, 0.2, x2vals, n, np.zeros(2, np.int64))
    f = make(variant, par); f(1, *args)
    R = 500000
    t = time.perf_counter(); f(R, *args); w = time.perf_counter() - t
    print(f"parallel={par} variant {variant}: {w / (2 * R * n) * 1e9:.2f} ns per visit")
