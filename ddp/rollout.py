"""Forward pass on the mesh (thesis B.1): apply the stored policy, snap each next state."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .problem import SeparableProblem
from .solution import Solution


@dataclass(frozen=True, eq=False)
class Rollout:
    """Indices and costs along a forward pass; arrays of length ``n_steps`` (``i1``/``i2``: +1)."""

    i1: np.ndarray
    i2: np.ndarray
    u: np.ndarray
    cost: np.ndarray          # step cost incl. penalties, as the recursion booked it
    feasible: np.ndarray      # the step met every constraint
    x2_next_raw: np.ndarray   # inner state before snapping


def start_index(problem: SeparableProblem, sol: Solution, x2_0: float, x1_0: float | None) -> tuple[int, int]:
    """Nearest node to ``(x1_0, x2_0)``; without ``x1_0`` the outer node of least cost-to-go at step 0."""
    i2 = int(problem.inner_grid.snap(x2_0))
    if x1_0 is not None:
        return int(problem.outer_grid.snap(x1_0)), i2
    col = sol.c2g0.reshape(sol.n1, sol.n2)[:, i2]
    return int(np.argmin(col)), i2


def rollout(problem: SeparableProblem, sol: Solution, x2_0: float, x1_0: float | None = None) -> Rollout:
    """Forward pass from ``(x1_0, x2_0)`` (thesis B.1). Reads one outer row per step where the
    problem has the optional ``stage_row`` hook, else every step's whole stage."""
    N, n2 = sol.n_steps, sol.n2
    i1 = np.empty(N + 1, np.int64)
    i2 = np.empty(N + 1, np.int64)
    u = np.empty(N, np.int64)
    cost = np.empty(N)
    feas = np.empty(N, bool)
    raw = np.empty(N)
    i1[0], i2[0] = start_index(problem, sol, x2_0, x1_0)
    tab = problem.inner_tables()
    pen = float(problem.infeasible_cost)
    stage_row = getattr(problem, "stage_row", None)
    for k in range(N):
        a, b = i1[k], i2[k]
        st = None       # as in the solver: no stage held while the next is made (a chunk of steps)
        st, r = (stage_row(k, int(a)), 0) if stage_row is not None else (problem.stage(k), a)
        uk = int(sol.policy[k, a * n2 + b])
        u[k] = uk
        if not st.valid[r, uk]:
            cost[k], feas[k], raw[k] = pen, False, problem.inner_grid.values[b]
            i1[k + 1], i2[k + 1] = a, b
            continue
        x2n, ok = problem.inner_numpy(st.aux[r, uk][None, :], problem.inner_grid.values[b:b + 1], tab[b][None, :])
        x2n, ok = float(x2n[0]), bool(ok[0])
        f = bool(st.feasible[r, uk]) and ok
        cost[k] = st.cost[r, uk] + (0.0 if f else pen)
        feas[k], raw[k] = f, x2n
        i1[k + 1] = st.next1[r, uk]
        i2[k + 1] = int(problem.inner_grid.snap(x2n))
    return Rollout(i1, i2, u, cost, feas, raw)
