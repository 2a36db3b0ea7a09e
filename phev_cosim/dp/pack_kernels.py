"""The pack part of a DDP step over SOC nodes, compiled by numba for the solver's kernels.

The numba twins of :func:`phev_cosim.dp.problem.inner_numpy` (``pack_row``) and
:func:`~phev_cosim.dp.problem.inner_numpy_level` (``pack_level``): the same arithmetic
(formulation §5; the current is :func:`phev_cosim.model.battery.pack_current`, compiled from the
one definition) for the SOC nodes ``lo..hi-1`` of one (engine-speed node, input). The loop body
has no branches, so that LLVM vectorises it: the square root and the division dominate a solve.
Module-level with ``cache=True``, so that ``ddp`` can cache the kernels that call them.
"""
import numba
import numpy as np  # noqa: F401 - numba resolves np.sqrt inside pack_current

from ..model.battery import pack_current

_current = numba.njit(inline="always", cache=True)(pack_current)


@numba.njit(inline="always", cache=True)
def _soc_next(s, v, rr, P, drop, dropping, dtq):
    deliv = v * v - 4.0 * rr * P >= 0
    nxt = s - _current(v, rr, P) * dtq        # NaN where not deliverable; not selected then
    nxt = nxt if deliv else s
    m = s - drop
    nxt = m if (dropping and m < nxt) else nxt
    return nxt, deliv


@numba.njit(error_model="numpy", cache=True)
def pack_row(aux_u, soc, tab_t, lo_i, hi_i, out_next, out_ok):
    """Next SOC and feasibility (deliverable, SOC now and next within limits) for nodes lo..hi-1;
    ``aux_u`` = (P_batt, forced drop), ``tab_t`` = the problem's pack table transposed."""
    P, drop = aux_u[0], aux_u[1]
    voc = tab_t[0]
    r = tab_t[1] if P > 0 else tab_t[2]
    dtq, lo, hi = tab_t[3, 0], tab_t[4, 0], tab_t[5, 0]
    dropping = drop > 0
    for i in range(lo_i, hi_i):
        s = soc[i]
        nxt, deliv = _soc_next(s, voc[i], r[i], P, drop, dropping, dtq)
        out_next[i] = nxt
        out_ok[i] = deliv & (s >= lo) & (s <= hi) & (nxt >= lo) & (nxt <= hi)


# inlined into the level-set kernel, which calls it on runs of a dozen nodes on average:
# measured 5-10% faster recursion inlined than called
@numba.njit(inline="always", error_model="numpy", cache=True)
def pack_level(aux_u, soc, tab_t, lo_i, hi_i, out_next, out_ok, out_g):
    """Next SOC, deliverability and the SOC-limit violation ``g`` (<= 0: inside) for nodes lo..hi-1."""
    P, drop = aux_u[0], aux_u[1]
    voc = tab_t[0]
    r = tab_t[1] if P > 0 else tab_t[2]
    dtq, lo, hi = tab_t[3, 0], tab_t[4, 0], tab_t[5, 0]
    dropping = drop > 0
    for i in range(lo_i, hi_i):
        s = soc[i]
        nxt, deliv = _soc_next(s, voc[i], r[i], P, drop, dropping, dtq)
        out_next[i] = nxt
        out_ok[i] = deliv
        out_g[i] = max(max(lo - s, s - hi), max(lo - nxt, nxt - hi))
