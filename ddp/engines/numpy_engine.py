"""The thesis's method: each partition of the mesh as arrays of (states, inputs) (thesis 4.1)."""
from __future__ import annotations

import numpy as np

from ..grid import Grid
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
