"""Battery pack: open-circuit voltage, resistance, current and SOC rate (thesis 2.3-2.5; formulation §5).

The thesis does not print its battery function; this is our reconstruction (formulation §5): an internal
resistance model with the discharge map for ``P_batt > 0`` and the charge map otherwise,
linear interpolation over the pack maps clamped at their ends, no coulombic efficiency.
"""
from __future__ import annotations

import math

import numpy as np

from .maps import interp1_clamped, interp1_scalar
from .params import Battery


def pack_maps(b: Battery, soc: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``V_oc``, ``R_dis`` and ``R_ch`` at ``soc`` (linear, clamped)."""
    return interp1_clamped(b.voc_map, soc), interp1_clamped(b.r_dis_map, soc), interp1_clamped(b.r_ch_map, soc)


def pack_current(voc, r, p_batt):
    """Pack current for a terminal power ``p_batt`` (W, > 0 discharging); NaN where impossible.

    The physical root of ``P = V_oc I - R I^2`` (Eq. 2.3; Eq. 2.5 as printed takes the other):
    ``I = (V_oc - sqrt(V_oc^2 - 4 R P)) / (2 R)``, written as ``2 P / (V_oc + sqrt(...))`` which is
    the same number without the cancellation at small ``P``. Plain arithmetic on purpose: numba
    compiles this same function for the DDP kernel, so the DDP and the FMU share one formula.
    """
    disc = voc * voc - 4.0 * r * p_batt
    return 2.0 * p_batt / (voc + np.sqrt(disc))


def battery_state(b: Battery, soc: np.ndarray, p_batt: np.ndarray) -> dict[str, np.ndarray]:
    """Current, SOC rate and deliverability at ``soc`` for ``p_batt`` (formulation §5).

    Returns ``voc``, ``r``, ``current`` (A), ``soc_dot`` (1/s, Eq. 2.4) and ``deliverable``
    (False where ``V_oc^2 < 4 R P``: the pack cannot deliver that power; current and rate are
    then NaN and the caller must treat the transition as infeasible).
    """
    if (type(soc) is float and type(p_batt) is float) or (np.ndim(soc) == 0 and np.ndim(p_batt) == 0):
        # one instant (the FMU): Python floats
        soc, p_batt = float(soc), float(p_batt)
        rmap = b.r_dis_map if p_batt > 0 else b.r_ch_map
        voc = interp1_scalar(b.voc_map, soc)
        r = interp1_scalar(rmap, soc)
        deliverable = voc * voc - 4.0 * r * p_batt >= 0
        current = float(pack_current(voc, r, p_batt)) if deliverable else math.nan
        return {"voc": voc, "r": r, "current": current, "soc_dot": -current / b.Q_pack,
                "deliverable": deliverable}
    else:
        soc = np.asarray(soc, dtype=float)
        p_batt = np.asarray(p_batt, dtype=float)
        voc, r_dis, r_ch = pack_maps(b, soc)
        r = np.where(p_batt > 0, r_dis, r_ch)
    deliverable = voc * voc - 4.0 * r * p_batt >= 0
    with np.errstate(invalid="ignore"):
        current = pack_current(voc, r, p_batt)
    return {"voc": voc, "r": r, "current": current, "soc_dot": -current / b.Q_pack,
            "deliverable": deliverable}


def max_discharge_power(voc, r):
    """The most power a pack with ``V_oc`` and ``R`` can deliver, ``V_oc^2 / (4 R)``."""
    return voc * voc / (4.0 * r)


def voc_integral(b: Battery, soc) -> np.ndarray:
    """``int_{x_0}^{soc} V_oc(s) ds`` (V), exact for the linear, end-clamped ``V_oc`` map: the
    chemical energy drawn between two SOCs is ``Q_pack`` times the difference (formulation §9)."""
    x, z = np.asarray(b.voc_map.x, float), np.asarray(b.voc_map.z, float)
    knots = np.concatenate([[0.0], np.cumsum(0.5 * (z[1:] + z[:-1]) * np.diff(x))])
    s = np.asarray(soc, dtype=float)
    i = np.clip(np.searchsorted(x, s, side="right") - 1, 0, len(x) - 2)
    d = np.clip(s, x[0], x[-1]) - x[i]
    slope = (z[i + 1] - z[i]) / (x[i + 1] - x[i])
    inside = knots[i] + z[i] * d + 0.5 * slope * d * d
    # clamped ends: V_oc is constant beyond the map
    return inside + np.where(s < x[0], z[0] * (s - x[0]), 0.0) + np.where(s > x[-1], z[-1] * (s - x[-1]), 0.0)


def pack_energy_between(b: Battery, soc_from, soc_to) -> np.ndarray:
    """Chemical energy (J) drawn from the pack going from ``soc_from`` to ``soc_to``:
    ``Q_pack int_{soc_to}^{soc_from} V_oc dSOC`` (negative when it is charged)."""
    return b.Q_pack * (voc_integral(b, soc_from) - voc_integral(b, soc_to))
