"""Replay a DDP policy through the FMU with FMPy as the master (formulation §9).

Closed loop (default): at each DDP step read the FMU's engine speed and SOC, snap them to the
nearest mesh node (engine off -> the off node), apply that node's stored input over the step.
Open loop: apply the forward pass's input sequence as it is.

**Fallback** (a node whose cost-to-go is the infeasibility cost has no meaningful input): take
the input of the nearest *feasible* node, nearest in mesh steps over both engine speed and SOC,
among the nodes whose engine is in the FMU's current on/off state; only when no such node exists
may a node of the other state be used. So the fallback never toggles the engine by itself, which
is what made the naive fallbacks chatter (formulation §9). Every fallback step is recorded with its reason.

**Interpolating DDP** (``interpolation != "nearest"``, formulation §7): no node input is reused; at each
DDP step the input is re-chosen at the FMU's own state by one DDP step on the interpolated
cost-to-go and level (:mod:`phev_cosim.dp.policy`), and the prediction is the DDP's own
continuous-SOC forward pass. Its fallback, when no input from the FMU's state has a feasible
continuation, is the choice at the nearest engine-speed node that has one, engine state kept.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np
import pandas as pd

from ddp import Solution

from ..dp.controller import Controller, input_command, state_nodes
from ..dp.forward import no_path_reasons, predict
from ..dp.problem import PHEVProblem
from ..dp.variants import Variant
from ..fmu.run import FmuRunner
from ..fmu.simulator import DEFAULT_H, DEFAULT_INTEGRATOR
from ..model.battery import pack_energy_between
from ..model.params import mpg
from .diagnostics import gap_budget

#: Engine-to-pack efficiency for the charge correction: fuel energy (LHV) to pack chemical energy
#: (engine ~35% x generator, inverter and charging ~85%), in the spirit of SAE J1711.
ENGINE_TO_PACK_EFFICIENCY = 0.30
LHV_J_PER_G = 44.4e3   # thesis C.3: LHV = 44.4 (MJ/kg)


def pack_energy_J(problem: PHEVProblem, soc_from: float, soc_to: float) -> float:
    """Chemical energy drawn from the pack between two SOCs, ``Q_pack * int V_oc dSOC``."""
    return float(pack_energy_between(problem.params.battery, soc_from, soc_to))


def charge_corrected_fuel_g(fuel_g: float, e_pack_J: float) -> float:
    """Fuel plus the net pack energy drawn, converted at :data:`ENGINE_TO_PACK_EFFICIENCY`."""
    return fuel_g + e_pack_J / (ENGINE_TO_PACK_EFFICIENCY * LHV_J_PER_G)


def fuel_economy(distance_mi: float, fuel_g: float, grams_to_gallons: float) -> float:
    """Miles per US gallon of a fuel mass through the vehicle's own conversion
    (``Params.grams_to_gallons``, formulation §2): the one place a run's grams meet gallons."""
    return mpg(distance_mi, fuel_g * grams_to_gallons)


@dataclass(frozen=True)
class ReplaySummary:
    """One replay: the DDP's prediction (``ddp_*``) beside what the FMU computed (``fmu_*``).

    Fuel in g (mpg beside it, :func:`fuel_economy`), energies in kJ; ``cc`` is charge-corrected
    fuel (formulation §9);
    ``fmu_violation_s`` the FMU's violation time per constraint (only those above 0).
    """

    mode: str
    h: float
    soc0: float
    omega0: float
    ddp_soc_final: float
    fmu_soc_final: float
    ddp_soc_depletion: float
    fmu_soc_depletion: float
    ddp_fuel_g: float
    fmu_fuel_g: float
    ddp_mpg: float
    fmu_mpg: float
    ddp_pack_energy_kJ: float
    fmu_pack_energy_kJ: float
    ddp_cc_fuel_g: float
    fmu_cc_fuel_g: float
    ddp_cc_mpg: float
    fmu_cc_mpg: float
    max_soc_gap: float
    ddp_engine_starts: int
    fmu_engine_starts: int
    ddp_free_steps: int
    ddp_wasted_steps: int
    ddp_feasible: bool
    ddp_moved_steps: int
    fallback_steps: int
    fmu_violation_s: dict
    fmu_violation_total_s: float
    fold_s: float
    ddp_no_path: tuple[str, ...] = ()    # why the DDP has no feasible path (empty when it has one)
    ddp_trace_miss_s: float = 0.0        # time and wheel energy the powertrain could not deliver
    ddp_trace_miss_kJ: float = 0.0
    fmu_trace_miss_s: float = 0.0
    fmu_trace_miss_kJ: float = 0.0
    gap_budget: dict = field(default_factory=dict)   # the headline gaps split by cause (diagnostics.gap_budget)

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True, eq=False)
class ReplayResult:
    trajectory: pd.DataFrame     # one row per DDP step (+ the initial state)
    ddp: pd.DataFrame            # the DDP's forward pass (its prediction)
    summary: ReplaySummary


def fmu_switches(formulation: Variant) -> dict:
    """The FMU parameters that make it treat a step as the formulation (a DDP variant) does: the
    engine-speed command of a steered formulation, M/G2 saturation where trace miss is allowed.
    Empty for the thesis's formulation (the FMU's defaults). The one map from a variant to the
    FMU's parameters (the FMU maps them onto its model switches with ``fmu.simulator.fmu_options``)."""
    out = {}
    if formulation.speed_steps:
        out["speed_control"] = "command"
    if formulation.trace_miss:
        out["trace_miss"] = True
    return out




def replay(problem: PHEVProblem, sol: Solution, fmu: FmuRunner, soc0: float, mode: str = "closed",
           h: float = DEFAULT_H, comm_per_step: int = 1, integrator: str = DEFAULT_INTEGRATOR,
           prediction: tuple | None = None, progress: bool = False) -> ReplayResult:
    """Replay the policy in ``sol`` through the FMU from the forward pass's start state.

    ``sol`` must carry the feasibility mask of every step (``solve(..., store_feasible=True)``),
    or J and L of every step for a level-set problem. ``prediction`` is the DDP's own forward
    pass from ``soc0`` (:func:`phev_cosim.dp.forward.predict`), if it was computed already.
    ``progress``: a bar over the steps, with the time left (long drives).
    """
    if mode not in ("closed", "open"):
        raise ValueError(f"replay mode: expected 'closed' or 'open', got {mode!r}")
    if not problem.level_set and sol.feasible is None:
        raise ValueError("replay: the solution has no per-step feasibility mask; solve with store_feasible=True")
    ddp_df, ddp_sum = prediction if prediction is not None else predict(problem, sol, soc0)
    ctl = Controller(problem, sol) if mode == "closed" else None
    cyc, N = problem.cycle, sol.n_steps
    w0, s0 = ddp_sum.omega0, ddp_sum.soc0
    fmu.reset({"soc0": s0, "engine_on0": w0 > 0, "omega_ce0": w0 if w0 > 0 else 0.0, "h": h, "integrator": integrator,
               **fmu_switches(problem.variant)})
    steer = bool(problem.speed_steps)
    dt = problem.dt / comm_per_step
    rows = []
    out = fmu.get()
    fallbacks = 0
    steps = range(N)
    if progress:
        from tqdm.auto import tqdm
        steps = tqdm(steps, desc=f"replay from SOC {soc0:g}", unit="step", leave=False)
    for k in steps:
        w, s, on = out["omega_ce"], out["soc"], out["engine_state"] != 0
        i_w, i_s = state_nodes(problem, w, s, on)
        reason = ""
        if ctl is None:
            # the node the prediction chose its input at (after a fallback not the snapped speed)
            i_w_cmd, u = int(ddp_df["node_w"].iloc[k]), int(ddp_df["input"].iloc[k])
            engine_cmd, T, w_cmd = input_command(problem, i_w_cmd, u)
        else:
            # the policy's decision at the FMU's own state (phev_cosim.dp.controller)
            c = ctl.decide(k, w, s, on)
            i_w_cmd, u, reason = c.node, c.u, c.fallback
            engine_cmd, T, w_cmd = c.engine_on, c.T_e, c.omega_cmd
            fallbacks += bool(reason)
        rows.append({"t_s": k * problem.dt, "v_mps": cyc.speed[k], "soc": s, "omega_ce": w,
                     "engine_state": out["engine_state"], "node_w": i_w_cmd if steer else i_w, "node_fmu": i_w, "node_s": i_s,
                     "input": u, "engine_cmd": engine_cmd, "T_e_cmd": T, "omega_ce_cmd": w_cmd, "fallback": reason,
                     "fuel_g": out["fuel_mass"], "P_batt": out["P_batt"], "feasible": out["feasible"],
                     "trace_miss_J": out.get("trace_miss_energy", 0.0)})
        for j in range(comm_per_step):
            a = cyc.accel[k]
            v = cyc.speed[k] + a * j * dt
            if not fmu.step(dt, v, a, engine_cmd, T, w_cmd if steer else None,
                            None if cyc.grade is None else float(cyc.grade[k])):
                msgs = "; ".join(m for _, _, m in fmu.messages[-3:])
                raise RuntimeError(f"FMU refused the step at t = {k * problem.dt + j * dt:g} s: {msgs}")
        out = fmu.get()
    rows.append({"t_s": N * problem.dt, "v_mps": cyc.speed[N], "soc": out["soc"], "omega_ce": out["omega_ce"],
                 "engine_state": out["engine_state"], "fuel_g": out["fuel_mass"], "P_batt": out["P_batt"],
                 "feasible": out["feasible"], "fallback": "", "trace_miss_J": out.get("trace_miss_energy", 0.0)})
    traj = pd.DataFrame(rows)
    g2gal = problem.params.grams_to_gallons
    miles = cyc.distance_mi
    fmu_fuel = float(out["fuel_mass"])
    fmu_epack = float(out["E_chem"])
    ddp_epack = pack_energy_J(problem, ddp_sum.soc0, ddp_sum.soc_final)
    ddp_cc = charge_corrected_fuel_g(ddp_sum.fuel_g, ddp_epack)
    fmu_cc = charge_corrected_fuel_g(fmu_fuel, fmu_epack)
    ddp_soc = np.append(ddp_df["soc"].to_numpy(), ddp_sum.soc_final)
    viol = {k[len("viol_time_"):]: float(v) for k, v in out.items() if k.startswith("viol_time_") and v > 0}
    eng = traj["engine_state"].to_numpy()
    summary = ReplaySummary(
        mode=mode, h=h, soc0=s0, omega0=w0,
        ddp_soc_final=ddp_sum.soc_final, fmu_soc_final=float(out["soc"]),
        ddp_soc_depletion=ddp_sum.soc_depletion, fmu_soc_depletion=s0 - float(out["soc"]),
        ddp_fuel_g=ddp_sum.fuel_g, fmu_fuel_g=fmu_fuel,
        ddp_mpg=fuel_economy(miles, ddp_sum.fuel_g, g2gal), fmu_mpg=fuel_economy(miles, fmu_fuel, g2gal),
        ddp_pack_energy_kJ=ddp_epack / 1e3, fmu_pack_energy_kJ=fmu_epack / 1e3,
        ddp_cc_fuel_g=ddp_cc, fmu_cc_fuel_g=fmu_cc,
        ddp_cc_mpg=fuel_economy(miles, ddp_cc, g2gal), fmu_cc_mpg=fuel_economy(miles, fmu_cc, g2gal),
        max_soc_gap=float(np.max(np.abs(ddp_soc - traj["soc"].to_numpy()))),
        ddp_engine_starts=ddp_sum.engine_starts,
        fmu_engine_starts=int(np.sum((eng[1:] != 0) & (eng[:-1] == 0))),
        ddp_free_steps=ddp_sum.free_steps, ddp_wasted_steps=ddp_sum.wasted_steps,
        ddp_feasible=ddp_sum.feasible, ddp_moved_steps=ddp_sum.moved_steps,
        fallback_steps=fallbacks, fmu_violation_s=viol, fmu_violation_total_s=float(sum(viol.values())),
        fold_s=viol.get("fold", 0.0),
        ddp_no_path=() if ddp_sum.feasible else tuple(no_path_reasons(problem, ddp_df)),
        ddp_trace_miss_s=ddp_sum.trace_miss_s, ddp_trace_miss_kJ=ddp_sum.trace_miss_kJ,
        fmu_trace_miss_s=float(out.get("trace_miss_time", 0.0)),
        fmu_trace_miss_kJ=float(out.get("trace_miss_energy", 0.0)) / 1e3,
        gap_budget=gap_budget(problem, traj, ddp_sum.soc_depletion, ddp_cc, fmu_cc,
                              1.0 / (ENGINE_TO_PACK_EFFICIENCY * LHV_J_PER_G)),
    )
    return ReplayResult(traj, ddp_df, summary)
