"""The DDP's prediction: the forward pass on the mesh as a DataFrame plus B.1's summary
(formulation §7, "Forward pass" and "Summary"). :func:`predict` is the one entry point: it picks
the forward pass the problem's formulation calls for."""
from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
import pandas as pd

from ddp import Solution, rollout

from ..model.params import mpg
from ..model.powertrain import CASE_NAMES, OFF2OFF, OFF2ON
from .problem import NO_SOLUTION, TRACE_MISS_COST, PHEVProblem


@dataclass(frozen=True)
class Prediction:
    """What the DDP predicts for one start state: the summary of its forward pass (B.1).

    Attributes
    ----------
    soc0, omega0 : the start state (SOC, engine speed in rad/s; 0 = off)
    soc_final, soc_depletion : SOC at the end of the cycle, and ``soc0 - soc_final``
    fuel_gal, fuel_g : the fuel the path burns (US gal, g); never the infeasibility cost, which
        is in ``penalty_gal``, nor the trace-miss charge
    distance_mi : the cycle's distance (mi)
    mpg : ``distance_mi / fuel_gal`` of the path (``inf`` without fuel); only a fuel economy
        where ``feasible``
    feasible : the path violates nothing (no infeasibility cost booked, A.1, B.1)
    engine_starts : OFF2ON steps
    free_steps, wasted_steps : steps whose SOC change the mesh hides (formulation §10)
    infeasible_steps : steps that violate a constraint
    penalty_gal : the infeasibility cost booked along the path, ``infeasible_steps`` times
        :data:`~phev_cosim.dp.problem.INFEASIBLE_COST` (the recursion's; not fuel)
    moved_steps : steps of an interpolating forward pass whose engine speed was moved to the
        nearest node with a feasible input
    trace_miss_s, trace_miss_kJ : steps (s) with a wheel-torque shortfall, and its wheel energy
    """

    soc0: float
    omega0: float
    soc_final: float
    soc_depletion: float
    fuel_gal: float
    fuel_g: float
    distance_mi: float
    mpg: float
    feasible: bool
    engine_starts: int
    free_steps: int
    wasted_steps: int
    infeasible_steps: int
    penalty_gal: float = 0.0
    moved_steps: int = 0
    trace_miss_s: float = 0.0
    trace_miss_kJ: float = 0.0

    def to_dict(self) -> dict:
        return asdict(self)


def forward_pass(problem: PHEVProblem, sol: Solution, soc0: float,
                 omega0: float | None = None) -> tuple[pd.DataFrame, Prediction]:
    """Apply the stored policy from ``(omega0, soc0)`` (``omega0=None``: the best engine speed).

    Returns one row per decision step (signals at the step's start node ``node_w``, the model's
    raw ``soc_next`` and the snapped one) and the summary of B.1 (:class:`Prediction`).
    :func:`predict` chooses between this and the interpolating DDP's forward pass.
    """
    r = rollout(problem, sol, soc0, omega0)
    N = sol.n_steps
    w = problem.outer_grid.values[r.i1]
    s = problem.inner_grid.values[r.i2]
    k = np.arange(N)
    case = problem.input_case[r.i1[:-1], r.u]
    T_e = problem.input_torque[r.i1[:-1], r.u]
    m = problem.evaluate_inputs(k, r.i1[:-1], r.u)
    sig = m.signals
    d = problem.d_soc
    delta_raw = r.x2_next_raw - s[:-1]
    same = r.i2[1:] == r.i2[:-1]
    df = pd.DataFrame({
        "t_s": k * problem.dt, "v_mps": problem.cycle.speed[:N], "a_mps2": problem.cycle.accel[:N],
        "omega_ce": w[:-1], "soc": s[:-1], "node_w": r.i1[:-1], "input": r.u, "case": [CASE_NAMES[c] for c in case],
        "T_e": T_e, "omega_s1": sig["omega_s1"], "T_mg1": sig["T_mg1"], "omega_r2": sig["omega_r2"],
        "T_mg2": sig["T_mg2"], "T_fb": sig["T_fb"], "P_miss": sig["P_miss"], "P_batt": m.P_batt, "fuel_g": m.fuel_g,
        "cost_gal": r.cost, "feasible": r.feasible, "soc_next_model": r.x2_next_raw,
        "soc_next": s[1:], "omega_ce_next": w[1:],
        "free_step": same & (delta_raw < -0.1 * d), "wasted_step": same & (delta_raw > 0.1 * d),
    })
    # the booked cost of each step without the infeasibility cost (a violating step: the model's
    # own step cost), then without the trace-miss charge: neither is fuel, both are reported apart
    booked = np.where(r.feasible, r.cost, problem.step_cost(m.fuel_g, m.miss_J))
    fuel = float(booked.sum()) - TRACE_MISS_COST * float(np.sum(m.miss_J))
    bad = int((~r.feasible).sum())
    penalty = bad * float(problem.infeasible_cost)
    miles = problem.cycle.distance_mi
    summary = Prediction(
        soc0=float(s[0]), omega0=float(w[0]), soc_final=float(s[-1]), soc_depletion=float(s[0] - s[-1]),
        fuel_gal=fuel, fuel_g=fuel / problem.params.grams_to_gallons, distance_mi=miles,
        mpg=mpg(miles, fuel), feasible=bool(fuel + penalty <= NO_SOLUTION),
        engine_starts=int(np.sum(case == OFF2ON)), free_steps=int(df["free_step"].sum()),
        wasted_steps=int(df["wasted_step"].sum()), infeasible_steps=bad, penalty_gal=penalty,
        **trace_miss_totals(df, problem.dt))
    return df, summary


def predict(problem: PHEVProblem, sol: Solution, soc0: float,
            omega0: float | None = None) -> tuple[pd.DataFrame, Prediction]:
    """The DDP's own prediction from ``soc0`` (and ``omega0``; ``None``: the best engine speed).

    With the nearest-node cost-to-go the forward pass on the mesh (:func:`forward_pass`, B.1);
    with a level-set problem the interpolating DDP's forward pass, SOC carried exactly and one
    DDP step re-chosen per step (:func:`phev_cosim.dp.policy.forward_interpolated`). Both return
    the same columns (``node_w``: the engine-speed node whose input table ``input`` indexes) and
    a :class:`Prediction` whose fields mean the same.
    """
    if problem.level_set:
        from .policy import forward_interpolated  # policy builds on this module
        return forward_interpolated(problem, sol, soc0, omega0)
    return forward_pass(problem, sol, soc0, omega0)


def trace_miss_totals(df: pd.DataFrame, dt: float) -> dict:
    """Trace-miss time (s) and wheel energy (kJ) of a forward pass (its ``P_miss`` column, W)."""
    p = df["P_miss"].to_numpy() if "P_miss" in df else np.zeros(0)
    return {"trace_miss_s": float(np.count_nonzero(p > 0) * dt), "trace_miss_kJ": float(p.sum() * dt / 1e3)}


def _runs(times: np.ndarray) -> str:
    """``[3, 4, 5, 9]`` -> ``"3-5 s, 9 s"`` (at most 6 runs, then "...")."""
    out, start, prev = [], None, None
    for t in list(times) + [None]:
        if start is None:
            start = prev = t
        elif t is not None and t == prev + 1:
            prev = t
        else:
            out.append(f"{start:g}-{prev:g} s" if prev != start else f"{start:g} s")
            start = prev = t
    return ", ".join(out[:6]) + (", ..." if len(out) > 6 else "")


def _steps(n: int) -> str:
    return f"{n} step" + ("" if n == 1 else "s")


def no_path_reasons(problem: PHEVProblem, df: pd.DataFrame) -> list[str]:
    """Why a forward pass has no feasible path: one line per violated constraint, with the
    cycle times (s) of the steps that violate it (formulation §6)."""
    from ..model.powertrain import CASE_NAMES as names
    from ..model.powertrain import DDP_CONSTRAINTS
    bad = df[~df["feasible"].astype(bool)]
    if bad.empty:
        return []
    k = np.rint(bad["t_s"].to_numpy() / problem.dt).astype(int)
    case = np.array([names.index(c) for c in bad["case"]])
    i_w = np.where(case == OFF2OFF, 0, np.maximum(problem.outer_grid.snap(bad["omega_ce"].to_numpy()), 1))
    i_w = np.where(case == OFF2ON, 0, i_w)
    m = problem.evaluate_inputs(k, i_w, bad["input"].to_numpy().astype(int))
    b = problem.params.battery
    t = bad["t_s"].to_numpy()
    lines = []
    for c in DDP_CONSTRAINTS:
        if c in ("soc", "pack_power"):
            continue
        hit = np.asarray(np.broadcast_to(m.violations[c], t.shape))
        if hit.any():
            lines.append(f"{c}: at t = {_runs(t[hit])} ({_steps(int(hit.sum()))})")
    soc, nxt = bad["soc"].to_numpy(), bad["soc_next_model"].to_numpy()
    hit = (soc < b.SOC_min) | (soc > b.SOC_max) | (nxt < b.SOC_min - 1e-12) | (nxt > b.SOC_max + 1e-12)
    if hit.any():
        lines.append(f"soc outside [{b.SOC_min:g}, {b.SOC_max:g}]: at t = {_runs(t[hit])} ({_steps(int(hit.sum()))})")
    if not lines:
        lines.append(f"{_steps(len(bad))} without a feasible continuation (level > 0) at t = {_runs(t)}")
    return lines
