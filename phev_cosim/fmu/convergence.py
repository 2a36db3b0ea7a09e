"""The FMU's own convergence in its internal step ``h``: one open-loop schedule at several ``h``.

The schedule keeps the engine on between 12 and 20 m/s at 60 N*m (so starts, stops and engine-on
driving all occur) from SOC 0.6; each ``h`` is a fresh instance of the same FMU.
"""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pandas as pd

from ..model.cycles import DriveCycle
from .run import FmuRunner, run_schedule

SOC0 = 0.6
TORQUE = 60.0
ON_BAND = (12.0, 20.0)


def engine_schedule(cycle: DriveCycle) -> tuple[np.ndarray, np.ndarray]:
    """Engine command and torque per step: on while ``12 < v < 20`` m/s, at 60 N*m."""
    on = (cycle.speed[:-1] > ON_BAND[0]) & (cycle.speed[:-1] < ON_BAND[1])
    return on, np.full(on.shape, TORQUE)


def _run(fmu, cycle, integrator: str, h: float) -> dict:
    on, T = engine_schedule(cycle)
    t0 = time.perf_counter()
    with FmuRunner(fmu, {"soc0": SOC0, "h": h, "integrator": integrator}) as r:
        df = run_schedule(r, cycle.speed, cycle.accel, on, T, grade=cycle.grade)
    last = df.iloc[-1]
    return {"integrator": integrator, "h_s": h, "soc_final": last["soc"], "fuel_g": last["fuel_mass"],
            "E_batt_kJ": last["E_batt"] / 1e3, "distance_m": last["distance"], "wall_s": time.perf_counter() - t0}


def h_convergence(fmu: str | Path, cycle: DriveCycle, hs, integrators=("heun", "euler"),
                  reference: tuple[str, float] = ("heun", 0.002)) -> pd.DataFrame:
    """Final SOC, fuel, pack energy and distance for every integrator at every ``h``, and each
    one's error against a reference run (an integrator at a much smaller step)."""
    ref = _run(fmu, cycle, *reference)
    rows = [_run(fmu, cycle, i, h) for i in integrators for h in sorted(hs, reverse=True)]
    res = pd.DataFrame(rows)
    for col in ("soc_final", "fuel_g", "E_batt_kJ"):
        res[f"{col}_error"] = res[col] - ref[col]
    res.attrs["reference"] = ref
    return res


def convergence_markdown(res: pd.DataFrame, cycle: DriveCycle, command: str, machine: str) -> str:
    ref = res.attrs["reference"]
    lines = [f"Command: `{command}`", "", f"Machine: {machine}", "",
             f"Cycle {cycle.name}; engine on between {ON_BAND[0]:g} and {ON_BAND[1]:g} m/s at {TORQUE:g} N*m; "
             f"SOC_0 = {SOC0:g}. Errors against the reference run ({ref['integrator']} at h = {ref['h_s']:g} s: "
             f"final SOC {ref['soc_final']:.10f}, fuel {ref['fuel_g']:.6f} g, E_batt {ref['E_batt_kJ']:.4f} kJ, "
             f"{ref['wall_s']:.1f} s).", "",
             "| integrator | h (s) | final SOC | SOC error | fuel (g) | fuel error (g) | E_batt error (kJ) | wall (s) |",
             "|---|---|---|---|---|---|---|---|"]
    for d in res.to_dict("records"):
        lines.append(f"| {d['integrator']} | {d['h_s']:g} | {d['soc_final']:.10f} | {d['soc_final_error']:+.2e} | "
                     f"{d['fuel_g']:.6f} | {d['fuel_g_error']:+.2e} | {d['E_batt_kJ_error']:+.3f} | {d['wall_s']:.2f} |")
    return "\n".join(lines) + "\n"
