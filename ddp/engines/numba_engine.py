"""A fused, parallel numba kernel: no (states x inputs) array is ever built.

It computes exactly what :mod:`ddp.engines.numpy_engine` computes, in the same floating-point
order. The loops are interchanged against the thesis's layout: for each outer node (in
parallel) and each input (in index order, so ties keep the lowest input), passes over the
inner mesh update a running-minimum row; the outer part of the transition is constant along a
pass. Splitting the pass (transition, snap, then gather + minimum) was 3x faster than one fused
loop on this machine. An exact pruning skips an input row whose lower bound
``cost + known penalty + min(C2G_next)`` cannot beat the row's current worst minimum; ties keep
the lower input, so no result changes.
"""
from __future__ import annotations

import math
from functools import lru_cache

import numpy as np


@lru_cache(maxsize=None)
def make_kernel(inner_row):
    """Compile the step kernel for one inner transition.

    ``inner_row(aux_u, x2vals, tab_t, out_x2n, out_ok)`` is a numba njit function that fills the
    next inner state and the feasibility flag for every inner node, for one (outer node,
    input) whose auxiliary numbers are ``aux_u``; ``tab_t`` is the problem's inner table
    transposed, ``(n_tab, n2)``, so that each column is contiguous. Row-wise rather than per element: a per-element
    call re-reads the row constants each time and kept LLVM from vectorising, 3x slower.
    """
    import numba

    @numba.njit(parallel=True, error_model="numpy")
    def kernel(cost, feas, valid, next1, aux, x2vals, tab, c2g_next, penalty,
               uniform, x0, dx, out_c2g, out_pol):
        n1, nu = cost.shape
        n2 = x2vals.shape[0]
        c2g_min = c2g_next.min()
        for i1 in numba.prange(n1):
            base = i1 * n2
            best = np.full(n2, np.inf)
            arg = np.zeros(n2, np.int64)
            jj = np.zeros(n2, np.int64)
            x2n = np.empty(n2)
            ok = np.empty(n2, np.bool_)
            worst = np.inf
            for u in range(nu):
                if not valid[i1, u]:
                    for i2 in range(n2):
                        if penalty < best[i2]:
                            best[i2] = penalty
                            arg[i2] = u
                    worst = best.max()
                    continue
                c = cost[i1, u]
                f = feas[i1, u]
                if c + (0.0 if f else penalty) + c2g_min >= worst:
                    continue          # exact: no node can improve (ties keep the lower input)
                row = next1[i1, u] * n2
                inner_row(aux[i1, u], x2vals, tab, x2n, ok)
                # snap, exactly as ddp.grid.Grid.snap
                if uniform:
                    for i2 in range(n2):
                        t = math.floor((x2n[i2] - x0) / dx + 0.5)
                        jj[i2] = 0 if not (t > 0) else (n2 - 1 if t > n2 - 1 else int(t))
                else:
                    for i2 in range(n2):
                        jj[i2] = _snap_sorted(x2vals, x2n[i2])
                for i2 in range(n2):
                    pen = 0.0 if (f and ok[i2]) else penalty
                    tot = (c + pen) + c2g_next[row + jj[i2]]
                    if tot < best[i2]:
                        best[i2] = tot
                        arg[i2] = u
                worst = best.max()
            for i2 in range(n2):
                out_c2g[base + i2] = best[i2]
                out_pol[base + i2] = arg[i2]

    return kernel


def _snap_sorted_py(v, x):
    """Nearest node of sorted ``v``, ties upward, clamped, NaN to 0 (as ddp.grid.Grid.snap)."""
    n = v.shape[0]
    if x != x or x <= v[0]:
        return 0
    if x >= v[n - 1]:
        return n - 1
    lo, hi = 0, n - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if v[mid] < x:
            lo = mid
        else:
            hi = mid
    return lo if x - v[lo] < v[hi] - x else hi


def _jit_snap():
    import numba
    return numba.njit(inline="always")(_snap_sorted_py)


_snap_sorted = _jit_snap()


def step_numba(stage, inner_grid, inner_row, tab, c2g_next, penalty, out_c2g, out_pol) -> None:
    """One backward step over all states: write their cost-to-go and arg-min."""
    kernel = make_kernel(inner_row)
    kernel(stage.cost, stage.feasible, stage.valid, stage.next1.astype(np.int64), stage.aux,
           inner_grid.values, np.ascontiguousarray(tab.T), c2g_next, float(penalty), inner_grid.uniform, inner_grid.x0,
           inner_grid.dx if inner_grid.dx else 1.0, out_c2g, out_pol)
