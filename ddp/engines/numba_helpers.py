"""Small numba functions the kernels inline: snapping, interpolation weights, the level-set blend.

Each is the compiled twin of the NumPy rule it names (``ddp.grid.Grid.snap``,
``ddp.interp.inner_weights``, ``ddp.interp.lin``) and computes the same numbers; the tests check
that. Compiled with ``cache=True`` so that a second process loads them from disk.
"""
import math

import numba
import numpy as np

from ..interp import SNAP_EPS, lin_scalar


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


def _weights_py(v, x, uniform, x0, dx):
    """Lower neighbour and its upper weight, exactly as ddp.interp.inner_weights."""
    n = v.shape[0]
    if uniform:
        u = (x - x0) / dx
    else:
        lo, hi = 0, n - 1
        while hi - lo > 1:
            mid = (lo + hi) // 2
            if v[mid] <= x:
                lo = mid
            else:
                hi = mid
        u = lo + (x - v[lo]) / (v[lo + 1] - v[lo])
    if not (u > 0.0):
        u = 0.0
    elif u > n - 1.0:
        u = n - 1.0
    r = math.floor(u + 0.5)
    if abs(u - r) <= SNAP_EPS:
        u = r
    i = int(math.floor(u))
    if i > n - 2:
        i = n - 2
    return i, u - i


def _deal_py(n, nt):
    """``0..n-1`` dealt round-robin to ``nt`` threads: thread r's contiguous block of a prange over
    the result holds r, r + nt, r + 2 nt, ... (balances rows of very different cost)."""
    out = np.empty(n, np.int64)
    q = 0
    for r in range(nt):
        for i in range(r, n, nt):
            out[q] = i
            q += 1
    return out


def _range_table_py(values, n2, out, log2):
    """Sparse table of range minima over each row of ``n2`` values of flat ``values``:
    ``out[r, k, i] = min(values[r n2 + i .. r n2 + i + 2**k - 1])``; ``log2[m]`` = floor(log2 m).
    A query over any run of a row is then two reads (:func:`range_min`)."""
    n1 = values.shape[0] // n2
    K = out.shape[1]
    log2[0] = 0
    log2[1] = 0
    for m in range(2, n2 + 1):
        log2[m] = log2[m // 2] + 1
    for r in numba.prange(n1):
        for i in range(n2):
            out[r, 0, i] = values[r * n2 + i]
        for k in range(1, K):
            h = 1 << (k - 1)
            for i in range(n2 - (1 << k) + 1):
                a = out[r, k - 1, i]
                b = out[r, k - 1, i + h]
                out[r, k, i] = a if a < b else b


def _range_min_py(table, log2, r, a, b):
    """Least value of row ``r`` over nodes ``a..b`` (inclusive) from :func:`range_table`."""
    k = log2[b - a + 1]
    x = table[r, k, a]
    y = table[r, k, b - (1 << k) + 1]
    return x if x < y else y


def _node_range_py(xi, dlo, dhi, x0, dx, n2):
    """The inner nodes whose values a next state in ``[xi + dlo, xi + dhi]`` can read on a
    uniform grid: its bracket's lower node at the lowest to the upper node at the highest,
    widened by a millionth of a cell for rounding (and the snap to a node within
    ``SNAP_EPS``)."""
    ulo = (xi + dlo - x0) / dx - 1e-6
    uhi = (xi + dhi - x0) / dx + 1e-6
    if not (ulo > 0.0):
        a = 0
    elif ulo > n2 - 1.0:
        a = n2 - 1
    else:
        a = int(math.floor(ulo))
    if not (uhi < n2 - 1.0):
        b = n2 - 1
    elif uhi < 0.0:
        b = 1 if n2 > 1 else 0
    else:
        b = int(math.floor(uhi)) + 1
    if a > b:
        a = b
    return a, b


snap_sorted = numba.njit(inline="always", cache=True)(_snap_sorted_py)
range_table = numba.njit(parallel=True, cache=True)(_range_table_py)
range_min = numba.njit(inline="always", cache=True)(_range_min_py)
node_range = numba.njit(inline="always", cache=True)(_node_range_py)
deal = numba.njit(cache=True)(_deal_py)
weights = numba.njit(inline="always", cache=True)(_weights_py)
lin = numba.njit(inline="always", cache=True)(lin_scalar)
