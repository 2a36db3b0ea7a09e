"""A fused, parallel numba kernel: no (states x inputs) array is ever built.

It computes exactly what :mod:`ddp.engines.numpy_engine` computes, in the same floating-point
order, and skips an input when a lower bound of its total (``cost`` plus the penalty already
known, the cost-to-go being non-negative) cannot beat the best so far; with ties kept by the
lower index this pruning changes no result.
"""
from __future__ import annotations

import math
from functools import lru_cache

import numpy as np


@lru_cache(maxsize=None)
def make_kernel(inner_fn):
    """Compile the step kernel for one inner transition function.

    ``inner_fn(aux, i1, u, x2, tab, i2) -> (x2_next, ok)`` is a numba njit function that reads
    ``aux[i1, u, :]`` and ``tab[i2, :]`` itself (indices, not row views: a view per call costs
    reference-count traffic that made the kernel five times slower).
    """
    import numba

    @numba.njit(parallel=True, cache=False)
    def kernel(cost, feas, valid, next1, aux, x2vals, tab, c2g_next, penalty,
               uniform, x0, dx, grid_vals, prune, out_c2g, out_pol):
        n1, nu = cost.shape
        n2 = x2vals.shape[0]
        for x in numba.prange(n1 * n2):
            i1 = x // n2
            i2 = x - i1 * n2
            x2 = x2vals[i2]
            best = np.inf
            arg = 0
            for u in range(nu):
                if not valid[i1, u]:
                    tot = penalty
                else:
                    c = cost[i1, u]
                    if prune:
                        lb = c + (0.0 if feas[i1, u] else penalty)
                        if lb >= best:
                            continue
                    x2n, ok = inner_fn(aux, i1, u, x2, tab, i2)
                    # snap, exactly as ddp.grid.Grid.snap
                    if uniform:
                        uu = math.floor((x2n - x0) / dx + 0.5)
                        if uu != uu:
                            j = 0
                        elif uu < 0:
                            j = 0
                        elif uu > n2 - 1:
                            j = n2 - 1
                        else:
                            j = int(uu)
                    else:
                        if x2n != x2n:
                            j = 0
                        else:
                            lo = 0
                            hi = n2 - 1
                            if x2n <= grid_vals[0]:
                                j = 0
                            elif x2n >= grid_vals[n2 - 1]:
                                j = n2 - 1
                            else:
                                while hi - lo > 1:
                                    mid = (lo + hi) // 2
                                    if grid_vals[mid] < x2n:
                                        lo = mid
                                    else:
                                        hi = mid
                                j = lo if x2n - grid_vals[lo] < grid_vals[hi] - x2n else hi
                    pen = 0.0 if (feas[i1, u] and ok) else penalty
                    tot = (c + pen) + c2g_next[next1[i1, u] * n2 + j]
                if tot < best:
                    best = tot
                    arg = u
            out_c2g[x] = best
            out_pol[x] = arg

    return kernel


def step_numba(stage, inner_grid, inner_fn, tab, c2g_next, penalty, out_c2g, out_pol, prune: bool) -> None:
    kernel = make_kernel(inner_fn)
    kernel(stage.cost, stage.feasible, stage.valid, stage.next1.astype(np.int64), stage.aux,
           inner_grid.values, tab, c2g_next, float(penalty), inner_grid.uniform, inner_grid.x0,
           inner_grid.dx if inner_grid.dx else 1.0, inner_grid.values, prune, out_c2g, out_pol)
