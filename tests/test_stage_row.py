"""One engine-speed row of a stage, as a forward pass reads it, against the whole stage."""
import numpy as np
import pytest

from ddp import check_problem, solve
from ddp.rollout import rollout
from phev_cosim.dp.problem import MeshSpec
from phev_cosim.dp.variants import INTERP, VARIANTS

FIELDS = ("cost", "feasible", "valid", "next1", "aux", "next1_w", "level1", "rise2")


@pytest.mark.parametrize("variant", [VARIANTS["thesis"], VARIANTS["recommended"],
                                     INTERP.with_switches(interpolation="soc+omega")], ids=lambda v: v.name)
def test_stage_row_equals_the_stage(params, udds, variant):
    """Every field of every node's row equal to the bit to the row of the whole stage, at
    random steps (standstill, driving, braking), and check_problem accepts the hook."""
    prob = variant.problem(params, udds, MeshSpec(n_s=41))
    check_problem(prob)
    for k in np.random.default_rng(2).integers(0, prob.n_steps, 12):
        st = prob.stage(int(k))
        for i1 in range(len(prob.outer_grid)):
            row = prob.stage_row(int(k), i1)
            for name in FIELDS:
                a, b = getattr(row, name), getattr(st, name)
                assert (a is None) == (b is None), name
                if b is not None:
                    assert np.array_equal(a, b[i1:i1 + 1]), (k, i1, name)


def test_rollout_by_rows_equals_rollout_by_stages(params, udds):
    """The thesis's forward pass, one row per step, gives the path of the whole stages."""
    prob = VARIANTS["thesis"].problem(params, udds.window(0, 500), MeshSpec(n_s=61))
    sol = solve(prob, store_feasible=True)
    by_rows = rollout(prob, sol, 0.6)

    class WholeStages:            # the same problem without the hook
        def __getattr__(self, name):
            if name == "stage_row":
                raise AttributeError(name)
            return getattr(prob, name)
    by_stages = rollout(WholeStages(), sol, 0.6)
    for name in ("i1", "i2", "u", "cost", "feasible", "x2_next_raw"):
        assert np.array_equal(getattr(by_rows, name), getattr(by_stages, name)), name
    assert 0 in set(by_rows.i1) and len(set(by_rows.i1)) > 2      # the engine off, and on at two speeds or more


def test_a_stage_row_that_differs_is_refused(params, udds):
    from dataclasses import replace

    from ddp import ProblemError
    prob = VARIANTS["thesis"].problem(params, udds.window(180, 200), MeshSpec(n_s=41))
    row = prob.stage_row
    prob.stage_row = lambda k, i1: replace(row(k, i1), cost=row(k, i1).cost * (1 + 1e-15) + 1e-18)
    with pytest.raises(ProblemError, match=r"stage_row\(0, 0\).cost differs"):
        check_problem(prob)
