"""The model's equations against facts derived by hand from formulation §3-§6 (not from the code)."""
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from phev_cosim.dp.variants import THESIS
from phev_cosim.model.battery import battery_state
from phev_cosim.model.powertrain import OFF2OFF, OFF2ON, ON2OFF, ON2ON, ModelOptions, ddp_mechanical_step, ddp_soc_step, evaluate

OPTS = THESIS.options()
speeds = st.floats(0.5, 35.0)
accels = st.floats(-3.0, 3.0)


@settings(max_examples=200, deadline=None)
@given(w=st.floats(105.0, 420.0), T=st.floats(0.0, 100.0), v=speeds, a=accels)
def test_on2on_power_balance(params, w, T, v, a):
    """Thesis 3.10: T_e w_ce + T_mg1 w_s1 + T_mg2* w_r2 = P_dem."""
    s = evaluate(params, ON2ON, w, T, v, a, 0.5, OPTS)
    lhs = T * w + s["T_mg1"] * s["omega_s1"] + s["T_mg2_star"] * s["omega_r2"]
    assert abs(lhs - s["P_dem"]) <= 1e-9 * max(1.0, abs(s["P_dem"]), abs(T * w))


@settings(max_examples=100, deadline=None)
@given(w=st.floats(150.0, 420.0), v=speeds, a=accels)
def test_on2on_engine_drift_independent_of_torque(params, w, v, a):
    """Formulation §4: w_ce_dot = w_r2_dot (I_mg1 w_s1 R/S - I_mg2 w_r2) / (I_e w_ce + I_mg1 w_s1 (R+S)/S)."""
    t = params.transmission
    R, S = t.R, t.S
    w_r2 = t.K * v / params.vehicle.R_tire
    w_r2_dot = t.K * a / params.vehicle.R_tire
    w_s1 = ((R + S) * w - R * w_r2) / S
    den = t.I_e * w + t.I_mg1 * w_s1 * (R + S) / S
    expected = w_r2_dot * (t.I_mg1 * w_s1 * R / S - t.I_mg2 * w_r2) / den
    rates = [evaluate(params, ON2ON, w, T, v, a, 0.5, OPTS)["omega_ce_dot"] for T in (0.0, 40.0, 100.0)]
    assert np.allclose(rates, expected, rtol=1e-8, atol=1e-10)


@settings(max_examples=100, deadline=None)
@given(w=st.floats(105.0, 420.0), T=st.floats(0.0, 100.0), v=speeds, a=accels)
def test_gear_kinematics(params, w, T, v, a):
    """Ring, sun and carrier obey (R+S) w_c = R w_r + S w_s, in speeds and in rates (2.7, 2.27)."""
    t = params.transmission
    s = evaluate(params, ON2ON, w, T, v, a, 0.5, OPTS)
    assert np.isclose((t.R + t.S) * w, t.R * s["omega_r2"] + t.S * s["omega_s1"])
    lhs = (t.R + t.S) * s["omega_ce_dot"]
    rhs = t.R * s["omega_r2_dot"] + t.S * s["omega_s1_dot"]
    assert abs(lhs - rhs) <= 1e-8 * max(1.0, abs(rhs))


@settings(max_examples=100, deadline=None)
@given(v=st.floats(0.5, 16.0), a=accels)
def test_off2off_power_balance(params, v, a):
    s = evaluate(params, OFF2OFF, 0.0, 0.0, v, a, 0.5, OPTS)
    lhs = s["T_mg1"] * s["omega_s1"] + s["T_mg2_star"] * s["omega_r2"]
    assert abs(lhs - s["P_dem"]) <= 1e-9 * max(1.0, abs(s["P_dem"]))


def test_road_load_by_hand(params):
    """F_road at 20 m/s from the C.1 values, computed by hand."""
    v = params.vehicle
    s = evaluate(params, OFF2OFF, 0.0, 0.0, 20.0, 0.0, 0.5, OPTS)
    f = 0.009 * v.m * 9.81 + 0.3 / 0.287 * 20 + 0.5 * 1.2 * 2.23 * 0.26 * 400
    assert np.isclose(s["P_dem"], f * 20)
    assert evaluate(params, OFF2OFF, 0.0, 0.0, 0.0, 0.0, 0.5, OPTS)["P_dem"] == 0


def test_battery_small_power_matches_open_circuit(params):
    b = params.battery
    for soc in (0.35, 0.5, 0.75):
        for P in (50.0, -50.0):
            s = battery_state(b, soc, P)
            voc = np.interp(soc, b.voc_map.x, b.voc_map.z)
            assert np.isclose(s["soc_dot"], -P / (voc * b.Q_pack), rtol=1e-3)
    assert battery_state(b, 0.5, 10e3)["soc_dot"] < 0       # discharging lowers SOC
    assert battery_state(b, 0.5, -10e3)["soc_dot"] > 0


def test_battery_undeliverable_power(params):
    b = params.battery
    voc = np.interp(0.5, b.voc_map.x, b.voc_map.z)
    r = np.interp(0.5, b.r_dis_map.x, b.r_dis_map.z)
    pmax = voc**2 / (4 * r)
    assert battery_state(b, 0.5, 0.999 * pmax)["deliverable"]
    s = battery_state(b, 0.5, 1.001 * pmax)
    assert not s["deliverable"]
    nxt, feas = ddp_soc_step(params, 0.5, 1.001 * pmax, False, 1.0, 1e-3, OPTS)
    assert not feas and np.isfinite(nxt)


def test_battery_current_solves_power_equation(params):
    """I solves P = V_oc I - R I^2 and is the smaller root (Eq. 2.3, physical root)."""
    b = params.battery
    for P in (-30e3, -1e3, 1e3, 30e3):
        s = battery_state(b, 0.6, P)
        I = s["current"]
        assert np.isclose(s["voc"] * I - s["r"] * I * I, P, rtol=1e-10)
        assert abs(I) < s["voc"] / (2 * s["r"])


def test_forced_start_soc_drop_switch(params):
    m = ddp_mechanical_step(params, OFF2ON, 0.0, 0.0, 5.0, 0.0, 1.0, OPTS)
    assert m.start
    d = 0.01
    on, _ = ddp_soc_step(params, 0.5, 0.0, True, 1.0, d, THESIS.options())
    off, _ = ddp_soc_step(params, 0.5, 0.0, True, 1.0, d, ModelOptions.fmu())
    assert on <= 0.5 - d and off == 0.5


def test_standstill_kinetic_energy_rule(params):
    """At v == 0 a launch charges 2/dt x the kinetic energy at step end (A.5)."""
    a = 1.0
    on = ddp_mechanical_step(params, OFF2OFF, 0.0, 0.0, 0.0, a, 1.0, THESIS.options())
    off = ddp_mechanical_step(params, OFF2OFF, 0.0, 0.0, 0.0, a, 1.0, ModelOptions.fmu())
    t = params.transmission
    w_r2 = t.K * a / params.vehicle.R_tire
    w_s1 = -t.R / t.S * w_r2
    ke = 0.5 * t.I_mg1 * w_s1**2 + 0.5 * params.I_prime_mg2 * w_r2**2
    assert np.isclose(on.P_batt, 2 * ke)
    assert off.P_batt == 0.0          # all speeds are zero at the step's start


def test_mg2_saturation_and_friction_brake(params):
    """Hard braking at speed: M/G2 limited to P_min / w (or T_min), the brake takes the rest."""
    s = evaluate(params, OFF2OFF, 0.0, 0.0, 15.0, -3.0, 0.5, OPTS)
    m2 = params.mg2
    assert s["T_mg2_star"] * s["omega_r2"] < m2.P_min
    assert np.isclose(s["T_mg2"], max(m2.T_min, m2.P_min / s["omega_r2"]))
    assert np.isclose(s["T_fb"], params.transmission.K * (s["T_mg2"] - s["T_mg2_star"]))
    assert s["T_fb"] > 0


def test_stop_has_no_saturation_in_thesis(params):
    s_th = evaluate(params, ON2OFF, 150.0, 0.0, 15.0, -3.0, 0.5, THESIS.options(), omega_ce_dot_forced=-150.0)
    s_fmu = evaluate(params, ON2OFF, 150.0, 0.0, 15.0, -3.0, 0.5, ModelOptions.fmu(), omega_ce_dot_forced=-150.0)
    assert s_th["T_fb"] == 0 and s_th["T_mg2"] == s_th["T_mg2_star"]
    assert s_fmu["T_fb"] > 0


def test_constraint_flags_name_the_limit(params):
    # Engine torque above 75.2 lb-ft: only the engine-torque flag trips.
    m = ddp_mechanical_step(params, ON2ON, 250.0, 104.0, 10.0, 0.0, 1.0, OPTS)
    assert not m.feasible and m.violations["engine_torque"]
    # Engine-off driving above 36.2 mph puts M/G1 beyond -5500 rpm (formulation §6: the M/G1 speed limit).
    m = ddp_mechanical_step(params, OFF2OFF, 0.0, 0.0, 17.0, 0.0, 1.0, OPTS)
    assert m.violations["mg1_speed"] and not m.feasible
    m = ddp_mechanical_step(params, OFF2OFF, 0.0, 0.0, 15.0, 0.0, 1.0, OPTS)
    assert not m.violations["mg1_speed"]


def test_no_nan_on_the_fold(params):
    """On the fold w_ce = 0.4473 w_r2 the ON2ON denominator vanishes: infeasible, finite outputs."""
    t = params.transmission
    v = 20.0
    w_r2 = t.K * v / params.vehicle.R_tire
    Ipf = params.I_prime_f
    w_fold = (Ipf - t.S) * t.R / (Ipf * (t.R + t.S)) * w_r2
    assert np.isclose(w_fold / w_r2, 0.4473, atol=1e-4)
    s = evaluate(params, ON2ON, w_fold, 50.0, v, 0.5, 0.5, OPTS)
    assert s["viol_fold"]
    m = ddp_mechanical_step(params, ON2ON, np.array([w_fold]), 50.0, v, 0.5, 1.0, OPTS)
    assert np.all(np.isfinite(m.P_batt)) and np.all(np.isfinite(m.omega_ce_next))
