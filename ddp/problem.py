"""The interface between the generic DDP and a problem (knows nothing about vehicles).

The state is a 2-D mesh ``x = i1 * n2 + i2`` (outer-major, as A.9). The transition is
*separable*, as in DynaProg's split between what depends on the inputs and the disturbance and
what depends on the state:

- the **outer** part depends on ``(i1, u, k)`` only and is given as arrays per step
  (:class:`Stage`): the step cost, the next outer index, a feasibility flag, a validity flag
  and a few auxiliary numbers handed to the inner part;
- the **inner** part maps ``(aux, x2)`` to ``(x2_next, ok)``; it is given twice, as a NumPy
  function over arrays and as a numba function over a run ``lo..hi-1`` of the inner mesh for one
  ``(i1, u)``, which must compute the same numbers.

The total cost of state ``x`` and input ``u`` at step ``k`` is

``penalty`` where ``valid`` is False (exactly; no cost-to-go), else
``(cost + penalty * (not (feasible and ok))) + C2G[k+1][next1, snap(x2_next)]``.

A problem whose ``level_set`` attribute is true is solved with the cost-to-go read by
:mod:`ddp.interp`'s feasibility-safe linear rule in the inner state, and in the outer state
between ``next1`` and ``next1 + 1`` with the stage's weight ``next1_w``; it then provides the
level hooks of :class:`SeparableProblem` too. :func:`check_problem` checks a problem against
this contract before a solve.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from .grid import Grid


def _all_finite(a: np.ndarray) -> bool:
    """Every value finite (NaN makes the least value NaN): two reductions, no temporary array."""
    return a.size == 0 or bool(np.isfinite(a.min()) and np.isfinite(a.max()))


def _any_nan(a: np.ndarray) -> bool:
    """Some value NaN (then the least value is NaN)."""
    return a.size > 0 and bool(np.isnan(a.min()))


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
    rise2: np.ndarray | None = None      # optional, with interpolation: an upper bound of
                                         # ``x2_next - x2`` over every inner node where the inner
                                         # part is ok (lets the kernel bound a node's cost locally);
                                         # (n1, n_u), or (n1, n_u, n_b): one per band of inner nodes
    rise2_band: int | None = None        # with a 3-D rise2: inner nodes per band (band b: nodes
                                         # b * rise2_band up to (b + 1) * rise2_band - 1)

    def check(self, n1: int, n_u: int, n1_max: int, n2: int | None = None) -> None:
        for name in ("cost", "feasible", "valid", "next1"):
            a = getattr(self, name)
            if a.shape != (n1, n_u):
                raise ValueError(f"Stage.{name}: expected shape {(n1, n_u)}, got {a.shape}")
        if self.aux.ndim != 3 or self.aux.shape[:2] != (n1, n_u):
            raise ValueError(f"Stage.aux: expected shape {(n1, n_u, 'n_aux')}, got {self.aux.shape}")
        if not (_all_finite(self.cost) and _all_finite(self.aux)):
            raise ValueError("Stage.cost/aux: non-finite values would leak into the cost-to-go")
        if self.next1.min() < 0 or self.next1.max() >= n1_max:
            raise ValueError("Stage.next1: outer index out of range")
        if self.level1 is not None and (self.level1.shape != (n1, n_u) or _any_nan(self.level1)):
            raise ValueError(f"Stage.level1: expected non-NaN values of shape {(n1, n_u)}")
        if self.rise2 is not None:
            banded = self.rise2.ndim == 3
            if self.rise2.shape[:2] != (n1, n_u) or self.rise2.ndim not in (2, 3) or _any_nan(self.rise2):
                raise ValueError(f"Stage.rise2: expected non-NaN values of shape {(n1, n_u)} or {(n1, n_u, 'n_b')}")
            if banded != (self.rise2_band is not None) or (banded and not (
                    isinstance(self.rise2_band, (int, np.integer)) and self.rise2_band > 0)):
                raise ValueError(f"Stage.rise2_band: expected a positive number of inner nodes per band with a "
                                 f"3-D rise2 and None with a 2-D one, got {self.rise2_band!r}")
            if banded and n2 is not None and self.rise2.shape[2] != -(-n2 // self.rise2_band):
                raise ValueError(f"Stage.rise2: {self.rise2.shape[2]} bands of {self.rise2_band} nodes, but "
                                 f"{n2} inner nodes need {-(-n2 // self.rise2_band)}")
        if self.next1_w is not None:
            w = self.next1_w
            if w.shape != (n1, n_u) or not np.all((w >= 0) & (w <= 1)):
                raise ValueError(f"Stage.next1_w: expected weights in [0, 1] of shape {(n1, n_u)}")
            if np.any((w > 0) & (self.next1 >= n1_max - 1)):
                raise ValueError("Stage.next1_w: a weight on the last outer node's upper neighbour")


class SeparableProblem(Protocol):
    """What :func:`ddp.solve` needs from a problem (run :func:`check_problem` on a new one)."""

    outer_grid: Grid
    inner_grid: Grid
    n_inputs: int
    n_steps: int               # decision steps; the cost-to-go has n_steps + 1 columns
    infeasible_cost: float
    level_set: bool            # True: solve by the level-set rule (ddp.interp), with the hooks below

    def stage(self, k: int) -> Stage: ...

    def inner_tables(self) -> np.ndarray:
        """Per-inner-node constants, shape ``(n2, n_tab)``, passed to the inner functions."""
        ...

    inner_numpy: Callable       # (aux (..., n_aux), x2 (...), tab (..., n_tab)) -> (x2_next, ok)
    inner_numba: Callable       # numba njit: (aux_u, x2vals, tab.T, lo, hi, out_x2n, out_ok) fills nodes lo..hi-1

    def terminal_cost(self) -> np.ndarray:
        """Cost at the last sample per state, shape ``(n1 * n2,)``."""
        ...

    def metadata(self) -> dict: ...

    # -- only where level_set is True ---------------------------------------------------------
    inner_numpy_level: Callable  # (aux, x2, tab) -> (x2_next, ok, g): g <= 0 where the inner constraints hold
    inner_numba_level: Callable  # numba njit: (aux_u, x2vals, tab.T, lo, hi, out_x2n, out_ok, out_g)

    def terminal_level(self) -> np.ndarray:
        """Level at the last sample per state (``<= 0``: feasible), shape ``(n1 * n2,)``."""
        ...

    # optional: the stage of one outer node, a Stage of arrays (1, n_u) equal to stage(k)'s row
    # i1 (a forward pass reads one row per step); checked by check_problem.
    #   def stage_row(self, k: int, i1: int) -> Stage
    # optional, where level_set is True: per inner node, a lower bound of the inner level ``g``
    # under every input (lets the numba kernel leave a node whose level is at it); checked by
    # check_problem.  def inner_level_floor(self) -> np.ndarray: (n2,)
    # optional, where level_set is True: a lower limit ``lo`` of the inner state whose shortfall
    # the inner level includes, ``g >= lo - x2_next`` for every pair (with a stage's rise2 it
    # bounds a node's level from below); checked by check_problem.  def inner_level_low(self) -> float


class ProblemError(ValueError):
    """A problem does not meet the :class:`SeparableProblem` contract; the message says where."""


def check_problem(problem, steps: tuple[int, ...] | None = None) -> None:
    """Check ``problem`` against the contract of :class:`SeparableProblem`, like scikit-learn's
    ``check_estimator``: attributes and their types, grids, the stages of ``steps`` (default: the
    first and the last), the inner functions' shapes, finiteness, and that the NumPy and numba
    inner functions agree on every inner node. Raises :class:`ProblemError` naming what is wrong.
    """
    for name in ("outer_grid", "inner_grid", "n_inputs", "n_steps", "infeasible_cost", "level_set",
                 "stage", "inner_tables", "inner_numpy", "inner_numba", "terminal_cost", "metadata"):
        if not hasattr(problem, name):
            raise ProblemError(f"problem has no attribute {name!r}")
    for name in ("outer_grid", "inner_grid"):
        if not isinstance(getattr(problem, name), Grid):
            raise ProblemError(f"problem.{name}: expected a ddp.Grid")
    for name in ("n_inputs", "n_steps"):
        v = getattr(problem, name)
        if not (isinstance(v, (int, np.integer)) and v >= 1):
            raise ProblemError(f"problem.{name}: expected a positive integer, got {v!r}")
    pen = problem.infeasible_cost
    if not (np.isfinite(pen) and pen > 0):
        raise ProblemError(f"problem.infeasible_cost: expected a positive finite number, got {pen!r}")
    level = bool(problem.level_set)
    if level:
        for name in ("inner_numpy_level", "inner_numba_level", "terminal_level"):
            if not hasattr(problem, name):
                raise ProblemError(f"problem.level_set is True but problem has no {name!r}")
    n1, n2, nu = len(problem.outer_grid), len(problem.inner_grid), int(problem.n_inputs)
    tab = np.ascontiguousarray(problem.inner_tables(), dtype=np.float64)
    if tab.ndim != 2 or tab.shape[0] != n2:
        raise ProblemError(f"problem.inner_tables(): expected shape ({n2}, n_tab), got {tab.shape}")
    for name in ("terminal_cost",) + (("terminal_level",) if level else ()):
        a = np.asarray(getattr(problem, name)())
        if a.shape != (n1 * n2,) or np.isnan(a).any():
            raise ProblemError(f"problem.{name}(): expected {n1 * n2} non-NaN values, got shape {a.shape}")
    x2 = np.asarray(problem.inner_grid.values)
    for k in (0, problem.n_steps - 1) if steps is None else steps:
        st = problem.stage(k)
        if not isinstance(st, Stage):
            raise ProblemError(f"problem.stage({k}): expected a ddp.Stage, got {type(st).__name__}")
        try:
            st.check(n1, nu, n1, n2)
        except ValueError as e:
            raise ProblemError(f"problem.stage({k}): {e}") from None
        if st.next1_w is not None and not level:
            raise ProblemError(f"problem.stage({k}): next1_w given, but level_set is False")
        for i1, u in ((0, 0), (n1 - 1, nu - 1), (n1 // 2, nu // 2)):
            aux = np.ascontiguousarray(st.aux[i1, u], dtype=np.float64)
            x_np, ok_np = problem.inner_numpy(aux[None, :], x2, tab)[:2]
            x_nb, ok_nb = np.empty(n2), np.empty(n2, np.bool_)
            problem.inner_numba(aux, x2, np.ascontiguousarray(tab.T), 0, n2, x_nb, ok_nb)
            if np.shape(x_np) != (n2,) or np.isnan(x_np).any():
                raise ProblemError(f"problem.inner_numpy at step {k}, node {i1}, input {u}: expected {n2} "
                                   f"non-NaN next states, got shape {np.shape(x_np)}")
            if not (np.array_equal(x_np, x_nb) and np.array_equal(np.asarray(ok_np, bool), ok_nb)):
                bad = int(np.flatnonzero((x_np != x_nb) | (np.asarray(ok_np, bool) != ok_nb))[0])
                raise ProblemError(f"inner_numpy and inner_numba disagree at step {k}, node {i1}, input {u}, "
                                   f"inner node {bad}: {x_np[bad]!r}/{bool(ok_np[bad])} against "
                                   f"{x_nb[bad]!r}/{bool(ok_nb[bad])}")
            if level:
                x_np, ok_np, g_np = problem.inner_numpy_level(aux[None, :], x2, tab)
                x_nb, ok_nb, g_nb = np.empty(n2), np.empty(n2, np.bool_), np.empty(n2)
                problem.inner_numba_level(aux, x2, np.ascontiguousarray(tab.T), 0, n2, x_nb, ok_nb, g_nb)
                if not (np.array_equal(x_np, x_nb) and np.array_equal(np.asarray(ok_np, bool), ok_nb)
                        and np.array_equal(g_np, g_nb)):
                    raise ProblemError(f"inner_numpy_level and inner_numba_level disagree at step {k}, "
                                       f"node {i1}, input {u}")
        floor = getattr(problem, "inner_level_floor", None) if level else None
        low = getattr(problem, "inner_level_low", None) if level else None
        f2 = lo2 = None
        if floor is not None:
            f2 = np.asarray(floor())
            if f2.shape != (n2,) or np.isnan(f2).any():
                raise ProblemError(f"problem.inner_level_floor(): expected {n2} non-NaN values, got shape {f2.shape}")
        if low is not None:
            lo2 = low()
            if not isinstance(lo2, (float, int, np.floating, np.integer)) or np.isnan(lo2):
                raise ProblemError(f"problem.inner_level_low(): expected a number, got {lo2!r}")
        for i1 in sorted({0, n1 // 2, n1 - 1}) if f2 is not None or lo2 is not None else ():
            x_np, ok_np, g_np = problem.inner_numpy_level(st.aux[i1, :, None, :], x2[None, :], tab[None])
            ok_np = np.asarray(ok_np, bool)
            if f2 is not None and (under := ok_np & (g_np < f2[None, :])).any():
                u, i2 = (int(v[0]) for v in np.nonzero(under))
                raise ProblemError(f"problem.inner_level_floor() at inner node {i2}: {f2[i2]!r}, but input {u} "
                                   f"at step {k}, node {i1} gives the level {g_np[u, i2]!r}")
            if lo2 is not None and (under := ok_np & (g_np < lo2 - x_np)).any():
                u, i2 = (int(v[0]) for v in np.nonzero(under))
                raise ProblemError(f"problem.inner_level_low(): {lo2!r}, but input {u} at step {k}, node {i1}, "
                                   f"inner node {i2} gives the level {g_np[u, i2]!r} at the next state "
                                   f"{x_np[u, i2]!r}")
        if st.rise2 is not None:
            # the rise bound must hold on every inner node where the inner part is ok: every input
            # of the first, middle and last outer node
            for i1 in sorted({0, n1 // 2, n1 - 1}):
                x_np, ok_np = problem.inner_numpy(st.aux[i1, :, None, :], x2[None, :], tab[None])[:2]
                if st.rise2.ndim == 2:
                    lim = np.broadcast_to(st.rise2[i1, :, None], x_np.shape)
                else:
                    lim = st.rise2[i1][:, np.arange(len(x2)) // st.rise2_band]
                over = np.asarray(ok_np, bool) & (x_np - x2[None, :] > lim)
                if over.any():
                    u, i2 = (int(v[0]) for v in np.nonzero(over))
                    raise ProblemError(f"problem.stage({k}).rise2 at node {i1}, input {u}: {lim[u, i2]!r}, "
                                       f"but inner node {i2} rises by {x_np[u, i2] - x2[i2]!r}")
        stage_row = getattr(problem, "stage_row", None)
        for i1 in sorted({0, n1 // 2, n1 - 1}) if stage_row is not None else ():
            row = stage_row(k, i1)
            if row.rise2_band != st.rise2_band:
                raise ProblemError(f"problem.stage_row({k}, {i1}).rise2_band differs from problem.stage({k}).rise2_band")
            for name in ("cost", "feasible", "valid", "next1", "aux", "next1_w", "level1", "rise2"):
                a, b = getattr(row, name), getattr(st, name)
                if (a is None) != (b is None) or (b is not None and not np.array_equal(a, b[i1:i1 + 1])):
                    raise ProblemError(f"problem.stage_row({k}, {i1}).{name} differs from problem.stage({k}).{name}[{i1}]")
