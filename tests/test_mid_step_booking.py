"""Booking a step at its mid-step engine speed, checked against the continuous-time simulator,
and the recommended DDP on the full UDDS against the FMU, with its gap budget.

The judge for the one-step booking is the FMU's integrator run with a fine step on the same
transition (its own code path, a scalar Heun integration over the step): booked at the
start-of-step engine speed the DDP misses the energy a stop gives back several times over; at the
mid-step speed it is within a few percent.
"""
import numpy as np
import pytest

from phev_cosim.dp.variants import VARIANTS
from phev_cosim.fmu.simulator import PowertrainSimulator
from phev_cosim.model.battery import pack_energy_between
from phev_cosim.model.powertrain import ON2OFF, ON2ON, ddp_mechanical_step, ddp_soc_step
from phev_cosim.validation.validate import ValidationConfig, gaps, run_validation

#: the targets for the recommended DDP (docs/validation.md): both headline gaps within 1% of
#: the FMU at 221 SOC points, FMU violation time at most 2 s, engine starts as planned +-1
GAP_PCT = 1.0
VIOLATION_S = 2.0


def _steered(variant):
    """The model switches of a steered variant's DDP problem (the variant's own options)."""
    o = variant.options()
    assert o.steer and o.trace_miss == variant.trace_miss
    return o


def _fmu_step_energy(params, v, a, w0, on_cmd, T, w_cmd=0.0, soc=0.6):
    """The pack's chemical energy (J) and fuel (g) the FMU's integrator books over one second."""
    sim = PowertrainSimulator(params, h=0.001, speed_control="command", trace_miss=True)
    sim.reset(soc0=soc, engine_on=True, omega0=w0)
    sim.do_step(1.0, v, a, on_cmd, T, w_cmd)
    return sim.state.e_chem_J, sim.state.fuel_g, sim.state.soc


def _ddp_step_energy(params, opts, case, v, a, w0, T, w1, soc=0.6):
    m = ddp_mechanical_step(params, case, w0, T, v, a, 1.0, opts, omega_next=w1)
    nxt, _ = ddp_soc_step(params, soc, m.P_batt, m.start, 1.0, 0.0, opts)
    return float(pack_energy_between(params.battery, soc, float(nxt))), float(m.fuel_g), bool(m.feasible)


@pytest.mark.parametrize("case, w0, T, w1", [(ON2OFF, 307.0, 0.0, 0.0), (ON2ON, 180.0, 60.0, 240.0),
                                              (ON2ON, 300.0, 40.0, 225.0)])
def test_mid_step_engine_speed_books_what_the_simulator_integrates(params, case, w0, T, w1):
    """A stop from 307 rad/s at 13.6 m/s (UDDS, t = 88 s) and two steered speed changes."""
    v, a = 13.6, -0.4
    e_fmu, f_fmu, _ = _fmu_step_energy(params, v, a, w0, case == ON2ON, T, w1)
    mid = _steered(VARIANTS["recommended"])
    start = _steered(VARIANTS["recommended"].with_switches(mid_step_engine_speed=False))
    e_mid, f_mid, ok = _ddp_step_energy(params, mid, case, v, a, w0, T, w1)
    e_start, _, _ = _ddp_step_energy(params, start, case, v, a, w0, T, w1)
    assert ok
    err_mid, err_start = abs(e_mid - e_fmu), abs(e_start - e_fmu)
    # the error of the mid-step booking is a small fraction of the start-of-step one's
    assert err_mid < 0.25 * err_start, (e_fmu, e_mid, e_start)
    if case == ON2ON:
        assert f_mid == pytest.approx(f_fmu, rel=0.03)


def test_torque_limit_is_checked_at_both_ends(params):
    """A torque the engine can give at the start speed but not at the end speed (its maximum
    falls with the speed below 1600 rpm) is infeasible with the mid-step booking, and was not
    with the start-of-step one."""
    tmax = lambda w: min(params.engine.T_max, float(np.polyval(params.engine.max_torque_polynomial, w)))
    w0, w1, T = 200.0, 120.0, 95.0
    assert tmax(w1) < T < tmax(w0)           # the hand check of the premise
    rec = VARIANTS["recommended"]
    m = ddp_mechanical_step(params, ON2ON, w0, T, 10.0, 0.0, 1.0, _steered(rec), omega_next=w1)
    old = ddp_mechanical_step(params, ON2ON, w0, T, 10.0, 0.0, 1.0,
                              _steered(rec.with_switches(mid_step_engine_speed=False)), omega_next=w1)
    assert bool(m.violations["engine_torque"]) and not bool(m.feasible)
    assert not bool(old.violations["engine_torque"])


@pytest.fixture(scope="module")
def udds_recommended(tmp_path_factory):
    d = tmp_path_factory.mktemp("rec")
    cfg = ValidationConfig(soc_points=(221,), variants=(VARIANTS["recommended"],), workers=2,
                           cache_dir=str(d / "cache"), h_check="all")
    df, _, _ = run_validation(cfg, progress=False, log=lambda m: None)
    return df, gaps(df)


def test_recommended_within_one_percent_on_udds(udds_recommended):
    df, g = udds_recommended
    h = g.iloc[0]
    assert h["ddp_feasible"]
    assert abs(h["depletion_gap_pct"]) <= GAP_PCT, h.to_dict()
    assert abs(h["cc_fuel_gap_pct"]) <= GAP_PCT, h.to_dict()
    for r in df.to_dict("records"):
        assert r["fmu_violation_total_s"] <= VIOLATION_S, (r["soc0"], r["fmu_violation_s"])
        assert abs(r["fmu_engine_starts"] - r["ddp_engine_starts"]) <= 1, r["soc0"]
        assert bool(r["h_converged"]), r["soc0"]


def test_gap_budget_adds_up_to_the_reported_gap(udds_recommended):
    """The parts are computed from the replay's trajectory, step by step; the total they must
    add up to is the report's gap, from the prediction's and the FMU's own totals."""
    df, _ = udds_recommended
    for r in df.to_dict("records"):
        b = r["gap_budget"]
        fuel = b["cc_fuel_g"]
        parts = sum(v for k, v in fuel.items() if k != "total")
        gap_g = r["ddp_cc_fuel_g"] - r["fmu_cc_fuel_g"]
        assert parts == pytest.approx(gap_g, abs=0.1), fuel
        soc = b["depletion"]
        assert sum(v for k, v in soc.items() if k != "total") == pytest.approx(
            r["ddp_soc_depletion"] - r["fmu_soc_depletion"], abs=1e-9)
        assert sum(b["steps"].values()) == 1369
