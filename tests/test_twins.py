"""Every scalar/array twin of the physics on random states: the scalar path of the array model
and the FMU's float-only ``instant`` (Python floats, one case) against the DDP's array path
(NumPy arrays, a case per element), and the DDP's pack update in NumPy against its numba kernel.
Equal to the last bit, everything (an efficiency enters as one division or one product, the same
IEEE operation in Python and in NumPy)."""
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from phev_cosim.dp.pack_kernels import pack_level, pack_row
from phev_cosim.dp.problem import inner_numpy, inner_numpy_level, pack_tables
from phev_cosim.model.battery import battery_state
from phev_cosim.model.instant import instant, instant_model
from phev_cosim.model.maps import lookup2d
from phev_cosim.model.params import load_params
from phev_cosim.model.powertrain import ModelOptions, evaluate, road_load, shaft_dynamics

P = load_params()
SETTINGS = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
finite = {"allow_nan": False, "allow_infinity": False}
#: states over the whole operating range and somewhat beyond (outside the maps, over the limits)
STATE = st.tuples(
    st.integers(0, 3),                                  # case
    st.floats(0.0, 500.0, **finite),                    # omega_ce (rad/s)
    st.floats(-20.0, 160.0, **finite),                  # T_e (N*m)
    st.floats(0.0, 45.0, **finite),                     # v (m/s)
    st.floats(-5.0, 5.0, **finite),                     # v_dot (m/s^2)
    st.floats(0.2, 0.9, **finite),                      # SOC
    st.floats(-400.0, 400.0, **finite),                 # forced engine acceleration (rad/s^2)
)
OPTIONS = [ModelOptions.fmu(), ModelOptions.fmu(trace_miss=True), ModelOptions.fmu(steer=True, trace_miss=True),
           ModelOptions(lookup="nearest", forced_start_soc_drop=True, standstill_ke_rule=True)]


def _same(a, b, rel=0.0):
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if rel == 0.0:
        return np.array_equal(a, b, equal_nan=True)
    return np.allclose(a, b, rtol=rel, atol=0.0, equal_nan=True)


def _arrays(states):
    return [np.array([s[i] for s in states], dtype=int if i == 0 else float) for i in range(7)]


@SETTINGS
@given(st.lists(STATE, min_size=1, max_size=8), st.booleans())
def test_shaft_dynamics_scalar_equals_array(states, steer):
    case, w, T, v, a, _, wdot = _arrays(states)
    rl = road_load(P, v, a)
    arr = shaft_dynamics(P, case, w, T, rl["omega_r2"], rl["omega_r2_dot"], rl["T_road"], rl["P_dem"], wdot, steer)
    for i, s in enumerate(states):
        rs = road_load(P, s[3], s[4])
        one = shaft_dynamics(P, s[0], s[1], s[2], rs["omega_r2"], rs["omega_r2_dot"], rs["T_road"], rs["P_dem"],
                             s[6], steer)
        for k in ("F", "omega_ce_dot", "omega_s1_dot", "T_mg1", "T_mg2_star", "omega_s1", "fold_denominator"):
            assert _same(one[k], np.broadcast_to(arr[k], case.shape)[i]), (k, s)


@SETTINGS
@given(st.lists(STATE, min_size=1, max_size=8), st.sampled_from(range(len(OPTIONS))))
def test_evaluate_scalar_equals_array(states, which):
    """The whole instant (shafts, saturation, the pack-limited drive's bisection, maps, pack,
    violations): the FMU's one-state call against a call on arrays of states."""
    opts = OPTIONS[which]
    case, w, T, v, a, soc, wdot = _arrays(states)
    arr = evaluate(P, case, w, T, v, a, soc, opts, wdot)
    for i, s in enumerate(states):
        one = evaluate(P, s[0], s[1], s[2], s[3], s[4], s[5], opts, s[6])
        for k, x in one.items():
            y = np.broadcast_to(arr[k], case.shape)[i]
            assert _same(x, y), (k, s, opts)


#: the FMU's switch sets, and linear look-ups without M/G2 saturation in a stop (the simulator
#: takes the float-only model for any options with linear look-ups)
FMU_OPTIONS = ([ModelOptions.fmu(steer=s, trace_miss=m) for s in (False, True) for m in (False, True)]
               + [ModelOptions(lookup="linear"), ModelOptions(lookup="linear", trace_miss=True)])


def _bits(x) -> object:
    """A value as its bits (a float's sign of zero counts; every NaN alike), for bit-for-bit checks."""
    x = float(x)
    return "nan" if x != x else np.float64(x).view(np.int64)
GRADE = st.one_of(st.just(0.0), st.floats(-0.3, 0.3, **finite))


@SETTINGS
@given(st.lists(STATE, min_size=1, max_size=8), st.sampled_from(range(len(FMU_OPTIONS))), GRADE,
       st.floats(0.2, 5.0, **finite), st.booleans())
def test_instant_equals_evaluate(states, which, grade, scale, standstill):
    """The FMU's float-only model (``instant``) against the array model on the same states, both
    as one-state calls and as one call on arrays: every key, to the last bit, for every switch
    set the FMU has, on a graded road and with a transition that is not 1 s long."""
    opts = FMU_OPTIONS[which]
    im = instant_model(P, opts)
    if standstill:
        states = [(s[0], s[1], s[2], 0.0, *s[4:]) for s in states]     # v == 0: the road-load switch
    case, w, T, v, a, soc, wdot = _arrays(states)
    arr = evaluate(P, case, w, T, v, a, soc, opts, wdot, scale, grade=np.full(len(states), grade))
    for i, s in enumerate(states):
        fast = instant(im, s[0], s[1], s[2], s[3], s[4], s[5], s[6], scale, grade)
        one = evaluate(P, s[0], s[1], s[2], s[3], s[4], s[5], opts, s[6], scale, grade=grade)
        assert list(fast) == list(one)          # the same keys in the same order (a saved state's bytes)
        for k, x in fast.items():
            assert _bits(x) == _bits(one[k]) == _bits(np.broadcast_to(arr[k], case.shape)[i]), (k, s, opts)


def test_instant_refuses_other_lookups():
    with pytest.raises(ValueError, match="linear"):
        instant_model(P, ModelOptions(lookup="nearest"))


def test_the_pack_limited_drive_binds_in_the_twin_test():
    """A state where the bisection runs (M/G2 over the pack's discharge limit): both paths give
    the same lowered torque, and it meets the limit (a check independent of either path)."""
    opts = ModelOptions.fmu(trace_miss=True)
    one = evaluate(P, 0, 0.0, 0.0, 20.0, 2.5, 0.6, opts)
    arr = evaluate(P, np.array([0, 0]), np.zeros(2), np.zeros(2), np.array([20.0, 5.0]), np.array([2.5, 0.1]),
                   np.full(2, 0.6), opts)
    assert one["T_mg2"] < one["T_mg2_star"] and one["T_miss"] > 0            # it bound
    assert one["T_mg2"] == arr["T_mg2"][0] and _same(one["P_batt"], arr["P_batt"][0])
    assert one["P_batt"] <= P.battery.P_max < one["P_batt"] + 50.0          # within the limit, at it
    fast = instant(instant_model(P, opts), 0, 0.0, 0.0, 20.0, 2.5, 0.6)     # the FMU's twin, the same
    assert all(_bits(fast[k]) == _bits(one[k]) for k in one) and list(fast) == list(one)


@SETTINGS
@given(st.lists(st.tuples(st.floats(0.0, 1.0, **finite), st.floats(-1e5, 1e5, **finite)), min_size=1, max_size=16))
def test_battery_state_scalar_equals_array(pairs):
    soc = np.array([s for s, _ in pairs])
    pw = np.array([p for _, p in pairs])
    arr = battery_state(P.battery, soc, pw)
    for i, (s, p) in enumerate(pairs):
        one = battery_state(P.battery, s, p)
        for k in ("voc", "r", "current", "soc_dot", "deliverable"):
            assert _same(one[k], arr[k][i]), (k, s, p)


@SETTINGS
@given(st.lists(st.tuples(st.floats(-100.0, 1200.0, **finite), st.floats(-400.0, 400.0, **finite)),
                min_size=1, max_size=16), st.sampled_from(["mg1", "mg2", "engine"]))
def test_bilinear_lookup_scalar_equals_array(points, which):
    m = {"mg1": P.mg1.efficiency_map, "mg2": P.mg2.efficiency_map, "engine": P.engine.fuel_rate_map}[which]
    sp = np.array([x for x, _ in points])
    tq = np.array([y for _, y in points])
    val, inside = lookup2d(m, sp, tq, "linear", 0.1)
    for i, (x, y) in enumerate(points):
        v1, in1 = lookup2d(m, float(x), float(y), "linear", 0.1)
        assert isinstance(v1, float)                    # the scalar twin ran, not the array code
        assert _same(v1, val[i]) and bool(in1) == bool(inside[i]), (x, y)


@SETTINGS
@given(st.floats(-8e4, 8e4, **finite), st.sampled_from([0.0, 1.0]), st.integers(0, 2))
def test_pack_update_numpy_equals_numba(P_batt, dropping, level):
    """The DDP's pack step over SOC nodes: the NumPy form (rollout, numpy engine) against the
    numba kernel (numba engine), on every node of a mesh that reaches past both SOC limits."""
    from phev_cosim.dp.problem import MeshSpec, soc_mesh
    grid = soc_mesh(P, MeshSpec(n_s=61))
    tab = pack_tables(P, grid, 1.0)
    soc = grid.values
    aux = np.array([P_batt, dropping * float(grid.dx)])
    n = len(soc)
    nxt, ok = np.empty(n), np.empty(n, bool)
    if level:
        g = np.empty(n)
        pack_level(aux, soc, np.ascontiguousarray(tab.T), 0, n, nxt, ok, g)
        ref_n, ref_ok, ref_g = inner_numpy_level(aux[None, :], soc, tab)
        assert _same(g, ref_g)
    else:
        pack_row(aux, soc, np.ascontiguousarray(tab.T), 0, n, nxt, ok)
        ref_n, ref_ok = inner_numpy(aux[None, :], soc, tab)
    assert _same(nxt, ref_n) and np.array_equal(ok, ref_ok)
    assert math.isfinite(float(np.nanmax(np.abs(nxt))))
