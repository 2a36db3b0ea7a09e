"""The nearest-node kernel keeps, per outer node, the runs of inner nodes that a later input may
still improve; when a run splits in several, the runs after it must survive (the level-set
kernel takes every node of a row for each input, and is checked here the same way). A one-outer-node problem
with a rough terminal cost and many inputs of random cost and pack power makes runs split at
every input; the numba engine must then give the NumPy engine's policy and cost-to-go (and
level), which evaluates every pair. The inner transition is the vehicle's pack step on a
constant ``V_oc`` and ``R``, a shift of the SOC by the power's current, so that no kernel is
compiled for this test alone."""
import dataclasses
import math

import numpy as np
import pytest

from ddp import Grid, Stage, solve
from ddp.engines.numba_helpers import _block_min_py, _cell_min_py
from ddp.engines.numba_kernels import _block_shift
from phev_cosim.dp.pack_kernels import pack_level, pack_row
from phev_cosim.dp.problem import inner_numpy, inner_numpy_level, pack_rise_max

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


class RoughLocal(RoughLevel):
    """:class:`RoughLevel` over more steps with the pack's rise bound (so that the level-set
    kernel's local bound, its block bound and its guess from the step after all run) and a
    terminal cost that is infinite at some inner nodes (cells with an infinite lower node); from
    seed 3 on with the SOC limits' level floor too, so that the block bound's blocks start at
    the first node the limits let be feasible and end at the last (not multiples of its width)."""

    def __init__(self, seed: int):
        super().__init__(seed, n2=301, n_steps=5)
        rng = np.random.default_rng(100 + seed)
        self.term[rng.random(len(self.term)) < 0.05] = np.inf
        # one bound of all inner nodes, one per band of 7 (across the kernel's blocks) or of 64
        self.band = (None, 7, 64)[seed % 3]
        if seed >= 3:
            x = self.inner_grid.values
            self.inner_level_floor = lambda: np.maximum(self.lo - x, x - self.hi)

    def stage(self, k: int) -> Stage:
        s = super().stage(k)
        return dataclasses.replace(s, rise2=pack_rise_max(s.aux, self.inner_tables(), self.band), rise2_band=self.band)


@pytest.mark.parametrize("seed", range(6))
def test_block_bound_and_guess_keep_the_exhaustive_choice(seed):
    fast = solve(RoughLocal(seed), store_all_c2g=True)
    full = solve(RoughLocal(seed), engine="numpy", store_all_c2g=True)
    assert fast.meta["pairs_evaluated"] < full.meta["pairs_evaluated"]
    assert np.array_equal(fast.policy, full.policy)
    assert np.array_equal(np.asarray(fast.c2g), np.asarray(full.c2g))
    assert np.array_equal(np.asarray(fast.level), np.asarray(full.level))


def test_block_width_is_the_power_of_two_nearest_a_twelfth_of_the_row():
    for n2 in range(1, 4000):
        want = min(128, max(32, 2 ** round(math.log2(n2 / 12))))
        assert 1 << _block_shift(n2) == want, n2
    assert [1 << _block_shift(n) for n in (221, 621, 1621)] == [32, 64, 128]


@pytest.mark.parametrize("seed, w", [(0, 32), (1, 32), (2, 64), (3, 128)])
def test_block_bound_is_below_every_node_bound_of_its_block(seed, w):
    """The block bound against each node's local bound, by brute force: rows with leading and
    scattered infinite nodes, bests of every kind (infinite, infeasible, below and above), for
    each block width the kernel takes."""
    rng = np.random.default_rng(seed)
    n = 20 * w
    J = np.cumsum(rng.normal(-0.01, 0.05, n)) + 5.0
    J[: rng.integers(0, 30)] = np.inf
    J[rng.random(n) < 1.6 / w] = np.inf          # as many scattered infinite nodes a block at every width
    fin = np.where(np.isfinite(J), J, np.inf)
    pJ = np.minimum.accumulate(fin)
    mJ = 1e-13 * (np.abs(J[np.isfinite(J)]).max() + 1.0)
    checked = 0
    with np.errstate(invalid="ignore"):      # inf - inf in the scalar helpers: handled by their rules
        for _ in range(1000):
            K = int(rng.integers(-w, 2 * w))
            t = float(rng.random())
            c = float(rng.normal(0.0, 0.1))
            lo_min = -(-max(0, -K) // w) * w              # the first block whose nodes all read the row
            lo_max = n - 1 - K - w                        # ... and the last: node lo + w - 1 reads K + 1 on
            if lo_max < lo_min:
                continue
            lo = lo_min + w * int(rng.integers(0, (lo_max - lo_min) // w + 1))
            idx = np.arange(lo, lo + w)
            shift = rng.uniform(-0.4, 0.05)         # bests below the bounds (closed) and around them
            bj = c + np.where(np.isfinite(pJ[idx + K]), pJ[idx + K], 5.0) + shift + rng.normal(0.0, 0.02, w)
            # an infinite or infeasible best as often per block at every width
            bj[rng.random(w) < 0.32 / w] = np.inf
            bl = np.where(rng.random(w) < 0.32 / w, 1.0, -1.0)
            best = np.full(n, np.nan)
            lvl = np.full(n, np.nan)
            best[idx], lvl[idx] = bj, bl
            t0 = _block_min_py(J, pJ, best, lvl, K, lo, w)
            t1 = _block_min_py(J, pJ, best, lvl, K + 1, lo, w)
            lb = (c - mJ) + ((1.0 - t) * t0 + t * t1) - (10.0 * mJ + 1e-12 * (abs(c) + abs(t0) + abs(t1) + 1.0))
            for i in idx:
                if lvl[i] > 0:
                    continue                     # an infeasible node is never closed by a cost bound
                node = c + (_cell_min_py(J[i + K], J[i + K + 1], t, pJ[i + K]) - mJ)
                assert not (lb > 0.0 and node <= best[i]), (seed, K, t, i)
                checked += lb > 0.0
    assert checked > 100                     # the bound closes blocks in this sample
