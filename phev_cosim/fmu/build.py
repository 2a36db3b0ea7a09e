"""Build the FMU: bundle the package and the vehicle, then make modelDescription.xml complete.

pythonfmu writes no units and a random GUID, and lists outputs without ``initial``; this module
adds units (from the ``[unit]`` at the end of each description) with their UnitDefinitions,
writes a GUID derived from a hash of everything that goes into the FMU (same sources, same
GUID), and drops the build date. Outputs are declared ``initial=exact`` in the slave, so FMPy's
validation expects no InitialUnknowns.
"""
from __future__ import annotations

import hashlib
import json
import re
import shutil
import tempfile
import uuid
import zipfile
from importlib import resources
from pathlib import Path
from xml.etree import ElementTree as ET

from ..io import atomic_file, remove_orphaned_temp_folders, temp_folder

MODEL_NAME = "PhevPowertrain"
DEFAULT_OUT = Path("build") / f"{MODEL_NAME}.fmu"

# SI base-unit exponents for the units the FMU uses (FMI 2.0 BaseUnit attributes)
_UNITS = {
    "m/s": {"m": 1, "s": -1}, "m/s2": {"m": 1, "s": -2}, "N.m": {"kg": 1, "m": 2, "s": -2},
    "rad": {"rad": 1}, "rad/s": {"rad": 1, "s": -1}, "W": {"kg": 1, "m": 2, "s": -3}, "A": {"A": 1}, "s": {"s": 1},
    "g": {"kg": 1, "factor": 1e-3}, "g/s": {"kg": 1, "s": -1, "factor": 1e-3}, "L": {"m": 3, "factor": 1e-3},
    "m": {"m": 1}, "J": {"kg": 1, "m": 2, "s": -2}, "1": {},
}


def _package_dir() -> Path:
    return Path(str(resources.files("phev_cosim")))


def _slave_source() -> Path:
    return Path(str(resources.files("phev_cosim._fmu_src").joinpath("phev_powertrain.py")))


def _copy_package(dst: Path) -> None:
    shutil.copytree(_package_dir(), dst, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))


def _fix_model_description(xml: bytes, guid: str, edit=None) -> bytes:
    root = ET.fromstring(xml)
    root.set("guid", "{" + guid + "}")
    root.attrib.pop("generationDateAndTime", None)
    used = set()
    mv = root.find("ModelVariables")
    index_of = {}
    for i, sv in enumerate(mv.findall("ScalarVariable"), start=1):
        index_of[sv.get("name")] = i
        m = re.search(r"\[([^\]]+)\]\s*$", sv.get("description", ""))
        real = sv.find("Real")
        if m and real is not None:
            unit = m.group(1)
            if unit not in _UNITS:
                raise ValueError(f"FMU variable {sv.get('name')}: unit '{unit}' has no definition")
            real.set("unit", unit)
            used.add(unit)
    if used:
        ud = ET.Element("UnitDefinitions")
        for u in sorted(used):
            e = ET.SubElement(ud, "Unit", name=u)
            base = {k: (repr(v) if k == "factor" else str(v)) for k, v in _UNITS[u].items()}
            ET.SubElement(e, "BaseUnit", base)
        children = list(root)
        pos = next(i for i, c in enumerate(children) if c.tag in ("LogCategories", "DefaultExperiment", "ModelVariables"))
        root.insert(pos, ud)
    if edit is not None:
        edit(root)
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def _package_files() -> list[tuple[str, bytes]]:
    """(path relative to the package's parent, content) of every file an FMU bundles."""
    pkg = _package_dir()
    out = []
    for f in sorted(pkg.rglob("*")):
        if f.is_file() and "__pycache__" not in f.parts and f.suffix != ".pyc":
            out.append((f"phev_cosim/{f.relative_to(pkg).as_posix()}", f.read_bytes()))
    return out


def code_tag() -> str:
    """A hash of the code an FMU bundles (the package and the slave), for caches of built FMUs."""
    h = hashlib.sha256()
    for name, data in _package_files():
        if name.endswith((".py", ".json")):
            h.update(name.encode())
            h.update(data)
    h.update(_slave_source().read_bytes())
    return h.hexdigest()[:10]


def vehicle_text(params) -> str:
    """The vehicle file as bundled into the FMU."""
    return json.dumps(params.raw, sort_keys=True, indent=1)


def bundle_tag(vehicle: str) -> str:
    """The name tag of the bundled package and slave: a hash of code and vehicle. pythonfmu imports
    the slave module and the bundled package by name once per process, so two of our FMUs with
    the same names would silently share the first one's code."""
    h = hashlib.sha256(vehicle.encode())
    for name, data in _package_files():
        h.update(name.encode())
        h.update(data)
    h.update(_slave_source().read_bytes())
    return h.hexdigest()[:10]


#: the parameters a build may give other defaults (``start_values``)
START_PARAMETERS = ("soc0", "engine_on0", "omega_ce0", "h", "integrator", "start_duration", "stop_duration",
                    "speed_control", "trace_miss")


def build_fmu(out: str | Path = DEFAULT_OUT, params_file: str | Path | None = None, params=None,
              start_values: dict | None = None) -> Path:
    """Build the FMU at ``out`` (default ``build/PhevPowertrain.fmu``) for a vehicle file (or the
    given ``params``); ``start_values`` replace the defaults of parameters in
    :data:`START_PARAMETERS` (a plant built for one system). Built in a temporary folder and
    renamed into place when complete."""
    from pythonfmu.builder import FmuBuilder

    out = Path(out).resolve()
    out.parent.mkdir(parents=True, exist_ok=True)
    if params is None:
        from ..model.params import load_params
        params = load_params(params_file)                    # fail here, not inside a host
    vehicle = vehicle_text(params)
    tag = bundle_tag(vehicle)
    remove_orphaned_temp_folders()                           # what killed builds and replays left
    tmp = temp_folder("fmu")
    saved_tempdir = tempfile.tempdir
    tempfile.tempdir = str(tmp)       # pythonfmu's own temporary folder goes inside ours: one to clean
    try:
        pkg_name, slave_name = f"phev_cosim_{tag}", f"phev_powertrain_{tag}"
        pkg = tmp / pkg_name
        _copy_package(pkg)
        script = tmp / f"{slave_name}.py"
        script.write_text(_slave_source().read_text().replace("from phev_cosim.", f"from {pkg_name}."))
        (tmp / "vehicle.json").write_text(vehicle)
        project = [pkg, tmp / "vehicle.json"]
        if start_values:
            bad = sorted(set(start_values) - set(START_PARAMETERS))
            if bad:
                raise ValueError(f"build_fmu start_values: {', '.join(bad)} not among {', '.join(START_PARAMETERS)}")
            (tmp / "start_values.json").write_text(json.dumps(start_values, sort_keys=True))
            project.append(tmp / "start_values.json")
        built = FmuBuilder.build_FMU(script, dest=tmp / "built" / f"{MODEL_NAME}.fmu", project_files=project,
                                     canGetAndSetFMUstate=True, canSerializeFMUstate=True)
        finish_fmu(built, out)
    finally:
        tempfile.tempdir = saved_tempdir
        shutil.rmtree(tmp, ignore_errors=True)
    return out


def finish_fmu(built: Path, out: Path, edit_model_description=None) -> Path:
    """Complete a pythonfmu build and write it to ``out`` through a temporary name: a GUID from a
    hash of every file, units and no build date in modelDescription.xml (``edit_model_description``,
    if given, then edits its XML root further)."""
    # GUID from the content of every file but the model description (whose GUID it is)
    h = hashlib.sha256()
    with zipfile.ZipFile(built) as z:
        names = sorted(n for n in z.namelist() if n != "modelDescription.xml")
        files = {n: z.read(n) for n in z.namelist()}
    for n in names:
        h.update(n.encode())
        h.update(files[n])
    md = files["modelDescription.xml"]
    md_no_date = re.sub(rb'generationDateAndTime="[^"]*"', b"", md)
    md_no_date = re.sub(rb'guid="[^"]*"', b"", md_no_date)
    h.update(md_no_date)
    guid = str(uuid.UUID(h.hexdigest()[:32]))
    files["modelDescription.xml"] = _fix_model_description(md, guid, edit_model_description)
    with atomic_file(out) as fh, zipfile.ZipFile(fh, "w", zipfile.ZIP_DEFLATED) as z:   # several may build at once
        for n in sorted(files):
            info = zipfile.ZipInfo(n, date_time=(2020, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            z.writestr(info, files[n])
    return out
