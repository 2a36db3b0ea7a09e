"""The DDP's prediction: one entry point whatever the formulation, fuel fields that are fuel
(the infeasibility cost apart), and a frame that names the node each input was chosen at."""
import numpy as np
import pytest

from ddp import solve
from phev_cosim import MeshSpec, load_cycle
from phev_cosim.dp.forward import forward_pass, predict
from phev_cosim.dp.policy import forward_interpolated
from phev_cosim.dp.problem import INFEASIBLE_COST, ON2ON
from phev_cosim.dp.variants import RECOMMENDED, THESIS
from phev_cosim.model.cycles import DriveCycle


@pytest.fixture(scope="module")
def hard(params):
    """A launch at 9 m/s^2, beyond M/G2: every path violates a constraint at one step at least."""
    return DriveCycle("hard", np.array([0, 0, 9, 12, 12, 10, 5, 0, 0], float), 1.0, "a test launch")


@pytest.mark.parametrize("v", [THESIS, RECOMMENDED.with_switches(trace_miss=False)], ids=["mesh", "interpolated"])
def test_no_penalty_in_the_fuel_fields(params, hard, v):
    prob = v.problem(params, hard, MeshSpec(n_s=41, n_T=5))
    sol = solve(prob, store_all_c2g=prob.level_set)
    df, p = predict(prob, sol, 0.6)
    ref = (forward_interpolated if prob.level_set else forward_pass)(prob, sol, 0.6)[1]
    assert p == ref
    assert not p.feasible and p.infeasible_steps >= 1
    assert p.infeasible_steps == int((~df["feasible"].astype(bool)).sum())
    # the fuel is the sum of the steps' model fuel, in both units; the penalty is apart
    assert p.fuel_g == pytest.approx(df["fuel_g"].sum(), rel=1e-9, abs=1e-9)
    assert p.fuel_gal == pytest.approx(p.fuel_g * params.grams_to_gallons, rel=1e-9, abs=1e-12)
    assert p.fuel_gal < 1.0 and p.penalty_gal == p.infeasible_steps * INFEASIBLE_COST


def test_feasible_prediction_books_the_cost_to_go(params, udds):
    """On a feasible path fuel plus nothing else is what the recursion booked (trace miss off)."""
    prob = THESIS.problem(params, udds.window(0, 120), MeshSpec(n_s=81, n_T=10))
    sol = solve(prob)
    df, p = predict(prob, sol, 0.6)
    i2 = prob.inner_grid.snap(0.6)
    assert p.feasible and p.penalty_gal == 0
    assert p.fuel_gal == pytest.approx(sol.c2g0.reshape(sol.n1, sol.n2)[:, i2].min(), rel=1e-12)
    # the mesh's frame: node_w is the node the state is on
    assert np.array_equal(df["node_w"], prob.outer_grid.snap(df["omega_ce"].to_numpy()))


def test_frame_carries_the_node_of_a_steered_choice(params):
    """A steered input goes from its node to the input's next node: the frame's ``node_w`` with
    its ``input`` gives the engine speed the prediction moved to, fallback steps included."""
    prob = RECOMMENDED.problem(params, load_cycle("us06").window(40, 90), MeshSpec(n_s=61, n_T=8))
    sol = solve(prob, store_all_c2g=True)
    df, _ = predict(prob, sol, 0.5)
    on2on = (df["case"] == "ON2ON").to_numpy()
    assert on2on.sum() > 10
    i_w, u = df["node_w"].to_numpy()[on2on], df["input"].to_numpy()[on2on]
    assert np.all(prob.input_case[i_w, u] == ON2ON)
    assert np.array_equal(prob.steer_target(i_w, u), df["omega_ce_next"].to_numpy()[on2on])
