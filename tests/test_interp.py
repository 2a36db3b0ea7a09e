"""The level-set interpolated DDP (ddp.interp): rules by hand, engines against each
other, and the recursion against brute force over every input sequence with continuous SOC."""
import itertools

import numpy as np
import pytest

from ddp import Grid, solve
from ddp.engines.numba_helpers import below as _below
from ddp.engines.numba_helpers import cell_min as _cell_min
from ddp.engines.numba_helpers import lin as _lin
from ddp.engines.numba_helpers import weights as _weights
from ddp.engines.numba_helpers import weights_uniform as _weights_uniform
from ddp.interp import inner_weights, lin, lin_scalar
from phev_cosim.dp.problem import MeshSpec, PHEVProblem
from phev_cosim.dp.variants import THESIS
from phev_cosim.model.battery import battery_state
from phev_cosim.model.powertrain import OFF2OFF, OFF2ON, ON2OFF, ON2ON, ddp_mechanical_step

INF = np.inf
LINEAR = THESIS.with_switches(lookup="linear", forced_start_soc_drop=False, standstill_ke_rule=False,
                             mid_step_speed=True)
OPTS = LINEAR.options()


def test_lin_never_blends_a_hard_infeasible_neighbour():
    # by hand: plain blend; on a node; inf next to the point -> the nearest decides (ties up)
    cases = [((1.0, 3.0, 0.25), 1.5), ((1.0, 3.0, 0.0), 1.0), ((1.0, INF, 0.0), 1.0),
             ((1.0, INF, 0.3), 1.0), ((1.0, INF, 0.5), INF), ((INF, 2.0, 0.5), 2.0),
             ((INF, 2.0, 0.49), INF), ((INF, INF, 0.7), INF), ((-0.1, 0.2, 0.5), 0.05)]
    for (a, b, t), want in cases:
        assert lin_scalar(a, b, t) == pytest.approx(want)
        assert float(lin(a, b, t)) == pytest.approx(want)
        assert _lin(a, b, t) == pytest.approx(want)


def test_weights_numba_equals_numpy():
    rng = np.random.default_rng(3)
    for values in (np.linspace(0.25, 0.85, 61), np.array([0.0, 0.5, 0.7, 2.0, 2.1])):
        g = Grid.from_values(values, exact=(values[3],))
        x = np.concatenate([rng.uniform(values[0] - 0.2, values[-1] + 0.2, 500), values, [np.nan]])
        lo, t = inner_weights(g, x)
        for xi, li, ti in zip(x, lo, t):
            a, b = _weights(g.values, xi, g.uniform, g.x0, g.dx if g.dx else 1.0)
            assert (a, b) == (li, pytest.approx(ti, abs=1e-12))
        # a node is a node: no weight leaks to a neighbour through rounding
        lo_n, t_n = inner_weights(g, g.values)
        assert np.all((t_n == 0) | (t_n == 1))


def test_uniform_weights_equal_the_general_rule_exactly():
    """The level-set kernel's branch-free weights on a uniform mesh: the same index and weight as
    the general rule, bit for bit, off the mesh, on and next to nodes, and for NaN."""
    rng = np.random.default_rng(5)
    values = np.linspace(0.25, 0.85, 221)
    g = Grid.from_values(values)
    assert g.uniform
    x = np.concatenate([rng.uniform(0.0, 1.1, 3000), values, values + 1e-12, values - 3e-12, [np.nan, -np.inf, np.inf]])
    for xi in x:
        assert _weights_uniform(xi, g.x0, g.dx, values.size) == _weights(g.values, xi, True, g.x0, g.dx)


def test_cell_and_row_bounds_hold_against_a_dense_sampling():
    """The local cost bound's two pieces, against the least of :func:`lin` sampled densely (an
    independent evaluation): on a cell up to ``t``, and over a row up to a position, with
    infinite nodes below, above and between finite ones (where ``lin`` takes the nearest node)."""
    rng = np.random.default_rng(11)
    s = np.linspace(0.0, 1.0, 2001)
    for a, b in [(1.0, 3.0), (3.0, 1.0), (INF, 2.0), (2.0, INF), (INF, INF), (-1.0, 0.5)]:
        for t in (0.0, 0.2, 0.49, 0.5, 0.51, 0.9, 1.0):
            want = min(lin_scalar(a, b, si * t) for si in s)
            assert _cell_min(a, b, t, a) <= want          # m: the running minimum, at most a
            if np.isfinite(want):
                assert _cell_min(a, b, t, a) == pytest.approx(want)
    n2, x0, dx = 41, 0.3, 0.01
    for _ in range(40):
        J = rng.uniform(0.0, 5.0, n2)
        J[rng.random(n2) < 0.3] = INF                     # hard-infeasible nodes anywhere
        pJ = np.minimum.accumulate(J)
        xs = x0 + dx * np.linspace(0.0, n2 - 1, 4001)
        vals = np.array([lin_scalar(J[min(int(p), n2 - 2)], J[min(int(p), n2 - 2) + 1], p - min(int(p), n2 - 2))
                         for p in (xs - x0) / dx])
        for xh in rng.uniform(x0 - 0.02, x0 + dx * (n2 + 2), 25):
            reach = vals[xs <= xh]
            want = reach.min() if reach.size else J[0]
            assert _below(xh, x0, 1.0 / dx, n2, J, pJ, 0, 0.0) <= want


@pytest.mark.parametrize("interp", ["soc", "soc+omega"])
def test_level_set_engines_agree(params, udds, interp):
    prob = PHEVProblem(params, udds.window(180, 330), MeshSpec(n_s=81, n_T=12), LINEAR.with_switches(interpolation=interp))
    a = solve(prob, engine="numpy", store_all_c2g=True)
    b = solve(prob, engine="numba", store_all_c2g=True)
    # the numba kernel prunes and reorders inputs; the result must still be bit-identical
    assert np.array_equal(a.policy, b.policy)
    assert np.array_equal(a.level, b.level) and np.array_equal(a.c2g, b.c2g) and np.array_equal(a.c2g0, b.c2g0)
    feas = a.level[0] <= 0
    assert 0.2 < feas.mean() < 1.0          # both feasible and infeasible states: the rule is exercised


class LinearTerminal(PHEVProblem):
    """A terminal cost linear in SOC (gal per unit SOC), so that the cost-to-go varies within a
    cell and nearest-node snapping is visibly wrong."""

    price = 0.8

    def terminal_cost(self):
        return np.tile(self.price * (0.6 - self.inner_grid.values), len(self.outer_grid))


def _nearest_upper(grid, x):
    d = np.abs(grid[None, :] - np.asarray(x)[:, None])
    return np.where(d == d.min(axis=1, keepdims=True), np.arange(len(grid))[None, :], -1).max(axis=1)


def brute_force(prob):
    """Every input sequence from every node with SOC carried exactly (never snapped) and the
    engine speed snapped to the nearest node (as ``interpolation='soc'`` meshes it): the least
    worst SOC/speed violation ``L`` and, among sequences with ``L <= 0``, the least cost ``J``."""
    p, cyc, b = prob.params, prob.cycle, prob.params.battery
    W, S, T = prob.outer_grid.values, prob.inner_grid.values, prob.trq_vec
    seqs = np.array(list(itertools.product(range(prob.n_inputs), repeat=prob.n_steps)))
    iw0, is0 = np.meshgrid(np.arange(len(W)), np.arange(len(S)), indexing="ij")
    iw = np.repeat(iw0.ravel(), len(seqs))
    soc = S[np.repeat(is0.ravel(), len(seqs))]
    useq = np.tile(seqs, (iw0.size, 1))
    fuel = np.zeros(len(iw))
    worst = np.full(len(iw), -np.inf)
    hard = np.zeros(len(iw), bool)
    for k in range(prob.n_steps):
        u = useq[:, k]
        off = iw == 0
        case = np.where(off, np.where(u == 0, OFF2OFF, OFF2ON), np.where(u == 0, ON2OFF, ON2ON))
        T_e = np.where(off | (u == 0), 0.0, T[np.maximum(u - 1, 0)])
        m = ddp_mechanical_step(p, case, W[iw], T_e, cyc.speed[k], cyc.accel[k], prob.dt, OPTS)
        bs = battery_state(b, soc, m.P_batt)
        nxt = np.where(bs["deliverable"], soc + np.where(bs["deliverable"], bs["soc_dot"], 0.0) * prob.dt, soc)
        g = np.maximum.reduce([b.SOC_min - soc, soc - b.SOC_max, b.SOC_min - nxt, nxt - b.SOC_max, m.speed_margin])
        hard |= (off & (u >= 2)) | ~m.hard_feasible | ~bs["deliverable"]
        worst = np.maximum(worst, g)
        fuel += m.fuel_g * p.grams_to_gallons
        iw = np.where(case == ON2OFF, 0, np.where(case == OFF2OFF, 0, _nearest_upper(W, m.omega_ce_next)))
        soc = nxt
    worst = np.maximum(worst, np.maximum(b.SOC_min - soc, soc - b.SOC_max))
    J = fuel + LinearTerminal.price * (0.6 - soc)
    n = iw0.size
    L = np.where(hard, np.inf, worst).reshape(n, -1)
    Jf = np.where(L <= 0, J.reshape(n, -1), np.inf)
    return L.min(axis=1), Jf.min(axis=1)


@pytest.fixture(scope="module")
def tiny_linear(params, udds):
    # the first launch of UDDS (a start from rest is possible), 6 steps
    return LinearTerminal(params, udds.window(15, 22), MeshSpec(n_w=10, n_s=25, n_T=3, buffer_w=1, buffer_s=2),
                          LINEAR.with_switches(interpolation="soc"))


def test_level_set_against_brute_force(tiny_linear):
    L_bf, J_bf = brute_force(tiny_linear)
    sol = solve(tiny_linear, engine="numba", store_all_c2g=True)
    L, J = sol.level[0].astype(float), sol.c2g[0].astype(float)
    feas_bf = L_bf <= 0
    assert 50 < feas_bf.sum() < len(L_bf)                 # feasible and infeasible starts both occur
    # feasibility: the same verdict wherever the brute-force margin exceeds the level's
    # interpolation error; on infeasible states (where both choose the least violation) the
    # level itself to a small fraction of a cell (d_SOC = 0.025). On feasible states the DDP
    # keeps the level of its cheapest input, not the largest margin, so only the sign is compared.
    clear = np.isfinite(L_bf) & (np.abs(L_bf) > 2e-3)
    assert np.array_equal(L[clear] <= 0, feas_bf[clear])
    assert np.array_equal(np.isfinite(L), np.isfinite(L_bf))
    bad = np.isfinite(L_bf) & (L_bf > 0)
    assert bad.sum() >= 10 and np.max(np.abs(L[bad] - L_bf[bad])) < 2e-3
    # cost: within float32 storage of the exact optimum where both call the state feasible
    both = feas_bf & (L <= 0)
    assert np.max(np.abs(J[both] - J_bf[both])) < 1e-4
    # and nearest-node snapping, the thesis's rule, is visibly further off on the same problem
    near = LinearTerminal(tiny_linear.params, tiny_linear.cycle, tiny_linear.mesh, LINEAR)
    Jn = solve(near, engine="numba").c2g0
    ok = both & (Jn < 1000)
    assert np.max(np.abs(Jn[ok] - J_bf[ok])) > 10 * np.max(np.abs(J[ok] - J_bf[ok]))
