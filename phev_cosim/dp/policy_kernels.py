"""The interpolating policy's step at one continuous state, compiled by numba (formulation §7).

:meth:`phev_cosim.dp.policy.InterpolatedPolicy.choose` evaluates every input of one row: the
pack's next SOC at the state's SOC, the next step's J and L interpolated there, and the
level-set choice among the inputs. Written over arrays of 251 inputs, its NumPy form costs
about 0.2 ms a call in small-array overhead, and a prediction and every closed-loop replay call
it once per step. This is its scalar twin: the same arithmetic (the pack step of
:mod:`phev_cosim.dp.pack_kernels`, the weights and blend of :mod:`ddp.engines.numba_helpers`,
the decoding of :class:`ddp.steps.StepStore`, the tie rules of
:func:`phev_cosim.dp.policy.best_choice`), the same choice and numbers to the last bit
(``tests/test_policy_kernel.py``). Used only where numba imports: the policy FMU runs the NumPy
form.
"""
import numba
import numpy as np

from ddp.engines.numba_helpers import lin, weights
from ddp.steps import LEVEL16_INF, LEVEL16_ZERO

from .pack_kernels import _soc_next


@numba.njit(inline="always")
def _npmax(a, b):
    """``np.maximum`` of two scalars: NaN propagates, and of two equal values (0.0 and -0.0) the
    second, as NumPy's."""
    if a != a:
        return a
    if b != b:
        return b
    return a if a > b else b


@numba.njit(inline="always")
def _value(codes, s1, s2, coded, i, n2):
    """Stored value ``i`` of one step, decoded as :meth:`ddp.steps.StepStore.decode`."""
    c = np.float64(codes[i])
    if not coded:
        return c
    if c == LEVEL16_INF:
        return np.inf
    r = i // n2
    return (c - LEVEL16_ZERO) * (s1[r] if c <= LEVEL16_ZERO else s2[r])


@numba.njit(inline="always")
def _lookup(codes, s1, s2, coded, n1, n2, i1, w1, blend, lo2, t2):
    """:func:`ddp.interp.lookup` at one input."""
    base = i1 * n2 + lo2
    v = lin(_value(codes, s1, s2, coded, base, n2), _value(codes, s1, s2, coded, base + 1, n2), t2)
    if not blend:
        return v
    up = min(i1 + 1, n1 - 1) * n2 + lo2
    return lin(v, lin(_value(codes, s1, s2, coded, up, n2), _value(codes, s1, s2, coded, up + 1, n2), t2), w1)


@numba.njit(inline="always")
def _argmin(v):
    """``np.argmin``: the first NaN if there is one, else the first least value."""
    best = 0
    for u in range(v.shape[0]):
        if v[u] != v[u]:
            return u
        if v[u] < v[best]:
            best = u
    return best


@numba.njit(cache=True)
def best_row(Lc, Jc, keep, use_keep):
    """:func:`phev_cosim.dp.policy.best_choice` rule for rule (``keep`` counts if ``use_keep``)."""
    nu = Lc.shape[0]
    # the least cost among feasible inputs ...
    m = np.empty(nu)
    any_feasible = False
    for u in range(nu):
        f = Lc[u] <= 0.0
        any_feasible |= f
        m[u] = Jc[u] if f else np.inf
    if any_feasible:
        best = _argmin(m)
    else:
        # ... else the least level (np.min: NaN if any) ...
        lmin = Lc[_argmin(Lc)]
        if not np.isfinite(lmin):
            best = _argmin(Lc)
        else:
            # ... among the inputs tied at it, those that keep the engine's state first, then
            # the least cost (NaN as inf), then the first index
            any_keep = False
            if use_keep:
                for u in range(nu):
                    any_keep |= (Lc[u] <= lmin) & keep[u]
            for u in range(nu):
                tied = (Lc[u] <= lmin) & (keep[u] | (not any_keep))
                m[u] = (Jc[u] if Jc[u] == Jc[u] else np.inf) if tied else np.inf
            best = _argmin(m)
    return best


@numba.njit(cache=True, error_model="numpy")
def choose_row(P, drop, hard0, margin, cost, keep, use_keep, nxt1, w1, blend, pack, values, uniform, x0, dx,
               n1, n2, J, J1, J2, J_coded, L, L1, L2, L_coded):
    """The chosen input of one row and what a :class:`~phev_cosim.dp.policy.Choice` books for it.

    ``P``, ``drop``: each input's pack power and forced SOC drop; ``hard0``: inputs already
    excluded (not valid, or a violated hard limit); ``margin``: the next-speed margin;
    ``cost``: the step's cost; ``keep``: the inputs that keep the engine's state (if
    ``use_keep``); ``nxt1``, ``w1``, ``blend``: each input's next engine-speed row and, if
    ``blend``, the weight of the row above; ``pack`` = (SOC, V_oc, R_dis, R_ch, dt/Q, SOC_min,
    SOC_max) at the state; ``values``, ``uniform``, ``x0``, ``dx``: the SOC mesh; ``J``, ``L``:
    the next step's stored codes with their per-row scales and whether they are 16-bit coded.
    Returns ``(u, level, soc_next, g, hard)`` of the chosen input ``u``.
    """
    soc, voc, rdis, rch, dtq, smin, smax = pack[0], pack[1], pack[2], pack[3], pack[4], pack[5], pack[6]
    nu = P.shape[0]
    Lc = np.empty(nu)
    Jc = np.empty(nu)
    x2n = np.empty(nu)
    g = np.empty(nu)
    hard = np.empty(nu, np.bool_)
    for u in range(nu):
        p, d = P[u], drop[u]
        nxt, deliv = _soc_next(soc, voc, rdis if p > 0 else rch, p, d, d > 0, dtq)
        x2n[u] = nxt
        g[u] = _npmax(_npmax(smin - soc, soc - smax), _npmax(smin - nxt, nxt - smax))
        h = hard0[u] or not deliv
        hard[u] = h
        if h:
            Lc[u] = np.inf
            Jc[u] = np.inf
            continue
        lo2, t2 = weights(values, nxt, uniform, x0, dx)
        lv = _lookup(L, L1, L2, L_coded, n1, n2, nxt1[u], w1[u], blend, lo2, t2)
        jv = _lookup(J, J1, J2, J_coded, n1, n2, nxt1[u], w1[u], blend, lo2, t2)
        Lc[u] = _npmax(_npmax(_npmax(smin - nxt, nxt - smax), margin[u]), lv)
        Jc[u] = cost[u] + jv
    best = best_row(Lc, Jc, keep, use_keep)
    return best, Lc[best], x2n[best], g[best], hard[best]
