"""Compiled twins of a stage's NumPy bookkeeping: the pack's rise bound
(:func:`phev_cosim.dp.problem.pack_rise_max`), the next engine-speed node (:meth:`ddp.Grid.snap`)
and a pair's stage fields (:meth:`~phev_cosim.dp.problem.PHEVProblem._stage_fields`), the same
numbers to the last bit (``tests/test_local_bound.py``, ``tests/test_pair.py``).

Measured on the day-long drive at 621 SOC points, the rise bound's and the snap's NumPy passes
were about a third of the stage tables' time. The per-pair rules (:func:`rise_one`,
:func:`pair_fields`) are inlined into the table fill of :mod:`phev_cosim.dp.pair_kernels`, which
writes a stage chunk's fields as it computes each pair. Compiled with ``cache=True``; used only
where numba imports.
"""
import math

import numba

from ddp.engines.numba_helpers import snap_sorted

from .pack_kernels import _current


@numba.njit(forceinline=True, cache=True, error_model="numpy")
def rise_one(p, d, voc_max, voc_min, rdis_min, rch_min, dtq):
    """:func:`~phev_cosim.dp.problem.pack_rise_max` for one power ``p`` and forced drop ``d``,
    given one band's extremes of the pack table."""
    # no power, no current (exactly: 2 * 0 / (V + sqrt(V^2))); a blank pair has none
    dis = p > 0
    c = 0.0 if p == 0.0 else _current(voc_max if dis else voc_min, rdis_min if dis else rch_min, p)
    r = -(0.0 if c != c else c) * dtq
    if d > 0 and -d < r:
        r = -d
    return r + (1e-12 + 1e-9 * abs(r))


@numba.njit(parallel=True, cache=True, error_model="numpy")
def rise_max(P, drop, voc_max, voc_min, rdis_min, rch_min, dtq, out):
    """:func:`~phev_cosim.dp.problem.pack_rise_max` over flat arrays of the powers ``P`` and
    forced drops ``drop``, given the pack table's extremes per band of SOC nodes (arrays, one
    entry per band; ``out``: one row per power, one column per band)."""
    for i in numba.prange(P.shape[0]):
        for b in range(voc_max.shape[0]):
            out[i, b] = rise_one(P[i], drop[i], voc_max[b], voc_min[b], rdis_min[b], rch_min[b], dtq)


@numba.njit(forceinline=True, cache=True, error_model="numpy")
def snap_one(values, uniform, x0, dx, x):
    """:meth:`ddp.Grid.snap` of one value onto the sorted mesh ``values``."""
    n = values.shape[0]
    if n == 1:
        return 0
    if uniform:
        u = math.floor((x - x0) / dx + 0.5)
        return 0 if not (u > 0) else (n - 1 if u > n - 1 else int(u))
    return snap_sorted(values, x)


@numba.njit(forceinline=True, cache=True, error_model="numpy")
def pair_fields(fuel_g, miss_J, w_next, start, feas_src, valid, g2g, miss_cost, drop_soc, values, uniform, x0, dx):
    """One pair's stage fields from its SOC-free step (:meth:`PHEVProblem._stage_fields`, the
    same arithmetic): the step cost, the feasibility, the next engine-speed node and the forced
    start drop (0 where there is none)."""
    return (fuel_g * g2g + miss_cost * miss_J, feas_src and valid, snap_one(values, uniform, x0, dx, w_next),
            drop_soc if start else 0.0)


def _make_snap(parallel: bool):
    """:meth:`ddp.Grid.snap` compiled on numba's threads or on one. The flag sits in the closure:
    numba's disk cache keys a function by its code and closure, not by its compile options, so
    the two compilations of one function would load each other's machine code."""
    def snap(values, uniform, x0, dx, x, out):
        """:meth:`ddp.Grid.snap` of the flat array ``x`` onto the sorted mesh ``values``."""
        _ = parallel
        for i in numba.prange(x.shape[0]):
            out[i] = snap_one(values, uniform, x0, dx, x[i])
    return numba.njit(parallel=parallel, cache=True, error_model="numpy")(snap)


#: for a stage chunk's hundreds of thousands of speeds, on every thread
snap_many = _make_snap(True)
#: for a policy's one row: starting the threads costs more than the loop (measured: 35 us a call)
snap_row = _make_snap(False)
