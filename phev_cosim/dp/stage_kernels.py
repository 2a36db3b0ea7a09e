"""Compiled twins of a stage's NumPy bookkeeping, for long drives: the pack's rise bound
(:func:`phev_cosim.dp.problem.pack_rise_max`) and the next engine-speed node
(:meth:`ddp.Grid.snap`), the same numbers to the last bit (``tests/test_local_bound.py``).

Measured on the day-long drive at 621 SOC points, these two NumPy passes were about a third of
the stage tables' time. Compiled with ``cache=True``; used only where numba imports.
"""
import math

import numba

from ddp.engines.numba_helpers import snap_sorted

from .pack_kernels import _current


@numba.njit(parallel=True, cache=True, error_model="numpy")
def rise_max(P, drop, voc_max, voc_min, rdis_min, rch_min, dtq, out):
    """:func:`~phev_cosim.dp.problem.pack_rise_max` over flat arrays of the powers ``P`` and
    forced drops ``drop``, given the pack table's extremes per band of SOC nodes (arrays, one
    entry per band; ``out``: one row per power, one column per band)."""
    for i in numba.prange(P.shape[0]):
        p = P[i]
        dis = p > 0
        d = drop[i]
        for b in range(voc_max.shape[0]):
            # no power, no current (exactly: 2 * 0 / (V + sqrt(V^2))); a blank pair has none
            c = 0.0 if p == 0.0 else _current(voc_max[b] if dis else voc_min[b], rdis_min[b] if dis else rch_min[b], p)
            r = -(0.0 if c != c else c) * dtq
            if d > 0 and -d < r:
                r = -d
            out[i, b] = r + (1e-12 + 1e-9 * abs(r))


def _make_snap(parallel: bool):
    """:meth:`ddp.Grid.snap` compiled on numba's threads or on one. The flag sits in the closure:
    numba's disk cache keys a function by its code and closure, not by its compile options, so
    the two compilations of one function would load each other's machine code."""
    def snap(values, uniform, x0, dx, x, out):
        """:meth:`ddp.Grid.snap` of the flat array ``x`` onto the sorted mesh ``values``."""
        _ = parallel
        n = values.shape[0]
        for i in numba.prange(x.shape[0]):
            xi = x[i]
            if n == 1:
                out[i] = 0
            elif uniform:
                u = math.floor((xi - x0) / dx + 0.5)
                out[i] = 0 if not (u > 0) else (n - 1 if u > n - 1 else int(u))
            else:
                out[i] = snap_sorted(values, xi)
    return numba.njit(parallel=parallel, cache=True, error_model="numpy")(snap)


#: for a stage chunk's hundreds of thousands of speeds, on every thread
snap_many = _make_snap(True)
#: for a policy's one row: starting the threads costs more than the loop (measured: 35 us a call)
snap_row = _make_snap(False)


@numba.njit(parallel=True, cache=True, error_model="numpy")
def stage_fields(fuel_g, miss_J, P, start, feas_src, valid, w_next, g2g, miss_cost, drop_soc,
                 values, uniform, x0, dx, cost, feas, next1, aux):
    """:meth:`~phev_cosim.dp.problem.PHEVProblem._stage_fields` in one pass, for arrays of shape
    ``(steps, rows, n_inputs)`` (``valid``: ``(rows, n_inputs)``): the step cost, the feasibility,
    the next engine-speed node (:meth:`ddp.Grid.snap`) and the pack's inputs (the power and the
    forced start drop ``drop_soc``, 0 where there is none), the same numbers as the NumPy passes."""
    n_t, rows, nu = P.shape
    n = values.shape[0]
    for q in numba.prange(n_t * rows):
        t = q // rows
        r = q - t * rows
        for u in range(nu):
            cost[t, r, u] = fuel_g[t, r, u] * g2g + miss_cost * miss_J[t, r, u]
            feas[t, r, u] = feas_src[t, r, u] and valid[r, u]
            x = w_next[t, r, u]
            if n == 1:
                next1[t, r, u] = 0
            elif uniform:
                s = math.floor((x - x0) / dx + 0.5)
                next1[t, r, u] = 0 if not (s > 0) else (n - 1 if s > n - 1 else int(s))
            else:
                next1[t, r, u] = snap_sorted(values, x)
            aux[t, r, u, 0] = P[t, r, u]
            aux[t, r, u, 1] = drop_soc if start[t, r, u] else 0.0
