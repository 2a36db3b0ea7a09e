"""The interpolating variant's policy: one DDP step from any continuous state (formulation §7).

With an interpolated cost-to-go there is no node whose stored input must be reused: at a state
``(omega_ce, SOC)`` off the mesh the best input is the one that minimises the step's cost plus
the interpolated cost-to-go, among those whose interpolated level says "feasible" (the rule of
:mod:`ddp.interp`, as DPM's forward simulation re-optimises at the actual state). The DDP's
prediction (:func:`forward_interpolated`) follows its own continuous state this way, and the
closed-loop replay (:mod:`phev_cosim.validation.replay`) follows the FMU's.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np

from ddp import Solution
from ddp.interp import inner_weights, lookup
from ddp.steps import StepStore

from ..model.battery import pack_maps
from ..model.params import mpg
from ..model.powertrain import CASE_NAMES, OFF2ON, ON2ON
from .problem import NO_SOLUTION, PHEVProblem, inner_numpy_level

if TYPE_CHECKING:   # pandas only for the prediction: the policy FMU runs this module with NumPy alone
    import pandas as pd

    from .forward import Prediction


@dataclass(frozen=True, eq=False)
class Choice:
    """The chosen input at one state and step, with what the DDP books for it."""

    u: int
    node: int               # the engine-speed node whose input table ``u`` indexes
    omega: float            # the engine speed the step was evaluated at (0: off)
    feasible: bool          # interpolated level <= 0 (a feasible continuation exists)
    level: float
    step_ok: bool           # this step itself violates nothing (hard constraints, SOC and speed limits)
    cost_gal: float         # the step's fuel (gal)
    soc_next: float
    omega_next: float
    case: int
    T_e: float
    P_batt: float
    fuel_g: float
    signals: dict


#: the signals a prediction step reports beside the input
SIGNALS = ("omega_s1", "T_mg1", "omega_r2", "T_mg2", "T_fb", "P_miss")


def best_choice(L: np.ndarray, J: np.ndarray, keep: np.ndarray | None = None) -> int:
    """The input to take given each input's level ``L`` and cost ``J``.

    Where some input is feasible (``L <= 0``): the least cost among those, first index on ties,
    which is the choice :func:`ddp.interp.better` makes when it scans the inputs in order. Where
    none is (a state outside the feasible set, formulation §9 "Recovery"): the least level; among
    inputs tied at it, those that ``keep`` the engine's on/off state first, then the least cost,
    then the first index, so that a plant state outside the plan neither toggles the engine by
    index order nor ignores what the inputs cost.
    """
    feasible = L <= 0.0
    if feasible.any():
        return int(np.argmin(np.where(feasible, J, np.inf)))
    least = L.min()
    if not np.isfinite(least):
        return int(np.argmin(L))
    tied = L <= least
    if keep is not None and (tied & keep).any():
        tied = tied & keep
    return int(np.argmin(np.where(tied, np.where(np.isnan(J), np.inf, J), np.inf)))


class InterpolatedPolicy:
    """Choose inputs from the J and L of every step of an interpolating solution."""

    def __init__(self, problem: PHEVProblem, sol: Solution):
        if not problem.level_set:
            raise ValueError("InterpolatedPolicy: the problem does not interpolate (interpolation='nearest')")
        if sol.c2g is None or sol.level is None:
            raise ValueError("InterpolatedPolicy: the solution has no per-step J and level; "
                             "solve with store_all_c2g=True")
        self.problem, self.sol = problem, sol
        self.n2 = sol.n2
        b = problem.params.battery
        self._dtq = problem.dt / b.Q_pack

    def _tab(self, soc: float) -> np.ndarray:
        b = self.problem.params.battery
        voc, rdis, rch = pack_maps(b, np.array([soc]))
        return np.array([voc[0], rdis[0], rch[0], self._dtq, b.SOC_min, b.SOC_max])

    @cached_property
    def _kernel(self) -> Callable | None:
        """The compiled twin of :meth:`_choose_arrays` (:mod:`phev_cosim.dp.policy_kernels`), or
        None where numba is absent (the policy FMU) or the solution is not stored per step."""
        if not (isinstance(self.sol.c2g, StepStore) and isinstance(self.sol.level, StepStore)):
            return None
        try:
            from .policy_kernels import choose_row
        except ImportError:
            return None
        return choose_row

    def choose(self, k: int, omega: float, soc: float, on: bool, signals: bool = True) -> Choice:
        """Best input at step ``k`` from the state (engine ``on`` at ``omega``, ``soc``); the
        chosen input's model signals (:data:`SIGNALS`) only with ``signals`` (a replay needs
        the input alone)."""
        pr = self.problem
        row = 0
        if on:
            row = max(1, int(pr.outer_grid.snap(omega)))
            if pr.interpolation == "soc":
                # engine speed is meshed by nearest node in this mode: evaluate where the DDP did
                omega = float(pr.outer_grid.values[row])
            if not pr.speed_steps:
                row = 1                          # any running node has the same input meanings
        case, T_e, valid = pr.input_case[row], pr.input_torque[row], pr.input_valid[row]
        m = pr.mechanical_row(k, omega, on)
        drop = pr.forced_drop(m["start"])
        nxt1, w1 = pr.outer_next(m["omega_ce_next"], case)
        keep = (case == ON2ON) if on else (case != OFF2ON)
        hard0 = ~(valid & m["hard_feasible"])
        cost = pr.step_cost(m["fuel_g"], m["miss_J"])
        choose = self._choose_compiled if self._kernel is not None else self._choose_arrays
        u, bl, soc_next, g_u, hard_u = choose(k, m, drop, hard0, cost, keep, soc, nxt1, w1)
        step_ok = bool(not hard_u and max(g_u, m["speed_margin"][u]) <= 0)
        sig = pr.input_signals(k, omega, on, u, SIGNALS) if signals else {}
        w_next = float(m["omega_ce_next"][u])
        if pr.interpolation == "soc" and w_next > 0:
            w_next = float(pr.outer_grid.values[max(1, int(pr.outer_grid.snap(w_next)))])
        return Choice(u=u, node=row, omega=float(omega) if on else 0.0, feasible=bool(bl <= 0), level=float(bl), step_ok=step_ok,
                      cost_gal=float(m["fuel_g"][u] * pr.params.grams_to_gallons),
                      soc_next=float(soc_next), omega_next=w_next, case=int(case[u]),
                      T_e=float(T_e[u]), P_batt=float(m["P_batt"][u]), fuel_g=float(m["fuel_g"][u]), signals=sig)

    def _choose_arrays(self, k: int, m: dict[str, np.ndarray], drop: np.ndarray, hard0: np.ndarray, cost: np.ndarray,
                       keep: np.ndarray, soc: float, nxt1: np.ndarray, w1: np.ndarray | None) -> tuple:
        """The choice over the row's inputs in arrays: ``(u, level, soc_next, g, hard)`` of it."""
        pr = self.problem
        aux = np.stack([m["P_batt"], drop], axis=-1)
        x2n, ok, g = inner_numpy_level(aux, np.full(drop.shape, soc), self._tab(soc)[None, :])
        # the level of a choice counts the SOC limits at the step's end only: a plant state
        # already outside them adds the same violation to every input and would hide which
        # inputs recover (formulation §9, "Recovery"); inside them this changes no choice
        b = pr.params.battery
        g_next = np.maximum(b.SOC_min - x2n, x2n - b.SOC_max)
        lo2, t2 = inner_weights(pr.inner_grid, x2n)
        L = lookup(self.sol.level.step(k + 1), self.n2, nxt1, w1, lo2, t2)
        J = lookup(self.sol.c2g.step(k + 1), self.n2, nxt1, w1, lo2, t2)
        hard = hard0 | ~ok
        Lc = np.where(hard, np.inf, np.maximum(np.maximum(g_next, m["speed_margin"]), L))
        Jc = np.where(hard, np.inf, cost + J)
        u = best_choice(Lc, Jc, keep=keep)
        return u, Lc[u], x2n[u], g[u], hard[u]

    def _choose_compiled(self, k: int, m: dict[str, np.ndarray], drop: np.ndarray, hard0: np.ndarray,
                         cost: np.ndarray, keep: np.ndarray, soc: float, nxt1: np.ndarray,
                         w1: np.ndarray | None) -> tuple:
        """:meth:`_choose_arrays` by its compiled twin (the same numbers)."""
        g = self.problem.inner_grid
        pack = np.concatenate(([soc], self._tab(soc)))
        J, J1, J2, Jq = self.sol.c2g.coded(k + 1)
        L, L1, L2, Lq = self.sol.level.coded(k + 1)
        blend = w1 is not None
        u, bl, soc_next, g_u, hard_u = self._kernel(
            m["P_batt"], drop, hard0, m["speed_margin"], cost, keep, True, nxt1,
            w1 if blend else np.zeros(len(drop)), blend, pack, g.values, g.uniform, g.x0, g.dx if g.dx else 1.0,
            self.sol.n1, self.n2, np.asarray(J), J1, J2, Jq, np.asarray(L), L1, L2, Lq)
        return int(u), float(bl), float(soc_next), float(g_u), bool(hard_u)

    def choose_with_fallback(self, k: int, omega: float, soc: float, on: bool,
                             signals: bool = True) -> tuple[Choice, str]:
        """:meth:`choose`, or, when no input has a feasible continuation from the plant's state,
        the choice at the nearest engine-speed node (in the same on/off state) that has one.

        The plant's engine speed drifts off the mesh while the DDP's snaps (formulation §9, gap cause 2);
        the fallback keeps the engine's state, so it never toggles the engine by itself. SOC
        needs no search: it is carried exactly. Returns the choice and the reason ("" if none).
        """
        c = self.choose(k, omega, soc, on, signals)
        if c.feasible or not on:
            return c, ""
        nodes = self.problem.outer_grid.values[1:]
        for w in nodes[np.argsort(np.abs(nodes - omega), kind="stable")]:
            alt = self.choose(k, float(w), soc, True, signals)
            if alt.feasible:
                return alt, f"no feasible input at {omega:.1f} rad/s; used the node at {w:.1f} rad/s"
        return c, f"no feasible input at any engine speed (least violation {c.level:.3g} chosen)"

    def start_omega(self, soc0: float) -> float:
        """The engine-speed node (0 = off) with the best step-0 value at ``soc0`` (B.1)."""
        pr, n1 = self.problem, self.sol.n1
        lo2, t2 = inner_weights(pr.inner_grid, np.full(n1, soc0))
        rows = np.arange(n1)
        L = lookup(self.sol.level.step(0), self.n2, rows, None, lo2, t2)
        J = lookup(self.sol.c2g.step(0), self.n2, rows, None, lo2, t2)
        return float(pr.outer_grid.values[best_choice(L, J)])


def forward_interpolated(problem: PHEVProblem, sol: Solution, soc0: float,
                         omega0: float | None = None) -> tuple[pd.DataFrame, Prediction]:
    """The interpolating DDP's prediction: its own continuous state, the input re-chosen each step.

    Same columns and :class:`~phev_cosim.dp.forward.Prediction` as :func:`phev_cosim.dp.forward.forward_pass` (``free_step`` and
    ``wasted_step`` are always False: nothing is snapped), plus ``fallback`` per step and
    ``moved_steps``: steps at which the engine speed was moved to the nearest node with a
    feasible input (:meth:`InterpolatedPolicy.choose_with_fallback`). ``node_w`` is the node of
    the choice (after a fallback, the node it used); with a drifting engine speed every running
    node has the same inputs and it is 1 for a running engine. Use
    :func:`phev_cosim.dp.forward.predict`, which picks this or the mesh's forward pass.
    """
    import pandas as pd

    from .forward import Prediction, trace_miss_totals
    pol = InterpolatedPolicy(problem, sol)
    w = pol.start_omega(soc0) if omega0 is None else float(omega0)
    s, on = float(soc0), w > 0
    rows, path, infeasible, moved = [], [], 0, 0
    pen = problem.infeasible_cost
    for k in range(sol.n_steps):
        # as the replay: if the continuous engine speed has left the feasible set (by less than a
        # cell, where a hard limit is resolved to the nearest node), continue from the nearest
        # engine-speed node that has a feasible input; counted in the summary
        c, reason = pol.choose_with_fallback(k, w, s, on, signals=False)
        moved += bool(reason) and c.feasible
        # what the prediction does at this step, not what the interpolated level expects of its
        # future (a start node next to the feasible set's boundary can read a level just above
        # 0 and still be followed by a path that violates nothing)
        step_ok = c.step_ok
        infeasible += not step_ok
        rows.append({
            "t_s": k * problem.dt, "v_mps": problem.cycle.speed[k], "a_mps2": problem.cycle.accel[k],
            "omega_ce": w, "soc": s, "node_w": c.node, "input": c.u, "case": CASE_NAMES[c.case], "T_e": c.T_e,
            "P_batt": c.P_batt, "fuel_g": c.fuel_g,
            "cost_gal": c.cost_gal + (0.0 if step_ok else pen), "feasible": step_ok, "level": c.level,
            "soc_next_model": c.soc_next, "soc_next": c.soc_next, "omega_ce_next": c.omega_next,
            "free_step": False, "wasted_step": False, "fallback": reason,
        })
        path.append((k, c.omega, on, c.u))
        on = c.case in (ON2ON, OFF2ON)
        w, s = (c.omega_next if on else 0.0), c.soc_next
    df = pd.DataFrame(rows)
    # the chosen inputs' signals along the path in one go (as one model call per step would give)
    sig = problem.input_signals_along(*(np.array(x) for x in zip(*path)), SIGNALS) if path else \
        {name: np.zeros(0) for name in SIGNALS}
    at = df.columns.get_loc("T_e") + 1
    for i, name in enumerate(SIGNALS):
        df.insert(at + i, name, sig[name])
    fuel_g = float(df["fuel_g"].sum())
    fuel = fuel_g * problem.params.grams_to_gallons
    miles = problem.cycle.distance_mi
    summary = Prediction(
        soc0=float(soc0), omega0=float(df["omega_ce"].iloc[0]), soc_final=s, soc_depletion=float(soc0) - s,
        fuel_gal=fuel, fuel_g=fuel_g, distance_mi=miles, mpg=mpg(miles, fuel),
        feasible=bool(infeasible == 0 and fuel <= NO_SOLUTION), engine_starts=int((df["case"] == "OFF2ON").sum()),
        free_steps=0, wasted_steps=0, infeasible_steps=infeasible, penalty_gal=infeasible * pen,
        moved_steps=moved, **trace_miss_totals(df, problem.dt))
    return df, summary
