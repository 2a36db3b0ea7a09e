"""The SSP 1.0 archive of the closed loop: the policy FMU and the plant FMU wired together.

``SystemStructure.ssd`` names both components, connects the policy's outputs (commands and
drive cycle) to the plant's inputs and the plant's outputs (state and identity) to the policy's
inputs, binds the start values and switches both FMUs must share, and sets a default experiment
over the whole cycle at a 1 s step. The FMUs are stored under ``resources/``.
"""
from __future__ import annotations

import io
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
POLICY, PLANT = "policy", "plant"

#: (policy output, plant input, type)
POLICY_TO_PLANT = (("v", "v", "Real"), ("a", "a", "Real"), ("engine_on", "engine_on", "Boolean"),
                   ("T_e_cmd", "T_e_cmd", "Real"), ("omega_ce_cmd", "omega_ce_cmd", "Real"))
#: (plant output, policy input, type)
PLANT_TO_POLICY = (("soc", "soc", "Real"), ("omega_ce", "omega_ce", "Real"), ("engine_state", "engine_state", "Integer"),
                   ("distance", "distance", "Real"), ("vehicle_id", "plant_vehicle_id", "Integer"))
#: plant outputs also exposed as connectors (results a host records)
PLANT_RESULTS = (("fuel_mass", "Real"), ("E_chem", "Real"), ("feasible", "Boolean"))
#: policy outputs exposed as connectors without a connection
POLICY_RESULTS = (("input_index", "Integer"), ("fallback", "Boolean"))


def _q(ns: str, tag: str) -> str:
    return f"{{{ns}}}{tag}"


def _value_element(parent, value) -> None:
    if isinstance(value, bool):
        ET.SubElement(parent, _q(SSV, "Boolean"), value="true" if value else "false")
    elif isinstance(value, int):
        ET.SubElement(parent, _q(SSV, "Integer"), value=str(value))
    elif isinstance(value, float):
        ET.SubElement(parent, _q(SSV, "Real"), value=repr(value))
    else:
        ET.SubElement(parent, _q(SSV, "String"), value=str(value))


def _component(elements, name: str, source: str, connectors: list[tuple[str, str, str]], parameters: dict) -> None:
    c = ET.SubElement(elements, _q(SSD, "Component"), name=name, type="application/x-fmu-sharedlibrary", source=source)
    cons = ET.SubElement(c, _q(SSD, "Connectors"))
    for cname, kind, typ in connectors:
        con = ET.SubElement(cons, _q(SSD, "Connector"), name=cname, kind=kind)
        ET.SubElement(con, _q(SSC, typ))
    if parameters:
        pb = ET.SubElement(ET.SubElement(c, _q(SSD, "ParameterBindings")), _q(SSD, "ParameterBinding"))
        ps = ET.SubElement(ET.SubElement(pb, _q(SSD, "ParameterValues")), _q(SSV, "ParameterSet"),
                           version="1.0", name=f"{name}_start")
        params = ET.SubElement(ps, _q(SSV, "Parameters"))
        for pname, value in parameters.items():
            _value_element(ET.SubElement(params, _q(SSV, "Parameter"), name=pname), value)


def system_description(plant_parameters: dict, policy_parameters: dict, stop_time: float, name: str = "PhevSystem") -> bytes:
    """``SystemStructure.ssd`` (module docstring)."""
    for prefix, ns in (("ssd", SSD), ("ssc", SSC), ("ssv", SSV)):
        ET.register_namespace(prefix, ns)
    root = ET.Element(_q(SSD, "SystemStructureDescription"), version="1.0", name=name)
    system = ET.SubElement(root, _q(SSD, "System"), name=name,
                           description="the DDP's supervisor (policy) driving the PHEV powertrain (plant) over its cycle")
    elements = ET.SubElement(system, _q(SSD, "Elements"))
    pol = [(o, "output", t) for o, _, t in POLICY_TO_PLANT] + [(i, "input", t) for _, i, t in PLANT_TO_POLICY] \
        + [(o, "output", t) for o, t in POLICY_RESULTS]
    plant = [(i, "input", t) for _, i, t in POLICY_TO_PLANT] + [(o, "output", t) for o, _, t in PLANT_TO_POLICY] \
        + [(o, "output", t) for o, t in PLANT_RESULTS]
    _component(elements, POLICY, "resources/PhevPolicy.fmu", pol, policy_parameters)
    _component(elements, PLANT, "resources/PhevPowertrain.fmu", plant, plant_parameters)
    conns = ET.SubElement(system, _q(SSD, "Connections"))
    for a, b, _ in POLICY_TO_PLANT:
        ET.SubElement(conns, _q(SSD, "Connection"), startElement=POLICY, startConnector=a, endElement=PLANT, endConnector=b)
    for a, b, _ in PLANT_TO_POLICY:
        ET.SubElement(conns, _q(SSD, "Connection"), startElement=PLANT, startConnector=a, endElement=POLICY, endConnector=b)
    ET.SubElement(root, _q(SSD, "DefaultExperiment"), startTime="0.0", stopTime=repr(float(stop_time)))
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def ssp_archive(policy_fmu: str | Path, plant_fmu: str | Path, plant_parameters: dict, policy_parameters: dict,
                stop_time: float) -> bytes:
    """The SSP archive's bytes: the SSD and both FMUs."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr(zipfile.ZipInfo("SystemStructure.ssd", date_time=(2020, 1, 1, 0, 0, 0)),
                   system_description(plant_parameters, policy_parameters, stop_time), compress_type=zipfile.ZIP_DEFLATED)
        for name, src in (("PhevPolicy.fmu", policy_fmu), ("PhevPowertrain.fmu", plant_fmu)):
            # an FMU is compressed already
            z.writestr(zipfile.ZipInfo(f"resources/{name}", date_time=(2020, 1, 1, 0, 0, 0)), Path(src).read_bytes(),
                       compress_type=zipfile.ZIP_STORED)
    return buf.getvalue()
