"""The level-set kernel's per-node bounds: the pack's rise bound holds on every SOC node (brute
force); a solve with the local cost bound and the level floor equals one without either and the
NumPy engine bit for bit while evaluating fewer pairs; a rise bound, a floor or a lower limit that
does not hold is refused by check_problem."""
from dataclasses import replace

import numpy as np
import pytest

from ddp import ProblemError, check_problem, solve
from phev_cosim.dp.problem import MeshSpec, inner_numpy, pack_rise_max
from phev_cosim.dp.variants import RECOMMENDED


@pytest.mark.parametrize("band", [None, 32, 7])
def test_pack_rise_bound_holds_on_every_node_and_is_tight(params, udds, band):
    """Every (engine-speed node, input) of a few steps, every SOC node: the next SOC rises by no
    more than the bound (of all nodes, or of the node's band) where the power is deliverable, and
    the bound is within 1e-4 of the steepest rise (the corners of the V_oc and R box are that
    close on this pack's maps). A band's bound is never above the bound of all nodes, and is below
    it somewhere."""
    prob = RECOMMENDED.problem(params, udds.window(0, 400), MeshSpec(n_s=121))
    tab = prob.inner_tables()
    soc = prob.inner_grid.values
    nb = 1 if band is None else -(-len(soc) // band)
    for k in (30, 150, 260, 390):
        st = prob.stage(k)
        x, ok = inner_numpy(st.aux[:, :, None, :], soc[None, None, :], tab[None, None])
        up = np.where(ok, x - soc[None, None, :], -np.inf)
        bound = pack_rise_max(st.aux, tab, band)
        whole = pack_rise_max(st.aux, tab)
        if band is None:
            bound = bound[..., None]
        assert bound.shape == st.cost.shape + (nb,)
        counted = 0
        for b in range(nb):
            nodes = slice(0, None) if band is None else slice(b * band, (b + 1) * band)
            rise = up[:, :, nodes].max(axis=2)
            assert np.all(rise <= bound[..., b])
            some = np.isfinite(rise)          # none in a band of buffer nodes beyond the SOC limits
            assert np.all(bound[..., b][some] - rise[some] < 1e-4)
            counted += some.sum()
        assert counted > 1000 * nb // 2
        assert np.all(bound <= whole[..., None])
        if band is not None:
            assert (bound < whole[..., None]).any()


def _without_bound(prob):
    stage = prob.stage
    prob.stage = lambda k: replace(stage(k), rise2=None)
    return prob


def _without_floor(prob):
    prob.inner_level_floor = None
    return prob


def _without_low(prob):
    prob.inner_level_low = None
    return prob


def test_local_bound_is_exact_and_prunes(params, udds):
    """The recommended DDP on a window: with the local cost bound and the level floor, each or
    neither, the same policy, J and L of every step as the NumPy engine; each prunes pairs."""
    make = lambda: RECOMMENDED.problem(params, udds.window(180, 260), MeshSpec(n_s=61, n_T=10))  # noqa: E731
    with_bound = solve(make(), store_all_c2g=True)
    without = solve(_without_bound(make()), store_all_c2g=True)
    no_floor = solve(_without_floor(make()), store_all_c2g=True)
    neither = solve(_without_floor(_without_bound(make())), store_all_c2g=True)
    no_low = solve(_without_low(make()), store_all_c2g=True)
    numpy = solve(make(), engine="numpy", store_all_c2g=True)
    for other in (without, no_floor, neither, no_low, numpy):
        assert np.array_equal(with_bound.policy, other.policy)
        assert np.array_equal(with_bound.c2g, other.c2g) and np.array_equal(with_bound.level, other.level)
        assert np.array_equal(with_bound.c2g0, other.c2g0)
    ev = {k: s.meta["pairs_evaluated"] for k, s in (("both", with_bound), ("floor", without), ("local", no_floor),
                                                     ("neither", neither))}
    assert ev["both"] < ev["floor"] < ev["neither"] and ev["both"] < ev["local"] < ev["neither"], ev
    assert no_low.meta["pairs_evaluated"] >= ev["both"], (no_low.meta["pairs_evaluated"], ev)


def test_a_rise_bound_that_does_not_hold_is_refused(params, udds):
    prob = RECOMMENDED.problem(params, udds.window(180, 200), MeshSpec(n_s=41, n_T=5))
    stage = prob.stage
    prob.stage = lambda k: replace(stage(k), rise2=stage(k).rise2 - 0.01)   # 0.01 SOC too low
    with pytest.raises(ProblemError, match="rise2 at node"):
        check_problem(prob)


def test_rise_bands_that_do_not_cover_the_soc_mesh_are_refused(params, udds):
    """A banded rise bound whose bands are too few for the SOC mesh (the kernel would read past
    its last band), or a band width that does not fit its rise bound, is named before a solve."""
    prob = RECOMMENDED.problem(params, udds.window(180, 200), MeshSpec(n_s=41, n_T=5))
    prob.rise_band = 8                                  # 41 nodes: 6 bands
    stage = prob.stage
    assert stage(3).rise2.shape[2] == 6
    prob.stage = lambda k: replace(stage(k), rise2=stage(k).rise2[:, :, :5])
    with pytest.raises(ProblemError, match="5 bands of 8 nodes, but 41 inner nodes need 6"):
        check_problem(prob)
    with pytest.raises(ValueError, match="5 bands of 8 nodes"):
        solve(prob)
    prob.stage = lambda k: replace(stage(k), rise2_band=None)
    with pytest.raises(ProblemError, match="rise2_band"):
        check_problem(prob)


def test_default_rise_band_is_the_least_multiple_of_128_nodes_with_at_most_four_bands(params, udds):
    """The default band, against its rule counted out by hand: 128 nodes up to 512 SOC points
    (221: two bands), 256 up to 1024 (621: three), 384 up to 1536, 512 from there to 2048 (1621:
    four); and a problem starts with its own mesh's band."""
    from phev_cosim.dp.problem import rise_band_for
    want = {1: 128, 221: 128, 512: 128, 513: 256, 621: 256, 1024: 256, 1025: 384, 1421: 384, 1536: 384,
            1537: 512, 1621: 512, 2048: 512, 2049: 640}
    for n, band in want.items():
        assert rise_band_for(n) == band, n
        assert -(-n // band) <= 4 and (band == 128 or -(-n // (band - 128)) > 4), n
    for n_s, band in ((41, 128), (621, 256)):
        assert RECOMMENDED.problem(params, udds.window(0, 10), MeshSpec(n_s=n_s)).rise_band == band


def test_banded_rise_bound_is_exact_and_prunes_more(params, udds):
    """Rise bounds per band of SOC nodes (bands of 16, across the kernel's blocks, and of 64,
    whole blocks) give the same policy, J and L of every step as one bound over all nodes and as
    the NumPy engine, and evaluate fewer pairs than one bound over all nodes."""
    def make(band):
        prob = RECOMMENDED.problem(params, udds.window(180, 240), MeshSpec(n_s=321, n_T=10))
        prob.rise_band = band
        return prob
    whole = solve(make(None), store_all_c2g=True)
    numpy = solve(make(64), engine="numpy", store_all_c2g=True)
    for band in (16, 64):
        banded = solve(make(band), store_all_c2g=True)
        for other in (whole, numpy):
            assert np.array_equal(banded.policy, other.policy)
            assert np.array_equal(banded.c2g, other.c2g) and np.array_equal(banded.level, other.level)
        assert banded.meta["pairs_evaluated"] < whole.meta["pairs_evaluated"], band


def test_a_level_floor_that_does_not_hold_is_refused(params, udds):
    prob = RECOMMENDED.problem(params, udds.window(180, 200), MeshSpec(n_s=41, n_T=5))
    floor = prob.inner_level_floor()
    prob.inner_level_floor = lambda: floor + 0.01                       # above what every input gives
    with pytest.raises(ProblemError, match="inner_level_floor"):
        check_problem(prob)


def test_a_level_low_that_does_not_hold_is_refused(params, udds):
    """The SOC's lower limit is what the level's shortfall term measures from; claiming a limit
    0.05 higher makes ``g >= low - x_next`` fail wherever a pair lands just above the true limit."""
    prob = RECOMMENDED.problem(params, udds.window(180, 200), MeshSpec(n_s=41, n_T=5))
    low = prob.inner_level_low()
    assert low == params.battery.SOC_min
    prob.inner_level_low = lambda: low + 0.05
    with pytest.raises(ProblemError, match="inner_level_low"):
        check_problem(prob)
    prob.inner_level_low = lambda: low
    check_problem(prob)


def test_compiled_stage_bookkeeping_equals_numpy_bit_for_bit(params, udds):
    """The stage's compiled rise bound and next engine-speed node against their NumPy
    definitions (pack_rise_max, Grid.snap): random powers either way, powers the pack cannot
    deliver and forced drops; speeds between, on, halfway between and beyond the nodes, and NaN."""
    from ddp import Grid
    from phev_cosim.dp.stage_kernels import rise_max, snap_many, snap_row
    prob = RECOMMENDED.problem(params, udds.window(0, 100), MeshSpec(n_s=121))
    tab = prob.inner_tables()
    rng = np.random.default_rng(2)
    P = np.concatenate([rng.uniform(-6e4, 6e4, 4000), [0.0, 1e9, -1e9]])
    drop = np.where(rng.random(P.size) < 0.3, rng.uniform(0, 1e-3, P.size), 0.0)
    aux = np.stack([P, drop], axis=-1)
    for band in (None, 128, 7):
        prob.__dict__.pop("_rise_extremes", None)
        prob.rise_band = band
        want = pack_rise_max(aux, tab, band)
        got = prob._rise_max(aux)
        assert got.shape == ((P.size,) if band is None else (P.size, -(-len(tab) // band)))
        assert np.array_equal(got, want) and np.isnan(want).sum() == 0
    out = np.empty((P.size, 1))
    ext = [np.array([f(tab[:, c])]) for f, c in ((np.max, 0), (np.min, 0), (np.min, 1), (np.min, 2))]
    rise_max(P, drop, *ext, float(tab[0, 3]), out)
    assert np.array_equal(out[:, 0], pack_rise_max(aux, tab))
    for values in (prob.outer_grid.values, np.linspace(0.0, 600.0, 51)):
        g = Grid.from_values(values)
        mid = 0.5 * (values[1:] + values[:-1])
        x = np.concatenate([rng.uniform(values[0] - 50, values[-1] + 50, 3000), values, mid, [np.nan]])
        for snap in (snap_many, snap_row):
            idx = np.empty(x.shape, np.int64)
            snap(g.values, g.uniform, g.x0, g.dx if g.dx else 1.0, x, idx)
            assert np.array_equal(idx, g.snap(x))


def test_a_chunks_rise_bounds_at_once_equal_each_steps(params, udds, monkeypatch):
    """A stage chunk's rise bounds computed in one call (small chunks) are each step's own, the
    NumPy definition's (pack_rise_max) to the bit, as when they are computed step by step (300
    SOC points: three bands)."""
    import phev_cosim.dp.problem as P
    cyc = udds.window(0, 150)
    prob = RECOMMENDED.problem(params, cyc, MeshSpec(n_s=300))
    steps = range(0, 150, 7)
    at_once = [prob.stage(k) for k in steps]          # chunks of 64 steps, each one call
    monkeypatch.setattr(P, "RISE_CHUNK_BYTES", 0)     # now every step on its own
    by_step = RECOMMENDED.problem(params, cyc, MeshSpec(n_s=300))
    tab = prob.inner_tables()
    for k, a in zip(steps, at_once):
        b = by_step.stage(k)
        assert a.rise2.shape == b.rise2.shape == a.cost.shape + (-(-300 // prob.rise_band),)
        assert np.array_equal(a.rise2, b.rise2)
        assert np.array_equal(a.rise2, pack_rise_max(a.aux, tab, prob.rise_band))
