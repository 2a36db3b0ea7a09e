"""The FMU in a C++ host: the `ecos` command-line simulator from the ecospy wheel, with the
environment `fmu-env` prints, against FMPy."""
import os
import shutil
import stat
import subprocess
from importlib import resources

import numpy as np
import pandas as pd
import pytest

from phev_cosim.cli import main
from phev_cosim.fmu.hosts import check, ecos_scenario, host_environment
from phev_cosim.fmu.run import FmuRunner, run_schedule


@pytest.fixture(scope="module")
def ecos_cli(tmp_path_factory):
    """The wheel's binary lacks the execute bit: copy it and set it."""
    src = resources.files("ecospy").joinpath("binaries/ecos")
    d = tmp_path_factory.mktemp("ecos")
    exe = d / "ecos"
    shutil.copyfile(str(src), exe)
    exe.chmod(exe.stat().st_mode | stat.S_IXUSR)
    return exe


def test_fmu_env_reports_a_working_environment(fmu_path, capsys):
    assert all(ok for _, ok, _ in check(fmu_path))
    assert main(["fmu-env", "--fmu", str(fmu_path)]) == 0
    out = capsys.readouterr().out
    assert "export LD_PRELOAD=" in out and "export PYTHONHOME=" in out


def test_ecos_cli_matches_fmpy(fmu_path, udds, ecos_cli, tmp_path):
    n = 300
    on = (udds.speed[:n] > 12) & (udds.speed[:n] < 20)
    T = np.full(n, 60.0)
    scen = tmp_path / "udds_schedule.xml"
    scen.write_text(ecos_scenario(udds.speed, udds.accel, on, T))
    fmu = tmp_path / "car.fmu"
    shutil.copyfile(fmu_path, fmu)
    env = {**os.environ, **host_environment()}
    r = subprocess.run([str(ecos_cli), "simulate", "--path", str(fmu), "--stopTime", str(n), "--stepSize", "1",
                        "--scenarioConfig", str(scen)], cwd=tmp_path, env=env, capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    got = pd.read_csv(tmp_path / "car.csv", skipinitialspace=True)
    with FmuRunner(fmu_path) as f:
        ref = run_schedule(f, udds.speed[:n], udds.accel[:n], on, T)
    # the CLI prints 6 decimals: agreement to its print resolution (the in-process Ecos engine
    # agrees to 1e-9, tests/test_fmu.py)
    for col, ours in (("instance::soc[REAL]", "soc"), ("instance::fuel_mass[REAL]", "fuel_mass"),
                      ("instance::omega_ce[REAL]", "omega_ce")):
        assert np.max(np.abs(got[col].to_numpy()[: n + 1] - ref[ours].to_numpy())) <= 5.1e-7, col
    assert ref["fuel_mass"].iloc[-1] > 10


def test_ecos_cli_without_the_environment_fails(fmu_path, ecos_cli, tmp_path):
    """Without libpython preloaded the C++ host cannot run the FMU (it crashes or refuses)."""
    fmu = tmp_path / "car.fmu"
    shutil.copyfile(fmu_path, fmu)
    env = {k: v for k, v in os.environ.items() if k not in ("LD_PRELOAD",)}
    r = subprocess.run([str(ecos_cli), "simulate", "--path", str(fmu), "--stopTime", "3", "--stepSize", "1"],
                       cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode != 0


def test_crosscheck_files_reproduce_with_fmpy(tmp_path):
    """export-crosscheck on a short user cycle; simulating its _in.csv with fmpy.simulate_fmu
    reproduces its _ref.csv."""
    from phev_cosim.validation.crosscheck import REF_OUTPUTS, simulate_crosscheck
    cyc = tmp_path / "short.csv"
    rows = ["time_s,speed_mps"] + [f"{t},{min(t, 40) * 0.3 if t < 80 else max(0.0, 12 - (t - 80) * 0.3)}"
                                   for t in range(121)]
    cyc.write_text("\n".join(rows) + "\n")
    out = tmp_path / "xc"
    assert main(["export-crosscheck", "--cycle", str(cyc), "--soc-points", "41", "--soc0", "0.31",
                 "--out", str(out), "--cache-dir", str(tmp_path / "cache")]) == 0
    for f in ("PhevPowertrain_in.csv", "PhevPowertrain_ref.csv", "PhevPowertrain_ref.opt"):
        assert (out / f).exists()
    ref = pd.read_csv(out / "PhevPowertrain_ref.csv")
    sim = simulate_crosscheck(out / "PhevPowertrain.fmu", out)
    assert len(sim) == len(ref)
    for c in REF_OUTPUTS:
        assert np.max(np.abs(sim[c].to_numpy() - ref[c].to_numpy())) < 1e-9, c
    assert ref["fuel_mass"].iloc[-1] > 0 or ref["soc"].iloc[-1] < 0.31     # the policy did something
