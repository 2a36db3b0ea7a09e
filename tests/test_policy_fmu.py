"""The DDP's policy as a controller FMU in an SSP system, against the closed-loop replay.

The expectation is always the Python closed-loop replay through the plant FMU (FmuRunner and
``replay``); the hosts here are independent of it: two FMPy slaves driven by a Jacobi and by a
Gauss-Seidel loop written below (start values read from the SSD), and FMPy's SSP simulation.
A short UDDS window at 221 SOC points keeps it quick.
"""
import json
import subprocess
import sys
import zipfile
from ctypes import byref
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np
import pytest

from ddp import solve
from phev_cosim.cli import main
from phev_cosim.dp.problem import MeshSpec
from phev_cosim.dp.variants import variant
from phev_cosim.fmu.build import build_fmu
from phev_cosim.fmu.run import FmuRunner
from phev_cosim.validation.policy_export import export_policy
from phev_cosim.validation.replay import replay

WINDOW = (0, 200)
TOL = 1e-9
SSD_NS = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
          "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues"}
POLICY_TO_PLANT = (("v", "v"), ("a", "a"), ("engine_on", "engine_on"), ("T_e_cmd", "T_e_cmd"),
                   ("omega_ce_cmd", "omega_ce_cmd"))
PLANT_TO_POLICY = (("soc", "soc"), ("omega_ce", "omega_ce"), ("engine_state", "engine_state"),
                   ("distance", "distance"), ("vehicle_id", "plant_vehicle_id"))


#: the FMUs' log messages by instance name (FMPy's native logger proxy keeps one callback per
#: process, the last one registered, so every slave shares this one and it sorts by instance)
_MESSAGES: dict[str, list] = {}


def _route(env, instance, status, category, message):
    _MESSAGES.setdefault((instance or b"").decode(), []).append((int(status), (message or b"").decode()))


class Slave:
    """An FMPy FMU2Slave with access by name and the FMU's log messages kept."""

    _logger = None

    def __init__(self, path, name):
        from fmpy import extract, read_model_description
        from fmpy.fmi1 import calloc, free
        from fmpy.fmi2 import (
            FMU2Slave,
            fmi2CallbackAllocateMemoryTYPE,
            fmi2CallbackFreeMemoryTYPE,
            fmi2CallbackFunctions,
            fmi2CallbackLoggerTYPE,
        )
        from fmpy.logging import addLoggerProxy
        md = read_model_description(str(path))
        self.vars = {v.name: (v.valueReference, v.type) for v in md.modelVariables}
        self.messages = _MESSAGES[name] = []
        if Slave._logger is None:
            Slave._logger = fmi2CallbackLoggerTYPE(_route)
        cb = fmi2CallbackFunctions()
        cb.logger = Slave._logger
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        addLoggerProxy(byref(cb))
        self._cb = cb
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)),
                             modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        self.fmu.instantiate(loggingOn=True, callbacks=cb)

    def get(self, name):
        vr, ty = self.vars[name]
        return {"Real": self.fmu.getReal, "Integer": self.fmu.getInteger, "Boolean": self.fmu.getBoolean}[ty]([vr])[0]

    def set(self, name, value):
        vr, ty = self.vars[name]
        {"Real": self.fmu.setReal, "Integer": self.fmu.setInteger, "Boolean": self.fmu.setBoolean,
         "String": self.fmu.setString}[ty]([vr], [value])

    def init(self, start: dict):
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        for k, v in start.items():
            self.set(k, v)
        self.fmu.exitInitializationMode()

    def step(self, t, dt) -> bool:
        from fmpy.fmi1 import FMICallException
        try:
            self.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=dt)
        except FMICallException:
            return False
        return True

    def errors(self):
        return [m for s, m in self.messages if s >= 3]


def ssd_start_values(ssp: Path) -> dict[str, dict]:
    """The SSD's parameter bindings per component, as Python values."""
    root = ET.fromstring(zipfile.ZipFile(ssp).read("SystemStructure.ssd"))
    out = {}
    conv = {"Real": float, "Integer": int, "Boolean": lambda s: s == "true", "String": str}
    for c in root.iter(f"{{{SSD_NS['ssd']}}}Component"):
        vals = {}
        for p in c.iter(f"{{{SSD_NS['ssv']}}}Parameter"):
            e = list(p)[0]
            vals[p.get("name")] = conv[e.tag.split("}")[1]](e.get("value"))
        out[c.get("name")] = vals
    return out


def unpack(ssp: Path, where: Path) -> tuple[Path, Path]:
    with zipfile.ZipFile(ssp) as z:
        z.extractall(where)
    return where / "resources" / "PhevPolicy.fmu", where / "resources" / "PhevPowertrain.fmu"


def run_loop(ssp: Path, tmp: Path, master: str, n_steps: int, plant_fmu: Path | None = None, speed_of=None):
    """Both FMUs stepped at 1 s by a ``jacobi`` or ``gauss-seidel`` master; per point the plant's
    SOC, fuel and engine state, and the step refused (None if none) with the policy's errors.
    ``plant_fmu`` replaces the system's plant, ``speed_of(k, v)`` the speed the plant gets."""
    pol_path, plant_path = unpack(ssp, tmp)
    start = ssd_start_values(ssp)
    pol, pl = Slave(pol_path, "policy"), Slave(plant_fmu or plant_path, "plant")
    pol.init(start["policy"])
    pl.init(start["plant"])
    rows, refused = [], None

    def to_plant(vals):
        for a, b in POLICY_TO_PLANT:
            pl.set(b, vals[a] if a != "v" or speed_of is None else speed_of(len(rows) - 1, vals[a]))

    for k in range(n_steps):
        t = float(k)
        rows.append((pl.get("soc"), pl.get("fuel_mass"), pl.get("engine_state")))
        if master == "jacobi":       # every output first, then every input: the controller's output is the old one
            y = {b: pl.get(a) for a, b in PLANT_TO_POLICY}
            u = {a: pol.get(a) for a, _ in POLICY_TO_PLANT}
            to_plant(u)
            for n, x in y.items():
                pol.set(n, x)
        else:                        # the plant's outputs to the policy, then its outputs (feedthrough) to the plant
            for a, b in PLANT_TO_POLICY:
                pol.set(b, pl.get(a))
            to_plant({a: pol.get(a) for a, _ in POLICY_TO_PLANT})
        ok_plant = pl.step(t, 1.0)
        if not pol.step(t, 1.0):
            refused = k
            break
        assert ok_plant, pl.errors()
    else:
        rows.append((pl.get("soc"), pl.get("fuel_mass"), pl.get("engine_state")))
    return np.array(rows), refused, pol


@pytest.fixture(scope="module")
def solved(params, udds):
    out = {}
    for name in ("thesis", "recommended"):
        prob = variant(name).problem(params, udds.window(*WINDOW), MeshSpec(n_s=221))
        sol = solve(prob, engine="numba", store_feasible=not prob.level_set, store_all_c2g=prob.level_set,
                    progress=False)
        out[name] = (prob, sol)
    return out


@pytest.fixture(scope="module")
def systems(solved, fmu_path, tmp_path_factory):
    """(variant, soc0) -> (exported files, the replay's trajectory). From SOC 0.3 both DDPs start with
    the engine running; from 0.4 with it off and start it within the window."""
    out = {}
    with FmuRunner(fmu_path) as runner:
        for name, (prob, sol) in solved.items():
            for soc0 in (0.3, 0.4):
                res = replay(prob, sol, runner, soc0)
                files = export_policy(prob, sol, variant(name), soc0, tmp_path_factory.mktemp(f"{name}{soc0}"))
                out[name, soc0] = (files, res.trajectory)
    return out


def _compare(rows, traj):
    assert len(rows) == len(traj)
    assert np.max(np.abs(rows[:, 0] - traj["soc"].to_numpy())) <= TOL
    assert np.max(np.abs(rows[:, 1] - traj["fuel_g"].to_numpy())) <= TOL
    assert np.array_equal(rows[:, 2].astype(int), traj["engine_state"].to_numpy().astype(int))


@pytest.mark.parametrize("soc0", [0.3, 0.4])
@pytest.mark.parametrize("name", ["thesis", "recommended"])
@pytest.mark.parametrize("master", ["gauss-seidel", "jacobi"])
def test_masters_reproduce_the_replay(systems, tmp_path, master, name, soc0):
    files, traj = systems[name, soc0]
    assert traj["fuel_g"].iloc[-1] > 1.0 and (traj["engine_state"] != 0).any()   # the engine works in the window
    rows, refused, pol = run_loop(files["system"], tmp_path, master, len(traj) - 1)
    assert refused is None, pol.errors()
    _compare(rows, traj)
    assert not pol.errors()


@pytest.mark.parametrize("name", ["thesis", "recommended"])
def test_fmpy_ssp_simulation_reproduces_the_replay(systems, name):
    """FMPy 0.3.32's simulate_ssp: a Jacobi master whose connections hold 0 until after the first
    step, and which applies neither the SSD's parameter bindings nor its default experiment (the
    plant in the system carries its start values as defaults). From SOC 0.4 the first command is
    "engine off" at a standstill, which is what those zeros mean, so the run is exact."""
    from fmpy.ssp.simulation import simulate_ssp
    files, traj = systems[name, 0.4]
    r = simulate_ssp(str(files["system"]), stop_time=float(len(traj) - 1), step_size=1.0)
    assert len(r) == len(traj) - 1                     # one row per step, after its exchange
    assert np.max(np.abs(r["plant.soc"] - traj["soc"].to_numpy()[1:])) <= TOL
    assert np.max(np.abs(r["plant.fuel_mass"] - traj["fuel_g"].to_numpy()[1:])) <= TOL
    assert np.array_equal(r["plant.engine_state"], traj["engine_state"].to_numpy()[1:].astype(int))


def test_fmpy_ssp_simulation_refused_where_its_first_step_is_wrong(systems):
    """From SOC 0.3 the DDP runs the engine from the start; FMPy's SSP simulation stops it during
    the first step (its inputs are 0), and the policy refuses the second step instead of going on."""
    from fmpy.fmi1 import FMICallException
    from fmpy.ssp.simulation import simulate_ssp
    files, traj = systems["thesis", 0.3]
    assert traj["engine_state"].iloc[0] != 0
    with pytest.raises(FMICallException):
        simulate_ssp(str(files["system"]), stop_time=5.0, step_size=1.0)


def test_policy_fmu_passes_fmpy_validation(systems):
    from fmpy.validation import validate_fmu
    for name in ("thesis", "recommended"):
        files, _ = systems[name, 0.3]
        assert validate_fmu(str(files["policy"])) == []
        assert validate_fmu(str(files["plant"])) == []


def test_ssd_connects_both_ways_with_a_default_experiment(systems, solved):
    files, _ = systems["recommended", 0.3]
    root = ET.fromstring(zipfile.ZipFile(files["system"]).read("SystemStructure.ssd"))
    conns = {(c.get("startElement"), c.get("startConnector"), c.get("endElement"), c.get("endConnector"))
             for c in root.iter(f"{{{SSD_NS['ssd']}}}Connection")}
    assert {("policy", a, "plant", b) for a, b in POLICY_TO_PLANT} <= conns
    assert {("plant", a, "policy", b) for a, b in PLANT_TO_POLICY} <= conns
    exp = root.find("ssd:DefaultExperiment", SSD_NS)
    assert float(exp.get("stopTime")) == WINDOW[1] - WINDOW[0] - 1
    start = ssd_start_values(files["system"])
    assert start["plant"]["speed_control"] == "command" and start["plant"]["trace_miss"] is True
    assert start["plant"]["soc0"] == start["policy"]["soc0"] == 0.3


def test_direct_feedthrough_is_declared(systems):
    from fmpy import read_model_description
    files, _ = systems["thesis", 0.4]
    md = read_model_description(str(files["policy"]))
    deps = {u.variable.name: {d.name for d in u.dependencies} for u in md.outputs}
    assert deps["T_e_cmd"] >= {"soc", "omega_ce", "engine_state"} and deps["engine_on"] == deps["T_e_cmd"]
    assert deps["v"] == set() and deps["a"] == set()


def test_another_vehicle_is_refused(systems, tmp_path, params):
    raw = json.loads(json.dumps(params.raw))
    raw["vehicle"]["m"]["value"] += 100.0
    (tmp_path / "heavy.json").write_text(json.dumps(raw))
    heavy = build_fmu(tmp_path / "heavy" / "PhevPowertrain.fmu", tmp_path / "heavy.json",
                      start_values={"soc0": 0.4})
    files, traj = systems["thesis", 0.4]
    for master in ("gauss-seidel", "jacobi"):
        _, refused, pol = run_loop(files["system"], tmp_path / master, master, 10, plant_fmu=heavy)
        assert refused == 0 and "plant_vehicle_id" in pol.errors()[-1] and "another vehicle" in pol.errors()[-1]
        # a master that reads the commands after delivering the plant's state gets none it could apply
        assert any("no command served" in m for m in pol.errors()) == (master == "gauss-seidel")


def test_another_cycle_is_refused(systems, tmp_path):
    """The plant driven by another speed trace (10% faster) than the policy's cycle: refused at the
    first point where the plant's distance or state shows it, not one step later."""
    files, traj = systems["thesis", 0.4]
    first_move = int(np.argmax(traj["v_mps"].to_numpy() > 0))
    _, refused, pol = run_loop(files["system"], tmp_path, "gauss-seidel", len(traj) - 1,
                               speed_of=lambda k, v: 1.1 * v)
    assert refused == first_move + 1
    assert "distance" in pol.errors()[-1] and "not driven by this policy's cycle" in pol.errors()[-1]


def test_other_start_values_are_refused(systems, tmp_path):
    files, _ = systems["thesis", 0.4]
    pol_path, plant_path = unpack(files["system"], tmp_path)
    start = ssd_start_values(files["system"])
    pol, pl = Slave(pol_path, "policy"), Slave(plant_path, "plant")
    pol.init(start["policy"])
    pl.init({**start["plant"], "soc0": 0.5})
    for a, b in PLANT_TO_POLICY:
        pol.set(b, pl.get(a))
    assert not pol.step(0.0, 1.0)
    assert f"soc 0.5 where the policy's copy has {start['policy']['soc0']!r}" in pol.errors()[-1]


def test_communication_step_and_end_of_cycle(systems, tmp_path):
    """A step other than the cycle's 1 s is refused (and the policy stays where it was); a step past
    the cycle's end is refused."""
    files, traj = systems["recommended", 0.4]
    pol_path, plant_path = unpack(files["system"], tmp_path)
    start = ssd_start_values(files["system"])
    pol, pl = Slave(pol_path, "policy"), Slave(plant_path, "plant")
    pol.init(start["policy"])
    pl.init(start["plant"])
    n = len(traj) - 1
    for k in range(n + 1):
        for a, b in PLANT_TO_POLICY:
            pol.set(b, pl.get(a))
        for a, b in POLICY_TO_PLANT:
            pl.set(b, pol.get(a))
        if k == 3:
            assert not pol.step(3.0, 0.5)
            assert "communication step 0.5 s" in pol.errors()[-1] and "1 s only" in pol.errors()[-1]
        if k == n:
            assert not pol.step(float(k), 1.0)
            assert f"past the end of the policy's cycle udds[{WINDOW[0]}:{WINDOW[1]}] at t = {n} s" in pol.errors()[-1]
            break
        assert pl.step(float(k), 1.0) and pol.step(float(k), 1.0), pol.errors()
    assert pl.get("soc") == pytest.approx(traj["soc"].iloc[-1], abs=TOL)


def test_fmus_run_without_numba_scipy_pandas(systems, tmp_path):
    """The importing machine has Python and NumPy only: a fresh interpreter in which numba, scipy
    and pandas cannot be imported runs the system a few steps with FMPy."""
    files, traj = systems["recommended", 0.3]
    pol_path, plant_path = unpack(files["system"], tmp_path)
    start = ssd_start_values(files["system"])
    code = f"""
import sys
class Block:
    def find_spec(self, name, path=None, target=None):
        if name.split('.')[0] in ('numba', 'scipy', 'pandas'):
            raise ImportError('blocked: ' + name)
sys.meta_path.insert(0, Block())
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
def slave(path, name, start):
    md = read_model_description(path)
    f = FMU2Slave(guid=md.guid, unzipDirectory=extract(path), modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName=name)
    f.instantiate()
    f.vars = {{v.name: (v.valueReference, v.type) for v in md.modelVariables}}
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    for k, v in start.items():
        put(f, k, v)
    f.exitInitializationMode()
    return f
def get(f, n):
    vr, ty = f.vars[n]
    return {{'Real': f.getReal, 'Integer': f.getInteger, 'Boolean': f.getBoolean}}[ty]([vr])[0]
def put(f, n, x):
    vr, ty = f.vars[n]
    {{'Real': f.setReal, 'Integer': f.setInteger, 'Boolean': f.setBoolean, 'String': f.setString}}[ty]([vr], [x])
pol = slave({str(pol_path)!r}, 'policy', {start['policy']!r})
pl = slave({str(plant_path)!r}, 'plant', {start['plant']!r})
for k in range(20):
    for a, b in {PLANT_TO_POLICY!r}:
        put(pol, b, get(pl, a))
    for a, b in {POLICY_TO_PLANT!r}:
        put(pl, b, get(pol, a))
    pl.doStep(float(k), 1.0)
    pol.doStep(float(k), 1.0)
assert not [m for m in sys.modules if m.split('.')[0] in ('numba', 'scipy', 'pandas')]
print(repr(get(pl, 'soc')))
"""
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    assert float(r.stdout.strip().splitlines()[-1]) == pytest.approx(traj["soc"].iloc[20], abs=TOL)


def test_cli_export_policy(tmp_path, capsys):
    cyc = tmp_path / "short.csv"
    cyc.write_text("time_s,speed_mps\n" + "".join(f"{t},{min(t, 20) * 0.4 if t < 40 else 0.0}\n" for t in range(61)))
    out = tmp_path / "sys"
    base = ["export-policy", "--cycle", str(cyc), "--soc-points", "41", "--torque-points", "8", "--variant", "thesis",
            "--soc0", "0.5", "--cache-dir", str(tmp_path / "cache"), "--out", str(out)]
    assert main(base) == 0
    for f in ("PhevPolicy.fmu", "PhevPowertrain.fmu", "PhevSystem.ssp"):
        assert (out / f).stat().st_size > 0
    assert "PhevSystem.ssp" in capsys.readouterr().out
    assert main(base[:-2] + ["--soc0", "0.5,0.6", "--out", str(tmp_path / "x")]) == 2
    assert "export-policy takes one initial SOC" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_policy_fmu_bundles_the_replays_decision(systems):
    """The FMU's decision is the package's own module (imports renamed for the build), and its
    slave decides with it: the same code as the replay, not a copy of it."""
    import re

    import phev_cosim.dp.controller as controller
    files, _ = systems["recommended", 0.4]
    with zipfile.ZipFile(files["policy"]) as z:
        names = z.namelist()
        bundled = [n for n in names if re.fullmatch(r"resources/phev_cosim_[0-9a-f]{10}/dp/controller\.py", n)]
        assert len(bundled) == 1
        tag = bundled[0].split("/")[1][len("phev_cosim_"):]
        text = z.read(bundled[0]).decode()
        slave = z.read(f"resources/phev_policy_{tag}.py").decode()
    assert f"resources/ddp_{tag}/interp.py" in names
    assert text.replace(f"ddp_{tag}", "ddp") == Path(controller.__file__).read_text()
    assert f"from phev_cosim_{tag}.dp.controller import" in slave and "Controller(problem, sol)" in slave
