"""The powertrain at one instant in Python floats: the FMU's hot path (formulation §3-§6, §9).

:func:`instant` is :func:`phev_cosim.model.powertrain.evaluate` for one state with the FMU's
linear look-ups, written straight through on floats: the same equations, each in the same order
of operations, so that the two agree to the last bit (``tests/test_twins.py`` checks every key
on random states, every case and every switch the FMU has). The array model stays the source of
the equations; this twin exists because the generic scalar-or-array helpers of that model cost
most of an evaluation, which the FMU makes about 29,000 times per UDDS (Heun at 0.1 s).

The constants are read once per vehicle and switch set into an :class:`InstantModel` by
:func:`instant_model`, each the expression the array model evaluates, so both round alike.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from .maps import _linear_scalar, interp1_scalar
from .params import Map1D, Map2D, Params
from .powertrain import BISECTIONS, OFF2OFF, OFF2ON, ON2OFF, ON2ON, P_TOL, ModelOptions

_INF, _NAN = math.inf, math.nan


@dataclass(frozen=True, eq=False)
class InstantModel:
    """What :func:`instant` reads: the vehicle's constants as floats, its maps, and the switches."""

    R: float
    S: float
    RpS: float
    K: float
    R_tire: float
    m: float
    c_roll: float         # mu_roll m g
    mg: float             # m g
    c_cw: float           # Cw / R_tire
    c_aero: float         # rho A Cd / 2
    I_e: float
    I_mg1: float
    Ip2: float
    Ipf: float
    k1: float             # (R + S) / S I_mg1 / I_e
    rsi1: float           # R / S I_mg1
    nrs: float            # -(R / S)
    m1: tuple[float, ...]  # T_min, T_max, P_min, P_max, speed_min, speed_max
    m2: tuple[float, ...]  # T_min, T_max, P_min - tol, P_max + tol, P_min, P_max
    b_pmin: float
    b_pmax: float
    soc_min: float
    soc_max: float
    q_pack: float
    e_wmin: float
    e_wmax: float
    e_tmax: float
    fuel_start: float
    fuel_stop: float
    fuel_idle: float
    poly: tuple[float, ...]
    mg1_map: Map2D
    mg2_map: Map2D
    fuel_map: Map2D
    voc_map: Map1D
    r_dis_map: Map1D
    r_ch_map: Map1D
    fold_rate_limit: float
    sat_stop: bool
    steer: bool
    trace_miss: bool


def instant_model(p: Params, opts: ModelOptions) -> InstantModel:
    """The inputs of :func:`instant` for vehicle ``p`` and switches ``opts``, which must use the
    FMU's linear look-ups (the only rule :func:`instant` implements)."""
    if opts.lookup != "linear":
        raise ValueError(f"instant_model: the one-instant model uses linear look-ups (the FMU's), got "
                         f"lookup={opts.lookup!r}; use powertrain.evaluate for the others")
    veh, t, e, m1, m2, b = p.vehicle, p.transmission, p.engine, p.mg1, p.mg2, p.battery
    R, S = t.R, t.S
    return InstantModel(
        R=R, S=S, RpS=R + S, K=t.K, R_tire=veh.R_tire, m=veh.m,
        c_roll=veh.mu_roll * veh.m * veh.g, mg=veh.m * veh.g, c_cw=veh.Cw / veh.R_tire,
        c_aero=0.5 * veh.rho_air * veh.A_fr * veh.C_d,
        I_e=t.I_e, I_mg1=t.I_mg1, Ip2=p.I_prime_mg2, Ipf=p.I_prime_f,
        k1=(R + S) / S * t.I_mg1 / t.I_e, rsi1=R / S * t.I_mg1, nrs=-(R / S),
        m1=(m1.T_min, m1.T_max, m1.P_min, m1.P_max, m1.speed_min, m1.speed_max),
        m2=(m2.T_min, m2.T_max, m2.P_min - P_TOL, m2.P_max + P_TOL, m2.P_min, m2.P_max),
        b_pmin=b.P_min, b_pmax=b.P_max, soc_min=b.SOC_min, soc_max=b.SOC_max, q_pack=b.Q_pack,
        e_wmin=e.omega_min, e_wmax=e.omega_max, e_tmax=e.T_max,
        fuel_start=e.fuel_start, fuel_stop=e.fuel_stop, fuel_idle=e.fuel_idle,
        poly=tuple(e.max_torque_polynomial),
        mg1_map=m1.efficiency_map, mg2_map=m2.efficiency_map, fuel_map=e.fuel_rate_map,
        voc_map=b.voc_map, r_dis_map=b.r_dis_map, r_ch_map=b.r_ch_map,
        fold_rate_limit=opts.fold_rate_limit, sat_stop=opts.mg2_saturation_in_stop,
        steer=opts.steer, trace_miss=opts.trace_miss)


def _div(a: float, b: float) -> float:
    """``a / b`` with IEEE results (inf, NaN) instead of ZeroDivisionError, as the array model's."""
    if b != 0:
        return a / b
    if a != a or a == 0:
        return _NAN
    return math.copysign(_INF, a) * math.copysign(1.0, b)


def _electric(P: float, eta: float) -> float:
    """A machine's electric power (thesis 2.6): ``P / eta`` motoring, ``P eta`` otherwise."""
    return _div(P, eta) if P > 0 else P * eta


def instant(im: InstantModel, case: int, omega_ce: float, T_e: float, v: float, v_dot: float, soc: float,
            omega_ce_dot_forced: float = 0.0, transition_scale: float = 1.0,
            grade: float = 0.0) -> dict[str, float | bool]:
    """Every signal and rate at one instant: :func:`powertrain.evaluate` (with the pack) for one
    state, its keys and values alike. ``case`` OFF2OFF..ON2ON; floats elsewhere."""
    R, S, RpS, K, I_mg1 = im.R, im.S, im.RpS, im.K, im.I_mg1
    # road load (formulation §3)
    if grade == 0:
        f_roll = im.c_roll if v != 0 else 0.0
    else:
        f_roll = im.c_roll * math.cos(grade) + im.mg * math.sin(grade) if v != 0 else 0.0
    f_road = f_roll + im.c_cw * v + im.c_aero * v * v
    T_road = im.R_tire * f_road
    P_dem = (f_road + im.m * v_dot) * v
    omega_r2 = K * v / im.R_tire
    omega_r2_dot = K * v_dot / im.R_tire
    # shaft dynamics (formulation §4; A.5-A.8)
    on = case == ON2ON
    T_e = T_e if on else 0.0
    omega_s1 = (RpS * omega_ce - R * omega_r2) / S
    fold_den = _INF
    if case == OFF2OFF:
        omega_s1_dot = im.nrs * omega_r2_dot
        den = S * omega_s1 - R * omega_r2
        num = (I_mg1 * omega_s1_dot * omega_s1 + im.Ip2 * omega_r2_dot * omega_r2 + T_road * omega_r2 / K
               - P_dem)
        F = 0.0 if omega_r2 == 0 else _div(num, den)
        omega_ce_dot = 0.0
        T_mg1 = I_mg1 * omega_s1_dot - F * S
    elif on and not im.steer:
        k1, Ipf = im.k1, im.Ipf
        fold_den = Ipf * omega_s1 + R * omega_r2
        num = (T_e * omega_ce + k1 * T_e * omega_s1 - im.rsi1 * omega_s1 * omega_r2_dot
               + im.Ip2 * omega_r2 * omega_r2_dot + T_road * omega_r2 / K - P_dem)
        F = _div(num, fold_den)
        T_mg1 = k1 * T_e - im.rsi1 * omega_r2_dot - Ipf * F
        omega_ce_dot = (T_e - F * RpS) / im.I_e
        omega_s1_dot = (T_mg1 + F * S) / I_mg1
    else:
        # a start, a stop, or a steered running engine: its speed rate is given
        omega_ce_dot = omega_ce_dot_forced
        F = (T_e - im.I_e * omega_ce_dot) / RpS
        omega_s1_dot = (RpS * omega_ce_dot - R * omega_r2_dot) / S
        T_mg1 = I_mg1 * omega_s1_dot - F * S
    T_star = im.Ip2 * omega_r2_dot + T_road / K + (F * R if case == OFF2OFF else -F * R)
    # M/G2 saturation (formulation §4, §6 "Trace miss")
    m2_tmin, m2_tmax, m2_pmin_tol, m2_pmax_tol, m2_pmin, m2_pmax = im.m2
    T_mg2 = m2_tmin if T_star < m2_tmin else T_star
    if T_mg2 * omega_r2 < m2_pmin and omega_r2 != 0:
        T_mg2 = _div(m2_pmin, omega_r2)
    if not (case != ON2OFF or im.sat_stop):
        T_mg2 = T_star
    top = _div(m2_pmax, omega_r2) if omega_r2 * m2_tmax > m2_pmax else m2_tmax
    if im.trace_miss and T_mg2 > top:
        T_mg2 = top
    diff = T_mg2 - T_star
    T_fb = K * (diff if diff > 0 else 0.0)
    T_miss = K * (-diff if diff < 0 else 0.0)
    # electric powers (thesis 2.2, 2.6; formulation §5)
    P1 = T_mg1 * omega_s1
    eta1, in1 = _linear_scalar(im.mg1_map, omega_s1, T_mg1)
    PE1 = _electric(P1, eta1)
    P2 = T_mg2 * omega_r2
    eta2, in2 = _linear_scalar(im.mg2_map, omega_r2, T_mg2)
    PE2 = _electric(P2, eta2)
    P_batt = PE1 + PE2
    if im.trace_miss:
        if P_batt > im.b_pmax and T_mg2 > 0 and case != OFF2ON:
            # the pack's discharge limit caps M/G2's drive (formulation §6): bisection on its torque
            lo, hi = 0.0, T_mg2
            for _ in range(BISECTIONS):
                mid = 0.5 * (lo + hi)
                if PE1 + _electric(mid * omega_r2, _linear_scalar(im.mg2_map, omega_r2, mid)[0]) > im.b_pmax:
                    hi = mid
                else:
                    lo = mid
            T_mg2 = lo                           # M/G1's power is unchanged
            P2 = T_mg2 * omega_r2
            eta2, in2 = _linear_scalar(im.mg2_map, omega_r2, T_mg2)
            PE2 = _electric(P2, eta2)
            P_batt = PE1 + PE2
        short = T_star - T_mg2
        T_miss = K * (short if short > 0 else 0.0)
    # fuel (formulation §6)
    fuel_inside = True
    if on:
        fuel, fuel_inside = _linear_scalar(im.fuel_map, omega_ce, T_e)
        fuel = max(fuel, im.fuel_idle)
    elif case == OFF2ON:
        fuel = im.fuel_start * transition_scale
    elif case == ON2OFF:
        fuel = im.fuel_stop * transition_scale
    else:
        fuel = 0.0
    # the pack (formulation §5)
    voc = interp1_scalar(im.voc_map, soc)
    r = interp1_scalar(im.r_dis_map if P_batt > 0 else im.r_ch_map, soc)
    # the physical root of P = V_oc I - R I^2, as battery.pack_current (math.sqrt and NumPy's are
    # both the correctly rounded root)
    disc = voc * voc - 4.0 * r * P_batt
    current = _div(2.0 * P_batt, voc + math.sqrt(disc)) if disc >= 0 else _NAN
    # the constraints at the instant (formulation §6)
    m1_tmin, m1_tmax, m1_pmin, m1_pmax, m1_smin, m1_smax = im.m1
    poly = 0.0
    for c in im.poly:
        poly = poly * omega_ce + c
    fin = math.isfinite
    return {
        "F_road": f_road, "T_road": T_road, "P_dem": P_dem, "omega_r2": omega_r2, "omega_r2_dot": omega_r2_dot,
        "omega_ce": omega_ce, "T_e": T_e, "omega_s1": omega_s1, "F": F, "omega_ce_dot": omega_ce_dot,
        "omega_s1_dot": omega_s1_dot, "T_mg1": T_mg1, "T_mg2_star": T_star, "fold_denominator": fold_den,
        "P_mg1": P1, "P_mg2": P2, "eta_mg1": eta1, "eta_mg2": eta2, "PE_mg1": PE1, "PE_mg2": PE2,
        "P_batt": P_batt, "maps_inside": in1 and in2,
        "T_mg2": T_mg2, "T_fb": T_fb, "T_miss": T_miss, "P_miss": T_miss * omega_r2 / K,
        "P_e": T_e * omega_ce, "fuel_rate": fuel,
        "voc": voc, "r_batt": r, "current": current, "soc_dot": -current / im.q_pack,
        "viol_mg1_torque": T_mg1 < m1_tmin or T_mg1 > m1_tmax,
        "viol_mg1_power": P1 < m1_pmin or P1 > m1_pmax,
        "viol_mg1_speed": omega_s1 < m1_smin or omega_s1 > m1_smax,
        "viol_mg2_torque": T_mg2 < m2_tmin or T_mg2 > m2_tmax,
        # a saturated M/G2 sits on its power limit to within rounding: not a violation
        "viol_mg2_power": P2 < m2_pmin_tol or P2 > m2_pmax_tol,
        "viol_batt_power": case != OFF2ON and (P_batt < im.b_pmin or P_batt > im.b_pmax),
        "viol_engine_torque": on and (T_e < 0 or T_e > im.e_tmax or T_e > poly),
        "viol_engine_speed": (on or case == ON2OFF) and (omega_ce < im.e_wmin or omega_ce > im.e_wmax),
        "viol_soc": soc < im.soc_min or soc > im.soc_max,
        "viol_pack_power": not disc >= 0,
        "viol_fold": on and (fold_den <= 0 or abs(omega_ce_dot) > im.fold_rate_limit),
        "viol_nonfinite": not (fin(F) and fin(T_mg1) and fin(T_mg2) and fin(omega_ce_dot) and fin(omega_s1_dot)
                               and fin(P_batt) and fin(fuel)),
        "viol_map_range": not (in1 and in2 and fuel_inside),
    }
