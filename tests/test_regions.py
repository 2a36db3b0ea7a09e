"""The level-set kernel's one test per input for the SOC nodes beyond its block bound's range
(each with a level floor above 0): whenever it closes a region, the per-node mask closes every
node of it, on random regions built to sit near each of the mask's rules (ties at the floor,
the row's level bound, the lower-limit bound at rounding distance); and it closes a region in
most of the cases where the mask closes all its nodes by one rule, so that it spares work."""
import numpy as np
import pytest

from ddp.engines.numba_helpers import _mask_py
from ddp.engines.numba_kernels import _region_closed, _region_summary


def _mask_closes_all(u, ll, lvb, bl, arg, floor2, x2):
    om = np.zeros(len(bl), bool)
    bj = np.zeros(len(bl))          # an infeasible node's mask does not read its cost
    for i in range(len(bl)):
        _mask_py(i, ll, 0.0, False, u, 0.0, bl, bj, arg, floor2, lvb, x2, om)
    return not om.any()


def _region(rng, n):
    """A region's nodes: SOC, level floor, level (some at the floor, some not yet reached) and
    arg-min, and an input's row level bound and lower-limit bound near them."""
    x2 = 0.25 + 0.0025 * np.arange(n) + rng.choice([0.0, 1e-17], n)
    floor2 = rng.uniform(1e-4, 0.05, n)
    bl = floor2 + np.where(rng.random(n) < 0.5, 0.0, rng.uniform(0.0, 0.05, n))
    bl[rng.random(n) < 0.05] = np.inf
    arg = rng.integers(0, 40, n)
    u = int(rng.integers(0, 40))
    pick = rng.integers(0, 4)
    if pick == 0:       # the row's level bound at a node's level, or just above or below
        ll = float(rng.choice(bl[np.isfinite(bl)] if np.isfinite(bl).any() else [0.01])) * (1.0 + rng.choice([-1e-15, 0.0, 1e-15]))
    else:
        ll = rng.uniform(0.0, 0.1)
    t = bl + x2
    t = t[np.isfinite(t)]
    # the lower-limit bound at rounding distance of the largest bl + x2, or anywhere
    lvb = float(t.max()) * (1.0 + rng.choice([-1e-15, 0.0, 1e-15, 1e-10])) if (pick == 1 and len(t)) else \
        rng.uniform(0.2, 0.4)
    if pick == 3:
        lvb = -np.inf
    return u, ll, lvb, bl, arg, floor2, x2


@pytest.mark.parametrize("seed", range(4))
def test_a_closed_region_has_every_node_closed_by_the_mask(seed):
    rng = np.random.default_rng(seed)
    closed = 0
    for _ in range(5000):
        u, ll, lvb, bl, arg, floor2, x2 = _region(rng, int(rng.integers(1, 12)))
        sm = _region_summary(0, len(bl), bl, arg, floor2, x2)
        if _region_closed(u, ll, lvb, sm):
            closed += 1
            assert _mask_closes_all(u, ll, lvb, bl, arg, floor2, x2), (u, ll, lvb, bl, arg, floor2, x2)
    assert closed > 500            # the cases exercise the test's closing side


def test_the_region_test_closes_what_one_rule_closes_for_every_node():
    rng = np.random.default_rng(7)
    for rule in ("tie", "row", "shortfall"):
        n, hits = 10, 0
        for _ in range(500):
            x2 = 0.25 + 0.0025 * np.arange(n)
            floor2 = rng.uniform(1e-4, 0.05, n)
            bl = floor2 + (0.0 if rule == "tie" else rng.uniform(1e-3, 0.05, n))
            arg = rng.integers(0, 20, n)
            u = 30 if rule == "tie" else int(rng.integers(0, 40))
            ll = float(bl.max()) + 1e-3 if rule == "row" else 0.0
            lvb = float((bl + x2).max()) + 1e-6 if rule == "shortfall" else -np.inf
            assert _mask_closes_all(u, ll, lvb, bl, arg, floor2, x2)
            hits += _region_closed(u, ll, lvb, _region_summary(0, n, bl, arg, floor2, x2))
        assert hits == 500, rule
