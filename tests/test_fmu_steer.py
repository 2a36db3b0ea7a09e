"""The FMU's engine-speed command and trace miss, against integrations written here.

The steered running engine is integrated from the gear set's four node equations (the Case
Study 2 form, ``four_variable_shafts``) with M/G1's torque solved in this file so that the engine
speed moves at the commanded rate: none of the model's steered-ON2ON code is used. The trace-miss
energy is integrated from M/G2's unsaturated demand and its drive limits (torque, power, and
the battery's discharge limit, solved here with a root finder) written out here.
"""
import numpy as np
import pytest
from scipy.optimize import brentq

from phev_cosim.fmu.run import FmuRunner, run_schedule
from phev_cosim.model.battery import battery_state
from phev_cosim.model.powertrain import (
    OFF2OFF,
    OFF2ON,
    ModelOptions,
    electric_power,
    engine_fuel_rate,
    evaluate,
    four_variable_shafts,
    mg2_saturate,
    road_load,
)


def steered_schedule(cycle, n):
    """On between 5 and 25 m/s at 40-80 N*m; the speed command walks between 120 and 300 rad/s."""
    v = cycle.speed[:n]
    on = (v > 5.0) & (v < 25.0)
    T = 60.0 + 20.0 * np.sin(np.arange(n) / 7.0)
    w = 210.0 + 90.0 * np.sin(np.arange(n) / 11.0)
    return on, T, w


def on_rates(params, w, T_e, wdot, v, a, soc, opts):
    """A running engine whose speed moves at ``wdot``: M/G1's torque from the node equations."""
    rl = road_load(params, v, a)
    def shafts(t1):
        return four_variable_shafts(params, w, T_e, t1, rl["omega_r2"], rl["omega_r2_dot"], rl["T_road"])
    r0, r1 = shafts(0.0)["omega_ce_dot"], shafts(1.0)["omega_ce_dot"]
    sh = shafts((wdot - r0) / (r1 - r0))                 # omega_ce_dot is affine in T_mg1
    assert sh["omega_ce_dot"] == pytest.approx(wdot, abs=1e-9)
    T_mg2, _, _ = mg2_saturate(params, sh["T_mg2_star"], rl["omega_r2"], True)
    el = electric_power(params, sh["T_mg1"], sh["omega_s1"], T_mg2, rl["omega_r2"], opts)
    fuel, _ = engine_fuel_rate(params, 3, w, T_e, opts)
    bs = battery_state(params.battery, soc, el["P_batt"])
    return bs["soc_dot"], fuel


def direct_steered(params, cycle, on, T, w_cmd, h, soc0):
    """Heun at step h; modes off, starting (1 s), on (steered to w_cmd[k] by each step's end)."""
    opts = ModelOptions.fmu()
    soc, w, mode, timer, fuel = soc0, 0.0, "off", 0.0, 0.0
    socs, ws, fuels = [soc], [w], [fuel]
    for k in range(len(on)):
        v, a, tau = cycle.speed[k], cycle.accel[k], 0.0
        assert not (mode == "on" and not on[k]), "this schedule never stops the engine"
        while 1.0 - tau > 1e-12:
            if mode == "off" and on[k]:
                mode, timer, w = "starting", 0.0, 0.0
            seg = min(h, 1.0 - tau, 1.0 - timer if mode == "starting" else 1.0)
            if mode == "on":
                wdot = (w_cmd[k] - w) / (1.0 - tau)
                r0 = on_rates(params, w, T[k], wdot, v + a * tau, a, soc, opts)
                r1 = on_rates(params, w + wdot * seg, T[k], wdot, v + a * (tau + seg), a, soc + r0[0] * seg, opts)
                dsoc, dfuel, dw = 0.5 * (r0[0] + r1[0]), 0.5 * (r0[1] + r1[1]), wdot
            else:
                case = OFF2ON if mode == "starting" else OFF2OFF
                wd = params.engine.omega_rev if mode == "starting" else 0.0
                e0 = evaluate(params, case, w, 0.0, v + a * tau, a, soc, opts, wd, 1.0)
                e1 = evaluate(params, case, w + e0["omega_ce_dot"] * seg, 0.0, v + a * (tau + seg), a,
                              soc + e0["soc_dot"] * seg, opts, wd, 1.0)
                dsoc = 0.5 * (e0["soc_dot"] + e1["soc_dot"])
                dfuel = 0.5 * (e0["fuel_rate"] + e1["fuel_rate"])
                dw = 0.5 * (e0["omega_ce_dot"] + e1["omega_ce_dot"])
            soc, w, fuel, tau = soc + dsoc * seg, w + dw * seg, fuel + dfuel * seg, tau + seg
            if mode == "starting":
                timer += seg
                if timer >= 1.0 - 1e-12:
                    mode, timer, w = "on", 0.0, params.engine.omega_rev
        socs.append(soc)
        ws.append(w)
        fuels.append(fuel)
    return np.array(socs), np.array(ws), np.array(fuels)


def test_speed_command_matches_node_equations(fmu_path, params, udds):
    n = 400
    on, T, w_cmd = steered_schedule(udds, n)
    # the schedule may not stop the engine: keep it on once started
    on = np.maximum.accumulate(on)
    with FmuRunner(fmu_path, {"soc0": 0.6, "speed_control": "command"}) as r:
        df = run_schedule(r, udds.speed[:n], udds.accel[:n], on, T, 1.0, w_cmd)
    soc, w, fuel = direct_steered(params, udds, on, T, w_cmd, 0.1, 0.6)
    assert on.sum() > 300
    running = np.flatnonzero(df["engine_state"].to_numpy()[1:] == 2) + 1
    assert len(running) > 300
    # the engine is where it was told to be at every communication point where it was running
    # through the step (the step that ends a start lands at omega_rev)
    was_on = running[df["engine_state"].to_numpy()[running - 1] == 2]
    assert np.max(np.abs(df["omega_ce"].to_numpy()[was_on] - w_cmd[was_on - 1])) < 1e-9
    assert np.max(np.abs(df["omega_ce"].to_numpy() - w)) < 1e-9
    assert np.max(np.abs(df["soc"].to_numpy() - soc)) < 1e-9
    assert np.max(np.abs(df["fuel_mass"].to_numpy() - fuel)) < 1e-9


def test_default_speed_control_ignores_the_command(fmu_path, udds):
    """Without speed_control the FMU is the drifting-engine model: the command has no effect."""
    n = 200
    on, T, w_cmd = steered_schedule(udds, n)
    runs = []
    for cmd in (None, w_cmd):
        with FmuRunner(fmu_path, {"soc0": 0.6}) as r:
            runs.append(run_schedule(r, udds.speed[:n], udds.accel[:n], on, T, 1.0, cmd))
    assert np.array_equal(runs[0]["soc"].to_numpy(), runs[1]["soc"].to_numpy())
    assert np.array_equal(runs[0]["omega_ce"].to_numpy(), runs[1]["omega_ce"].to_numpy())


def test_trace_miss_energy_integrates_the_shortfall(fmu_path, params):
    """US06 with the engine off: M/G2 cannot drive its hard accelerations alone. With trace_miss
    the FMU delivers its limits and counts the rest; without, it counts an M/G2 violation."""
    from phev_cosim import load_cycle
    us06 = load_cycle("us06")
    n = 120
    off = np.zeros(n, bool)
    zeros = np.zeros(n)
    out = {}
    for miss in (False, True):
        with FmuRunner(fmu_path, {"soc0": 0.7, "trace_miss": miss}) as r:
            out[miss] = run_schedule(r, us06.speed[:n], us06.accel[:n], off, zeros)
    m2 = params.mg2
    h, energy, seconds = 0.1, 0.0, 0.0

    opts = ModelOptions.fmu()

    def shortfall(v, a):
        rl = road_load(params, v, a)
        s = evaluate(params, OFF2OFF, 0.0, 0.0, v, a, 0.7, opts, with_pack=False)
        wr2 = rl["omega_r2"]
        top = min(m2.T_max, m2.P_max / wr2) if wr2 > 0 else m2.T_max

        def excess(t2):            # battery power above its discharge limit with M/G2 at t2
            return electric_power(params, s["T_mg1"], s["omega_s1"], t2, wr2, opts)["P_batt"] - params.battery.P_max
        if s["T_mg2_star"] > 0 and excess(min(top, s["T_mg2_star"])) > 0:
            top = brentq(excess, 0.0, min(top, s["T_mg2_star"]), xtol=1e-12)
        return max(s["T_mg2_star"] - top, 0.0) * wr2             # M/G2 shaft power not delivered

    for k in range(n):
        v, a = us06.speed[k], us06.accel[k]
        for j in range(10):
            p0, p1 = shortfall(v + a * j * h, a), shortfall(v + a * (j + 1) * h, a)
            energy += 0.5 * (p0 + p1) * h
            seconds += h if p0 > 0 else 0.0
    assert seconds > 5
    last_miss, last_plain = out[True].iloc[-1], out[False].iloc[-1]
    assert last_miss["trace_miss_energy"] == pytest.approx(energy, rel=1e-6)
    assert last_miss["trace_miss_time"] == pytest.approx(seconds, abs=1e-9)
    assert last_plain["trace_miss_energy"] == 0.0 and last_plain["trace_miss_time"] == 0.0
    assert (last_plain["viol_time_mg2_torque"] + last_plain["viol_time_mg2_power"]
            + last_plain["viol_time_batt_power"]) >= seconds - 1e-9
    assert last_miss["viol_time_mg2_torque"] == 0.0 and last_miss["viol_time_mg2_power"] == 0.0
    assert last_miss["viol_time_batt_power"] == 0.0 < last_plain["viol_time_batt_power"]
    # M/G2 delivering less costs the pack less
    assert last_miss["E_batt"] < last_plain["E_batt"]
