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


def _below_py(xh, x0, inv_dx, n2, J, pJ, row, mar):
    """A lower bound of the interpolated ``J`` (row starting at ``row``) at every inner state up
    to ``xh`` on a uniform mesh (``inv_dx``: one over its spacing): the least of the row's nodes
    below ``xh`` (``pJ``, the running minimum) and of the interpolant at ``xh``, minus the row's
    rounding margin ``mar``. The position is taken 1e-8 cells above ``xh``'s, far beyond what
    rounding and snapping to a node move a position (:data:`ddp.interp.SNAP_EPS`). Branch-free:
    where a neighbour is infinite the interpolant is NaN or infinite and the nodes' least value
    is the bound; ``xh`` must not be NaN."""
    u = (xh - x0) * inv_dx + 1e-8
    u = min(max(u, 0.0), n2 - 1.0)
    fl = min(int(u), n2 - 2)
    a = J[row + fl]
    v = a + (u - fl) * (J[row + fl + 1] - a)
    m = pJ[row + fl]
    return (v if v < m else m) - mar


def _open_at_py(i, u, bl, bj, arg, floor2, near, c, xh, x0, inv_dx, n2, J, pJ, row, mar):
    """May input ``u`` (step cost ``c``) still change inner node ``i`` of a run the row bounds
    left open? An infeasible node not once its level is at its floor ``floor2[i]`` and ``u`` is
    above its arg-min (only a tie with a lower input could change it); a feasible one, with the
    local bound (``near``), not where ``c`` plus :func:`_below_py` at ``xh`` exceeds its cost."""
    b = bl[i]
    if b > 0.0:
        return not (b <= floor2[i] and u > arg[i])
    return (not near) or c + below(xh, x0, inv_dx, n2, J, pJ, row, mar) <= bj[i]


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


snap_sorted = numba.njit(inline="always", cache=True)(_snap_sorted_py)
deal = numba.njit(cache=True)(_deal_py)
weights = numba.njit(inline="always", cache=True)(_weights_py)
lin = numba.njit(inline="always", cache=True)(lin_scalar)
below = numba.njit(inline="always", cache=True)(_below_py)
open_at = numba.njit(inline="always", cache=True)(_open_at_py)
