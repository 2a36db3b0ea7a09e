"""The steered-engine-speed DDP with trace miss: the recursion against brute force over every
input sequence (inputs decoded here, independently of the problem's tables), the two engines
against each other, and the model's steered ON2ON against the gear set's node equations."""
import itertools
from dataclasses import replace

import numpy as np
import pytest

from ddp import solve
from phev_cosim import load_cycle
from phev_cosim.dp.problem import MeshSpec
from phev_cosim.dp.variants import RECOMMENDED, STEER, VARIANTS, variant
from phev_cosim.model.powertrain import (
    OFF2OFF,
    OFF2ON,
    ON2OFF,
    ON2ON,
    ModelOptions,
    ddp_mechanical_step,
    ddp_soc_step,
    evaluate,
    four_variable_shafts,
    road_load,
)

D = 1           # next node within one of the present one
N_T = 3
MESH = MeshSpec(n_w=10, n_s=25, n_T=N_T, buffer_w=1, buffer_s=2)


def _nearest_upper(grid, x):
    d = np.abs(grid[None, :] - np.asarray(x)[:, None])
    return np.where(d == d.min(axis=1, keepdims=True), np.arange(len(grid))[None, :], -1).max(axis=1)


def decode(iw, u, n_w):
    """Case, torque index, next node (-1: none) and validity of input ``u`` at node ``iw``."""
    off = iw == 0
    n_d = 2 * D + 1
    d = (u - 1) % n_d - D
    case = np.where(off, np.where(u == 0, OFF2OFF, OFF2ON), np.where(u == 0, ON2OFF, ON2ON))
    nxt = np.where(case == ON2ON, iw + d, -1)
    valid = np.where(off, u <= 1, (u == 0) | ((nxt >= 1) & (nxt <= n_w - 1)))
    return case, np.where(case == ON2ON, (u - 1) // n_d, 0), nxt, valid


def brute_force(prob):
    """Least cost (gal) over every input sequence from every node, SOC snapped to the nearest
    node after each step (the thesis's rule); inf where no sequence is feasible. The cost is the
    fuel plus the documented trace-miss charge, 0.1 gal per kJ of wheel energy not delivered."""
    p, cyc = prob.params, prob.cycle
    W, S, T = prob.outer_grid.values, prob.inner_grid.values, prob.trq_vec
    n_u = 1 + N_T * (2 * D + 1)
    seqs = np.array(list(itertools.product(range(n_u), repeat=prob.n_steps)))
    iw0, is0 = np.meshgrid(np.arange(len(W)), np.arange(len(S)), indexing="ij")
    iw = np.repeat(iw0.ravel(), len(seqs))
    i_s = np.repeat(is0.ravel(), len(seqs))
    useq = np.tile(seqs, (iw0.size, 1))
    fuel = np.zeros(len(iw))
    missed = np.zeros(len(iw))
    ok = np.ones(len(iw), bool)
    for k in range(prob.n_steps):
        case, t, nxt, valid = decode(iw, useq[:, k], len(W))
        m = ddp_mechanical_step(p, case, W[iw], np.where(case == ON2ON, T[t], 0.0), cyc.speed[k], cyc.accel[k],
                                prob.dt, prob.options, omega_next=W[np.clip(nxt, 0, len(W) - 1)])
        soc_next, soc_ok = ddp_soc_step(p, S[i_s], m.P_batt, m.start, prob.dt, prob.d_soc, prob.options)
        ok &= valid & m.feasible & soc_ok
        fuel += m.fuel_g * p.grams_to_gallons + 0.1 * m.miss_J / 1e3
        missed += m.miss_J
        iw = np.where(case == ON2ON, np.clip(nxt, 1, len(W) - 1),      # (an invalid next node: ok is False)
                      np.where(case == OFF2ON, _nearest_upper(W, m.omega_ce_next), 0))
        i_s = _nearest_upper(S, soc_next)
    best = np.where(ok, fuel, np.inf).reshape(iw0.size, -1)
    arg = best.argmin(axis=1)
    return best.min(axis=1), missed.reshape(iw0.size, -1)[np.arange(iw0.size), arg]


@pytest.fixture(scope="module")
def launch(params):
    """US06's second hard launch: 5 steps, one of which M/G2 cannot deliver on this mesh."""
    v = replace(STEER, speed_steps=D, interpolation="nearest")
    return v.problem(params, load_cycle("us06").window(46, 51), MESH)


def test_steered_ddp_against_brute_force(launch):
    best, missed = brute_force(launch)
    sol = solve(launch, engine="numba")
    feasible = np.isfinite(best)
    assert 20 < feasible.sum() < len(best)          # feasible and infeasible starts both occur
    assert np.array_equal(sol.c2g0 < 1000, feasible)
    assert np.max(np.abs(sol.c2g0[feasible] - best[feasible])) < 1e-9
    assert missed[feasible].min() > 0               # on this launch every path misses the trace
    # without trace miss the same launch has no feasible start at all
    plain = replace(STEER, speed_steps=D, interpolation="nearest", trace_miss=False).problem(
        launch.params, launch.cycle, MESH)
    assert np.all(solve(plain, engine="numba").c2g0 >= 1000)


@pytest.mark.parametrize("interp", ["nearest", "soc"])
def test_steered_engines_agree(params, udds, interp):
    prob = replace(STEER, interpolation=interp).problem(params, udds.window(180, 240), MeshSpec(n_s=41, n_T=8))
    a = solve(prob, engine="numpy", store_all_c2g=True)
    b = solve(prob, engine="numba", store_all_c2g=True)
    assert np.array_equal(a.policy, b.policy)
    assert np.array_equal(a.c2g, b.c2g) and np.array_equal(a.c2g0, b.c2g0)


def test_steered_on2on_is_the_node_equations(params):
    """The model's steered ON2ON gives the M/G1 torque for which the node equations (thesis
    3.18-3.21, written in ``four_variable_shafts``) move the engine at the requested rate."""
    opts = ModelOptions(steer=True)
    rng = np.random.default_rng(5)
    for _ in range(20):
        w, T_e, v, a, wdot = rng.uniform(110, 400), rng.uniform(0, 100), rng.uniform(1, 30), rng.uniform(-2, 2), \
            rng.uniform(-60, 60)
        s = evaluate(params, ON2ON, w, T_e, v, a, 0.6, opts, wdot, with_pack=False)
        rl = road_load(params, v, a)
        ref = four_variable_shafts(params, w, T_e, s["T_mg1"], rl["omega_r2"], rl["omega_r2_dot"], rl["T_road"])
        assert ref["omega_ce_dot"] == pytest.approx(wdot, abs=1e-9)
        assert ref["T_mg2_star"] == pytest.approx(s["T_mg2_star"], abs=1e-9)


def test_recommended_is_the_steered_variant():
    rec = variant("recommended")
    assert rec.speed_steps > 0 and rec.trace_miss and rec.interpolation == "soc"
    assert variant("thesis").speed_steps == 0 and not variant("thesis").trace_miss


def test_the_variant_alone_sets_the_formulation(params, udds):
    """Each variant's switches reach the DDP problem, its model options and the FMU's parameters
    unchanged, and from one place: nothing downstream overrides them."""
    from phev_cosim.dp.problem import PHEVProblem
    from phev_cosim.fmu.simulator import PowertrainSimulator, fmu_options
    from phev_cosim.validation.replay import fmu_switches
    for v in VARIANTS.values():
        o = v.options()
        assert (o.lookup, o.forced_start_soc_drop, o.standstill_ke_rule, o.mid_step_speed, o.trace_miss) == \
            (v.lookup, v.forced_start_soc_drop, v.standstill_ke_rule, v.mid_step_speed, v.trace_miss)
        assert o.steer == (v.speed_steps > 0)
        prob = PHEVProblem(params, udds.window(0, 5), MeshSpec(n_s=41, n_T=3), v)
        assert prob.options == o and prob.variant is v
        assert (prob.interpolation, prob.speed_steps, prob.trace_miss) == (v.interpolation, v.speed_steps, v.trace_miss)
        fo = fmu_options(**fmu_switches(v))
        assert (fo.steer, fo.trace_miss) == (o.steer, o.trace_miss)
        sim = PowertrainSimulator(params, **fmu_switches(v))
        assert sim.options == fo
    # the recommended DDP's options are the steered ones with trace miss (they once were not)
    assert RECOMMENDED.options().steer and RECOMMENDED.options().trace_miss
    with pytest.raises(TypeError, match="Variant"):
        PHEVProblem(params, udds.window(0, 5), MeshSpec(n_s=41, n_T=3), RECOMMENDED.options())
    with pytest.raises(ValueError, match="contradict"):
        PowertrainSimulator(params, options=ModelOptions.fmu(), speed_control="command")
