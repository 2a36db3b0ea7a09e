"""Build the policy FMU: the solved DDP's closed-loop decision as an FMI 2.0 co-simulation FMU.

The FMU carries the ``phev_cosim`` and ``ddp`` packages under names unique to the build (the
absolute ``ddp`` imports rewritten to match; pythonfmu imports by name once per process, so two
policies of other code, vehicles or solutions must not share modules), the vehicle file and the
policy data (:mod:`phev_cosim.control.policy_data`). modelDescription.xml declares what each output
depends on: the commands on the plant's state inputs (direct feedthrough: a master that honours
it delivers them without delay), the drive cycle on nothing.
"""
from __future__ import annotations

import hashlib
import re
import shutil
import tempfile
from importlib import resources
from pathlib import Path

from ddp import Solution

from ..dp.problem import PHEVProblem
from ..dp.variants import Variant
from ..fmu.build import finish_fmu, vehicle_text
from ..fmu.identity import vehicle_id
from .policy_data import write_policy_data

MODEL_NAME = "PhevPolicy"
#: the outputs that the decision computes from the plant's state (direct feedthrough)
COMMAND_OUTPUTS = ("engine_on", "T_e_cmd", "omega_ce_cmd", "input_index", "fallback")
#: the inputs they depend on (distance is only checked, never decided on)
DECISION_INPUTS = ("soc", "omega_ce", "engine_state", "plant_vehicle_id")
START_PARAMETERS = ("soc0", "engine_on0", "omega_ce0")


def _sources() -> list[tuple[str, Path]]:
    """(package name, folder) of the packages the FMU bundles, and the slave script."""
    return [("phev_cosim", Path(str(resources.files("phev_cosim")))), ("ddp", Path(str(resources.files("ddp"))))]


def _slave_source() -> Path:
    return Path(str(resources.files("phev_cosim._fmu_src").joinpath("phev_policy.py")))


def _renamed(text: str, tag: str) -> str:
    """A bundled module's source with its imports of both packages renamed by ``tag``."""
    text = re.sub(r"\b(from|import) ddp\b", rf"\1 ddp_{tag}", text)
    return re.sub(r"\bfrom phev_cosim\.", f"from phev_cosim_{tag}.", text)


def _copy_renamed(src: Path, dst: Path, tag: str) -> None:
    shutil.copytree(src, dst, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    for f in dst.rglob("*.py"):
        f.write_text(_renamed(f.read_text(), tag))


def _tag(*blobs: bytes) -> str:
    h = hashlib.sha256()
    for _, folder in _sources():
        for f in sorted(folder.rglob("*.py")):
            if "__pycache__" not in f.parts:
                h.update(f.relative_to(folder).as_posix().encode())
                h.update(f.read_bytes())
    h.update(_slave_source().read_bytes())
    for b in blobs:
        h.update(b)
    return h.hexdigest()[:10]


def _model_structure(root) -> None:
    """Outputs with their dependencies and InitialUnknowns (pythonfmu lists outputs only)."""
    from xml.etree import ElementTree as ET
    mv = root.find("ModelVariables").findall("ScalarVariable")
    index = {sv.get("name"): str(i) for i, sv in enumerate(mv, start=1)}
    cmd_deps = " ".join(index[n] for n in DECISION_INPUTS)
    init_deps = " ".join(index[n] for n in DECISION_INPUTS + START_PARAMETERS)
    ms = root.find("ModelStructure")
    for child in list(ms):
        ms.remove(child)
    outs = ET.SubElement(ms, "Outputs")
    inits = ET.SubElement(ms, "InitialUnknowns")
    for sv in mv:
        if sv.get("causality") != "output":
            continue
        cmd = sv.get("name") in COMMAND_OUTPUTS
        ET.SubElement(outs, "Unknown", index=index[sv.get("name")], dependencies=cmd_deps if cmd else "")
        ET.SubElement(inits, "Unknown", index=index[sv.get("name")], dependencies=init_deps if cmd else "")


def build_policy_fmu(out: str | Path, problem: PHEVProblem, sol: Solution, variant: Variant, start: dict,
                     switches: dict) -> Path:
    """Build ``PhevPolicy.fmu`` at ``out`` for ``sol`` of ``problem`` (``variant`` names its switches).

    ``start``: the plant's start values and internal step (``soc0``, ``engine_on0``,
    ``omega_ce0``, ``h``, ``integrator``), the defaults of the FMU's parameters of the same names;
    ``switches``: the plant parameters the formulation fixes (``speed_control``, ``trace_miss``).
    Built in a temporary folder and renamed into place when complete.
    """
    from pythonfmu.builder import FmuBuilder

    out = Path(out).resolve()
    out.parent.mkdir(parents=True, exist_ok=True)
    vehicle = vehicle_text(problem.params)
    info = {"start": dict(start), "switches": dict(switches), "vehicle_id": vehicle_id(problem.params)}
    with tempfile.TemporaryDirectory(prefix="phev_policy_fmu_") as tmp:
        tmp = Path(tmp)
        data = write_policy_data(tmp / "policy.zip", problem, sol, variant, info)
        tag = _tag(vehicle.encode(), data.read_bytes())
        project = []
        for name, folder in _sources():
            _copy_renamed(folder, tmp / f"{name}_{tag}", tag)
            project.append(tmp / f"{name}_{tag}")
        script = tmp / f"phev_policy_{tag}.py"
        script.write_text(_renamed(_slave_source().read_text(), tag))
        (tmp / "vehicle.json").write_text(vehicle)
        project += [tmp / "vehicle.json", data]
        stop = float(problem.cycle.duration_s)
        text = script.read_text().replace("stop_time=1369.0", f"stop_time={stop!r}")
        script.write_text(text)
        built = FmuBuilder.build_FMU(script, dest=tmp / "built" / f"{MODEL_NAME}.fmu", project_files=project)
        finish_fmu(built, out, _model_structure)
    return out
