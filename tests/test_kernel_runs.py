"""The numba kernels keep, per outer node, the runs of inner nodes that a later input may still
improve; when a run splits in several, the runs after it must survive. A one-outer-node problem
with a rough terminal cost and many inputs of random cost and pack power makes runs split at
every input; the numba engine must then give the NumPy engine's policy and cost-to-go (and
level), which evaluates every pair. The inner transition is the vehicle's pack step on a
constant ``V_oc`` and ``R``, a shift of the SOC by the power's current, so that no kernel is
compiled for this test alone."""
import numpy as np
import pytest

from ddp import Grid, Stage, solve
from phev_cosim.dp.pack_kernels import pack_level, pack_row
from phev_cosim.dp.problem import inner_numpy, inner_numpy_level

NU = 40
V_OC, R, DTQ = 200.0, 0.1, 3e-4          # up to 100 kW deliverable; 1000 A moves the SOC by 0.3


class Rough:
    """One outer node, ``NU`` inputs of random step cost and pack power, a terminal cost that
    jumps from node to node; SOC limits ``lo, hi`` in the pack table."""

    infeasible_cost = 1e6
    level_set = False
    inner_numpy = staticmethod(inner_numpy)
    inner_numba = staticmethod(pack_row)
    lo, hi = 0.0, 1.0

    def __init__(self, seed: int, n2: int = 301, n_steps: int = 2):
        rng = np.random.default_rng(seed)
        self.outer_grid = Grid.from_values(np.array([0.0]))
        self.inner_grid = Grid.from_values(np.linspace(0.0, 1.0, n2))
        self.n_inputs, self.n_steps = NU, n_steps
        self.costs = rng.uniform(0.0, 1.0, (n_steps, 1, NU))
        power = rng.uniform(-60e3, 60e3, (n_steps, 1, NU, 1))
        self.aux = np.concatenate([power, np.zeros_like(power)], axis=-1)      # P_batt, no drop
        self.term = rng.uniform(0.0, 2.0, n2)

    def stage(self, k: int) -> Stage:
        return Stage(cost=self.costs[k].copy(), feasible=np.ones((1, NU), bool), valid=np.ones((1, NU), bool),
                     next1=np.zeros((1, NU), np.int64), aux=self.aux[k].copy())

    def inner_tables(self) -> np.ndarray:
        n = len(self.inner_grid)
        return np.column_stack([np.full(n, V_OC), np.full(n, R), np.full(n, R), np.full(n, DTQ),
                                np.full(n, self.lo), np.full(n, self.hi)])

    def terminal_cost(self) -> np.ndarray:
        return self.term.copy()

    def metadata(self) -> dict:
        return {"problem": "rough"}


class RoughLevel(Rough):
    """:class:`Rough` under the level-set rule, with SOC limits 0.2 and 0.8 inside the mesh, so
    that infeasible nodes (beyond the limits) and feasible ones mix."""

    level_set = True
    inner_numpy_level = staticmethod(inner_numpy_level)
    inner_numba_level = staticmethod(pack_level)
    lo, hi = 0.2, 0.8

    def terminal_level(self) -> np.ndarray:
        x = self.inner_grid.values
        return np.maximum(self.lo - x, x - self.hi)


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("problem", [Rough, RoughLevel])
def test_split_runs_keep_the_runs_after_them(problem, seed):
    fast = solve(problem(seed), store_all_c2g=True)
    full = solve(problem(seed), engine="numpy", store_all_c2g=True)
    assert np.array_equal(fast.policy, full.policy)
    assert np.array_equal(np.asarray(fast.c2g), np.asarray(full.c2g))
    if problem.level_set:
        assert np.array_equal(np.asarray(fast.level), np.asarray(full.level))
