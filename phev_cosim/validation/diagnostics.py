"""Where a gap comes from: the DDP's one-step predictions along the FMU's own trajectory.

For every step of a replay, the DDP's model is applied to the input that was applied, from the
FMU's actual SOC and either the engine-speed node the replay snapped to or the FMU's actual engine
speed. Summing ``predicted - FMU`` separates the per-step model error (bookkeeping: the 1 s step,
look-ups, artefacts) from the rest of the gap (the FMU being in other states than the DDP planned).
"""
from __future__ import annotations

import numpy as np
import pandas as pd

from ..dp.problem import PHEVProblem
from ..model.powertrain import ddp_mechanical_step, ddp_soc_step


def one_step_errors(problem: PHEVProblem, replay: pd.DataFrame) -> pd.DataFrame:
    """Per step: the DDP's predicted SOC change and fuel minus the FMU's (``replay`` as written by
    ``validate``: columns node_w, input, omega_ce, soc, fuel_g; one row per step plus the last)."""
    n = len(replay) - 1
    iw = replay["node_w"].to_numpy()[:n].astype(int)
    u = replay["input"].to_numpy()[:n].astype(int)
    case, T = problem.input_case[iw, u], problem.input_torque[iw, u]
    soc = replay["soc"].to_numpy()
    cyc, p = problem.cycle, problem.params
    out = {"t_s": replay["t_s"].to_numpy()[:n], "engine_on": iw > 0}
    for label, w in (("node", problem.outer_grid.values[iw]),
                     ("actual", np.where(iw > 0, replay["omega_ce"].to_numpy()[:n], 0.0))):
        m = ddp_mechanical_step(p, case, w, T, cyc.speed[:n], cyc.accel[:n], problem.dt, problem.options,
                                omega_next=problem.steer_target(iw, u), grade=problem.grade_at(np.arange(n)))
        nxt, _ = ddp_soc_step(p, soc[:n], m.P_batt, m.start, problem.dt, problem.d_soc, problem.options)
        out[f"dsoc_err_{label}_w"] = (nxt - soc[:n]) - np.diff(soc)
        out[f"fuel_err_{label}_w"] = m.fuel_g - np.diff(replay["fuel_g"].to_numpy())
    return pd.DataFrame(out)


def summarize(errors: pd.DataFrame) -> dict:
    on = errors["engine_on"].to_numpy()
    return {
        "soc_err_engine_on": float(errors["dsoc_err_node_w"][on].sum()),
        "soc_err_engine_off": float(errors["dsoc_err_node_w"][~on].sum()),
        "soc_err_actual_w_engine_on": float(errors["dsoc_err_actual_w"][on].sum()),
        "fuel_err_g": float(errors["fuel_err_node_w"].sum()),
        "engine_on_steps": int(on.sum()),
    }
