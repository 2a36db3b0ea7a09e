"""The compiled scalar pair model (model/pair.py, dp/pair_kernels.py) against its twin, the NumPy
array model (powertrain.ddp_mechanical_step): the DDP's stage tables equal field by field for
every variant, on full UDDS and on windows of US06, WLTC 3b and a graded drive; and one pair, in
plain Python and compiled, equal to the array model on random states (pack-limited and
infeasible ones included)."""
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from phev_cosim.dp import pair_kernels
from phev_cosim.dp.problem import MeshSpec, PHEVProblem
from phev_cosim.dp.variants import RECOMMENDED, THESIS, VARIANTS
from phev_cosim.model import pair
from phev_cosim.model.cycles import load_cycle
from phev_cosim.model.params import load_params
from phev_cosim.model.powertrain import OFF2ON, ON2ON, ddp_mechanical_step, mg2_drive_limit

P = load_params()
FIELDS = PHEVProblem._TABLE_FIELDS
#: every variant, and the look-up rule no preset uses
ALL_VARIANTS = list(VARIANTS.values()) + [THESIS.with_switches(lookup="matlab_star"),
                                          RECOMMENDED.with_switches(lookup="nearest")]


def _tables(prob, ks, compiled: bool):
    prob.__dict__["_compiled_model"] = prob._compiled_model if compiled else None
    out = prob._mechanical_tables(ks)
    prob.__dict__.pop("_compiled_model")
    return out


def _graded(cyc):
    """A hilly road: up to 6 % up and down over the window."""
    t = np.arange(cyc.n_samples)
    return type(cyc)(cyc.name + "_hill", cyc.speed, cyc.dt, cyc.source, np.arctan(0.06 * np.sin(t / 40.0)))


CYCLES = {
    "udds": lambda: load_cycle("udds").window(0, 600),     # launches, stops, cruising and braking
    "us06": lambda: load_cycle("us06").window(280, 420),
    "wltc_3b": lambda: load_cycle("wltc_3b").window(1480, 1600),
    "graded": lambda: _graded(load_cycle("us06").window(60, 200)),
}


def test_the_compiled_model_is_the_one_used():
    """With numba present the tables come from the compiled model (otherwise the comparisons
    below would compare the NumPy model with itself)."""
    prob = PHEVProblem(P, load_cycle("udds").window(0, 20), MeshSpec(n_s=41), RECOMMENDED)
    assert prob._compiled_model is not None


@pytest.mark.parametrize("cycle", sorted(CYCLES))
@pytest.mark.parametrize("variant", ALL_VARIANTS, ids=lambda v: v.name)
def test_stage_tables_equal_the_numpy_model(variant, cycle):
    prob = PHEVProblem(P, CYCLES[cycle](), MeshSpec(n_s=41), variant)
    for c0 in range(0, prob.n_steps, 256):
        ks = np.arange(c0, min(c0 + 256, prob.n_steps))
        a, b = _tables(prob, ks, True), _tables(prob, ks, False)
        for name in FIELDS:
            assert a[name].dtype == b[name].dtype and np.array_equal(a[name], b[name]), (name, c0)
            assert not np.isnan(a[name].astype(float)).any(), name


def test_the_table_fill_compiles_once():
    """A solve's stage tables (whose engine-speed grid is read-only) and a policy's one-row calls
    use one compiled fill: each further type signature would be another compile of the whole pair
    model (about 4 s) in every new process."""
    from ddp import solve
    from phev_cosim.dp import pair_kernels
    prob = PHEVProblem(P, load_cycle("us06").window(280, 300), MeshSpec(n_s=41), RECOMMENDED)
    solve(prob, engine="numba")
    prob.mechanical_row(3, 260.0, True)
    assert len(pair_kernels._fill.signatures) == 1, pair_kernels._fill.signatures


def test_mechanical_row_equals_the_numpy_model():
    """The single-state rows of the prediction and replay (compiled when no signals are asked)."""
    cyc = load_cycle("us06").window(280, 300)
    for on, omega in ((False, 0.0), (True, 260.0)):
        a = PHEVProblem(P, cyc, MeshSpec(n_s=41), RECOMMENDED)
        b = PHEVProblem(P, cyc, MeshSpec(n_s=41), RECOMMENDED)
        b.__dict__["_compiled_model"] = None
        for k in range(0, 19, 3):
            ra, rb = a.mechanical_row(k, omega, on), b.mechanical_row(k, omega, on)
            assert all(np.array_equal(ra[n], rb[n]) for n in FIELDS)


# --- one pair on random states -------------------------------------------------------------

finite = {"allow_nan": False, "allow_infinity": False}
STATE = st.tuples(
    st.integers(0, 3),                                   # case
    st.floats(0.0, 500.0, **finite),                     # omega_ce (rad/s)
    st.floats(-20.0, 160.0, **finite),                   # T_e (N*m)
    st.floats(0.0, 500.0, **finite),                     # next engine speed of a steered step
    st.one_of(st.just(0.0), st.floats(0.0, 45.0, **finite)),     # v (m/s), standstill often
    st.floats(-5.0, 5.0, **finite),                      # a (m/s^2)
    st.one_of(st.just(0.0), st.floats(-0.15, 0.15, **finite)),   # grade (rad)
)
OPTIONS = [v.options() for v in ALL_VARIANTS] + [replace(RECOMMENDED.options(), mg2_saturation_in_stop=True)]


def _array_model(opts, s, dt=1.0):
    case, w, T_e, wn, v, a, g = s
    one = lambda x: np.array([x], dtype=float)  # noqa: E731 - the tables' arithmetic: NumPy arrays
    m = ddp_mechanical_step(P, case, one(w), one(T_e), one(v), one(a), dt, opts,
                            omega_next=one(wn) if opts.steer else None, grade=one(g))
    return tuple(np.broadcast_to(getattr(m, f), (1,))[0] for f in FIELDS), m


def _pair_args(opts, s, dt=1.0):
    case, w, T_e, wn, v, a, g = s
    th = np.array([g])
    model = pair.pair_model(P, opts, dt)
    return model, (case, w, T_e, wn, v, a, float(np.cos(th)[0]), float(np.sin(th)[0]))


def _check(opts, s):
    want, _ = _array_model(opts, s)
    model, args = _pair_args(opts, s)
    py = pair.pair_step(model.par, model.flags, model.tab, *args)
    jit = pair_kernels.pair_one(model.par, model.flags, model.tab, *args)
    for name, w, p, j in zip(FIELDS, want, py, jit):
        assert w == p and w == j, (name, s, w, p, j)
    # blanked (a level-set stage's tables): the same where hard-feasible, else blank, start kept
    blank = pair.pair_model(P, opts, 1.0, blank_infeasible=True)
    got = pair.pair_step(blank.par, blank.flags, blank.tab, *args)
    assert got == pair_kernels.pair_one(blank.par, blank.flags, blank.tab, *args)
    hard = want[FIELDS.index("hard_feasible")]
    expect = want if hard else (0.0, 0.0, 0.0, s[1], 0.0, False, False, want[FIELDS.index("start")])
    assert tuple(got) == tuple(expect), (s, got, expect)


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(range(len(OPTIONS))), STATE)
def test_pair_equals_the_array_model_on_random_states(k, s):
    _check(OPTIONS[k], s)


def test_pair_states_that_matter_are_covered():
    """By hand: a pack-limited M/G2 (trace miss, bisection on its torque), an infeasible step and
    a start; each checked against the array model, and the state's kind asserted from it."""
    rec = RECOMMENDED.options()
    limited = (ON2ON, 300.0, 0.0, 300.0, 25.0, 2.5, 0.0)
    _, m = _array_model(rec, limited)
    T2, wr2 = m.signals["T_mg2"][0], m.signals["omega_r2"][0]
    assert T2 < mg2_drive_limit(P, wr2) - 1.0 and m.miss_J[0] > 0       # below M/G2's own limit: the pack's
    assert m.signals["P_batt"][0] <= P.battery.P_max < m.signals["P_batt"][0] + 100.0
    _check(rec, limited)
    infeasible = (ON2ON, 480.0, 150.0, 90.0, 30.0, -4.0, 0.1)
    assert not _array_model(rec, infeasible)[1].feasible[0]
    _check(rec, infeasible)
    for opts in OPTIONS:
        _check(opts, (OFF2ON, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0))
        _check(opts, limited)
        _check(opts, infeasible)


@pytest.mark.parametrize("variant", [v for v in ALL_VARIANTS if v.interpolation != "soc+omega"],
                         ids=lambda v: v.name)
def test_compiled_stage_fields_equal_numpys(variant):
    """A stage chunk's fields (cost, feasibility, next engine-speed node, the pack's inputs) from
    the compiled pass equal NumPy's, on the same tables; every variant, forced start drop on
    and off."""
    prob = PHEVProblem(P, CYCLES["us06"](), MeshSpec(n_s=41), variant)
    tables, _ = prob._mechanical_unique(np.arange(prob.n_steps))
    a = prob._stage_fields(tables, prob.input_case, prob.input_valid)
    prob.__dict__["_compiled_model"] = None
    b = prob._stage_fields(tables, prob.input_case, prob.input_valid)
    assert np.array_equal(a["next1_w"][0], b["next1_w"][0]) and a["next1_w"][1] is b["next1_w"][1] is None
    for name in ("cost", "feasible", "aux", "level1"):
        assert (a[name] is b[name] is None) or (a[name].dtype == b[name].dtype and np.array_equal(a[name], b[name])), name
    assert b["aux"][..., 1].any() == variant.forced_start_soc_drop


def test_a_level_set_solve_does_not_read_blank_pairs():
    """The premise of blank pairs: a level-set solve reads nothing of a pair that is not
    feasible. Random costs, powers, next nodes, levels and rise bounds there give the same
    cost-to-go, levels and policy, to the bit, in both engines."""
    from ddp import solve

    class Scrambled(PHEVProblem):
        def stage(self, k):
            st = super().stage(k)
            rng = np.random.default_rng(k)
            off = ~st.feasible
            scr = lambda a, lo, hi: np.where(off.reshape(off.shape + (1,) * (a.ndim - 2)),  # noqa: E731
                                              rng.uniform(lo, hi, a.shape), a)
            return type(st)(cost=scr(st.cost, 0.0, 5.0), feasible=st.feasible, valid=st.valid,
                            next1=np.where(off, rng.integers(0, len(self.outer_grid), off.shape), st.next1),
                            aux=scr(st.aux, -3e4, 3e4).clip(min=np.where(np.arange(2) == 1, 0.0, -np.inf)),
                            next1_w=st.next1_w, level1=scr(st.level1, -1.0, 1.0), rise2=scr(st.rise2, -0.01, 0.01),
                            rise2_band=st.rise2_band)

    cyc = load_cycle("udds").window(20, 60)      # a launch, braking and accelerating again
    for variant in (RECOMMENDED, VARIANTS["interp"]):
        base = solve(PHEVProblem(P, cyc, MeshSpec(n_s=61), variant), engine="numba", store_all_c2g=True)
        assert (~PHEVProblem(P, cyc, MeshSpec(n_s=61), variant).stage(30).feasible).mean() > 0.3   # blank pairs abound
        for engine in ("numba", "numpy"):
            s = solve(Scrambled(P, cyc, MeshSpec(n_s=61), variant), engine=engine, store_all_c2g=True)
            for name in ("c2g", "policy", "level"):
                assert np.array_equal(getattr(s, name), getattr(base, name)), (variant.name, engine, name)


def test_look_ups_equal_the_maps_rules():
    """The three look-up rules for one query against maps.lookup2d, inside, on and outside the
    axes (the packed table of pair_model)."""
    from phev_cosim.model.maps import lookup2d
    model = pair.pair_model(P, THESIS.options(), 1.0)
    rng = np.random.default_rng(3)
    for k, m in enumerate((P.mg1.efficiency_map, P.mg2.efficiency_map, P.engine.fuel_rate_map)):
        s = np.concatenate([rng.uniform(m.speed[0] - 50, m.speed[-1] + 50, 300), m.speed, [np.nan]])
        t = np.concatenate([rng.uniform(m.torque[0] - 20, m.torque[-1] + 20, 300),
                            rng.choice(m.torque, len(m.speed)), [1.0]])
        for code, rule in enumerate(("nearest", "matlab_star", "linear")):
            want, inside = lookup2d(m, s, t, rule, 0.1)
            got = [pair.lookup(model.tab, k, a, b, code, 0.1) for a, b in zip(s, t)]
            assert np.array_equal(want, [g[0] for g in got], equal_nan=True), (k, rule)
            assert np.array_equal(inside, [g[1] for g in got]), (k, rule)


def test_one_inputs_signals_equal_its_rows(params, udds):
    """A policy evaluates the row of a state without signals (the compiled model) and then the
    signals of the input it chose alone: those equal the row's own, to the bit, on random states
    of the steered and the drifting DDP."""
    from phev_cosim.dp.policy import SIGNALS
    rng = np.random.default_rng(3)
    n = 0
    for name in ("recommended", "interp"):
        prob = VARIANTS[name].problem(params, udds, MeshSpec(n_s=61))
        for _ in range(40):
            k, on = int(rng.integers(0, prob.n_steps)), bool(rng.integers(0, 2))
            omega = float(rng.uniform(105, 418)) if on else 0.0
            if name == "interp" and on:           # this DDP evaluates at its engine-speed node
                omega = float(prob.outer_grid.values[max(1, int(prob.outer_grid.snap(omega)))])
            row = prob.mechanical_row(k, omega, on, signals=SIGNALS)
            for u in rng.integers(0, prob.n_inputs, 4):
                if not prob.input_valid[1 if on else 0, u]:
                    continue
                one = prob.input_signals(k, omega, on, int(u), SIGNALS)
                assert all(np.array_equal(one[s], row[s][u], equal_nan=True) for s in SIGNALS), (name, k, omega, u)
                n += 1
    assert n > 100
