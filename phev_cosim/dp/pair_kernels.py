"""The DDP's stage tables from the scalar pair model, compiled by numba (formulation §7).

:func:`stage_tables` fills the SOC-free tables of :meth:`PHEVProblem.mechanical_blocks` with
:func:`phev_cosim.model.pair.pair_step`, one loop over (time, engine-speed row, input), instead of
the array model's NumPy passes over whole blocks; the numbers are the same to the last bit.

Every operation is IEEE arithmetic in the array model's order (the electric power too: one
division or one product, ``powertrain._electric``), so nothing needs NumPy at run time; the
road's cosine and sine come from NumPy through the caller.

Compiled with ``cache=True``: a second process loads the machine code from disk. Numba's cache
checks only this file, so the driver closes over a hash of the pair model's source and of the
rows' deal, which is part of numba's cache key.
"""
from __future__ import annotations

import hashlib
import inspect
import math

import numba
import numpy as np
from numba.extending import intrinsic, register_jitable

from ddp.engines.numba_helpers import deal as _deal

from ..model import pair, powertrain
from .chunk_buffers import ChunkBuffers, chunk_array

_FLOAT_FIELDS = ("P_batt", "fuel_g", "miss_J", "omega_ce_next", "speed_margin")
_BOOL_FIELDS = ("feasible", "hard_feasible", "start")

@intrinsic
def _borrowed(typingctx, arr):
    """A view of ``arr`` without its reference count (no meminfo): the pair model's helpers are
    called many times a pair with the same few arrays, and counting each of those references
    (an atomic operation) was a large share of a pair's time. Only for arrays that outlive the call."""
    def codegen(context, builder, signature, args):
        src = context.make_array(signature.args[0])(context, builder, value=args[0])
        out = context.make_array(signature.return_type)(context, builder)
        context.populate_array(out, data=src.data, shape=src.shape, strides=src.strides, itemsize=src.itemsize,
                               meminfo=None)
        return out._getvalue()
    return arr(arr), codegen


# forceinline: LLVM inlines each of these into its caller (the pair model into the fill's loop).
# Compiled apart and called (the look-ups, the axis searches, the pair model itself), the fill took
# about 40% longer; numba's own inlining (inline="always") gained less for 20-40 s of compile, or
# more for 146 s (docs/benchmarks.md, speed round 17)
for _fn in (pair._at, pair._div, pair._max, pair.polyval, pair._axis, pair.speed_axis, pair.lookup_at, pair.lookup,
            pair.electric, pair.booked_engine_speed, pair.fuel_rate, pair.road_step, pair.blank_pair,
            pair.pair_step_road, pair.pair_step_fuel, pair.pair_step):
    register_jitable(error_model="numpy", forceinline=True)(_fn)

#: the pair model's source, the constants it takes from the array model and the rows' deal: the
#: compiled driver's cache key
_SOURCE_TAG = hashlib.sha256((inspect.getsource(pair) + inspect.getsource(powertrain) +
                              inspect.getsource(_deal.py_func)).encode()).hexdigest()


def _make_fill(tag: str):
    """The table fill, compiled parallel; the tag sits in its closure, which numba's disk cache
    keys it by."""
    def fill(par, flags, tab, v, a, cos_g, sin_g, with_off, w_on, torque, w_target, nt, out_f, out_b):
        """Every evaluated pair of every row and step (the layout of mechanical_blocks); the rows
        on numba's ``nt`` threads (each writes its own slots)."""
        _ = tag                 # in the closure, so in numba's cache key
        par, flags, tab = _borrowed(par), _borrowed(flags), _borrowed(tab)
        n_t, nu, n_run = v.shape[0], out_f.shape[3], w_on.shape[0]
        r0 = 1 if with_off else 0
        steer = flags[pair._F_STEER] != 0
        rule = flags[pair._F_LOOKUP]
        R, S, RpS = par[pair._R], par[pair._S], par[pair._RPS]
        # a blanking model returns a pair whose M/G1 speed is out of range blank at its first test
        # (pair_step_road): known per booked speed and, at mid-step, per row before the pair model
        blank = flags[pair._F_BLANK] != 0
        mid_w = flags[pair._F_MID_W] != 0
        s_lo, s_hi = par[pair._M1_SMIN], par[pair._M1_SMAX]
        # a row's work falls with its engine speed (fewer feasible pairs), and prange hands each thread
        # a contiguous block: dealt as the DDP kernels deal theirs (in static halves the first thread
        # had 56% of the recommended DDP's work on WLTC 3b, docs/benchmarks.md, speed round 22)
        rows = _deal(r0 + n_run, nt)
        for jd in numba.prange(r0 + n_run):
            r = rows[jd]
            nj = 2 if r < r0 else nu
            # what does not depend on the step, per input: once for all steps (the maximum-torque
            # polynomial at the steered target only for a steered step, whose end it is)
            cs = np.empty(nj, np.int64)
            w0s, tes, wts, ws, fs = np.empty(nj), np.empty(nj), np.empty(nj), np.empty(nj), np.empty(nj)
            pws, pw0s, pwts = np.empty(nj), np.empty(nj), np.empty(nj)
            egone = np.empty(nj, np.bool_)
            # the row's distinct booked engine speeds (bit for bit, the sign of a zero too): M/G1's
            # speed, so its place on the map's speed axis, is one per step for all inputs booked
            # at the same speed
            slot = np.empty(nj, np.int64)
            sw = np.empty(nj)
            ns = 0
            for j in range(nj):
                if r < r0:
                    case, w0, T_e, wt = (pair.OFF2OFF if j == 0 else pair.OFF2ON), 0.0, 0.0, 0.0
                else:
                    w0 = w_on[r - r0]
                    case = pair.ON2OFF if j == 0 else pair.ON2ON
                    T_e = 0.0 if j == 0 else torque[j]
                    wt = 0.0 if j == 0 else w_target[r - r0, j - 1]
                w = pair.booked_engine_speed(par, flags, case, w0, wt)
                cs[j], w0s[j], tes[j], wts[j], ws[j] = case, w0, T_e, wt, w
                fs[j] = pair.fuel_rate(par, flags, tab, case, w, T_e if case == pair.ON2ON else 0.0)
                pws[j], pw0s[j] = pair.polyval(tab, w), pair.polyval(tab, w0)
                pwts[j] = pair.polyval(tab, wt) if case == pair.ON2ON and steer else np.nan
                # the engine's torque limits at the booked speed and, at mid-step, at both ends:
                # the same for every step (a blanking model's pair out of them is blank)
                egone[j] = blank and case == pair.ON2ON and (
                    T_e < 0 or T_e > par[pair._E_TMAX] or T_e > pws[j]
                    or (mid_w and (T_e > pw0s[j] or (steer and T_e > pwts[j]))))
                k = 0
                while k < ns and not (sw[k] == w and math.copysign(1.0, sw[k]) == math.copysign(1.0, w)):
                    k += 1
                if k == ns:
                    sw[ns] = w
                    ns += 1
                slot[j] = k
            si = np.empty(ns, np.int64)
            swi = np.empty(ns)
            sin1 = np.empty(ns, np.bool_)
            gone = np.empty(ns, np.bool_)
            w0r = w0s[0]
            for t in range(n_t):
                # what every pair of a step shares, once per row and step, as a tuple rather than a
                # row view of an array, which numba counts in and out at every pair: the fill took
                # about 7-9% less (docs/benchmarks.md, speed round 17)
                rd = pair.road_step(par, flags, tab, v[t], a[t], cos_g[t], sin_g[t])
                wr2 = rd[pair._RD_WR2]
                # M/G1's speed at the step's start, at mid-step the same for the whole row
                s0 = (RpS * w0r - R * rd[pair._RD_WR2_0]) / S
                row_gone = blank and mid_w and (s0 < s_lo or s0 > s_hi)
                for k in range(ns):
                    # M/G1's speed as pair_step_road computes it, the same expression
                    s1 = (RpS * sw[k] - R * wr2) / S
                    gone[k] = row_gone or (blank and (s1 < s_lo or s1 > s_hi))
                    if not gone[k]:
                        si[k], swi[k], sin1[k] = pair.speed_axis(tab, pair.MG1, s1, rule)
                for j in range(nj):
                    k = slot[j]
                    if gone[k] or egone[j]:
                        res = pair.blank_pair(cs[j], w0s[j])
                    else:
                        res = pair.pair_step_road(par, flags, tab, cs[j], w0s[j], tes[j], wts[j], v[t], a[t], rd,
                                                  ws[j], fs[j], pws[j], pw0s[j], pwts[j], si[k], swi[k], sin1[k])
                    out_f[0, t, r, j] = res[0]
                    out_f[1, t, r, j] = res[1]
                    out_f[2, t, r, j] = res[2]
                    out_f[3, t, r, j] = res[3]
                    out_f[4, t, r, j] = res[4]
                    out_b[0, t, r, j] = res[5]
                    out_b[1, t, r, j] = res[6]
                    out_b[2, t, r, j] = res[7]

    return numba.njit(cache=True, error_model="numpy", parallel=True)(fill)


def _make_driver(tag: str):
    fill = _make_fill(tag)

    @numba.njit(cache=True, error_model="numpy")
    def one(par, flags, tab, case, w0, T_e, w_target, v0, a, cos_g, sin_g):
        """:func:`pair.pair_step` compiled, for one pair."""
        _ = tag
        return pair.pair_step(par, flags, tab, case, w0, T_e, w_target, v0, a, cos_g, sin_g)
    return fill, one


_fill, pair_one = _make_driver(_SOURCE_TAG)


def stage_tables(model: pair.PairModel, v, a, cos_g, sin_g, w_on, with_off: bool, torque,
                 w_target, buffers: ChunkBuffers | None = None) -> dict[str, np.ndarray]:
    """The stage fields of :meth:`PHEVProblem.mechanical_blocks` (shape ``(T, rows, n_inputs)``)
    for speeds ``v``, accelerations ``a`` and the cosine and sine of the road's angle (each of
    shape ``(T,)``), running engine speeds ``w_on`` (``(R,)``), the input torques ``torque``
    (``(n_inputs,)``) and a steered input's next engine speed ``w_target`` (``(R, n_inputs - 1)``);
    written into ``buffers`` (a :class:`~phev_cosim.dp.chunk_buffers.ChunkBuffers`) where given."""
    n_t, rows, nu = len(v), int(with_off) + len(w_on), len(torque)
    # the fill writes every slot but the "off" row's inputs past its two (stay off, start), which
    # hold zeros: only those are zeroed, not the whole output, which a chunk's heap memory would
    # need zeroed by a memset (32 MB for the recommended DDP's 64 steps)
    shape_f, shape_b = (len(_FLOAT_FIELDS), n_t, rows, nu), (len(_BOOL_FIELDS), n_t, rows, nu)
    out_f = chunk_array(buffers, "tables_f", shape_f, np.float64, steps_axis=1)
    out_b = chunk_array(buffers, "tables_b", shape_b, np.bool_, steps_axis=1)
    if with_off:
        out_f[:, :, 0, 2:] = 0.0
        out_b[:, :, 0, 2:] = False
    # contiguous and writeable: a read-only array (a grid's values) is a type of its own to numba,
    # and a second compile of the fill
    f64 = lambda x: np.require(x, float, ("C", "W"))
    args = (model.par, model.flags, model.tab, f64(v), f64(a), f64(cos_g), f64(sin_g), bool(with_off), f64(w_on),
            f64(torque), f64(w_target))
    # the thread count as an argument: numba.get_num_threads() inside the fill would make it
    # uncacheable (a dynamic global), compiled again by every process
    threads = numba.get_num_threads()
    if rows > 1 or threads == 1:
        _fill(*args, threads, out_f, out_b)
    else:
        # a policy's one-row calls on one thread: waking the pool costs more than such a row. The
        # same compiled fill, rather than a serial copy: that second compile of the pair model
        # took about 4 s in every process of a new installation.
        numba.set_num_threads(1)
        try:
            _fill(*args, 1, out_f, out_b)
        finally:
            numba.set_num_threads(threads)
    out = {name: out_f[i] for i, name in enumerate(_FLOAT_FIELDS)}
    out.update({name: out_b[i] for i, name in enumerate(_BOOL_FIELDS)})
    return out
