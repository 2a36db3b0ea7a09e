"""Road grade (formulation §2-§3): the cycle file's grade columns, the road load on a ramp by
hand, the flat road unchanged bit for bit, the DDP's step against the FMU on a ramp, and a
graded hill of a few minutes solved and replayed."""
import math
import warnings
from dataclasses import replace

import numpy as np
import pytest

from phev_cosim.dp.problem import MeshSpec, PHEVProblem
from phev_cosim.dp.variants import THESIS, VARIANTS
from phev_cosim.fmu.run import FmuRunner
from phev_cosim.model.cycles import CycleError, CycleWarning, load_cycle
from phev_cosim.model.powertrain import OFF2OFF, ON2ON, ddp_mechanical_step, evaluate, road_load


def _write(tmp_path, text, name="c.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_road_load_on_a_ramp_by_hand(params):
    """15 m/s, 0.3 m/s^2 up a 6% ramp: every force typed from the vehicle's numbers."""
    veh = params.vehicle
    v, a, g = 15.0, 0.3, 0.06
    th = math.atan(g)
    cos_th, sin_th = 1 / math.sqrt(1 + g * g), g / math.sqrt(1 + g * g)    # of atan(0.06), by hand
    f_roll = veh.mu_roll * veh.m * veh.g * cos_th
    f_climb = veh.m * veh.g * sin_th
    f_damp = veh.Cw / veh.R_tire * v
    f_drag = 0.5 * veh.rho_air * veh.A_fr * veh.C_d * v ** 2
    rl = road_load(params, v, a, th)
    assert rl["F_road"] == pytest.approx(f_roll + f_climb + f_damp + f_drag, rel=1e-12)
    assert rl["P_dem"] == pytest.approx((f_roll + f_climb + f_damp + f_drag + veh.m * a) * v, rel=1e-12)
    # the extra power is the rate of potential energy m g (v sin th), less the rolling resistance
    # that the ramp's normal force takes away
    flat = road_load(params, v, a)
    extra = veh.m * veh.g * v * sin_th - veh.mu_roll * veh.m * veh.g * (1 - cos_th) * v
    assert rl["P_dem"] - flat["P_dem"] == pytest.approx(extra, rel=1e-9)
    # downhill the same force pulls; at rest the brakes hold the car (no force, as rolling resistance)
    assert road_load(params, v, a, -th)["F_road"] == pytest.approx(f_roll - f_climb + f_damp + f_drag, rel=1e-12)
    assert road_load(params, 0.0, a, th)["F_road"] == 0.0
    # arrays and one instant give the same numbers
    arr = road_load(params, np.array([v, v]), np.array([a, a]), np.array([th, 0.0]))
    assert arr["F_road"][0] == rl["F_road"] and arr["F_road"][1] == flat["F_road"]


def test_flat_road_is_bit_identical(params, udds):
    """A grade of 0 takes the flat arithmetic: no change to any number of any step."""
    cyc = udds.window(0, 300)
    flat = PHEVProblem(params, cyc, MeshSpec(n_s=41), THESIS)
    zero = PHEVProblem(params, type(cyc)(cyc.name, cyc.speed, cyc.dt, cyc.source, np.zeros(cyc.n_samples)),
                       MeshSpec(n_s=41), THESIS)
    # a graded cycle whose grade is 0 on the first half: those steps are the flat ones exactly
    g = np.where(np.arange(cyc.n_samples) < 150, 0.0, 0.03)
    half = PHEVProblem(params, type(cyc)(cyc.name, cyc.speed, cyc.dt, cyc.source, g), MeshSpec(n_s=41),
                       THESIS)
    ks = np.arange(150)
    a, b, c = (p._mechanical_tables(ks) for p in (flat, zero, half))
    for name in a:
        assert np.array_equal(a[name], b[name]) and np.array_equal(a[name], c[name]), name
    later = half._mechanical_tables(np.arange(150, 200))
    assert not np.array_equal(later["P_batt"], flat._mechanical_tables(np.arange(150, 200))["P_batt"])
    s = evaluate(params, ON2ON, 250.0, 80.0, 12.0, 0.4, 0.6, THESIS.options())
    s0 = evaluate(params, ON2ON, 250.0, 80.0, 12.0, 0.4, 0.6, THESIS.options(), grade=0.0)
    assert all(np.array_equal(s[k], s0[k]) for k in s)
    assert flat.metadata() == zero.metadata() and "grade_sha" in half.metadata()


def test_grade_columns(tmp_path):
    rows = "".join(f"{t},{10.0},{x}\n" for t, x in ((0, 2.0), (1, 2.0), (2, -1.0), (3, -1.0)))
    pct = load_cycle(_write(tmp_path, "time_s,speed_mps,grade_pct\n" + rows))
    frac = load_cycle(_write(tmp_path, "time_s,speed_mps,grade\n" + rows.replace(",2.0", ",0.02")
                             .replace(",-1.0", ",-0.01"), "f.csv"))
    assert np.allclose(pct.grade, np.arctan([0.02, 0.02, -0.01, -0.01]), rtol=0, atol=1e-15)
    assert np.allclose(frac.grade, pct.grade, rtol=0, atol=1e-15)
    # 10 m along the road per step: up 10 sin(atan 0.02) m twice, down 10 sin(atan 0.01) m once
    d = pct.describe()
    assert d["elevation_gain_m"] == pytest.approx(2 * 0.2 / math.sqrt(1.0004), rel=1e-12)
    assert d["elevation_loss_m"] == pytest.approx(0.1 / math.sqrt(1.0001), rel=1e-12)
    # elevation: the sine of each step's angle is its rise over its distance (10 m a step)
    elev = load_cycle(_write(tmp_path, "time_s,speed_mps,elevation_m\n0,10,100\n1,10,100.5\n2,10,100.5\n"
                             "3,10,100.2\n", "e.csv"))
    assert np.allclose(np.sin(elev.grade[:3]), [0.05, 0.0, -0.03], rtol=0, atol=1e-12)
    assert elev.elevation_gain_m == pytest.approx(0.5) and elev.elevation_loss_m == pytest.approx(0.3)
    # a column of zeros is a flat road, the same cycle as without it
    assert load_cycle(_write(tmp_path, "time_s,speed_mps,grade\n0,1,0\n1,2,0\n", "z.csv")).grade is None


def test_unused_column_is_named_in_one_warning(tmp_path):
    p = _write(tmp_path, "time_s,speed_mps,grade,lat,lon\n0,1,0.01,1,2\n1,2,0.01,1,2\n")
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        c = load_cycle(p)
    msgs = [str(x.message) for x in w if issubclass(x.category, CycleWarning)]
    assert len(msgs) == 1 and "lat, lon" in msgs[0] and str(p) in msgs[0] and "\n" not in msgs[0]
    assert c.grade is not None


@pytest.mark.parametrize("header, body, msg", [
    ("time_s,speed_mps,grade", "0,1,0.5\n1,1,0.5\n", "line 2: grade 0.5 is steeper"),
    ("time_s,speed_mps,grade_pct", "0,1,3\n1,1,x\n", "line 3: grade_pct: expected a number"),
    ("time_s,speed_mps,grade,elevation_m", "0,1,0,1\n1,1,0,1\n", "2 grade columns"),
    ("time_s,speed_mps,elevation_m", "0,1,0\n1,1,5\n", "steeper than 35%"),
])
def test_bad_grade_refused(tmp_path, header, body, msg):
    p = _write(tmp_path, header + "\n" + body)
    with pytest.raises(CycleError) as e:
        load_cycle(p)
    assert str(p) in str(e.value) and msg in str(e.value)


@pytest.mark.parametrize("v0, a, pct", [(15.0, 0.0, 5.0), (12.0, 0.5, 3.0), (18.0, -0.4, -4.0)])
def test_ddp_step_matches_fmu_on_a_ramp(params, fmu_path, v0, a, pct):
    """One EV step on a ramp: the DDP's P_batt dt (mid-step, linear maps) against the FMU's
    integral at h = 1 ms; the ramp's own share is many times the tolerance."""
    th = math.atan(pct / 100)
    opts = THESIS.with_switches(mid_step_speed=True, lookup="linear").options()
    m = ddp_mechanical_step(params, OFF2OFF, 0.0, 0.0, v0, a, 1.0, opts, grade=th)
    flat = ddp_mechanical_step(params, OFF2OFF, 0.0, 0.0, v0, a, 1.0, opts)
    with FmuRunner(fmu_path, {"soc0": 0.6, "h": 0.001}) as r:
        assert r.step(1.0, v0, a, False, 0.0, grade=th)
        e_fmu = r.get()["E_batt"]
    assert abs(float(m.P_batt) - e_fmu) < 0.01 * abs(e_fmu)
    assert abs(float(flat.P_batt) - e_fmu) > 10 * abs(float(m.P_batt) - e_fmu)


def test_fmu_grade_is_a_last_input_with_default_zero(fmu_path, params):
    """The grade input comes after every earlier variable (their value references stay); left
    at its default the FMU runs the flat road exactly."""
    from fmpy import read_model_description
    md = read_model_description(str(fmu_path))
    names = [v.name for v in md.modelVariables]
    g = next(v for v in md.modelVariables if v.name == "grade")
    assert names[-1] == "grade" and g.causality == "input" and float(g.start) == 0.0 and g.unit == "rad"
    runs = []
    for grade in (None, 0.0, 0.04):
        with FmuRunner(fmu_path, {"soc0": 0.6}) as r:
            for k in range(5):
                r.step(1.0, 10.0 + k, 1.0, False, 0.0, grade=grade)
            runs.append(r.get())
    assert runs[0] == runs[1] and runs[2]["E_batt"] > runs[0]["E_batt"]
    with FmuRunner(fmu_path, {"soc0": 0.6}) as r:                    # a wall is refused, not run
        assert not r.step(1.0, 10.0, 0.0, False, 0.0, grade=2.0)
        assert "road grade 2 rad" in r.messages[-1][2]


def hill_csv(tmp_path):
    """A 4-minute hill: launch, 80 s up 5%, 80 s down 5%, 40 s on the flat, stop."""
    t = np.arange(241.0)
    v = np.clip(np.minimum(t / 20.0, (240.0 - t) / 20.0), 0.0, 1.0) * 20.0
    pct = np.where((t >= 20) & (t < 100), 5.0, np.where((t >= 100) & (t < 180), -5.0, 0.0))
    body = "".join(f"{a:g},{b:.6f},{c:g}\n" for a, b, c in zip(t, v, pct))
    return _write(tmp_path, "# a synthetic hill\ntime_s,speed_mps,grade_pct\n" + body, "hill.csv")


def test_graded_hill_ddp_and_fmu_agree(tmp_path):
    """The recommended DDP at 221 points on the hill, replayed through the FMU: both headline
    gaps (depletion from 0.8, charge-corrected fuel from 0.3) within 1%."""
    from phev_cosim.validation.validate import ValidationConfig, gaps, run_validation
    path = hill_csv(tmp_path)
    cyc = load_cycle(path)
    assert cyc.elevation_gain_m == pytest.approx(80 * 20 * 0.05 / math.sqrt(1.0025), rel=1e-6)
    cfg = ValidationConfig(cycle=str(path), soc_points=(221,), soc0s=(0.8, 0.3), variants=(VARIANTS["recommended"],),
                           workers=1, cache_dir=str(tmp_path / "cache"), h_check="none")
    df, _, _ = run_validation(cfg, progress=False, log=lambda m: None)
    g = gaps(df).iloc[0]
    assert g["ddp_feasible"]
    assert abs(g["depletion_gap_pct"]) <= 1.0 and abs(g["cc_fuel_gap_pct"]) <= 1.0


def test_cycles_cli_shows_elevation_and_one_line_warning(tmp_path, capsys):
    from phev_cosim.cli import main
    assert main(["cycles", "--cycle", str(hill_csv(tmp_path))]) == 0
    out = capsys.readouterr().out
    gain = 80 * 20 * 0.05 / math.sqrt(1.0025)                         # 80 steps of 20 m up 5%
    assert f"elevation +{gain:.1f} m / -{gain:.1f} m" in out and "steepest 5.0%" in out
    # the unused column: one line on stderr (in a process of its own, outside pytest's capture)
    import subprocess
    import sys
    p = _write(tmp_path, "time_s,speed_mps,grade_pct,lat\n0,1,1,3\n1,2,1,3\n")
    r = subprocess.run([sys.executable, "-m", "phev_cosim", "cycles", "--cycle", str(p)], capture_output=True,
                       text=True)
    err = r.stderr.strip().splitlines()
    assert r.returncode == 0 and len(err) == 1 and err[0].startswith("warning: ") and "lat" in err[0]


def test_steered_engine_step_matches_fmu_on_a_ramp(params, fmu_path):
    """A running engine held at 250 rad/s at 80 N*m, 15 m/s up 4%: the steered DDP step's fuel
    and pack energy (mid-step, linear maps) against the FMU's integral with the speed command."""
    th = math.atan(0.04)
    opts = replace(VARIANTS["recommended"].options(), steer=True, trace_miss=True)
    m = ddp_mechanical_step(params, ON2ON, 250.0, 80.0, 15.0, 0.0, 1.0, opts, omega_next=250.0, grade=th)
    flat = ddp_mechanical_step(params, ON2ON, 250.0, 80.0, 15.0, 0.0, 1.0, opts, omega_next=250.0)
    start = {"soc0": 0.6, "h": 0.001, "engine_on0": True, "omega_ce0": 250.0, "speed_control": "command",
             "trace_miss": True}
    with FmuRunner(fmu_path, start) as r:
        assert r.step(1.0, 15.0, 0.0, True, 80.0, 250.0, grade=th)
        out = r.get()
    assert bool(m.feasible) and float(m.fuel_g) == pytest.approx(out["fuel_mass"], rel=1e-3)
    assert abs(float(m.P_batt) - out["E_batt"]) < 0.01 * abs(out["E_batt"])
    assert abs(float(flat.P_batt) - out["E_batt"]) > 10 * abs(float(m.P_batt) - out["E_batt"])
