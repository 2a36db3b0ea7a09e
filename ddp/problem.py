"""The interface between the generic DDP and a problem (knows nothing about vehicles).

The state is a 2-D mesh ``x = i1 * n2 + i2`` (outer-major, as A.9). The transition is
*separable*, as in DynaProg's split between what depends on the inputs and the disturbance and
what depends on the state:

- the **outer** part depends on ``(i1, u, k)`` only and is given as arrays per step
  (:class:`Stage`): the step cost, the next outer index, a feasibility flag, a validity flag
  and a few auxiliary numbers handed to the inner part;
- the **inner** part maps ``(aux, x2)`` to ``(x2_next, ok)``; it is given twice, as a NumPy
  function over arrays and as a numba function over one row of the inner mesh, which must
  compute the same numbers.

The total cost of state ``x`` and input ``u`` at step ``k`` is

``penalty`` where ``valid`` is False (exactly; no cost-to-go), else
``(cost + penalty * (not (feasible and ok))) + C2G[k+1][next1, snap(x2_next)]``.

A problem whose ``interpolation`` attribute is true is solved with the cost-to-go read by
:mod:`ddp.interp`'s feasibility-safe linear rule in the inner state, and in the outer state
between ``next1`` and ``next1 + 1`` with the stage's weight ``next1_w``.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Protocol

import numpy as np

from .grid import Grid


@dataclass(frozen=True, eq=False)
class Stage:
    """Outer part of one step, arrays of shape ``(n1, n_u)`` (``aux``: ``(n1, n_u, n_aux)``)."""

    cost: np.ndarray
    feasible: np.ndarray
    valid: np.ndarray
    next1: np.ndarray
    aux: np.ndarray
    next1_w: np.ndarray | None = None    # with interpolation: weight of outer node next1 + 1
    level1: np.ndarray | None = None     # with interpolation: continuous violation (<= 0: met) of
                                         # the outer constraints that ``feasible`` leaves out

    def check(self, n1: int, n_u: int, n1_max: int) -> None:
        for name in ("cost", "feasible", "valid", "next1"):
            a = getattr(self, name)
            if a.shape != (n1, n_u):
                raise ValueError(f"Stage.{name}: expected shape {(n1, n_u)}, got {a.shape}")
        if self.aux.ndim != 3 or self.aux.shape[:2] != (n1, n_u):
            raise ValueError(f"Stage.aux: expected shape {(n1, n_u, 'n_aux')}, got {self.aux.shape}")
        if not np.all(np.isfinite(self.cost)) or not np.all(np.isfinite(self.aux)):
            raise ValueError("Stage.cost/aux: non-finite values would leak into the cost-to-go")
        if self.next1.min() < 0 or self.next1.max() >= n1_max:
            raise ValueError("Stage.next1: outer index out of range")
        if self.level1 is not None and (self.level1.shape != (n1, n_u) or np.isnan(self.level1).any()):
            raise ValueError(f"Stage.level1: expected non-NaN values of shape {(n1, n_u)}")
        if self.next1_w is not None:
            w = self.next1_w
            if w.shape != (n1, n_u) or not np.all((w >= 0) & (w <= 1)):
                raise ValueError(f"Stage.next1_w: expected weights in [0, 1] of shape {(n1, n_u)}")
            if np.any((w > 0) & (self.next1 >= n1_max - 1)):
                raise ValueError("Stage.next1_w: a weight on the last outer node's upper neighbour")


class SeparableProblem(Protocol):
    """What :func:`ddp.solve` needs from a problem."""

    outer_grid: Grid
    inner_grid: Grid
    n_inputs: int
    n_steps: int               # decision steps; the cost-to-go has n_steps + 1 columns
    infeasible_cost: float

    def stage(self, k: int) -> Stage: ...

    def inner_tables(self) -> np.ndarray:
        """Per-inner-node constants, shape ``(n2, n_tab)``, passed to the inner functions."""
        ...

    inner_numpy: Callable       # (aux (..., n_aux), x2 (...), tab (..., n_tab)) -> (x2_next, ok)
    inner_numba: Callable       # numba njit: (aux_u, x2vals, tab.T, out_x2n, out_ok) for one (i1, u), all inner nodes

    def terminal_cost(self) -> np.ndarray:
        """Cost at the last sample per state, shape ``(n1 * n2,)``."""
        ...

    def metadata(self) -> dict: ...
