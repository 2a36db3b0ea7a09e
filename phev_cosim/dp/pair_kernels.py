"""The DDP's stage tables from the scalar pair model, compiled by numba (formulation §7).

:func:`stage_tables` fills the SOC-free tables of :meth:`PHEVProblem.mechanical_blocks` with
:func:`phev_cosim.model.pair.pair_step`, one loop over (time, engine-speed row, input), instead of
the array model's NumPy passes over whole blocks; the numbers are the same to the last bit.

One operation is not IEEE arithmetic: NumPy's float64 array power (the electric power
``P eta^-sign(P)``, formulation §5), which NumPy computes with its own SIMD ``pow`` where the CPU
has AVX-512 and with the C library's elsewhere; the two can differ in the last bit. A value at a
map node takes its power from a table NumPy made (:func:`pair._node_power`); any other value
calls the same one of the two routines (NumPy's exported SIMD routine, or the C library's
``pow`` under a name the compiler does not rewrite), and :func:`power_kind` checks on probe
values that it reproduces NumPy before any table is made this way; without a match (or without
numba) the problem keeps the NumPy model.

Compiled with ``cache=True``: a second process loads the machine code from disk. Numba's cache
checks only this file, so the driver closes over a hash of the pair model's source, which is part
of numba's cache key.
"""
from __future__ import annotations

import ctypes
import ctypes.util
import hashlib
import inspect
from functools import cache

import llvmlite.binding as llb
import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic, overload, register_jitable

from ..model import pair, powertrain

_LIBM_POW = "phev_cosim_libm_pow"
_SIMD_POW = "phev_cosim_numpy_pow8"
_FLOAT_FIELDS = ("P_batt", "fuel_g", "miss_J", "omega_ce_next", "speed_margin")
_BOOL_FIELDS = ("feasible", "hard_feasible", "start")


def _register_symbols() -> bool:
    """Give the JIT linker the two ``pow`` routines by private names; True if NumPy's SIMD one exists."""
    libm = ctypes.CDLL(ctypes.util.find_library("m") or "libm.so.6")
    libm_pow = ctypes.cast(libm.pow, ctypes.c_void_p).value
    llb.add_symbol(_LIBM_POW, libm_pow)
    try:
        from numpy._core import _multiarray_umath as umath
        simd = ctypes.cast(ctypes.CDLL(umath.__file__).__svml_pow8_ha, ctypes.c_void_p).value
    except (AttributeError, ImportError, OSError):
        simd = None
    llb.add_symbol(_SIMD_POW, simd or libm_pow)     # only ever called once power_kind() chose it
    return simd is not None


_HAVE_SIMD = _register_symbols()    # before any cached machine code that calls them is loaded


@intrinsic
def _libm_pow(typingctx, x, y):
    def codegen(context, builder, signature, args):
        fnty = ir.FunctionType(ir.DoubleType(), [ir.DoubleType(), ir.DoubleType()])
        return builder.call(cgutils.get_or_insert_function(builder.module, fnty, _LIBM_POW), args)
    return types.float64(types.float64, types.float64), codegen


@intrinsic
def _simd_pow(typingctx, x, y):
    def codegen(context, builder, signature, args):
        vec = ir.VectorType(ir.DoubleType(), 8)
        fn = cgutils.get_or_insert_function(builder.module, ir.FunctionType(vec, [vec, vec]), _SIMD_POW)
        ones, lane = ir.Constant(vec, [1.0] * 8), ir.Constant(ir.IntType(32), 0)
        r = builder.call(fn, [builder.insert_element(ones, args[0], lane), builder.insert_element(ones, args[1], lane)])
        return builder.extract_element(r, lane)
    return types.float64(types.float64, types.float64), codegen


@intrinsic
def _simd_pow2(typingctx, x1, y1, x2, y2):
    def codegen(context, builder, signature, args):
        vec = ir.VectorType(ir.DoubleType(), 8)
        fn = cgutils.get_or_insert_function(builder.module, ir.FunctionType(vec, [vec, vec]), _SIMD_POW)
        ones, l0, l1 = ir.Constant(vec, [1.0] * 8), ir.Constant(ir.IntType(32), 0), ir.Constant(ir.IntType(32), 1)
        vx = builder.insert_element(builder.insert_element(ones, args[0], l0), args[2], l1)
        vy = builder.insert_element(builder.insert_element(ones, args[1], l0), args[3], l1)
        r = builder.call(fn, [vx, vy])
        return context.make_tuple(builder, signature.return_type, [builder.extract_element(r, l0),
                                                                    builder.extract_element(r, l1)])
    return types.UniTuple(types.float64, 2)(types.float64, types.float64, types.float64, types.float64), codegen


@intrinsic
def _borrowed(typingctx, arr):
    """A view of ``arr`` without its reference count (no meminfo): the pair model's helpers are
    called many times a pair with the same few arrays, and counting each of those references
    (an atomic operation) cost more than the physics. Only for arrays that outlive the call."""
    def codegen(context, builder, signature, args):
        src = context.make_array(signature.args[0])(context, builder, value=args[0])
        out = context.make_array(signature.return_type)(context, builder)
        context.populate_array(out, data=src.data, shape=src.shape, strides=src.strides, itemsize=src.itemsize,
                               meminfo=None)
        return out._getvalue()
    return arr(arr), codegen


@overload(pair.array_power2)
def _array_power2(x1, y1, x2, y2, kind):
    def impl(x1, y1, x2, y2, kind):
        if kind == 1:
            return _simd_pow2(x1, y1, x2, y2)
        return _libm_pow(x1, y1), _libm_pow(x2, y2)
    return impl


@overload(pair.array_power)
def _array_power(x, y, kind):
    def impl(x, y, kind):
        return _simd_pow(x, y) if kind == 1 else _libm_pow(x, y)
    return impl


for _fn in (pair._div, pair._max, pair._neg_sign, pair.polyval, pair._axis, pair.lookup,
            pair._node_power, pair._over_limit, pair.booked_engine_speed, pair.fuel_rate,
            pair.pair_step_fuel, pair.pair_step):
    register_jitable(error_model="numpy")(_fn)

#: the pair model's source and the constants it takes from the array model: the compiled
#: driver's cache key
_SOURCE_TAG = hashlib.sha256((inspect.getsource(pair) + inspect.getsource(powertrain)).encode()).hexdigest()


def _make_driver(tag: str):
    @numba.njit(cache=True, error_model="numpy")
    def fill(par, flags, tab, v, a, cos_g, sin_g, with_off, w_on, torque, w_target, out_f, out_b):
        """Every evaluated pair of every row and step (the layout of mechanical_blocks)."""
        _ = tag                 # in the closure, so in numba's cache key
        par, flags, tab = _borrowed(par), _borrowed(flags), _borrowed(tab)
        n_t, nu, n_run = v.shape[0], out_f.shape[3], w_on.shape[0]
        r0 = 1 if with_off else 0
        for r in range(r0 + n_run):
            for j in range(2 if r < r0 else nu):
                if r < r0:
                    case, w0, T_e, wt = (pair.OFF2OFF if j == 0 else pair.OFF2ON), 0.0, 0.0, 0.0
                else:
                    w0 = w_on[r - r0]
                    case = pair.ON2OFF if j == 0 else pair.ON2ON
                    T_e = 0.0 if j == 0 else torque[j]
                    wt = 0.0 if j == 0 else w_target[r - r0, j - 1]
                # what does not depend on the step: once for all steps
                w = pair.booked_engine_speed(par, flags, case, w0, wt)
                fuel = pair.fuel_rate(par, flags, tab, case, w, T_e if case == pair.ON2ON else 0.0)
                for t in range(n_t):
                    res = pair.pair_step_fuel(par, flags, tab, case, w0, T_e, wt, v[t], a[t], cos_g[t], sin_g[t],
                                              w, fuel)
                    out_f[0, t, r, j] = res[0]
                    out_f[1, t, r, j] = res[1]
                    out_f[2, t, r, j] = res[2]
                    out_f[3, t, r, j] = res[3]
                    out_f[4, t, r, j] = res[4]
                    out_b[0, t, r, j] = res[5]
                    out_b[1, t, r, j] = res[6]
                    out_b[2, t, r, j] = res[7]

    @numba.njit(cache=True, error_model="numpy")
    def one(par, flags, tab, case, w0, T_e, w_target, v0, a, cos_g, sin_g):
        """:func:`pair.pair_step` compiled, for one pair."""
        _ = tag
        return pair.pair_step(par, flags, tab, case, w0, T_e, w_target, v0, a, cos_g, sin_g)
    return fill, one


_fill, pair_one = _make_driver(_SOURCE_TAG)


@numba.njit(cache=True, error_model="numpy")
def _probe(x, y, kind):
    out = np.empty_like(x)
    for i in range(x.size):
        out[i] = pair.array_power(x[i], y[i], kind)
    return out


@cache
def power_kind() -> int | None:
    """Which ``pow`` NumPy's float64 array power uses here (0: the C library's, 1: its SIMD one),
    checked on probe values against NumPy itself; None if the compiled model cannot match it."""
    rng = np.random.default_rng(20261217)
    x = np.concatenate([rng.uniform(0.01, 1.0, 8192), rng.uniform(1.0, 50.0, 512), [0.1, 0.5, 1.0, 2.0, np.nan]])
    y = np.resize(np.array([-1.0, 1.0, -0.0, 0.0, -1.0, -1.0, np.nan]), x.size)
    ref = np.power(x, y)
    if np.array_equal(_probe(x, y, 0), ref, equal_nan=True):
        return 0
    from numpy._core._multiarray_umath import __cpu_features__ as cpu
    if _HAVE_SIMD and cpu.get("AVX512F") and cpu.get("AVX512_SKX"):
        if np.array_equal(_probe(x, y, 1), ref, equal_nan=True):
            return 1
    return None


def stage_tables(model: pair.PairModel, v, a, cos_g, sin_g, w_on, with_off: bool, torque,
                 w_target) -> dict[str, np.ndarray]:
    """The stage fields of :meth:`PHEVProblem.mechanical_blocks` (shape ``(T, rows, n_inputs)``)
    for speeds ``v``, accelerations ``a`` and the cosine and sine of the road's angle (each of
    shape ``(T,)``), running engine speeds ``w_on`` (``(R,)``), the input torques ``torque``
    (``(n_inputs,)``) and a steered input's next engine speed ``w_target`` (``(R, n_inputs - 1)``).
    ``model`` carries its power rule (:func:`power_kind`)."""
    n_t, rows, nu = len(v), int(with_off) + len(w_on), len(torque)
    out_f = np.zeros((len(_FLOAT_FIELDS), n_t, rows, nu))
    out_b = np.zeros((len(_BOOL_FIELDS), n_t, rows, nu), dtype=np.bool_)
    f64 = np.ascontiguousarray
    _fill(model.par, model.flags, model.tab, f64(v, dtype=float), f64(a, dtype=float),
          f64(cos_g, dtype=float), f64(sin_g, dtype=float), bool(with_off), f64(w_on, dtype=float),
          f64(torque, dtype=float), f64(w_target, dtype=float), out_f, out_b)
    out = {name: out_f[i] for i, name in enumerate(_FLOAT_FIELDS)}
    out.update({name: out_b[i] for i, name in enumerate(_BOOL_FIELDS)})
    return out
