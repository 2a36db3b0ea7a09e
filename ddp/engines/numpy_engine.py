"""The thesis's method: each partition of the mesh as arrays of (states, inputs) (thesis 4.1)."""
from __future__ import annotations

import numpy as np

from ..grid import Grid
from ..interp import better, inner_weights, lookup
from ..problem import Stage


def step_numpy(stage: Stage, inner_grid: Grid, inner_numpy, tab: np.ndarray, c2g_next: np.ndarray,
               penalty: float, lo: int, hi: int, out_c2g: np.ndarray, out_pol: np.ndarray) -> None:
    """Minimise over inputs for flat states ``lo..hi-1``; write their cost-to-go and arg-min."""
    n2 = len(inner_grid)
    x = np.arange(lo, hi)
    i1, i2 = x // n2, x % n2
    cost = stage.cost[i1]                      # (P, U)
    feas = stage.feasible[i1]
    valid = stage.valid[i1]
    nxt1 = stage.next1[i1]
    x2 = inner_grid.values[i2][:, None]
    x2n, ok = inner_numpy(stage.aux[i1], x2, tab[i2][:, None, :])
    j = inner_grid.snap(x2n)
    pen = np.where(feas & ok, 0.0, penalty)
    total = (cost + pen) + c2g_next[nxt1 * n2 + j]
    total = np.where(valid, total, penalty)
    arg = np.argmin(total, axis=1)             # ties: lowest input index, as MATLAB's min
    out_pol[lo:hi] = arg
    out_c2g[lo:hi] = np.take_along_axis(total, arg[:, None], axis=1)[:, 0]


def step_numpy_level(stage: Stage, inner_grid: Grid, inner_level, tab: np.ndarray, J_next: np.ndarray,
                     L_next: np.ndarray, lo: int, hi: int, out_J: np.ndarray, out_L: np.ndarray,
                     out_pol: np.ndarray) -> None:
    """The level-set step (:mod:`ddp.interp`) for flat states ``lo..hi-1``: cost-to-go ``J``,
    level ``L`` and arg-min, the next values read by interpolation."""
    n2 = len(inner_grid)
    x = np.arange(lo, hi)
    i1, i2 = x // n2, x % n2
    x2n, ok, g = inner_level(stage.aux[i1], inner_grid.values[i2][:, None], tab[i2][:, None, :])
    lo2, t2 = inner_weights(inner_grid, x2n)
    nxt1 = stage.next1[i1]
    w1 = None if stage.next1_w is None else stage.next1_w[i1]
    hard = ~(stage.valid[i1] & stage.feasible[i1] & ok)
    if stage.level1 is not None:
        g = np.maximum(g, stage.level1[i1])
    Lc = np.where(hard, np.inf, np.maximum(g, lookup(L_next, n2, nxt1, w1, lo2, t2)))
    Jc = np.where(hard, np.inf, stage.cost[i1] + lookup(J_next, n2, nxt1, w1, lo2, t2))
    bl, bj = np.full(len(x), np.inf), np.full(len(x), np.inf)
    arg = np.zeros(len(x), np.int64)
    for u in range(Lc.shape[1]):            # in input order, so ties keep the lower input
        take = better(Lc[:, u], Jc[:, u], bl, bj)
        bl, bj, arg = np.where(take, Lc[:, u], bl), np.where(take, Jc[:, u], bj), np.where(take, u, arg)
    out_J[lo:hi], out_L[lo:hi], out_pol[lo:hi] = bj, bl, arg
