"""The interpolating policy's compiled step against its NumPy form, and the prediction's signals
made along the whole path against one model call per step."""
import numpy as np
import pytest

from ddp import solve
from phev_cosim import load_cycle
from phev_cosim.dp.forward import predict
from phev_cosim.dp.policy import SIGNALS, InterpolatedPolicy
from phev_cosim.dp.problem import MeshSpec
from phev_cosim.dp.variants import INTERP, VARIANTS


def _same(a, b) -> bool:
    """Two choices equal field by field, floats by their bytes (the sign of zero, NaN)."""
    return a.__dict__.keys() == b.__dict__.keys() and all(
        np.float64(x).tobytes() == np.float64(y).tobytes() if isinstance(x, float) else x == y
        for x, y in zip(a.__dict__.values(), b.__dict__.values()))


def _compiled_and_arrays(prob, sol, monkeypatch):
    compiled, arrays = InterpolatedPolicy(prob, sol), InterpolatedPolicy(prob, sol)
    assert compiled._kernel is not None
    monkeypatch.setitem(arrays.__dict__, "_kernel", None)       # the NumPy form, as where numba is absent
    return compiled, arrays


def _states(prob, sol, rng):
    """States a policy meets: a prediction's own, the same perturbed (off the mesh in SOC and
    engine speed, some outside the SOC limits), and the engine off at each."""
    df, _ = predict(prob, sol, 0.35)
    own = [(int(k), float(w), float(s), bool(w > 0)) for k, w, s in zip(range(len(df)), df.omega_ce, df.soc)]
    moved = [(k, w * (1 + 0.03 * rng.standard_normal()) if on else 0.0,
              float(np.clip(s + 0.08 * rng.standard_normal(), 0.15, 0.95)), on) for k, w, s, on in own]
    return own + moved + [(k, 0.0, s, False) for k, _, s, _ in moved[::3]]


@pytest.mark.parametrize("name,cycle,window", [
    ("recommended", "udds", (0, 400)),
    ("interp", "udds", (0, 400)),
    ("interp+omega", "udds", (100, 400)),
    ("recommended", "wltc_3b", (1477, 1800)),     # the extra-high phase: states with no feasible input
])
def test_compiled_choice_equals_arrays(params, name, cycle, window, monkeypatch):
    """Every field of the choice (input, level, next SOC, costs) equal to the bit on every state
    of a prediction, perturbed and not, both of the level-set rule's branches met (some feasible
    input, none)."""
    variant = INTERP.with_switches(interpolation="soc+omega") if name == "interp+omega" else VARIANTS[name]
    prob = variant.problem(params, load_cycle(cycle).window(*window), MeshSpec(n_s=61))
    sol = solve(prob, store_all_c2g=True)
    compiled, arrays = _compiled_and_arrays(prob, sol, monkeypatch)
    states = _states(prob, sol, np.random.default_rng(11))
    branches = set()
    for st in states:
        a, b = compiled.choose(*st, signals=False), arrays.choose(*st, signals=False)
        assert _same(a, b), (st, a, b)
        branches.add(a.feasible)
    assert len(states) > 2 * prob.n_steps
    assert branches == {True, False}


def test_compiled_choice_reads_a_streamed_solution(params, udds, tmp_path, monkeypatch):
    """A solution streamed to files (its J and L read-only maps of one window at a time) and one
    saved to a file and loaded again give the compiled step the numbers of the NumPy form."""
    from ddp import Solution
    prob = VARIANTS["recommended"].problem(params, udds.window(100, 300), MeshSpec(n_s=61))
    streamed = solve(prob, store_all_c2g=True, stream_to=tmp_path / "streamed")
    loaded = Solution.load(solve(prob, store_all_c2g=True).save(tmp_path / "saved.npz"))
    assert streamed.c2g.streamed and not loaded.c2g.streamed
    for sol in (streamed, loaded):
        compiled, arrays = _compiled_and_arrays(prob, sol, monkeypatch)
        states = _states(prob, sol, np.random.default_rng(4))
        assert all(_same(compiled.choose(*st, signals=False), arrays.choose(*st, signals=False)) for st in states)


@pytest.mark.parametrize("name", ["recommended", "interp", "interp+omega"])
def test_prediction_signals_equal_one_call_per_step(params, udds, name):
    """The prediction books each step's signals from one array call along its path: the same
    numbers as the model evaluated at each step's chosen input alone, at the engine speed the
    choice was evaluated at (the node for ``interp``, the drifting speed with ``soc+omega``)."""
    variant = INTERP.with_switches(interpolation="soc+omega") if name == "interp+omega" else VARIANTS[name]
    prob = variant.problem(params, udds.window(0, 300), MeshSpec(n_s=61))
    sol = solve(prob, store_all_c2g=True)
    df, _ = predict(prob, sol, 0.6)
    running = df["case"].isin(["ON2ON", "ON2OFF"]).to_numpy()
    assert 20 < running.sum() < len(df)          # both engine states on the path
    checked = 0
    for k, row in df.iterrows():
        if row["fallback"]:
            continue                             # evaluated at another node: not this row's speed
        w = float(row["omega_ce"])
        if running[k] and prob.interpolation == "soc":
            w = float(prob.outer_grid.values[max(1, int(prob.outer_grid.snap(w)))])
        one = prob.input_signals(int(k), w, bool(running[k]), int(row["input"]), SIGNALS)
        assert all(np.array_equal(one[s], row[s], equal_nan=True) for s in SIGNALS), (k, one, row[list(SIGNALS)])
        checked += 1
    assert checked > 250


def test_compiled_tie_rules_equal_best_choice():
    """The compiled choice rule against :func:`best_choice` on rows built to tie: levels and
    costs from a few values (with inf and NaN), rows with no feasible input, with and without
    ``keep``; the mutation of any one tie rule changes some of these choices."""
    from phev_cosim.dp.policy import best_choice
    from phev_cosim.dp.policy_kernels import best_row
    rng = np.random.default_rng(5)
    levels = np.array([-0.2, 0.0, 0.1, 0.3, np.inf, np.nan])
    costs = np.array([1.0, 2.0, np.inf, np.nan])
    seen = set()
    for n in range(4000):
        nu = int(rng.integers(1, 9))
        p = [0.05, 0.05, 0.35, 0.35, 0.15, 0.05] if n % 2 else None    # half the rows mostly infeasible
        L, J = rng.choice(levels, nu, p=p), rng.choice(costs, nu)
        keep = rng.random(nu) < 0.5
        use_keep = bool(n % 3)
        want = best_choice(L, J, keep if use_keep else None)
        assert best_row(L, J, keep, use_keep) == want, (L, J, keep, use_keep)
        feasible = bool((L <= 0).any())
        least = np.min(L)
        tied = L <= least
        seen.add((feasible, bool(np.isfinite(least)), bool(use_keep and (tied & keep).any() and (tied & ~keep).any())))
    assert (False, True, True) in seen and (True, True, False) in seen and (False, False, False) in seen
