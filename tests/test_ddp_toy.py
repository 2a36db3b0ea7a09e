"""The generic ``ddp`` solver on a problem of its own (no vehicle): a pumped reservoir.

Outer state: the pump's speed level (0..3). Input: the next level (a change of more than one
level is infeasible). Inner state: the reservoir's fill in [0, 1]; per step it gains the pumped
inflow and loses a leak that grows with the fill, ``x' = x + q - c x^2``, and must stay in
[0.2, 1]. Cost: energy price x level^2 plus a switching cost. Judged by brute force over every
input sequence, with a snap written here independently of ``ddp.grid``.
"""
import itertools

import numba
import numpy as np
import pytest

from ddp import Grid, ProblemError, Stage, check_problem, rollout, solve

N1, NU, LEAK, LO, HI = 4, 4, 0.3, 0.2, 1.0
PRICE = np.array([1.0, 3.0, 0.5, 2.0, 1.5, 0.8, 2.5])
INFLOW = np.array([0.0, 0.06, 0.12, 0.2])


def _inner_numpy(aux, x2, tab):
    q = aux[..., 0]
    nxt = x2 + q - LEAK * x2 * x2
    return nxt, (x2 >= LO) & (x2 <= HI) & (nxt >= LO) & (nxt <= HI)


@numba.njit
def _inner_numba(aux_u, x2, tab_t, lo, hi, out_next, out_ok):
    q = aux_u[0]
    for i in range(lo, hi):
        s = x2[i]
        nxt = s + q - LEAK * s * s
        out_next[i] = nxt
        out_ok[i] = s >= LO and s <= HI and nxt >= LO and nxt <= HI


@numba.njit
def _inner_numba_wrong(aux_u, x2, tab_t, lo, hi, out_next, out_ok):
    for i in range(lo, hi):
        out_next[i] = x2[i] + aux_u[0]          # forgets the leak
        out_ok[i] = True


class Reservoir:
    """A ``ddp.SeparableProblem`` that knows nothing of vehicles."""

    infeasible_cost = 1e6
    level_set = False
    inner_numpy = staticmethod(_inner_numpy)
    inner_numba = staticmethod(_inner_numba)

    def __init__(self, n2: int = 17, n_steps: int = 5):
        self.outer_grid = Grid.from_values(np.arange(N1, dtype=float))
        self.inner_grid = Grid.from_values(np.linspace(0.1, 1.1, n2), exact=(LO, HI))
        self.n_inputs, self.n_steps = NU, n_steps

    def stage(self, k: int) -> Stage:
        i1 = np.arange(N1)[:, None]
        u = np.arange(NU)[None, :]
        cost = PRICE[k] * (u * u) + 0.7 * (u != i1)
        aux = np.broadcast_to(INFLOW[u][..., None], (N1, NU, 1)).astype(float)
        return Stage(cost=np.ascontiguousarray(np.broadcast_to(cost, (N1, NU)), dtype=float),
                     feasible=np.abs(u - i1) <= 1, valid=np.ones((N1, NU), bool),
                     next1=np.broadcast_to(u, (N1, NU)).astype(np.int64), aux=np.ascontiguousarray(aux))

    def inner_tables(self) -> np.ndarray:
        return np.zeros((len(self.inner_grid), 1))

    def terminal_cost(self) -> np.ndarray:
        # a terminal value on the fill makes the answer depend on the inner transition
        return np.tile(5.0 * (1.0 - self.inner_grid.values), N1)

    def metadata(self) -> dict:
        return {"problem": "reservoir", "n2": len(self.inner_grid), "n_steps": self.n_steps}


def _snap(values, x):
    """Nearest node by distance, ties to the upper one, clamped (independent of ddp.grid)."""
    d = np.abs(values - x)
    return int(np.flatnonzero(d == d.min()).max())


def brute_force(prob: Reservoir) -> np.ndarray:
    x2v = prob.inner_grid.values
    term = prob.terminal_cost().reshape(N1, -1)
    best = np.full((N1, len(x2v)), np.inf)
    for i1, i2 in itertools.product(range(N1), range(len(x2v))):
        for seq in itertools.product(range(NU), repeat=prob.n_steps):
            a, b, total = i1, i2, 0.0
            for k, u in enumerate(seq):
                x = x2v[b]
                nxt = x + INFLOW[u] - LEAK * x * x
                ok = abs(u - a) <= 1 and LO <= x <= HI and LO <= nxt <= HI
                total += PRICE[k] * u * u + 0.7 * (u != a) + (0.0 if ok else prob.infeasible_cost)
                a, b = u, _snap(x2v, nxt)
            best[i1, i2] = min(best[i1, i2], total + term[a, b])
    return best.ravel()


def test_toy_against_brute_force():
    prob = Reservoir()
    check_problem(prob)
    expected = brute_force(prob)
    assert np.sum(expected < 1e6) > 20 and np.sum(expected >= 1e6) > 5     # both kinds of state occur
    for engine in ("numpy", "numba"):
        sol = solve(prob, engine=engine)
        assert np.allclose(sol.c2g0, expected, rtol=1e-12, atol=1e-12), engine


def test_toy_rollout_books_the_cost_to_go():
    prob = Reservoir()
    sol = solve(prob)
    r = rollout(prob, sol, x2_0=0.6, x1_0=1.0)
    x0 = 1 * len(prob.inner_grid) + prob.inner_grid.snap(0.6)
    end = prob.terminal_cost()[r.i1[-1] * len(prob.inner_grid) + r.i2[-1]]
    assert r.cost.sum() + end == pytest.approx(sol.c2g0[x0], rel=1e-12)


def test_check_problem_names_the_fault():
    prob = Reservoir()
    prob.inner_numba = _inner_numba_wrong
    with pytest.raises(ProblemError, match="inner_numpy and inner_numba disagree"):
        check_problem(prob)
    prob = Reservoir()
    prob.n_inputs = 0
    with pytest.raises(ProblemError, match="n_inputs"):
        check_problem(prob)
    prob = Reservoir()
    prob.level_set = True
    with pytest.raises(ProblemError, match="inner_numpy_level"):
        check_problem(prob)


def test_phev_problem_meets_the_contract(params, udds):
    from phev_cosim import MeshSpec, PHEVProblem
    from phev_cosim.dp.variants import THESIS
    for interp in ("nearest", "soc", "soc+omega"):
        check_problem(PHEVProblem(params, udds.window(0, 200), MeshSpec(n_s=41, n_T=5),
                                  THESIS.with_switches(interpolation=interp)),
                      steps=(0, 30, 198))


@pytest.mark.parametrize("engine", ["numpy", "numba"])
def test_solver_lets_each_stage_go_before_it_asks_for_the_next(engine):
    """A problem may hand out views of a large block of steps; the solver (and a rollout) must
    hold no stage when it asks for the next, or two such blocks are alive at once (the peak of a
    solve's RSS)."""
    import weakref

    class Watched(Reservoir):
        def __init__(self):
            super().__init__()
            self.held = []

        def stage(self, k):
            # a stage is freed by its reference count as soon as nothing holds it (no gc needed)
            self.held.append(sum(r() is not None for r in getattr(self, "refs", [])))
            st = super().stage(k)
            self.refs = [weakref.ref(st), weakref.ref(st.cost)]
            return st

    prob = Watched()
    sol = solve(prob, engine=engine)
    assert prob.held == [0] * prob.n_steps
    prob.held, prob.refs = [], []
    rollout(prob, sol, 0.5)                     # the forward pass likewise
    assert prob.held == [0] * prob.n_steps
