"""Where a gap comes from: the DDP's one-step bookings along the FMU's own trajectory.

For every step of a replay, the DDP's model is applied to the input that was applied, from the
FMU's actual SOC and the engine-speed state the policy evaluated it at. Summing ``booked - FMU``
per step separates the one-step model error (the 1 s step, look-ups, artefacts) from the rest of
the gap, the closed loop's: the FMU being in other states than the DDP planned, so that the DDP's
own cost of the FMU's path differs from its cost of the plan (formulation §9, "Gap budget").
"""
from __future__ import annotations

import numpy as np
import pandas as pd

from ..dp.problem import PHEVProblem
from ..model.battery import pack_energy_between
from ..model.powertrain import OFF2ON, ON2OFF, ON2ON, ddp_mechanical_step, ddp_soc_step

#: the step kinds a gap budget splits the one-step model error into, in the order a step is
#: classified (the first that applies)
STEP_KINDS = ("trace miss", "pack near a limit", "start", "stop", "speed change", "steady")


def _booked(problem: PHEVProblem, replay: pd.DataFrame):
    """The DDP's one-step booking of every replayed step from the FMU's state: (step, next SOC)."""
    n = len(replay) - 1
    # a steered input is relative to the node the policy used; otherwise the FMU's own node
    col = "node_w" if problem.speed_steps or "node_fmu" not in replay else "node_fmu"
    node = replay[col].to_numpy()[:n].astype(int)
    u = replay["input"].to_numpy()[:n].astype(int)
    case, T = problem.input_case[node, u], problem.input_torque[node, u]
    w = problem.outer_grid.values[node]
    if problem.interpolation == "soc+omega":     # that mode evaluates at the plant's own speed
        w = np.where(node > 0, replay["omega_ce"].to_numpy()[:n], 0.0)
    soc = replay["soc"].to_numpy()
    cyc = problem.cycle
    m = ddp_mechanical_step(problem.params, case, w, T, cyc.speed[:n], cyc.accel[:n], problem.dt, problem.options,
                            omega_next=problem.steer_target(node, u), grade=problem.grade_at(np.arange(n)))
    nxt, _ = ddp_soc_step(problem.params, soc[:n], m.P_batt, m.start, problem.dt, problem.d_soc, problem.options)
    return case, node, u, m, nxt


def one_step_errors(problem: PHEVProblem, replay: pd.DataFrame) -> pd.DataFrame:
    """Per step: the DDP's booked SOC change and fuel minus the FMU's (``replay``: the closed-loop
    replay's trajectory, one row per step plus the last)."""
    n = len(replay) - 1
    case, node, u, m, nxt = _booked(problem, replay)
    soc = replay["soc"].to_numpy()
    return pd.DataFrame({"t_s": replay["t_s"].to_numpy()[:n], "case": case, "engine_on": node > 0,
                         "dsoc_err": (nxt - soc[:n]) - np.diff(soc),
                         "fuel_err_g": m.fuel_g - np.diff(replay["fuel_g"].to_numpy())})


def step_kinds(problem: PHEVProblem, replay: pd.DataFrame) -> np.ndarray:
    """Each replayed step's kind (:data:`STEP_KINDS`)."""
    case, node, u, m, _ = _booked(problem, replay)
    return _kinds(problem, replay, case, node, u, m)


def _kinds(problem: PHEVProblem, replay: pd.DataFrame, case, node, u, m) -> np.ndarray:
    n = len(replay) - 1
    b = problem.params.battery
    soc = replay["soc"].to_numpy()
    near = problem.d_soc
    s0, s1 = soc[:n], soc[1:]
    pack = (np.minimum(s0, s1) < b.SOC_min + near) | (np.maximum(s0, s1) > b.SOC_max - near)
    fmu_miss = np.diff(replay["trace_miss_J"].to_numpy()) > 0 if "trace_miss_J" in replay else np.zeros(n, bool)
    miss = (np.asarray(m.miss_J) > 0) | fmu_miss
    moved = (case == ON2ON) & (problem.steer_target(node, u) != problem.outer_grid.values[node]) \
        if problem.speed_steps else np.zeros(n, bool)
    kinds = np.select([miss, pack, case == OFF2ON, case == ON2OFF, moved], list(STEP_KINDS[:5]), STEP_KINDS[5])
    return np.asarray(kinds, dtype=object)


def gap_budget(problem: PHEVProblem, replay: pd.DataFrame, plan_soc_depletion: float, plan_cc_fuel_g: float,
               fmu_cc_fuel_g: float, g_per_J: float) -> dict:
    """Split a replay's two headline gaps (prediction - FMU) into their causes.

    ``cc_fuel_g`` (charge-corrected fuel, g; ``g_per_J`` converts pack energy to fuel) and
    ``depletion`` (SOC), each a dict: ``total`` (the gap the report states), ``closed_loop`` (the
    DDP's own booking of the plan minus its one-step bookings along the FMU's path), one entry per
    step kind (the one-step model error, booked - FMU, on the steps of that kind), and
    ``unattributed`` (total minus the parts: the FMU's own pack-energy integration against the
    exact integral of V_oc over SOC, which the one-step parts use; near zero). ``steps``: how
    many steps of each kind.
    """
    n = len(replay) - 1
    case, node, u, m, nxt = _booked(problem, replay)
    b = problem.params.battery
    soc = replay["soc"].to_numpy()
    fuel_fmu = np.diff(replay["fuel_g"].to_numpy())
    kinds = _kinds(problem, replay, case, node, u, m)
    booked_cc = np.asarray(m.fuel_g) + g_per_J * pack_energy_between(b, soc[:n], nxt)
    err_cc = (np.asarray(m.fuel_g) - fuel_fmu) + g_per_J * pack_energy_between(b, soc[1:], nxt)
    err_soc = soc[1:] - nxt                        # booked depletion minus the FMU's, per step
    plan_total_soc = plan_soc_depletion - (soc[0] - soc[-1])
    out = {}
    for name, err, closed, total in (
            ("cc_fuel_g", err_cc, plan_cc_fuel_g - float(booked_cc.sum()), plan_cc_fuel_g - fmu_cc_fuel_g),
            ("depletion", err_soc, plan_soc_depletion - float(np.sum(soc[:n] - nxt)), plan_total_soc)):
        parts = {k: float(err[kinds == k].sum()) for k in STEP_KINDS}
        out[name] = {"total": float(total), "closed_loop": float(closed), **parts,
                     "unattributed": float(total - closed - sum(parts.values()))}
    out["steps"] = {k: int(np.sum(kinds == k)) for k in STEP_KINDS}
    return out
