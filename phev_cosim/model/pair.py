"""One pair of a DDP step in scalars: the SOC-free step of one (case, engine speed, engine torque,
next engine speed) at one (speed, acceleration, grade) (formulation §3-§7).

The same equations, in the same order of operations, as :func:`powertrain.ddp_mechanical_step`
over arrays, written for one pair with floats, ints and small arrays only, so that numba compiles
them for the DDP's stage tables (:mod:`phev_cosim.dp.pair_kernels`) while they still run as plain
Python. The array model stays the source of every signal (the forward pass, the FMU); this one
gives only what a stage needs, equal to the last bit (``tests/test_pair.py``).

Inputs are built once from :class:`Params` and :class:`ModelOptions` by :func:`pair_model`: a flat
float array of constants (indices ``_...`` below), an int array of switches, the engine's
maximum-torque polynomial and the three maps packed in one array.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .params import Map2D, Params
from .powertrain import BISECTIONS, OFF2OFF, OFF2ON, ON2OFF, ON2ON, P_TOL

_LOOKUP_CODE = {"nearest": 0, "matlab_star": 1, "linear": 2}

# flat constants (``PairModel.par``)
(_DT, _R, _S, _RPS, _K, _RTIRE, _M, _CROLL, _MG, _CCW, _CAERO, _IE, _IMG1, _IP2, _IPF, _K1, _RSI1, _NRS,
 _WREV, _KE_REV, _HALF_IE, _HALF_IMG1, _HALF_IP2, _FUEL_START, _FUEL_STOP, _FUEL_IDLE,
 _M1_TMIN, _M1_TMAX, _M1_PMIN, _M1_PMAX, _M1_SMIN, _M1_SMAX, _M1_SRANGE,
 _M2_TMIN, _M2_TMAX, _M2_PMIN, _M2_PMAX, _M2_PMIN_TOL, _M2_PMAX_TOL,
 _B_PMIN, _B_PMAX, _E_WMIN, _E_WMAX, _E_WRANGE, _E_TMAX, _EFF_OUT, _FUEL_OUT, _N_PAR) = range(48)
# switches (``PairModel.flags``)
_F_LOOKUP, _F_MID_V, _F_MID_W, _F_STEER, _F_TRACE, _F_KE, _F_SAT_STOP, _F_BLANK, _N_FLAGS = range(9)


@dataclass(frozen=True, eq=False)
class PairModel:
    """Everything :func:`pair_step` reads, as two arrays and the switches: ``par`` the constants
    (indices ``_...``), ``flags`` the switches, ``tab`` the maximum-torque polynomial and the
    three maps packed (M/G1 efficiency, M/G2 efficiency, fuel rate; :func:`_pack`), so that
    compiled code passes few arrays from call to call."""

    par: np.ndarray
    flags: np.ndarray
    tab: np.ndarray


#: ``tab`` layout: a header of 14 numbers (polynomial offset and length, then per map its speed
#: axis offset and length, torque axis offset and length), then the data; map k = 0, 1, 2; a
#: map's values follow its torque axis
_HEAD = 14
_MAP = 4
MG1, MG2, FUEL = 0, 1, 2


def _pack(poly, maps: tuple[Map2D, ...]) -> np.ndarray:
    head = np.zeros(_HEAD)
    parts = [np.asarray(poly, dtype=np.float64)]
    pos = _HEAD
    head[0], head[1] = pos, len(poly)
    pos += len(poly)
    for k, m in enumerate(maps):
        ns, nt, nz = len(m.speed), len(m.torque), m.z.size
        z = np.asarray(m.z, dtype=np.float64).ravel()
        head[2 + _MAP * k: 2 + _MAP * (k + 1)] = pos, ns, pos + ns, nt
        parts += [np.asarray(m.speed, dtype=np.float64), np.asarray(m.torque, dtype=np.float64), z]
        pos += ns + nt + nz
    return np.concatenate([head] + parts)


def pair_model(p: Params, opts, dt: float, blank_infeasible: bool = False) -> PairModel:
    """The scalar model's inputs for vehicle ``p``, model switches ``opts`` (a
    :class:`~phev_cosim.model.powertrain.ModelOptions`) and step ``dt``. Each constant is the
    expression the array model evaluates on Python floats, so that both round alike.

    With ``blank_infeasible`` a pair that is not hard-feasible is given blank (no battery power,
    fuel or trace miss, its start speed as the next engine speed, a margin of 0, infeasible; its
    ``start`` kept), and one that M/G1 or the engine rules out is not evaluated past them: what a
    level-set stage table holds (formulation §7, "Blank pairs")."""
    veh, t, e, m1, m2, b = p.vehicle, p.transmission, p.engine, p.mg1, p.mg2, p.battery
    par = np.zeros(_N_PAR)
    R, S = t.R, t.S
    vals = {
        _DT: dt, _R: R, _S: S, _RPS: R + S, _K: t.K, _RTIRE: veh.R_tire, _M: veh.m,
        _CROLL: veh.mu_roll * veh.m * veh.g, _MG: veh.m * veh.g, _CCW: veh.Cw / veh.R_tire,
        _CAERO: 0.5 * veh.rho_air * veh.A_fr * veh.C_d,
        _IE: t.I_e, _IMG1: t.I_mg1, _IP2: p.I_prime_mg2, _IPF: p.I_prime_f,
        _K1: (R + S) / S * t.I_mg1 / t.I_e, _RSI1: R / S * t.I_mg1, _NRS: -(R / S),
        _WREV: e.omega_rev, _KE_REV: 0.5 * t.I_e * e.omega_rev ** 2,
        _HALF_IE: 0.5 * t.I_e, _HALF_IMG1: 0.5 * t.I_mg1, _HALF_IP2: 0.5 * p.I_prime_mg2,
        _FUEL_START: e.fuel_start * 1.0, _FUEL_STOP: e.fuel_stop * 1.0, _FUEL_IDLE: e.fuel_idle,
        _M1_TMIN: m1.T_min, _M1_TMAX: m1.T_max, _M1_PMIN: m1.P_min, _M1_PMAX: m1.P_max,
        _M1_SMIN: m1.speed_min, _M1_SMAX: m1.speed_max, _M1_SRANGE: m1.speed_max - m1.speed_min,
        _M2_TMIN: m2.T_min, _M2_TMAX: m2.T_max, _M2_PMIN: m2.P_min, _M2_PMAX: m2.P_max,
        _M2_PMIN_TOL: m2.P_min - P_TOL, _M2_PMAX_TOL: m2.P_max + P_TOL,
        _B_PMIN: b.P_min, _B_PMAX: b.P_max,
        _E_WMIN: e.omega_min, _E_WMAX: e.omega_max, _E_WRANGE: e.omega_max - e.omega_min, _E_TMAX: e.T_max,
        _EFF_OUT: opts.eff_outside, _FUEL_OUT: opts.fuel_outside,
    }
    for i, x in vals.items():
        par[i] = x
    flags = np.zeros(_N_FLAGS, dtype=np.int64)
    flags[_F_LOOKUP] = _LOOKUP_CODE[opts.lookup]
    flags[_F_MID_V], flags[_F_MID_W] = opts.mid_step_speed, opts.mid_step_engine_speed
    flags[_F_STEER], flags[_F_TRACE] = opts.steer, opts.trace_miss
    flags[_F_KE], flags[_F_SAT_STOP] = opts.standstill_ke_rule, opts.mg2_saturation_in_stop
    flags[_F_BLANK] = blank_infeasible
    return PairModel(par, flags, _pack(e.max_torque_polynomial, (m1.efficiency_map, m2.efficiency_map,
                                                                  e.fuel_rate_map)))


# --- arithmetic as NumPy's -------------------------------------------------------------------

def _div(a: float, b: float) -> float:
    """``a / b`` with IEEE results (a NumPy division under ``errstate``), also in plain Python."""
    if b != 0.0:
        return a / b
    if a != a or a == 0.0:
        return math.nan
    return math.copysign(math.inf, a) * math.copysign(1.0, b)


def _max(a: float, b: float) -> float:
    """``np.maximum`` of two floats: NaN if either is NaN."""
    if a != a:
        return a
    if b != b:
        return b
    return a if a >= b else b


def _at(tab: np.ndarray, i) -> float:
    """``tab[i]`` for an index known to be >= 0: compiled, an unsigned index leaves out numba's
    test for a negative one (counted from the end), which kept the look-ups' loads slow."""
    return tab[np.uint64(i)]


def polyval(tab: np.ndarray, x: float) -> float:
    """The maximum-torque polynomial at ``x`` by Horner's rule from 0.0, as ``powertrain._polyval``."""
    r = 0.0
    o = int(_at(tab, 0))
    for i in range(o, o + int(_at(tab, 1))):
        r = r * x + _at(tab, i)
    return r


# --- map look-ups (formulation §5-§6; the rules of :mod:`phev_cosim.model.maps`) ---------------

def _axis(tab: np.ndarray, o: int, n: int, x: float, rule: int) -> tuple[int, float, bool]:
    """Where ``x`` falls on the axis ``tab[o:o+n]``: ``(index, weight, inside)``. Nearest
    (``maps.nearest_index``: ties upward) and MATLAB star (``maps.star_index``) give the node, linear
    (``maps._bracket``) the lower node and the weight of the upper one."""
    a0, an = _at(tab, o), _at(tab, o + n - 1)
    inside = (x >= a0) and (x <= an)
    if rule == 1:
        u = 1.0 + (x - a0) / (an - a0) * (n - 1)
        inside = (u >= 0.5) and (u < n + 0.5)
        idx = int(math.floor((u if inside else 1.0) + 0.5)) - 1
        return min(max(idx, 0), n - 1), 0.0, inside
    right = rule == 2
    xc = x
    if right and x == x:                # np.clip to the axis (NaN stays NaN)
        xc = a0 if x < a0 else (an if x > an else x)
    # np.searchsorted: the count of nodes below (right: not above) the query; NaN after every node
    lo, hi = 0, n
    if xc != xc:
        lo = n
    while lo < hi:
        mid = (lo + hi) >> 1
        am = _at(tab, o + mid)
        if am < xc or (right and am == xc):
            lo = mid + 1
        else:
            hi = mid
    if right:
        i = min(max(lo - 1, 0), n - 2)
        return i, (xc - _at(tab, o + i)) / (_at(tab, o + i + 1) - _at(tab, o + i)), inside
    i = min(max(lo, 1), n - 1)
    lower = (x - _at(tab, o + i - 1)) < (_at(tab, o + i) - x)
    return i - (1 if lower else 0), 0.0, inside


def lookup(tab: np.ndarray, k: int, speed: float, torque: float, rule: int,
           outside: float) -> tuple[float, bool]:
    """``maps.lookup2d`` of map ``k`` (MG1, MG2, FUEL) for one query: ``(value, inside)``;
    ``rule`` 0 nearest, 1 matlab_star, 2 linear."""
    i, wi, a = speed_axis(tab, k, speed, rule)
    return lookup_at(tab, k, i, wi, a, torque, rule, outside)


def speed_axis(tab: np.ndarray, k: int, speed: float, rule: int) -> tuple[int, float, bool]:
    """Where ``speed`` falls on map ``k``'s speed axis (:func:`_axis`): what :func:`lookup_at`
    takes, so that the look-ups of many torques at one speed search the axis once."""
    h = 2 + _MAP * k
    return _axis(tab, int(_at(tab, h)), int(_at(tab, h + 1)), speed, rule)


def lookup_at(tab: np.ndarray, k: int, i: int, wi: float, a: bool, torque: float, rule: int,
              outside: float) -> tuple[float, bool]:
    """:func:`lookup` of map ``k`` at the speed-axis place ``(i, wi, a)`` of :func:`speed_axis`."""
    h = 2 + _MAP * k
    to, nt = int(_at(tab, h + 2)), int(_at(tab, h + 3))
    zo = to + nt
    j, wj, b = _axis(tab, to, nt, torque, rule)
    if rule == 2:
        r0, r1 = zo + i * nt + j, zo + (i + 1) * nt + j
        val = ((1 - wi) * ((1 - wj) * _at(tab, r0) + wj * _at(tab, r0 + 1))
               + wi * ((1 - wj) * _at(tab, r1) + wj * _at(tab, r1 + 1)))
        return val, a and b
    if a and b:
        return _at(tab, zo + i * nt + j), True
    return outside, False


# --- the pair ----------------------------------------------------------------------------

def electric(P: float, eta: float) -> float:
    """A machine's electric power, as ``powertrain._electric`` (thesis 2.6, formulation §5):
    ``P / eta`` motoring, ``P eta`` otherwise (a NaN ``P`` gives NaN)."""
    return _div(P, eta) if P > 0 else P * eta


def booked_engine_speed(par, flags, case, w0: float, w_target: float) -> float:
    """The engine speed a step is booked at: its start speed, or with mid-step engine speed the
    mean of its two ends for a start, a stop and a steered step (formulation §7, "Booking a step")."""
    if flags[_F_MID_W] == 0:
        return w0
    on = case == ON2ON
    w_end = par[_WREV] if case == OFF2ON else ((w_target if flags[_F_STEER] != 0 else w0) if on else 0.0)
    return 0.5 * (w0 + w_end)


def fuel_rate(par, flags, tab, case, w: float, T_e: float) -> float:
    """Fuel rate (g/s, formulation §6) at the booked engine speed ``w``: the fuel map and at
    least idle when running, the start and stop rates of a 1 s transition. It does not depend on
    the vehicle's speed, so the compiled tables compute it once per pair for all steps."""
    if case == ON2ON:
        rate, _ = lookup(tab, FUEL, w, T_e, flags[_F_LOOKUP], par[_FUEL_OUT])
        return _max(rate, par[_FUEL_IDLE])
    if case == OFF2ON:
        return par[_FUEL_START]
    if case == ON2OFF:
        return par[_FUEL_STOP]
    return 0.0


def pair_step(par, flags, tab, case, w0, T_e, w_target, v0, a, cos_g, sin_g):
    """The stage fields of one pair (formulation §4-§7, "the SOC-free split"): ``(P_batt, fuel_g,
    miss_J, omega_ce_next, speed_margin, feasible, hard_feasible, start)``, as
    :func:`powertrain.ddp_mechanical_step` gives them for one element (NaN-free).

    ``case`` OFF2OFF..ON2ON from engine speed ``w0`` at torque ``T_e``; ``w_target`` is the next
    engine speed of a steered ON2ON (ignored otherwise); ``v0, a`` the step's start speed and
    acceleration; ``cos_g, sin_g`` the cosine and sine of the road's angle (1 and 0 when flat,
    which is the flat road's arithmetic exactly; computed by the caller with NumPy).
    """
    w = booked_engine_speed(par, flags, case, w0, w_target)
    fuel = fuel_rate(par, flags, tab, case, w, T_e if case == ON2ON else 0.0)
    return pair_step_fuel(par, flags, tab, case, w0, T_e, w_target, v0, a, cos_g, sin_g, w, fuel)


def pair_step_fuel(par, flags, tab, case, w0, T_e, w_target, v0, a, cos_g, sin_g, w, fuel):
    """:func:`pair_step` given the pair's booked engine speed ``w`` (:func:`booked_engine_speed`)
    and fuel rate ``fuel`` (:func:`fuel_rate`), which do not change from step to step."""
    return pair_step_road(par, flags, tab, case, w0, T_e, w_target, v0, a,
                          road_step(par, flags, tab, v0, a, cos_g, sin_g), w, fuel, math.nan, math.nan, math.nan,
                          -1, 0.0, False)


#: the fields of :func:`road_step`, in order
(_RD_V, _RD_PDEM, _RD_WR2, _RD_WR2DOT, _RD_ROADP, _RD_TSTAR0, _RD_IP2R2, _RD_TOP, _RD_WR2NEXT, _RD_WR2_0,
 _RD_AXI, _RD_AXW, _RD_AXIN, N_ROAD) = range(14)


def road_step(par, flags, tab, v0, a, cos_g, sin_g):
    """What every pair of a step shares (formulation §3-§4): the booked speed, the demanded power,
    M/G2's speed and its rate, the road's terms of the shaft balances, M/G2's top torque, its speed
    at the step's end and start, and where its speed falls on its efficiency map, as a tuple
    indexed by ``_RD_...`` (the axis index and the inside flag as floats). Each is the
    subexpression :func:`pair_step_road` would evaluate, so the results are bit for bit alike."""
    dt, K = par[_DT], par[_K]
    mid_v = flags[_F_MID_V] != 0
    v = v0 + 0.5 * a * dt if mid_v else v0
    # road load (formulation §3)
    f_roll = par[_CROLL] * cos_g + par[_MG] * sin_g if v != 0 else 0.0
    f_road = f_roll + par[_CCW] * v + par[_CAERO] * v * v
    T_road = par[_RTIRE] * f_road
    P_dem = (f_road + par[_M] * a) * v
    omega_r2 = K * v / par[_RTIRE]
    omega_r2_dot = K * a / par[_RTIRE]
    top = par[_M2_PMAX] / omega_r2 if omega_r2 * par[_M2_TMAX] > par[_M2_PMAX] else par[_M2_TMAX]
    i2, w2, in2 = speed_axis(tab, MG2, omega_r2, flags[_F_LOOKUP])
    return (v, P_dem, omega_r2, omega_r2_dot, T_road * omega_r2 / K, par[_IP2] * omega_r2_dot + T_road / K,
            par[_IP2] * omega_r2 * omega_r2_dot, top, omega_r2 + omega_r2_dot * (0.5 * dt if mid_v else dt),
            K * v0 / par[_RTIRE], float(i2), w2, 1.0 if in2 else 0.0)


def blank_pair(case, w0):
    """A blanking model's result for a pair that is not hard-feasible: no battery power, fuel or
    trace miss, the engine speed left where it was, infeasible, and the start flag of its case."""
    return 0.0, 0.0, 0.0, w0, 0.0, False, False, case == OFF2ON


def pair_step_road(par, flags, tab, case, w0, T_e, w_target, v0, a, rd, w, fuel, pw, pw0, pwt, i1, wi1, in1):
    """:func:`pair_step_fuel` given the step's shared terms ``rd`` (:func:`road_step`, a tuple or
    an array of its fields), and the engine's maximum-torque polynomial (:func:`polyval`) at the
    pair's booked speed ``pw``, its start speed ``pw0`` and a steered step's target ``pwt``, which
    do not change from step to step (NaN: computed here); ``(i1, wi1, in1)``, where M/G1's speed
    falls on its map's speed axis (:func:`speed_axis`; ``i1 < 0``: searched here), which all pairs
    of a step with the same booked engine speed share."""
    dt, R, S, RpS, K = par[_DT], par[_R], par[_S], par[_RPS], par[_K]
    I_e, I_mg1, Ip2 = par[_IE], par[_IMG1], par[_IP2]
    rule = flags[_F_LOOKUP]
    mid_v, mid_w = flags[_F_MID_V] != 0, flags[_F_MID_W] != 0
    on = case == ON2ON
    steered = flags[_F_STEER] != 0 and on
    v, P_dem, omega_r2, omega_r2_dot = rd[_RD_V], rd[_RD_PDEM], rd[_RD_WR2], rd[_RD_WR2DOT]
    road_p = rd[_RD_ROADP]                      # T_road * omega_r2 / K
    i2, w2, in2 = int(rd[_RD_AXI]), rd[_RD_AXW], rd[_RD_AXIN] != 0.0
    # the engine speed a start, a stop and a steered step are set to (formulation §4)
    if case == OFF2ON:
        wdot_forced = par[_WREV] / dt
    elif case == ON2OFF:
        wdot_forced = -w0 / dt
    elif steered:
        wdot_forced = (w_target - w0) / dt
    else:
        wdot_forced = 0.0
    # shaft dynamics (formulation §4; A.5-A.8)
    T_e = T_e if on else 0.0
    omega_s1 = (RpS * w - R * omega_r2) / S
    if case == OFF2OFF:
        omega_s1_dot = par[_NRS] * omega_r2_dot
        den = S * omega_s1 - R * omega_r2
        num = (I_mg1 * omega_s1_dot * omega_s1 + Ip2 * omega_r2_dot * omega_r2 + road_p - P_dem)
        F = 0.0 if omega_r2 == 0 else _div(num, den)
        omega_ce_dot = 0.0
        T_mg1 = I_mg1 * omega_s1_dot - F * S
    elif on and not steered:
        k1, rsi1, Ipf = par[_K1], par[_RSI1], par[_IPF]
        den = Ipf * omega_s1 + R * omega_r2
        num = (T_e * w + k1 * T_e * omega_s1 - rsi1 * omega_s1 * omega_r2_dot + rd[_RD_IP2R2]
               + road_p - P_dem)
        F = _div(num, den)
        T_mg1 = k1 * T_e - rsi1 * omega_r2_dot - Ipf * F
        omega_ce_dot = (T_e - F * RpS) / I_e
        omega_s1_dot = (T_mg1 + F * S) / I_mg1
    else:
        F = (T_e - I_e * wdot_forced) / RpS
        omega_s1_dot = (RpS * wdot_forced - R * omega_r2_dot) / S
        omega_ce_dot = wdot_forced
        T_mg1 = I_mg1 * omega_s1_dot - F * S
    T_star = rd[_RD_TSTAR0] + (F * R if case == OFF2OFF else -F * R)
    # M/G2 saturation (formulation §4, §6 "Trace miss")
    T_mg2 = par[_M2_TMIN] if T_star < par[_M2_TMIN] else T_star
    if T_mg2 * omega_r2 < par[_M2_PMIN] and omega_r2 != 0:
        T_mg2 = par[_M2_PMIN] / omega_r2
    if case == ON2OFF and flags[_F_SAT_STOP] == 0:
        T_mg2 = T_star
    trace = flags[_F_TRACE] != 0
    top = rd[_RD_TOP]
    if trace and T_mg2 > top:
        T_mg2 = top
    diff = T_mg2 - T_star
    T_miss = K * (-diff if diff < 0 else 0.0)
    # the step's end (formulation §7)
    if case == OFF2ON:
        w_next = par[_WREV]
    elif on:
        w_next = w_target if steered else w0 + omega_ce_dot * dt
    else:
        w_next = 0.0
    omega_r2_next = rd[_RD_WR2NEXT]
    if mid_v or mid_w:
        omega_s1_next = (RpS * w_next - R * omega_r2_next) / S
    else:
        omega_s1_next = omega_s1 + omega_s1_dot * dt
    # the constraints at the instant that M/G1 and the engine alone decide (formulation §6), before
    # the look-ups: a pair they rule out is blank where blanking is on
    P1 = T_mg1 * omega_s1
    v_mg1_torque = T_mg1 < par[_M1_TMIN] or T_mg1 > par[_M1_TMAX]
    v_mg1_power = P1 < par[_M1_PMIN] or P1 > par[_M1_PMAX]
    v_mg1_speed = omega_s1 < par[_M1_SMIN] or omega_s1 > par[_M1_SMAX]
    if pw != pw:
        pw = polyval(tab, w)
    v_engine_torque = on and (T_e < 0 or T_e > par[_E_TMAX] or T_e > pw)
    v_engine_speed = (on or case == ON2OFF) and (w < par[_E_WMIN] or w > par[_E_WMAX])
    if mid_w:       # the limits at both ends of a step booked at mid-step (formulation §7)
        if pw0 != pw0:
            pw0 = polyval(tab, w0)
        if not (steered and pwt == pwt):
            pwt = polyval(tab, w_next)           # a steered step's end is its target
        v_engine_torque = v_engine_torque or (on and (T_e > pw0 or T_e > pwt))
        omega_s1_0 = (RpS * w0 - R * rd[_RD_WR2_0]) / S
        v_engine_speed = (on or case == ON2OFF) and (w0 < par[_E_WMIN] or w0 > par[_E_WMAX])
        v_mg1_speed = v_mg1_speed or omega_s1_0 < par[_M1_SMIN] or omega_s1_0 > par[_M1_SMAX]
        for w1 in (omega_s1_0, omega_s1_next):
            P1w = T_mg1 * w1
            v_mg1_power = v_mg1_power or P1w < par[_M1_PMIN] or P1w > par[_M1_PMAX]
    blank = flags[_F_BLANK] != 0
    if blank and (v_mg1_torque or v_mg1_power or v_mg1_speed or v_engine_torque or v_engine_speed):
        return blank_pair(case, w0)
    # electric powers (thesis 2.2, 2.6; formulation §5)
    if i1 < 0:
        i1, wi1, in1 = speed_axis(tab, MG1, omega_s1, rule)
    eta1, _ = lookup_at(tab, MG1, i1, wi1, in1, T_mg1, rule, par[_EFF_OUT])
    P2 = T_mg2 * omega_r2
    eta2, _ = lookup_at(tab, MG2, i2, w2, in2, T_mg2, rule, par[_EFF_OUT])
    PE1 = electric(P1, eta1)
    P_batt = PE1 + electric(P2, eta2)
    if trace:
        if P_batt > par[_B_PMAX] and T_mg2 > 0 and case != OFF2ON:
            # the pack's discharge limit caps M/G2's drive (formulation §6): bisection on its torque
            lo, hi = 0.0, T_mg2
            for _ in range(BISECTIONS):
                mid = 0.5 * (lo + hi)
                eta_mid, _ = lookup_at(tab, MG2, i2, w2, in2, mid, rule, par[_EFF_OUT])
                if PE1 + electric(mid * omega_r2, eta_mid) > par[_B_PMAX]:
                    hi = mid
                else:
                    lo = mid
            T_mg2 = lo
            P2 = T_mg2 * omega_r2
            eta2, _ = lookup_at(tab, MG2, i2, w2, in2, T_mg2, rule, par[_EFF_OUT])
            P_batt = PE1 + electric(P2, eta2)
        short = T_star - T_mg2
        T_miss = K * (short if short > 0 else 0.0)
    P_miss = T_miss * omega_r2 / K
    v_mg2 = (T_mg2 < par[_M2_TMIN] or T_mg2 > par[_M2_TMAX]
             or P2 < par[_M2_PMIN_TOL] or P2 > par[_M2_PMAX_TOL])
    fin = math.isfinite
    v_nonfinite = not (fin(F) and fin(T_mg1) and fin(T_mg2) and fin(omega_ce_dot) and fin(omega_s1_dot)
                       and fin(P_batt) and fin(fuel))
    if flags[_F_KE] != 0 and v == 0 and (case == OFF2OFF or case == OFF2ON):
        # the standstill rule (formulation §6, artefact 2): twice the kinetic energy at step end
        ke_e = par[_KE_REV] if case == OFF2ON else par[_HALF_IE] * (w_next * w_next)
        ke = (ke_e + par[_HALF_IMG1] * (omega_s1_next * omega_s1_next)
              + par[_HALF_IP2] * (omega_r2_next * omega_r2_next))
        P_batt = 2.0 / dt * ke
    v_batt = case != OFF2ON and (P_batt < par[_B_PMIN] or P_batt > par[_B_PMAX])
    hard = not (v_mg1_torque or v_mg1_power or v_mg1_speed or v_mg2 or v_batt or v_engine_torque
                or v_engine_speed)
    margin = _max(par[_M1_SMIN] - omega_s1_next, omega_s1_next - par[_M1_SMAX]) / par[_M1_SRANGE]
    if on:
        margin = _max(margin, _max(par[_E_WMIN] - w_next, w_next - par[_E_WMAX]) / par[_E_WRANGE])
    v_mg1_speed = v_mg1_speed or omega_s1_next < par[_M1_SMIN] or omega_s1_next > par[_M1_SMAX]
    v_engine_speed = v_engine_speed or (on and (w_next < par[_E_WMIN] or w_next > par[_E_WMAX]))
    bad = not (math.isfinite(w_next) and math.isfinite(P_batt))
    v_nonfinite = v_nonfinite or bad
    feasible = not (v_mg1_torque or v_mg1_power or v_mg1_speed or v_mg2 or v_batt or v_engine_torque
                    or v_engine_speed or v_nonfinite)
    hard = hard and not v_nonfinite and math.isfinite(margin)
    if blank and not hard:
        return blank_pair(case, w0)
    return ((0.0 if bad else P_batt), (fuel if math.isfinite(fuel) else 0.0) * dt,
            (P_miss if math.isfinite(P_miss) else 0.0) * dt, (w0 if bad else w_next),
            (margin if math.isfinite(margin) else 0.0), feasible, hard, case == OFF2ON)
