"""The numba kernels keep, per outer node, the runs of inner nodes that a later input may still
improve; when a run splits in several, the runs after it must survive. A one-outer-node problem
with a rough terminal cost and many inputs of random cost and inflow makes runs split at every
input; the numba engine must then give the NumPy engine's policy and cost-to-go, which evaluates
every pair."""
import numba
import numpy as np
import pytest

from ddp import Grid, Stage, solve

NU = 40


def _inner_numpy(aux, x2, tab):
    nxt = x2 + aux[..., 0]
    return nxt, (nxt >= 0.0) & (nxt <= 1.0)


@numba.njit
def _inner_numba(aux_u, x2, tab_t, lo, hi, out_next, out_ok):
    for i in range(lo, hi):
        nxt = x2[i] + aux_u[0]
        out_next[i] = nxt
        out_ok[i] = nxt >= 0.0 and nxt <= 1.0


class Rough:
    """One outer node, ``NU`` inputs of random step cost moving the inner state by a random
    amount, a terminal cost that jumps from node to node."""

    infeasible_cost = 1e6
    level_set = False
    inner_numpy = staticmethod(_inner_numpy)
    inner_numba = staticmethod(_inner_numba)

    def __init__(self, seed: int, n2: int = 301, n_steps: int = 2):
        self.rng = np.random.default_rng(seed)
        self.outer_grid = Grid.from_values(np.array([0.0]))
        self.inner_grid = Grid.from_values(np.linspace(0.0, 1.0, n2))
        self.n_inputs, self.n_steps = NU, n_steps
        self.costs = self.rng.uniform(0.0, 1.0, (n_steps, 1, NU))
        self.moves = self.rng.uniform(-0.3, 0.3, (n_steps, 1, NU, 1))
        self.term = self.rng.uniform(0.0, 2.0, n2)

    def stage(self, k: int) -> Stage:
        return Stage(cost=self.costs[k].copy(), feasible=np.ones((1, NU), bool), valid=np.ones((1, NU), bool),
                     next1=np.zeros((1, NU), np.int64), aux=self.moves[k].copy())

    def inner_tables(self) -> np.ndarray:
        return np.zeros((len(self.inner_grid), 1))

    def terminal_cost(self) -> np.ndarray:
        return self.term.copy()

    def metadata(self) -> dict:
        return {"problem": "rough"}


@pytest.mark.parametrize("seed", range(6))
def test_split_runs_keep_the_runs_after_them(seed):
    fast = solve(Rough(seed), store_all_c2g=True)
    full = solve(Rough(seed), engine="numpy", store_all_c2g=True)
    assert np.array_equal(fast.policy, full.policy)
    assert np.array_equal(np.asarray(fast.c2g), np.asarray(full.c2g))


LO, HI = 0.2, 0.8


def _level_numpy(aux, x2, tab):
    nxt = x2 + aux[..., 0]
    g = np.maximum(np.maximum(LO - x2, x2 - HI), np.maximum(LO - nxt, nxt - HI))
    return nxt, np.ones(np.shape(nxt), bool), g


@numba.njit
def _level_numba(aux_u, x2, tab_t, lo, hi, out_next, out_ok, out_g):
    for i in range(lo, hi):
        s = x2[i]
        nxt = s + aux_u[0]
        out_next[i] = nxt
        out_ok[i] = True
        out_g[i] = max(max(LO - s, s - HI), max(LO - nxt, nxt - HI))


class RoughLevel(Rough):
    """:class:`Rough` under the level-set rule: the inner state's limits ``[LO, HI]`` as a
    continuous violation, so that infeasible nodes (beyond the limits) and feasible ones mix."""

    level_set = True
    inner_numpy_level = staticmethod(_level_numpy)
    inner_numba_level = staticmethod(_level_numba)

    def terminal_level(self) -> np.ndarray:
        x = self.inner_grid.values
        return np.maximum(LO - x, x - HI)


@pytest.mark.parametrize("seed", range(6))
def test_split_runs_keep_the_runs_after_them_level_set(seed):
    fast = solve(RoughLevel(seed), store_all_c2g=True)
    full = solve(RoughLevel(seed), engine="numpy", store_all_c2g=True)
    assert np.array_equal(fast.policy, full.policy)
    assert np.array_equal(np.asarray(fast.c2g), np.asarray(full.c2g))
    assert np.array_equal(np.asarray(fast.level), np.asarray(full.level))
