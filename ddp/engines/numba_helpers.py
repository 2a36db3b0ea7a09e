"""Small numba functions the kernels call and mostly inline: snapping, interpolation weights, the
level-set blend, the level-set kernel's bounds.

Each is the compiled twin of the NumPy rule it names (``ddp.grid.Grid.snap``,
``ddp.interp.inner_weights``, ``ddp.interp.lin``) and computes the same numbers; the tests check
that. Compiled with ``cache=True`` so that a second process loads them from disk.

Two ways of inlining. ``forceinline=True`` (with the kernels' ``error_model="numpy"`` set here:
compiled apart, a function would take the error model of whichever caller compiles it first):
compiled once and inlined by LLVM into each caller, which keeps the kernels' compile short.
``inline="always"`` (numba inlines the function's own code before compiling the caller) for
three in the level-set kernel's per-node loops, ``blend``, ``cell_min`` and ``mask``: with
``blend``, ``lin`` and ``weights_uniform`` inlined by LLVM instead the kernel took 3.07-3.14 s
against 2.74-2.95 s, and with all eleven inlined by numba the first solve of a new installation
took 18 s longer (docs/benchmarks.md, speed round 17). Why LLVM's inlining was slower there was
not measured. ``deal`` and ``block_min`` are called, not inlined.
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


def _blend_py(V, j, t, w1, n2):
    """``V`` (flat, outer-major) at inner position ``(j, t)`` of its row, blended with weight
    ``w1`` with the same position of the next outer row (``n2`` nodes on), as
    :func:`ddp.interp.lookup`; ``j`` and ``n2`` unsigned."""
    one = np.uint64(1)
    v = lin(V[j], V[j + one], t)
    if w1 > 0.0:
        v = lin(v, lin(V[j + n2], V[j + n2 + one], t), w1)
    return v


def _cell_min_py(a, b, t, m):
    """A lower bound of :func:`ddp.interp.lin_scalar` ``(a, b, s)`` over ``0 <= s <= t`` (``a``,
    ``b``: a cell's two node values), given ``m <= a`` (callers pass a running minimum up to the
    cell's lower node): the least of ``m`` and of the interpolant at ``t``, exact where both are
    finite (the interpolant is linear there). Where one is infinite ``lin`` takes the nearest
    node: ``b`` from ``t >= 0.5`` on, before that ``a`` or infinity, which ``m`` covers.
    Branch-free selects, so that the loops calling it are vectorised."""
    v = a + t * (b - a)
    v = v if v == v else (b if t >= 0.5 else np.inf)     # NaN: a neighbour is infinite
    return v if v < m else m


def _below_py(xh, x0, inv_dx, n2, J, pJ, row, mar):
    """A lower bound of the interpolated ``J`` (row starting at ``row``) at every inner state up
    to ``xh`` on a uniform mesh (``inv_dx``: one over its spacing): the least of the row's nodes
    below ``xh`` (``pJ``, the running minimum) and of the interpolant up to ``xh``, minus the row's
    rounding margin ``mar``. The position is taken 1e-8 cells above ``xh``'s, far beyond what
    rounding and snapping to a node move a position (:data:`ddp.interp.SNAP_EPS`); ``xh`` must
    not be NaN."""
    u = (xh - x0) * inv_dx + 1e-8
    u = min(max(u, 0.0), n2 - 1.0)
    fl = min(int(u), n2 - 2)
    return cell_min(J[row + fl], J[row + fl + 1], u - fl, pJ[row + fl]) - mar


def _block_min_py(J, pJ, bj, bl, q0, lo, w):
    """The level-set kernel's block table entry: the least ``pJ[q0 + i] - bj[i]`` over the block's
    nodes ``lo..lo+w-1``, or -inf if any of them is infeasible (``bl > 0``) or has an infinite
    ``J[q0 + i]`` (where the interpolant is not above the line between the running minima); ``q0
    + lo >= 0``. Branch-free over unsigned indices: with signed ones, numba's test for a negative
    index (counted from the end) stayed in the loop, which then took 2.5x as long (measured,
    docs/benchmarks.md, speed round 12). A NaN term, ``inf - inf``, is never taken."""
    v = np.inf
    q = np.uint64(q0 + lo)
    i = np.uint64(lo)
    for k in range(np.uint64(w)):
        d = _block_term(J, pJ, bj, bl, q + k, i + k)
        v = d if d < v else v
    return v


def _block_term_py(J, pJ, bj, bl, q, i):
    """One node's term of :func:`_block_min_py`: node ``i`` against the next row's node ``q``."""
    d = pJ[q] - bj[i]
    return -np.inf if (bl[i] > 0.0) | (J[q] == np.inf) else d


def _mask_py(i, ll, lj, rowf, u, bnd, bl, bj, arg, floor2, lvb, x2vals, om):
    """The level-set kernel's open flag of inner node ``i`` for input ``u``, branch-free: ``om``,
    may the row bounds (level ``ll``, cost ``lj``; ``rowf``: ``ll <= 0``) and the per-node bounds
    (an infeasible node's level floor, the larger of ``floor2`` and ``lvb - x2``; a feasible
    node's local cost bound ``bnd``) still change it. Returns 1 where the row bounds alone
    would (row-open), else 0."""
    bli = bl[i]
    bji = bj[i]
    inf_ = bli > 0.0
    r_inf = inf_ & (ll <= bli)
    r_f = (~inf_) & rowf & (lj <= bji)
    flo = max(floor2[i], lvb - x2vals[i])
    om[i] = (r_inf & ~((bli < flo) | ((bli <= flo) & (u > arg[i])))) | (r_f & (bnd <= bji))
    return np.int64(r_inf | r_f)


def _push_run_py(cr_a, cr_b, n, a, b):
    """Append the run of nodes ``a..b-1`` (unsigned) to the ``n`` runs ``cr_a/cr_b``, merged into
    the last one where it continues it; returns the new count."""
    if n > 0 and cr_b[n - 1] == a:
        cr_b[n - 1] = b
        return n
    cr_a[n] = a
    cr_b[n] = b
    return n + 1


def _weights_uniform_py(x, x0, dx, n):
    """:func:`_weights_py` on a uniform mesh, the same numbers by branch-free selects."""
    u = (x - x0) / dx
    u = u if u > 0.0 else 0.0                  # NaN to 0 too
    u = u if u <= n - 1.0 else n - 1.0
    r = math.floor(u + 0.5)
    u = r if abs(u - r) <= SNAP_EPS else u
    i = min(int(math.floor(u)), n - 2)
    return i, u - i


def _next_run_py(flags, a, end):
    """The next run ``[a, b)`` of set ``flags`` from ``a`` on, before ``end`` (``a == end``: none);
    unsigned indices in, unsigned out (the kernels' loops avoid negative-index wrap-around)."""
    one = np.uint64(1)
    while a < end and not flags[a]:
        a += one
    b = a
    while b < end and flags[b]:
        b += one
    return a, b


def _deal_py(n, nt):
    """``0..n-1`` dealt to ``nt`` threads in a snake: rounds of ``nt`` consecutive rows, every
    second round reversed, a last partial round not (two threads: 0, 3, 4, 7, 8, ... and 1, 2,
    5, 6, ...). Thread r's rows come out as the r-th contiguous block of a static prange, whose
    first ``n % nt`` blocks hold one row more. A row's work changes steadily with its engine
    speed, so round-robin gave one thread the heavier row of every round."""
    nt = max(nt, 1)
    out = np.empty(n, np.int64)
    q = 0
    tail = n - n % nt                 # the partial round's first row
    for r in range(nt):
        for i in range(n):
            g = i // nt
            p = i - g * nt
            if (p if (g % 2 == 0 or i >= tail) else nt - 1 - p) == r:
                out[q] = i
                q += 1
    return out


snap_sorted = numba.njit(forceinline=True, error_model="numpy", cache=True)(_snap_sorted_py)
deal = numba.njit(cache=True)(_deal_py)
weights = numba.njit(forceinline=True, error_model="numpy", cache=True)(_weights_py)
lin = numba.njit(forceinline=True, error_model="numpy", cache=True)(lin_scalar)
blend = numba.njit(inline="always", cache=True)(_blend_py)
cell_min = numba.njit(inline="always", cache=True)(_cell_min_py)
below = numba.njit(forceinline=True, error_model="numpy", cache=True)(_below_py)
mask = numba.njit(inline="always", cache=True)(_mask_py)
_block_term = numba.njit(forceinline=True, error_model="numpy", cache=True)(_block_term_py)
block_min = numba.njit(cache=True)(_block_min_py)
weights_uniform = numba.njit(forceinline=True, error_model="numpy", cache=True)(_weights_uniform_py)
next_run = numba.njit(forceinline=True, error_model="numpy", cache=True)(_next_run_py)
push_run = numba.njit(forceinline=True, error_model="numpy", cache=True)(_push_run_py)
