"""The power-split powertrain, vectorised: the source of every signal (formulation §3-§6).

Two callers use it with different switches (:class:`ModelOptions`):

- the DDP: :func:`ddp_mechanical_step` (everything that does not depend on SOC, one step of
  ``dt`` on a whole mesh of engine speeds and inputs) and :func:`ddp_soc_step` (the pack);
- the FMU: :func:`evaluate` gives the same equations as rates at one instant, which the FMU
  integrates at a small step ``h`` (through its float-only twin :func:`phev_cosim.model.instant.instant`,
  equal to the last bit; ``tests/test_twins.py``).

The DDP's stage tables come from :mod:`phev_cosim.model.pair`, this model's scalar twin for one
pair, compiled by numba where it is present; ``tests/test_pair.py`` holds the two equal to the bit.

Every function takes NumPy arrays that broadcast together and returns arrays. A step is one of
four cases (thesis 3.4-3.6, A.5-A.8): :data:`OFF2OFF`, :data:`OFF2ON`, :data:`ON2OFF`,
:data:`ON2ON`. Violated constraints are reported one flag per constraint.
"""
from __future__ import annotations

import contextlib
import math
from dataclasses import dataclass, field, replace

import numpy as np

from .battery import battery_state
from .maps import LOOKUPS, lookup2d
from .params import Params

OFF2OFF, OFF2ON, ON2OFF, ON2ON = 0, 1, 2, 3
CASE_NAMES = ("OFF2OFF", "OFF2ON", "ON2OFF", "ON2ON")

#: Constraint flags (formulation §6), and the FMU's own: fold and map range (§9).
CONSTRAINTS = (
    "mg1_torque", "mg1_power", "mg1_speed", "mg2_torque", "mg2_power", "batt_power",
    "engine_torque", "engine_speed", "soc", "pack_power", "nonfinite", "fold", "map_range",
)
#: the key of each constraint's flag in :func:`evaluate`'s result
VIOLATION_KEYS = {c: f"viol_{c}" for c in CONSTRAINTS}
#: The flags that make a DDP transition infeasible (formulation §6; the fold is caught as non-finite).
DDP_CONSTRAINTS = tuple(c for c in CONSTRAINTS if c not in ("fold", "map_range"))


@dataclass(frozen=True)
class ModelOptions:
    """Switches that separate the thesis's DDP model from the continuous-time FMU model.

    Three sets are in use, each built in one place:

    - the DDP's: ``Variant.options()`` (:mod:`phev_cosim.dp.variants`), e.g. ``THESIS.options()``
      for the thesis's DDP (nearest look-ups and both DDP-only artefacts); a DDP problem takes
      its variant, never these options directly;
    - the FMU's: :meth:`fmu` (linear look-ups, no artefacts, M/G2 saturation in every mode), with
      ``steer`` and ``trace_miss`` from the FMU's parameters (``fmu.simulator.fmu_options``);
    - ``ModelOptions()``: the bare equations (nearest look-ups, no artefacts, nothing steered),
      for tests and studies of one equation; neither the DDP's nor the FMU's model.

    Parameters
    ----------
    lookup : {"nearest", "matlab_star", "linear"}
        Efficiency and fuel map rule (see :mod:`phev_cosim.model.maps`).
    forced_start_soc_drop : bool
        A.6 artefact: a start lowers SOC by at least one mesh step (formulation §6, artefact 1).
    standstill_ke_rule : bool
        A.5/A.6 artefact: at ``v == 0`` the pack pays twice the kinetic energy at step end
        instead of ``P_dem`` (formulation §6, artefact 2).
    mg2_saturation_in_stop : bool
        Apply the M/G2 saturation and friction brake in ON2OFF too (A.7 does not; the FMU does).
    eff_outside, fuel_outside : float
        Values a nearest-rule lookup returns outside a map (0.1 and 1e6 g/s, A.5-A.8).
    fold_rate_limit : float
        ``|omega_ce_dot|`` (rad/s^2) above which ON2ON counts as being on the fold (formulation §9).
    mid_step_speed : bool
        DDP only: evaluate a step at the mid-step speed ``v + a dt / 2`` instead of the start
        speed, so the booked kinetic energy ``m a v_mid dt`` is the exact change over the step
        (formulation §9, gap cause 3). Off in the thesis variant.
    mid_step_engine_speed : bool
        DDP only: book a step whose engine speed is set over the step (a start, a stop, a
        steered ON2ON) at the mean of its two engine speeds instead of the start-of-step one,
        and check the engine-torque, engine-speed, M/G1-speed and M/G1-power limits at both ends
        of the step (formulation §7, "Booking a step"). Off in the thesis variant.
    steer : bool
        A running engine's speed rate is commanded (M/G1 holds or moves the engine speed, as in
        a real power-split hybrid) instead of following from the power balance 3.10
        (formulation §4, "Steered engine speed"). Off: the thesis's ON2ON.
    trace_miss : bool
        M/G2 saturates at its drive limits (torque, power, and the battery's discharge limit)
        like it does at its regenerative ones; the wheel torque it cannot deliver is a trace
        miss (``T_miss``, ``P_miss``), not a violated constraint (formulation §6, "Trace miss").
        Off: a demand above the limits is a violation.
    """

    lookup: str = "nearest"
    forced_start_soc_drop: bool = False
    standstill_ke_rule: bool = False
    mg2_saturation_in_stop: bool = False
    eff_outside: float = 0.1
    fuel_outside: float = 1e6
    fold_rate_limit: float = 500.0
    mid_step_speed: bool = False
    mid_step_engine_speed: bool = False
    steer: bool = False
    trace_miss: bool = False

    def __post_init__(self) -> None:
        if self.lookup not in LOOKUPS:
            raise ValueError(f"ModelOptions.lookup: expected one of {LOOKUPS}, got {self.lookup!r}")

    @classmethod
    def fmu(cls, **kw) -> ModelOptions:
        """The FMU's model: linear look-ups, no artefacts, M/G2 saturation in every mode."""
        return replace(cls(lookup="linear", mg2_saturation_in_stop=True), **kw)


# One instant on Python floats (the twin tests, studies of one state; the FMU itself runs the
# float-only twin in model/instant.py): 0-d arrays cost ~1 us an operation. These helpers keep
# one formula for arrays and scalars alike.

def _scalar(x) -> bool:
    """One value (not an array)? Cheaper than ``np.ndim``."""
    return not isinstance(x, np.ndarray) or x.ndim == 0


def _num(x):
    """Float array, or a Python float for one instant."""
    if type(x) is float:
        return x
    return float(x) if np.ndim(x) == 0 else np.asarray(x, dtype=float)


_NO_CONTEXT = contextlib.nullcontext()


def _quiet(x):
    """``np.errstate`` for arrays; nothing for a Python float (its divisions go through _div)."""
    return _NO_CONTEXT if type(x) is float else np.errstate(divide="ignore", invalid="ignore")


def _div(a, b):
    """``a / b`` with IEEE results (inf, NaN) instead of ZeroDivisionError for Python floats."""
    if isinstance(b, float) and _scalar(a):
        if b != 0:
            return a / b
        if a != a or a == 0:
            return math.nan
        return math.copysign(math.inf, a) * math.copysign(1.0, b)
    return a / b


def _isfinite(x):
    return math.isfinite(x) if isinstance(x, float) else np.isfinite(x)


def _not(x):
    return not x if _scalar(x) else ~np.asarray(x)


def _polyval(coeffs, x):
    """Horner's rule, as ``np.polyval`` (coefficients highest power first)."""
    r = 0.0
    for c in coeffs:
        r = r * x + c
    return r


def _flat(grade) -> bool:
    """No grade anywhere: the flat road's arithmetic is then kept exactly as it was."""
    if type(grade) is float or type(grade) is int:
        return grade == 0
    return not np.any(grade)


def road_load(p: Params, v, v_dot, grade=0.0) -> dict[str, np.ndarray]:
    """Road load, power demand and ring speed (formulation §3; thesis 2.5, 3.8-3.9).

    ``grade`` is the road's angle ``theta`` (rad, > 0 uphill): rolling resistance scales with
    ``cos(theta)`` and the load gains ``m g sin(theta)``, both only while ``v != 0`` (a stopped
    car is held by its brakes, as for rolling resistance). On a flat road (every ``theta == 0``)
    the grade terms are not computed at all, so the numbers are exactly the flat model's.
    """
    veh, K = p.vehicle, p.transmission.K
    v, v_dot = _num(v), _num(v_dot)
    if _flat(grade):
        f_roll = _where(v != 0, veh.mu_roll * veh.m * veh.g, 0.0)  # v != 0 in every case (formulation §3)
    else:
        th = _num(grade)
        cos, sin = (math.cos, math.sin) if type(th) is float else (np.cos, np.sin)
        f_roll = _where(v != 0, veh.mu_roll * veh.m * veh.g * cos(th) + veh.m * veh.g * sin(th), 0.0)
    f_road = f_roll + veh.Cw / veh.R_tire * v + 0.5 * veh.rho_air * veh.A_fr * veh.C_d * v * v
    f_drive = f_road + veh.m * v_dot
    return {
        "F_road": f_road,
        "T_road": veh.R_tire * f_road,
        "P_dem": f_drive * v,
        "omega_r2": K * v / veh.R_tire,
        "omega_r2_dot": K * v_dot / veh.R_tire,
    }


def sun_speed(p: Params, omega_ce, omega_r2):
    """M/G1's (sun) speed from the engine's (carrier) and the ring's: the gear kinematics (2.7)."""
    t = p.transmission
    return ((t.R + t.S) * omega_ce - t.R * omega_r2) / t.S


def _sel(case, a, b, c, d):
    """Pick ``a``..``d`` by case (OFF2OFF, OFF2ON, ON2OFF, ON2ON)."""
    if _scalar(case):          # one instant: no array machinery
        return (a, b, c, d)[int(case)]
    return np.select([case == OFF2OFF, case == OFF2ON, case == ON2OFF], [a, b, c], d)


def _where(cond, a, b):
    """``np.where`` that stays a cheap scalar for scalar conditions."""
    if _scalar(cond):
        return a if cond else b
    return np.where(cond, a, b)


def _off2off(p: Params, omega_s1, omega_r2, omega_r2_dot, T_road, P_dem):
    """OFF2OFF (A.5), engine locked at rest: gear force and M/G1 acceleration."""
    t = p.transmission
    R, S = t.R, t.S
    ws1d = -(R / S) * omega_r2_dot
    den = S * omega_s1 - R * omega_r2
    num = t.I_mg1 * ws1d * omega_s1 + p.I_prime_mg2 * omega_r2_dot * omega_r2 + T_road * omega_r2 / t.K - P_dem
    return _where(omega_r2 == 0, 0.0, _div(num, den)), ws1d


def _transition(p: Params, omega_ce_dot, omega_r2_dot, T_e=0.0):
    """Engine speed rate given: force and M/G1 rate (formulation §4).

    OFF2ON / ON2OFF (A.6, A.7) with ``T_e = 0`` (Eq. 3.31); a steered ON2ON with the engine's
    torque: the carrier balance ``I_e w_ce' = T_e - F (R+S)`` solved for the gear force.
    """
    t = p.transmission
    R, S = t.R, t.S
    wced = _num(omega_ce_dot)
    return (T_e - t.I_e * wced) / (R + S), ((R + S) * wced - R * omega_r2_dot) / S, wced


def _on2on(p: Params, T_e, omega_ce, omega_s1, omega_r2, omega_r2_dot, T_road, P_dem):
    """ON2ON (A.8): force, M/G1 torque, both accelerations and the fold denominator."""
    t = p.transmission
    R, S, I_e, I_mg1 = t.R, t.S, t.I_e, t.I_mg1
    Ipf = p.I_prime_f
    k1 = (R + S) / S * I_mg1 / I_e
    den = Ipf * omega_s1 + R * omega_r2
    num = (T_e * omega_ce + k1 * T_e * omega_s1 - R / S * I_mg1 * omega_s1 * omega_r2_dot
           + p.I_prime_mg2 * omega_r2 * omega_r2_dot + T_road * omega_r2 / t.K - P_dem)
    F = _div(num, den)
    T_mg1 = k1 * T_e - R / S * I_mg1 * omega_r2_dot - Ipf * F
    return F, T_mg1, (T_e - F * (R + S)) / I_e, (T_mg1 + F * S) / I_mg1, den


def shaft_dynamics(p: Params, case, omega_ce, T_e, omega_r2, omega_r2_dot, T_road, P_dem,
                   omega_ce_dot_forced, steer: bool = False) -> dict[str, np.ndarray]:
    """Gear force, shaft accelerations and M/G torques for the four cases (formulation §4).

    ``omega_ce_dot_forced`` is the engine acceleration of a start or stop (OFF2ON, ON2OFF), and
    with ``steer`` also of a running engine (ON2ON: M/G1 takes whatever torque makes the engine
    follow it); without ``steer`` ON2ON computes its own from 3.10, and OFF2OFF has none. ``T_mg2_star`` is before saturation. With one
    case (a scalar) only that case's equations are evaluated; with an array of cases every case
    is evaluated and each element takes its own (the same arithmetic either way).
    """
    t = p.transmission
    R, S, I_mg1 = t.R, t.S, t.I_mg1
    case = int(case) if _scalar(case) else np.asarray(case)
    omega_ce = _num(omega_ce)  # OFF2OFF callers pass 0; a start may be under way
    T_e = _where(case == ON2ON, T_e, 0.0)
    omega_s1 = sun_speed(p, omega_ce, omega_r2)
    fold_den = np.inf
    with _quiet(omega_s1):
        if isinstance(case, int):
            if case == OFF2OFF:
                F, omega_s1_dot = _off2off(p, omega_s1, omega_r2, omega_r2_dot, T_road, P_dem)
                omega_ce_dot = 0.0
            elif case == ON2ON and not steer:
                F, T_mg1_on, omega_ce_dot, omega_s1_dot, fold_den = _on2on(
                    p, T_e, omega_ce, omega_s1, omega_r2, omega_r2_dot, T_road, P_dem)
            elif case == ON2ON:
                F, omega_s1_dot, omega_ce_dot = _transition(p, omega_ce_dot_forced, omega_r2_dot, T_e)
                T_mg1_on = I_mg1 * omega_s1_dot - F * S
            else:
                F, omega_s1_dot, omega_ce_dot = _transition(p, omega_ce_dot_forced, omega_r2_dot)
            T_mg1 = T_mg1_on if case == ON2ON else I_mg1 * omega_s1_dot - F * S
        else:
            F_off, ws1d_off = _off2off(p, omega_s1, omega_r2, omega_r2_dot, T_road, P_dem)
            F_tr, ws1d_tr, wced_tr = _transition(p, omega_ce_dot_forced, omega_r2_dot)
            if steer:
                F_on, ws1d_on, wced_on = _transition(p, omega_ce_dot_forced, omega_r2_dot, T_e)
                T_mg1_on, den_on = I_mg1 * ws1d_on - F_on * S, np.inf
            else:
                F_on, T_mg1_on, wced_on, ws1d_on, den_on = _on2on(p, T_e, omega_ce, omega_s1, omega_r2,
                                                                  omega_r2_dot, T_road, P_dem)
            F = _sel(case, F_off, F_tr, F_tr, F_on)
            omega_ce_dot = _sel(case, 0.0, wced_tr, wced_tr, wced_on)
            omega_s1_dot = _sel(case, ws1d_off, ws1d_tr, ws1d_tr, ws1d_on)
            T_mg1 = _where(case == ON2ON, T_mg1_on, I_mg1 * omega_s1_dot - F * S)
            fold_den = _where(case == ON2ON, den_on, np.inf)
    # OFF2OFF adds F*R, the others subtract it (A.5-A.8; signs follow from the force's direction).
    T_mg2_star = p.I_prime_mg2 * omega_r2_dot + T_road / t.K + _where(case == OFF2OFF, F * R, -F * R)
    return {
        "omega_ce": omega_ce, "T_e": T_e, "omega_s1": omega_s1, "F": F,
        "omega_ce_dot": omega_ce_dot, "omega_s1_dot": omega_s1_dot,
        "T_mg1": T_mg1, "T_mg2_star": T_mg2_star, "fold_denominator": fold_den,
    }


def mg2_drive_limit(p: Params, omega_r2):
    """The most torque M/G2 can drive with at ``omega_r2``: its torque limit, or its power limit."""
    m = p.mg2
    with _quiet(omega_r2):
        return _where(omega_r2 * m.T_max > m.P_max, _div(m.P_max, omega_r2), m.T_max)


def mg2_saturate(p: Params, T_mg2_star, omega_r2, apply, drive_limit=False) -> tuple[np.ndarray, ...]:
    """M/G2 saturation (formulation §4): returns ``(T_mg2, T_fb, T_miss)``.

    Regenerative: below its torque or power limit M/G2 holds the limit and the friction brake
    ``T_fb = K (T_mg2 - T_mg2*) >= 0`` (at the wheels) takes the rest (``apply``). Driving (with
    ``drive_limit``, formulation §6 "Trace miss"): above its limits M/G2 delivers the limit and
    ``T_miss = K (T_mg2* - T_mg2) >= 0`` is the wheel torque the powertrain cannot deliver.
    """
    m = p.mg2
    T = _where(T_mg2_star < m.T_min, m.T_min, T_mg2_star)
    with _quiet(T):
        T = _where((T * omega_r2 < m.P_min) & (omega_r2 != 0), _div(m.P_min, omega_r2), T)
    T = _where(apply, T, T_mg2_star)
    top = mg2_drive_limit(p, omega_r2)
    T = _where(drive_limit & (T > top), top, T)
    K = p.transmission.K
    diff = T - T_mg2_star
    return T, K * _where(diff > 0, diff, 0.0), K * _where(diff < 0, -diff, 0.0)


def _electric(P, eta):
    """A machine's electric power from its mechanical power (thesis 2.6): motoring (``P > 0``)
    draws ``P / eta``, generating returns ``P eta``. Written as one division or one product, not
    as the thesis's ``P eta^-sign(P)``: NumPy computes a power with an array exponent by the
    CPU's vector library (on AVX-512 it differs from ``1 / eta`` in about 3% of values, in the
    last bit), which made results depend on the CPU and the scalar and array paths differ."""
    return _where(P > 0, _div(P, eta), P * eta)


def electric_power(p: Params, T_mg1, omega_s1, T_mg2, omega_r2, opts: ModelOptions) -> dict[str, np.ndarray]:
    """M/G mechanical and electric powers and the pack power (thesis 2.2, 2.6; formulation §5)."""
    P1 = T_mg1 * omega_s1
    P2 = T_mg2 * omega_r2
    eta1, in1 = lookup2d(p.mg1.efficiency_map, omega_s1, T_mg1, opts.lookup, opts.eff_outside)
    eta2, in2 = lookup2d(p.mg2.efficiency_map, omega_r2, T_mg2, opts.lookup, opts.eff_outside)
    with _quiet(P1):
        PE1 = _electric(P1, eta1)
        PE2 = _electric(P2, eta2)
    return {"P_mg1": P1, "P_mg2": P2, "eta_mg1": eta1, "eta_mg2": eta2, "PE_mg1": PE1, "PE_mg2": PE2,
            "P_batt": PE1 + PE2, "maps_inside": in1 & in2}


BISECTIONS = 24   # 305 N*m / 2**24: 2e-5 N*m


def _pack_limited_drive(p: Params, case, T_mg1, omega_s1, T_mg2, omega_r2, el: dict, opts: ModelOptions):
    """With trace miss, M/G2 also drives no harder than the pack's discharge limit allows
    (formulation §6, "Trace miss"): where ``P_batt`` exceeds it with M/G2 driving (a start
    excepted, which the limit does not constrain), M/G2's torque is lowered, by bisection on the
    electric power through the efficiency map, to the largest that keeps ``P_batt`` within it.
    Returns ``(T_mg2, electric powers)``; elsewhere both are as given."""
    lim = p.battery.P_max
    over = (el["P_batt"] > lim) & (T_mg2 > 0) & (case != OFF2ON)
    if _scalar(over):
        if not over:
            return T_mg2, el
        lo, hi = 0.0, T_mg2
        for _ in range(BISECTIONS):
            mid = 0.5 * (lo + hi)
            if electric_power(p, T_mg1, omega_s1, mid, omega_r2, opts)["P_batt"] > lim:
                hi = mid
            else:
                lo = mid
        return lo, electric_power(p, T_mg1, omega_s1, lo, omega_r2, opts)
    if not over.any():
        return T_mg2, el
    shape = np.broadcast(over, T_mg1, omega_s1, T_mg2, omega_r2).shape
    idx = np.nonzero(np.broadcast_to(over, shape))
    t1, w1, w2 = (np.broadcast_to(x, shape)[idx] for x in (T_mg1, omega_s1, omega_r2))
    lo, hi = np.zeros(len(t1)), np.broadcast_to(T_mg2, shape)[idx].copy()
    for _ in range(BISECTIONS):
        mid = 0.5 * (lo + hi)
        high = electric_power(p, t1, w1, mid, w2, opts)["P_batt"] > lim
        hi = np.where(high, mid, hi)
        lo = np.where(high, lo, mid)
    T_new = np.array(np.broadcast_to(T_mg2, shape), dtype=float)
    T_new[idx] = lo
    return T_new, electric_power(p, T_mg1, omega_s1, T_new, omega_r2, opts)


def engine_fuel_rate(p: Params, case, omega_ce, T_e, opts: ModelOptions,
                     transition_scale=1.0) -> tuple[np.ndarray, np.ndarray]:
    """Fuel rate (g/s) by case (formulation §6) and an inside-the-map mask.

    ON2ON: the fuel map, at least the idle rate; a start burns ``fuel_start`` and a stop
    ``fuel_stop`` per second of a 1 s transition, scaled by ``transition_scale`` (= 1 s over the
    transition's duration in the FMU, so the mass is the same whatever the duration).
    """
    e = p.engine
    if _scalar(case) and int(case) != ON2ON:    # no map look-up for a case that does not use it
        return _sel(case, 0.0, e.fuel_start * transition_scale, e.fuel_stop * transition_scale, 0.0), True
    rate, inside = lookup2d(e.fuel_rate_map, omega_ce, T_e, opts.lookup, opts.fuel_outside)
    rate = max(rate, e.fuel_idle) if _scalar(rate) else np.maximum(rate, e.fuel_idle)
    rate = _sel(case, 0.0, e.fuel_start * transition_scale, e.fuel_stop * transition_scale, rate)
    return rate, _where(case == ON2ON, inside, True)


def evaluate(p: Params, case, omega_ce, T_e, v, v_dot, soc, opts: ModelOptions,
             omega_ce_dot_forced=0.0, transition_scale=1.0, with_pack: bool = True,
             grade=0.0) -> dict[str, np.ndarray]:
    """Every signal and rate at one instant, with one violation flag per constraint.

    This is the continuous-time form the FMU integrates. Keys: the road-load and shaft signals,
    ``T_mg2``, ``T_fb``, ``T_miss`` and ``P_miss`` (the trace miss at the wheels), powers,
    ``P_e``, ``current``, ``soc_dot``, ``fuel_rate``, and ``viol_<name>`` for each name in
    :data:`CONSTRAINTS` (True where violated). With ``with_pack=False`` the pack is left out (no
    ``voc``, ``current``, ``soc_dot``; the SOC and pack-power flags are False): the DDP's SOC-free
    step computes the pack per SOC node itself. ``grade``: the road's angle (rad, :func:`road_load`).
    """
    case = int(case) if _scalar(case) else np.asarray(case)
    rl = road_load(p, v, v_dot, grade)
    sh = shaft_dynamics(p, case, omega_ce, T_e, rl["omega_r2"], rl["omega_r2_dot"], rl["T_road"],
                        rl["P_dem"], omega_ce_dot_forced, opts.steer)
    apply_sat = (case != ON2OFF) | opts.mg2_saturation_in_stop
    T_mg2, T_fb, T_miss = mg2_saturate(p, sh["T_mg2_star"], rl["omega_r2"], apply_sat, opts.trace_miss)
    el = electric_power(p, sh["T_mg1"], sh["omega_s1"], T_mg2, rl["omega_r2"], opts)
    if opts.trace_miss:
        T_mg2, el = _pack_limited_drive(p, case, sh["T_mg1"], sh["omega_s1"], T_mg2, rl["omega_r2"], el, opts)
        short = sh["T_mg2_star"] - T_mg2
        T_miss = p.transmission.K * _where(short > 0, short, 0.0)
    fuel, fuel_inside = engine_fuel_rate(p, case, sh["omega_ce"], sh["T_e"], opts, transition_scale)
    out = {**rl, **sh, **el, "T_mg2": T_mg2, "T_fb": T_fb, "T_miss": T_miss,
           "P_miss": T_miss * rl["omega_r2"] / p.transmission.K,
           "P_e": sh["T_e"] * sh["omega_ce"], "fuel_rate": fuel}
    deliverable = True
    if with_pack:
        bs = battery_state(p.battery, soc, el["P_batt"])
        out.update({"voc": bs["voc"], "r_batt": bs["r"], "current": bs["current"], "soc_dot": bs["soc_dot"]})
        deliverable = bs["deliverable"]
    viol = instant_violations(p, case, out, _num(soc), deliverable, opts)
    viol["map_range"] = _not(el["maps_inside"] & fuel_inside)
    for k, v in viol.items():
        out[VIOLATION_KEYS[k]] = v
    return out


P_TOL = 1e-6   # W


def instant_violations(p: Params, case, s: dict, soc, deliverable, opts: ModelOptions) -> dict[str, np.ndarray]:
    """The constraints (formulation §6) that hold at an instant (start-of-step values)."""
    m1, m2, e, b = p.mg1, p.mg2, p.engine, p.battery
    on = case == ON2ON
    w = s["omega_ce"]
    v = {
        "mg1_torque": (s["T_mg1"] < m1.T_min) | (s["T_mg1"] > m1.T_max),
        "mg1_power": (s["P_mg1"] < m1.P_min) | (s["P_mg1"] > m1.P_max),
        "mg1_speed": (s["omega_s1"] < m1.speed_min) | (s["omega_s1"] > m1.speed_max),
        "mg2_torque": (s["T_mg2"] < m2.T_min) | (s["T_mg2"] > m2.T_max),
        # a saturated M/G2 sits on its power limit: T = P_lim / omega gives T omega = P_lim only to
        # within rounding, which must not count as a violation
        "mg2_power": (s["P_mg2"] < m2.P_min - P_TOL) | (s["P_mg2"] > m2.P_max + P_TOL),
        "batt_power": (case != OFF2ON) & ((s["P_batt"] < b.P_min) | (s["P_batt"] > b.P_max)),
        "engine_torque": on & ((s["T_e"] < 0) | (s["T_e"] > e.T_max)
                               | (s["T_e"] > _polyval(e.max_torque_polynomial, w))),
        "engine_speed": ((case == ON2ON) | (case == ON2OFF)) & ((w < e.omega_min) | (w > e.omega_max)),
        "soc": (soc < b.SOC_min) | (soc > b.SOC_max),
        "pack_power": _not(deliverable),
        "fold": on & ((s["fold_denominator"] <= 0) | (abs(s["omega_ce_dot"]) > opts.fold_rate_limit)),
    }
    finite = True
    for k in ("F", "T_mg1", "T_mg2", "omega_ce_dot", "omega_s1_dot", "P_batt", "fuel_rate"):
        finite = finite & _isfinite(s[k])
    v["nonfinite"] = _not(finite)
    return v


@dataclass(frozen=True, eq=False)
class MechanicalStep:
    """The SOC-free part of one DDP step on a mesh (formulation §7, "the SOC-free split")."""

    P_batt: np.ndarray          # W, NaN-free (0 where infeasible)
    fuel_g: np.ndarray          # g over the step
    omega_ce_next: np.ndarray   # rad/s, NaN-free
    start: np.ndarray           # bool, OFF2ON (forced SOC drop applies)
    feasible: np.ndarray        # bool, every SOC-free constraint holds
    violations: dict = field(repr=False)
    signals: dict = field(repr=False)
    # for the level-set DDP (ddp.interp): the step's constraints without the two on the next
    # engine and M/G1 speeds, and those two as one continuous violation (<= 0: met), in
    # fractions of each speed range, so that a boundary in engine speed can fall between nodes
    hard_feasible: np.ndarray | None = field(default=None, repr=False)
    speed_margin: np.ndarray | None = field(default=None, repr=False)
    miss_J: np.ndarray | float = 0.0   # wheel energy not delivered over the step (trace miss)


def ddp_mechanical_step(p: Params, case, omega_ce, T_e, v, v_dot, dt: float,
                        opts: ModelOptions, omega_next=None, grade=0.0) -> MechanicalStep:
    """One DDP step of ``dt`` without the pack: everything that does not depend on SOC (formulation §4-§7).

    Forward Euler over ``dt`` with all powers at the step's start speeds; a start spins the engine
    to ``omega_rev`` and a stop to 0 within the step (A.6, A.7). With ``opts.steer`` a running
    engine goes to ``omega_next`` at a constant rate (the steered ON2ON of formulation §4), so
    its next speed is exactly that value. With ``opts.trace_miss`` M/G2 saturates at its drive
    limits and ``miss_J`` is the wheel energy not delivered (formulation §6). With
    ``opts.mid_step_speed`` the powers are taken at the mid-step vehicle speed, and with
    ``opts.mid_step_engine_speed`` a step whose engine speed is set over the step (start, stop,
    steered ON2ON) at the mean of its two engine speeds, its limits checked at both ends
    (formulation §7, "Booking a step").
    ``grade``: the road's angle over the step (rad, :func:`road_load`).
    """
    case = np.asarray(case)
    omega_ce = np.asarray(omega_ce, dtype=float)
    if opts.steer and omega_next is None and np.any(case == ON2ON):
        raise ValueError("ddp_mechanical_step: a steered engine speed needs omega_next")
    v0 = np.asarray(v, dtype=float)
    if opts.mid_step_speed:
        v = v0 + 0.5 * np.asarray(v_dot, dtype=float) * dt
    steered = opts.steer and omega_next is not None
    on_rate = (np.asarray(omega_next, dtype=float) - omega_ce) / dt if steered else 0.0
    wdot_forced = _where(case == OFF2ON, p.engine.omega_rev / dt, _where(case == ON2OFF, -omega_ce / dt, on_rate))
    w_eval = omega_ce
    if opts.mid_step_engine_speed:
        # the engine speed of a start, a stop or a steered step moves linearly over the step:
        # its powers (M/G1's above all, which moves the rotors' energy) are booked at the mean
        # of the two ends; an unsteered ON2ON's end follows from its own rate (start speed kept)
        w_set_end = _sel(case, 0.0, p.engine.omega_rev, 0.0, np.asarray(omega_next, dtype=float) if steered else omega_ce)
        w_eval = 0.5 * (omega_ce + w_set_end)
    s = evaluate(p, case, w_eval, T_e, v, v_dot, p.battery.SOC_min, opts, wdot_forced, with_pack=False,
                 grade=grade)
    w_on = np.asarray(omega_next, dtype=float) if steered else omega_ce + s["omega_ce_dot"] * dt
    w_next = _sel(case, 0.0, p.engine.omega_rev, 0.0, w_on)
    # end-of-step M/G speeds: from the step's start, or from mid-step in the mid-step variant
    # (the M/G1 speed also moves with the engine's, which starts at its node)
    tail = 0.5 * dt if opts.mid_step_speed else dt
    t = p.transmission
    wr2_next = s["omega_r2"] + s["omega_r2_dot"] * tail
    kinematic = opts.mid_step_speed or opts.mid_step_engine_speed
    ws1_next = sun_speed(p, w_next, wr2_next) if kinematic else \
        s["omega_s1"] + s["omega_s1_dot"] * dt
    P_batt = s["P_batt"]
    if opts.standstill_ke_rule:
        ke = 0.5 * t.I_e * w_next ** 2 + 0.5 * t.I_mg1 * ws1_next ** 2 + 0.5 * p.I_prime_mg2 * wr2_next ** 2
        rule = (np.asarray(v) == 0) & ((case == OFF2OFF) | (case == OFF2ON))
        P_batt = _where(rule, 2.0 / dt * ke, P_batt)
        b = p.battery
        s["viol_batt_power"] = (case != OFF2ON) & ((P_batt < b.P_min) | (P_batt > b.P_max))
    m1, e = p.mg1, p.engine
    viol = {k[5:]: np.asarray(s[k]) for k in s if k.startswith("viol_")}    # replaced below, never in place
    if opts.mid_step_engine_speed:
        viol.update(_end_point_violations(p, case, omega_ce, w_next, T_e, v0, ws1_next, s, viol))
    hard = np.ones(np.shape(P_batt), bool)
    for k in DDP_CONSTRAINTS:
        if k not in ("soc", "pack_power", "nonfinite"):
            hard &= ~viol[k]                    # start-of-step checks only, so far
    with np.errstate(invalid="ignore"):
        margin = np.maximum(
            (np.maximum(m1.speed_min - ws1_next, ws1_next - m1.speed_max)) / (m1.speed_max - m1.speed_min),
            _where(case == ON2ON, np.maximum(e.omega_min - w_next, w_next - e.omega_max) / (e.omega_max - e.omega_min),
                   -np.inf))
    viol["mg1_speed"] = viol["mg1_speed"] | (ws1_next < m1.speed_min) | (ws1_next > m1.speed_max)
    viol["engine_speed"] = viol["engine_speed"] | ((case == ON2ON) & ((w_next < e.omega_min) | (w_next > e.omega_max)))
    viol["nonfinite"] = viol["nonfinite"] | ~np.isfinite(w_next) | ~np.isfinite(P_batt)
    viol["soc"] = np.zeros_like(viol["soc"])            # SOC is checked in ddp_soc_step
    viol["pack_power"] = np.zeros_like(viol["pack_power"])
    feasible = np.ones(np.shape(P_batt), bool)
    for k in DDP_CONSTRAINTS:
        feasible &= ~viol[k]
    bad = ~np.isfinite(P_batt) | ~np.isfinite(w_next)
    fuel = _where(np.isfinite(s["fuel_rate"]), s["fuel_rate"], 0.0) * dt
    hard = hard & ~viol["nonfinite"] & np.isfinite(margin)
    return MechanicalStep(
        P_batt=_where(bad, 0.0, P_batt), fuel_g=fuel,
        omega_ce_next=_where(bad, omega_ce, w_next), start=case == OFF2ON,
        feasible=feasible, violations=viol, signals=s,
        hard_feasible=hard, speed_margin=_where(np.isfinite(margin), margin, 0.0),
        miss_J=_where(np.isfinite(s["P_miss"]), s["P_miss"], 0.0) * dt,
    )


def _end_point_violations(p: Params, case, omega_ce, w_next, T_e, v0, ws1_next, s: dict, viol: dict) -> dict:
    """A step booked at its mid-step engine speed keeps its limits at both ends (formulation §7,
    "Booking a step"): the engine's torque against its speed-dependent maximum and the engine
    speed (a stop: at its start only), M/G1's speed and power (its torque is constant over such a
    step, so its power is extreme at an end). The mid-step point's own checks stay."""
    e, m1, t = p.engine, p.mg1, p.transmission
    on = case == ON2ON
    running0 = on | (case == ON2OFF)
    with np.errstate(invalid="ignore"):
        T_e = _where(on, T_e, 0.0)
        torque = viol["engine_torque"] | (on & ((T_e > _polyval(e.max_torque_polynomial, omega_ce))
                                                | (T_e > _polyval(e.max_torque_polynomial, w_next))))
        ws1_0 = sun_speed(p, omega_ce, t.K * v0 / p.vehicle.R_tire)
        speed = running0 & ((omega_ce < e.omega_min) | (omega_ce > e.omega_max))
        mg1_speed = viol["mg1_speed"] | (ws1_0 < m1.speed_min) | (ws1_0 > m1.speed_max)
        power = viol["mg1_power"]
        for w1 in (ws1_0, ws1_next):
            P1 = s["T_mg1"] * w1
            power = power | (P1 < m1.P_min) | (P1 > m1.P_max)
    return {"engine_torque": torque, "engine_speed": speed, "mg1_speed": mg1_speed, "mg1_power": power}


def ddp_soc_step(p: Params, soc, P_batt, start, dt: float, d_soc: float,
                 opts: ModelOptions) -> tuple[np.ndarray, np.ndarray]:
    """The pack part of a DDP step: ``(SOC_next, feasible)`` (formulation §5-§6).

    SOC must be inside its limits at the step's start and end; an undeliverable power is
    infeasible (``SOC_next`` then equals ``SOC``, so no NaN leaves this function). With
    ``forced_start_soc_drop`` a start lowers SOC by at least ``d_soc`` (A.6).
    """
    b = p.battery
    bs = battery_state(b, soc, P_batt)
    soc = np.asarray(soc, dtype=float)
    ok = bs["deliverable"]
    nxt = _where(ok, soc + _where(ok, bs["soc_dot"], 0.0) * dt, soc)
    if opts.forced_start_soc_drop:
        nxt = _where(start, np.minimum(nxt, soc - d_soc), nxt)
    feas = ok & (soc >= b.SOC_min) & (soc <= b.SOC_max) & (nxt >= b.SOC_min) & (nxt <= b.SOC_max)
    return nxt, feas


def four_variable_shafts(p: Params, omega_ce, T_e, T_mg1, omega_r2, omega_r2_dot, T_road) -> dict[str, np.ndarray]:
    """Engine on with both T_e and T_mg1 given (thesis Case Study 2, the node equations 3.18-3.21).

    The carrier, sun and ring balances with the gear force F, ``I_e w_ce' = T_e - F (R+S)``,
    ``I_mg1 w_s1' = T_mg1 + F S``, ``I'_mg2 w_r2' = T_mg2 + F R - T_road / K``, and the kinematics
    ``(R+S) w_ce' = R w_r2' + S w_s1'`` determine F, both accelerations and T_mg2 without the power
    balance 3.10; so, unlike the three-variable model, T_mg1 steers the engine speed.
    """
    t = p.transmission
    R, S, I_e, I_mg1 = t.R, t.S, t.I_e, t.I_mg1
    F = (((R + S) / I_e) * T_e - R * omega_r2_dot - (S / I_mg1) * T_mg1) / ((R + S) ** 2 / I_e + S * S / I_mg1)
    omega_s1 = sun_speed(p, omega_ce, omega_r2)
    return {
        "omega_ce": _num(omega_ce), "T_e": T_e, "omega_s1": omega_s1, "F": F, "T_mg1": T_mg1,
        "omega_ce_dot": (T_e - F * (R + S)) / I_e, "omega_s1_dot": (T_mg1 + F * S) / I_mg1,
        "T_mg2_star": p.I_prime_mg2 * omega_r2_dot + T_road / t.K - F * R, "fold_denominator": np.inf,
    }


def ddp_four_variable_step(p: Params, omega_ce, T_e, T_mg1, v, v_dot, dt: float,
                           opts: ModelOptions, grade=0.0) -> MechanicalStep:
    """The SOC-free part of a Case Study 2 step (engine always on, T_e and T_mg1 meshed)."""
    rl = road_load(p, v, v_dot, grade)
    sh = four_variable_shafts(p, omega_ce, T_e, T_mg1, rl["omega_r2"], rl["omega_r2_dot"], rl["T_road"])
    T_mg2, T_fb, _ = mg2_saturate(p, sh["T_mg2_star"], rl["omega_r2"], True)
    el = electric_power(p, sh["T_mg1"], sh["omega_s1"], T_mg2, rl["omega_r2"], opts)
    fuel, _ = engine_fuel_rate(p, ON2ON, sh["omega_ce"], sh["T_e"], opts)
    s = {**rl, **sh, **el, "T_mg2": T_mg2, "T_fb": T_fb, "fuel_rate": fuel}
    viol = instant_violations(p, ON2ON, s, p.battery.SOC_min, True, opts)
    w_next = sh["omega_ce"] + sh["omega_ce_dot"] * dt
    ws1_next = sh["omega_s1"] + sh["omega_s1_dot"] * dt
    e, m1 = p.engine, p.mg1
    viol["mg1_speed"] = viol["mg1_speed"] | (ws1_next < m1.speed_min) | (ws1_next > m1.speed_max)
    viol["engine_speed"] = viol["engine_speed"] | (w_next < e.omega_min) | (w_next > e.omega_max)
    shape = np.broadcast(np.asarray(omega_ce), np.asarray(T_e), np.asarray(T_mg1)).shape
    feasible = np.ones(shape, bool)
    for k in DDP_CONSTRAINTS:
        if k not in ("soc", "pack_power"):
            feasible &= ~np.broadcast_to(viol[k], shape)
    P_batt = np.broadcast_to(el["P_batt"], shape)
    return MechanicalStep(P_batt=np.where(np.isfinite(P_batt), P_batt, 0.0),
                          fuel_g=np.broadcast_to(fuel * dt, shape), omega_ce_next=np.broadcast_to(w_next, shape),
                          start=np.zeros(shape, bool), feasible=feasible, violations=viol, signals=s)
