"""One validation run's result, typed, and what is derived from results once: the h check's
verdict, the headline gaps and fuel economy (formulation §9).

A run is one (variant, SOC mesh, SOC_0): the replay's summary at ``h`` (:class:`~phev_cosim.
validation.replay.ReplaySummary`), the replay again at ``2 h`` where the mesh is checked, and
whether solve and replay came from the cache (``cached``: an explicit flag, never a time of 0).
:meth:`RunResult.to_dict` is the row of ``results.json`` and of the report's tables. Fuel in a
run is a mass in grams (``*_fuel_g``); its mpg is computed from it by
:func:`~phev_cosim.validation.replay.fuel_economy`.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: A replay counts as converged in h when halving h (2h -> h) changes SOC depletion by less than
#: this (absolute) and charge-corrected fuel by less than this (relative).
H_CONVERGENCE_SOC = 0.002
H_CONVERGENCE_FUEL = 0.01

#: a run's fuel fields (g: raw and charge-corrected, the DDP's prediction and the FMU's, the FMU's
#: charge-corrected fuel of the replay at 2h) as results files written before fuel was a mass
#: named them (US gal)
GALLON_FIELDS = {"ddp_fuel_gal": "ddp_fuel_g", "fmu_fuel_gal": "fmu_fuel_g", "ddp_cc_fuel_gal": "ddp_cc_fuel_g",
                 "fmu_cc_fuel_gal": "fmu_cc_fuel_g", "fmu_cc_fuel_gal_2h": "fmu_cc_fuel_g_2h"}


def row_in_grams(row: dict, grams_to_gallons: float) -> dict:
    """A results row of either format with its fuel in grams: the gallon fields of a file written
    before fuel was a mass (:data:`GALLON_FIELDS`) divided once by the vehicle's conversion and
    renamed; a row already in grams is returned as it is. Missing values (``None``) stay missing."""
    if not any(k in row for k in GALLON_FIELDS):
        return row
    out = {}
    for k, v in row.items():
        if k in GALLON_FIELDS:
            k, v = GALLON_FIELDS[k], None if v is None else v / grams_to_gallons
        out[k] = v
    return out


def h_status(value) -> bool | None:
    """The h check's tri-state from a stored value: True (converged), False (not), None (not
    checked: ``None`` or NaN, as a DataFrame or ``results.json`` gives it back)."""
    if value is None or (isinstance(value, float) and np.isnan(value)):
        return None
    return bool(value)


def h_word(value) -> str:
    """``yes``, ``no`` or ``not checked`` (:func:`h_status`)."""
    s = h_status(value)
    return "not checked" if s is None else ("yes" if s else "no")


def all_converged(values) -> bool | None:
    """True/False if any run of a mesh was checked in h (and all of those converged), None if
    none was checked."""
    checked = [s for s in map(h_status, values) if s is not None]
    return bool(all(checked)) if checked else None


def gap_pct(ddp: float, fmu: float) -> float:
    """The DDP's prediction against the FMU, in percent: ``100 (ddp / fmu - 1)``."""
    return 100 * (ddp / fmu - 1)


@dataclass(frozen=True)
class HCheck:
    """The replay at ``2 h`` beside the one at ``h``: the changes and the verdict."""

    fmu_soc_depletion_2h: float
    fmu_cc_fuel_g_2h: float
    replay_2h_s: float
    change_soc: float
    change_cc_fuel: float

    @classmethod
    def of(cls, at_h: dict, at_2h: dict, replay_2h_s: float) -> HCheck:
        d_soc = abs(at_2h["fmu_soc_depletion"] - at_h["fmu_soc_depletion"])
        d_fuel = abs(at_2h["fmu_cc_fuel_g"] / at_h["fmu_cc_fuel_g"] - 1)
        return cls(at_2h["fmu_soc_depletion"], at_2h["fmu_cc_fuel_g"], replay_2h_s, d_soc, d_fuel)

    @property
    def converged(self) -> bool:
        return bool(self.change_soc < H_CONVERGENCE_SOC and self.change_cc_fuel < H_CONVERGENCE_FUEL)


@dataclass(frozen=True)
class RunResult:
    """One (variant, SOC mesh, SOC_0) of a validation run.

    Attributes
    ----------
    variant, soc_points, d_soc : the DDP and its SOC mesh (``d_soc``: the mesh step)
    summary : the replay's summary at ``h`` (``ReplaySummary.to_dict()``; fuel in g)
    replay_s : seconds the replay took in this run (0 when ``cached``)
    cached : the replay's summary came from the replay cache
    h_check : the replay at ``2 h``, or None where the mesh is not checked
    solve_s : seconds the solution took when it was made; ``solve_cached``: it came from the cache
    """

    variant: str
    soc_points: int
    d_soc: float
    summary: dict
    replay_s: float
    cached: bool
    h_check: HCheck | None = None
    solve_s: float = float("nan")
    solve_cached: bool = False

    @property
    def h_converged(self) -> bool | None:
        """True/False where checked in h, None where not."""
        return None if self.h_check is None else self.h_check.converged

    def to_dict(self) -> dict:
        """The flat row of ``results.json`` (the summary's keys with the run's around them)."""
        row = {"variant": self.variant, "soc_points": self.soc_points, "d_soc": self.d_soc, **self.summary,
               "replay_s": self.replay_s, "replay_cached": self.cached}
        c = self.h_check
        if c is not None:
            row.update({"fmu_soc_depletion_2h": c.fmu_soc_depletion_2h, "fmu_cc_fuel_g_2h": c.fmu_cc_fuel_g_2h,
                        "replay_2h_s": c.replay_2h_s, "h_change_soc": c.change_soc,
                        "h_change_cc_fuel": c.change_cc_fuel, "h_converged": c.converged})
        else:
            row.update({"h_change_soc": np.nan, "h_change_cc_fuel": np.nan, "h_converged": None})
        row.update({"solve_s": self.solve_s, "solve_cached": self.solve_cached})
        return row
