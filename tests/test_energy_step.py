"""The one-second DDP step's energy against the exact integral over a constant-acceleration step
(formulation §9, gap cause 3): the thesis's start-of-step evaluation misses 0.5 m a^2 dt of kinetic energy;
the mid-step variant books it."""
import numpy as np
import pytest
from scipy.integrate import quad

from phev_cosim.dp.variants import THESIS
from phev_cosim.fmu.run import FmuRunner
from phev_cosim.model.powertrain import OFF2OFF, ddp_mechanical_step, road_load


@pytest.mark.parametrize("v0, a", [(5.0, 1.5), (10.0, -2.0), (14.0, 0.8)])
def test_wheel_energy_of_one_step(params, v0, a):
    dt = 1.0
    exact, _ = quad(lambda t: float(road_load(params, v0 + a * t, a)["P_dem"]), 0.0, dt)
    start = ddp_mechanical_step(params, OFF2OFF, 0.0, 0.0, v0, a, dt, THESIS.options())
    mid = ddp_mechanical_step(params, OFF2OFF, 0.0, 0.0, v0, a, dt, THESIS.with_switches(mid_step_speed=True).options())
    booked_start = float(start.signals["P_dem"]) * dt
    booked_mid = float(mid.signals["P_dem"]) * dt
    missed = 0.5 * params.vehicle.m * a * a * dt
    # kinetic part alone: m a v booked at the start speed vs m a times the exact mean speed
    kin_booked = float(start.signals["P_dem"] - start.signals["F_road"] * v0) * dt
    kin_exact = params.vehicle.m * a * (v0 + 0.5 * a * dt) * dt
    assert kin_exact - kin_booked == pytest.approx(missed, rel=1e-9)     # the thesis's miss, by hand
    assert exact - booked_start > 0.9 * missed if a > 0 else exact - booked_start > 0
    assert abs(booked_mid - exact) < 0.01 * missed                        # midpoint: only road-load curvature

def test_mid_step_battery_energy_matches_fmu(params, fmu_path):
    """EV launch step 5 -> 6.5 m/s: the DDP's P_batt dt (mid-step, linear maps) vs the FMU's integral."""
    v0, a = 5.0, 1.5
    opts = THESIS.with_switches(mid_step_speed=True, lookup="linear").options()
    m = ddp_mechanical_step(params, OFF2OFF, 0.0, 0.0, v0, a, 1.0, opts)
    th = ddp_mechanical_step(params, OFF2OFF, 0.0, 0.0, v0, a, 1.0, THESIS.with_switches(lookup="linear").options())
    with FmuRunner(fmu_path, {"soc0": 0.6, "h": 0.001}) as r:
        r.step(1.0, v0, a, False, 0.0)
        e_fmu = r.get()["E_batt"]
    assert abs(float(m.P_batt) - e_fmu) < 0.01 * e_fmu
    assert abs(float(th.P_batt) - e_fmu) > 3 * abs(float(m.P_batt) - e_fmu)   # the thesis step misses more


def test_one_step_errors_vanish_on_the_models_own_trajectory(params, udds):
    """Feed the diagnostic a 'replay' produced by the DDP model itself (no snapping, actual
    states): its one-step errors must be zero; on a changed trajectory they must not."""
    import pandas as pd

    from phev_cosim.dp.problem import MeshSpec, PHEVProblem
    from phev_cosim.model.powertrain import ddp_soc_step
    from phev_cosim.validation.diagnostics import one_step_errors
    prob = PHEVProblem(params, udds.window(20, 80), MeshSpec(n_s=221))
    n = prob.n_steps
    soc, fuel = [0.6], [0.0]
    for k in range(n):                      # engine off all along (input 0 at the off node)
        m = ddp_mechanical_step(params, OFF2OFF, 0.0, 0.0, prob.cycle.speed[k], prob.cycle.accel[k], 1.0, prob.options)
        nxt, _ = ddp_soc_step(params, soc[-1], m.P_batt, False, 1.0, prob.d_soc, prob.options)
        soc.append(float(nxt))
        fuel.append(fuel[-1] + float(m.fuel_g))
    rep = pd.DataFrame({"t_s": np.arange(n + 1), "node_w": 0, "input": 0, "omega_ce": 0.0, "soc": soc, "fuel_g": fuel})
    e = one_step_errors(prob, rep)
    assert abs(e["dsoc_err"].sum()) < 1e-12 and e["fuel_err_g"].sum() == 0
    rep["soc"] = np.array(soc) * 1.001
    assert abs(one_step_errors(prob, rep)["dsoc_err"].sum()) > 1e-6
