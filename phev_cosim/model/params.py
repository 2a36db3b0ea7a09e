"""Load and check a vehicle parameter file into frozen dataclasses.

The file format is JSON with one object per component; every leaf is
``{"value", "unit", "source"}`` (``"note"`` optional) and every map is
``{<axis>: [...], ..., "data": [[...]], "unit", "source"}``. The thesis's vehicle
ships as ``phev_cosim/model/data/thesis_prius_phev.json``: every value the model uses, read from the
thesis's listings and tables (code over prose; formulation §3-§6), each leaf naming its source.

Errors name the file and the dotted key, e.g. ``vehicle.m: expected a positive value``.
"""
from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from functools import cached_property
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError

GRAMS_TO_GALLONS_NUMERATOR = 264.172  # US gal per m^3 (C.3)


class ParameterError(InputError):
    """A parameter file is malformed; the message names the file and the key."""


def _frozen(a: Any) -> np.ndarray:
    arr = np.array(a, dtype=float)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class Map1D:
    """A table over one axis (linear interpolation, clamped at the ends)."""

    x: np.ndarray
    z: np.ndarray
    unit: str
    source: str

    # plain-float copies for the FMU's one-point look-ups (maps.interp1_scalar)
    @cached_property
    def x_list(self) -> tuple:
        return tuple(self.x.tolist())

    @cached_property
    def z_list(self) -> tuple:
        return tuple(self.z.tolist())


@dataclass(frozen=True, eq=False)
class Map2D:
    """A table over (speed, torque): ``z[i, j]`` at ``speed[i], torque[j]``."""

    speed: np.ndarray
    torque: np.ndarray
    z: np.ndarray
    unit: str
    source: str

    # plain-float copies for the FMU's one-point look-ups (maps.lookup2d's scalar path)
    @cached_property
    def speed_list(self) -> tuple:
        return tuple(self.speed.tolist())

    @cached_property
    def torque_list(self) -> tuple:
        return tuple(self.torque.tolist())

    @cached_property
    def z_list(self) -> tuple:
        return tuple(tuple(r) for r in self.z.tolist())


@dataclass(frozen=True)
class Vehicle:
    """Road-load parameters (thesis 2.5, C.1)."""

    m: float
    R_tire: float
    Cw: float
    mu_roll: float
    A_fr: float
    C_d: float
    rho_air: float
    g: float


@dataclass(frozen=True)
class Transmission:
    """Planetary gear and inertias (thesis 2.4, C.5)."""

    R: float
    S: float
    K: float
    I_e: float
    I_mg1: float
    I_mg2: float


@dataclass(frozen=True, eq=False)
class Engine:
    """Engine fuel map and limits (thesis 2.1, A.2, A.8, C.3)."""

    fuel_rate_map: Map2D
    omega_min: float
    omega_max: float
    T_max: float
    max_torque_polynomial: tuple[float, ...]
    fuel_idle: float
    fuel_start: float
    fuel_stop: float
    omega_rev: float


@dataclass(frozen=True, eq=False)
class Machine:
    """A motor/generator: efficiency map (incl. power electronics) and limits (C.4)."""

    efficiency_map: Map2D
    T_min: float
    T_max: float
    P_min: float
    P_max: float

    @cached_property
    def speed_min(self) -> float:
        return float(self.efficiency_map.speed[0])

    @cached_property
    def speed_max(self) -> float:
        return float(self.efficiency_map.speed[-1])


@dataclass(frozen=True, eq=False)
class Battery:
    """Pack maps and limits (thesis 2.3, C.2; formulation §5)."""

    voc_map: Map1D
    r_dis_map: Map1D
    r_ch_map: Map1D
    Q_pack: float
    P_min: float
    P_max: float
    SOC_min: float
    SOC_max: float


@dataclass(frozen=True, eq=False)
class Params:
    """A whole vehicle. ``sha256`` identifies the file content (used in cache keys)."""

    vehicle: Vehicle
    transmission: Transmission
    engine: Engine
    mg1: Machine
    mg2: Machine
    battery: Battery
    rho_fuel: float
    source: str = ""
    sha256: str = ""
    raw: dict = field(default_factory=dict, repr=False)

    @property
    def I_prime_mg2(self) -> float:
        """Ring-side equivalent inertia, I'_mg2 = (R_tire/K)^2 m + I_mg2 (thesis 2.25)."""
        return (self.vehicle.R_tire / self.transmission.K) ** 2 * self.vehicle.m + self.transmission.I_mg2

    @property
    def I_prime_f(self) -> float:
        """I'_f = (R+S)^2/S * I_mg1/I_e + S (thesis 3.25, typo corrected)."""
        t = self.transmission
        return (t.R + t.S) ** 2 / t.S * t.I_mg1 / t.I_e + t.S

    @property
    def grams_to_gallons(self) -> float:
        """US gallons per gram of fuel (formulation §2)."""
        return 1.0 / 1000.0 / self.rho_fuel * GRAMS_TO_GALLONS_NUMERATOR


def mpg(distance_mi: float, fuel_gal: float) -> float:
    """Fuel economy (miles per US gallon); ``inf`` for a distance driven without fuel. The one
    place it is computed."""
    return distance_mi / fuel_gal if fuel_gal > 0 else float("inf")


# --- schema -----------------------------------------------------------------------------------
# (unit, rule) per scalar; rule: "pos" > 0, "nonneg" >= 0, "neg" < 0, "any", "frac" in (0, 1)
_SCALARS: dict[str, dict[str, tuple[str, str]]] = {
    "vehicle": {
        "m": ("kg", "pos"), "R_tire": ("m", "pos"), "Cw": ("N*s", "nonneg"),
        "mu_roll": ("-", "nonneg"), "A_fr": ("m^2", "pos"), "C_d": ("-", "nonneg"),
        "rho_air": ("kg/m^3", "nonneg"), "g": ("m/s^2", "pos"),
    },
    "transmission": {
        "R": ("-", "pos"), "S": ("-", "pos"), "K": ("-", "pos"),
        "I_e": ("kg*m^2", "pos"), "I_mg1": ("kg*m^2", "pos"), "I_mg2": ("kg*m^2", "nonneg"),
    },
    "engine": {
        "omega_min": ("rad/s", "pos"), "omega_max": ("rad/s", "pos"), "T_max": ("N*m", "pos"),
        "max_torque_polynomial": ("N*m", "vector"), "fuel_idle": ("g/s", "nonneg"),
        "fuel_start": ("g/s", "nonneg"), "fuel_stop": ("g/s", "nonneg"), "omega_rev": ("rad/s", "pos"),
    },
    "motor_generator_1": {
        "T_min": ("N*m", "neg"), "T_max": ("N*m", "pos"), "P_min": ("W", "neg"), "P_max": ("W", "pos"),
    },
    "motor_generator_2": {
        "T_min": ("N*m", "neg"), "T_max": ("N*m", "pos"), "P_min": ("W", "neg"), "P_max": ("W", "pos"),
    },
    "battery": {
        "Q_pack": ("A*s", "pos"), "P_min": ("W", "neg"), "P_max": ("W", "pos"),
        "SOC_min": ("-", "frac"), "SOC_max": ("-", "frac"),
    },
    "fuel": {"rho_fuel": ("kg/m^3", "pos")},
}
# map key -> (axes, unit, value rule)
_MAPS: dict[str, dict[str, tuple[tuple[str, ...], str, str]]] = {
    "engine": {"fuel_rate_map": (("speed_rad_s", "torque_Nm"), "g/s", "nonneg")},
    "motor_generator_1": {"efficiency_map": (("speed_rad_s", "torque_Nm"), "-", "frac")},
    "motor_generator_2": {"efficiency_map": (("speed_rad_s", "torque_Nm"), "-", "frac")},
    "battery": {
        "voc_map": (("soc",), "V", "pos"), "r_dis_map": (("soc",), "ohm", "pos"),
        "r_ch_map": (("soc",), "ohm", "pos"),
    },
}
_RULE_TEXT = {"pos": "a positive value", "nonneg": "a value >= 0", "neg": "a negative value",
              "frac": "a value in (0, 1]", "any": "a number"}


def _check_rule(where: str, arr: np.ndarray, rule: str) -> None:
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"{where}: expected finite numbers, got {arr.tolist() if arr.size < 8 else 'NaN/Inf'}")
    ok = {"pos": arr > 0, "nonneg": arr >= 0, "neg": arr < 0, "frac": (arr > 0) & (arr <= 1),
          "any": np.ones_like(arr, bool)}[rule]
    if not np.all(ok):
        bad = arr[~ok].ravel()[0]
        raise ParameterError(f"{where}: expected {_RULE_TEXT[rule]}, got {bad:g}")


def _leaf(where: str, node: Any, unit: str, rule: str) -> Any:
    if not isinstance(node, dict):
        raise ParameterError(f"{where}: expected an object with value/unit/source, got {type(node).__name__}")
    for k in ("value", "unit", "source"):
        if k not in node:
            raise ParameterError(f"{where}: missing key '{k}'")
    extra = set(node) - {"value", "unit", "source", "note"}
    if extra:
        raise ParameterError(f"{where}: unknown key '{sorted(extra)[0]}'")
    if node["unit"] != unit:
        raise ParameterError(f"{where}: expected unit '{unit}', got '{node['unit']}'")
    try:
        arr = np.asarray(node["value"], dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"{where}.value: expected a number, got {node['value']!r}") from None
    if rule == "vector":
        if arr.ndim != 1 or arr.size < 1:
            raise ParameterError(f"{where}.value: expected a list of numbers")
        _check_rule(where, arr, "any")
        return tuple(float(a) for a in arr)
    if arr.ndim != 0:
        raise ParameterError(f"{where}.value: expected a single number, got a list")
    _check_rule(where, arr, rule)
    return float(arr)


def _map(where: str, node: Any, axes: tuple[str, ...], unit: str, rule: str) -> Map1D | Map2D:
    if not isinstance(node, dict):
        raise ParameterError(f"{where}: expected a map object")
    for k in (*axes, "data", "unit", "source"):
        if k not in node:
            raise ParameterError(f"{where}: missing key '{k}'")
    extra = set(node) - {*axes, "data", "unit", "source", "note"}
    if extra:
        raise ParameterError(f"{where}: unknown key '{sorted(extra)[0]}'")
    if node["unit"] != unit:
        raise ParameterError(f"{where}: expected unit '{unit}', got '{node['unit']}'")
    ax = []
    for a in axes:
        try:
            v = np.asarray(node[a], dtype=float)
        except (TypeError, ValueError):
            raise ParameterError(f"{where}.{a}: expected a list of numbers") from None
        if v.ndim != 1 or v.size < 2 or not np.all(np.isfinite(v)) or np.any(np.diff(v) <= 0):
            raise ParameterError(f"{where}.{a}: expected a strictly increasing list of at least 2 numbers")
        ax.append(v)
    try:
        z = np.asarray(node["data"], dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"{where}.data: expected a rectangular table of numbers") from None
    shape = tuple(len(a) for a in ax)
    if z.shape != shape:
        raise ParameterError(f"{where}.data: expected shape {shape} (axes {', '.join(axes)}), got {z.shape}")
    _check_rule(f"{where}.data", z, rule)
    if len(axes) == 1:
        return Map1D(_frozen(ax[0]), _frozen(z), unit, str(node["source"]))
    return Map2D(_frozen(ax[0]), _frozen(ax[1]), _frozen(z), unit, str(node["source"]))


def params_from_dict(d: dict, source: str = "<dict>") -> Params:
    """Check a parameter dictionary and build :class:`Params`; errors name ``source`` and the key."""
    try:
        return _build(d, source)
    except ParameterError as e:
        raise ParameterError(f"{source}: {e}") from None


def _build(d: dict, source: str) -> Params:
    if not isinstance(d, dict):
        raise ParameterError("expected a JSON object at top level")
    sections = set(_SCALARS) | set(_MAPS)
    for k in d:
        if k not in sections and not k.startswith("_"):
            raise ParameterError(f"unknown key '{k}' (expected one of {sorted(sections)})")
    vals: dict[str, dict[str, Any]] = {}
    for sec in sorted(sections):
        if sec not in d:
            raise ParameterError(f"missing key '{sec}'")
        node = d[sec]
        if not isinstance(node, dict):
            raise ParameterError(f"{sec}: expected an object")
        known = set(_SCALARS.get(sec, {})) | set(_MAPS.get(sec, {}))
        for k in node:
            if k not in known:
                raise ParameterError(f"{sec}.{k}: unknown key (expected one of {sorted(known)})")
        out: dict[str, Any] = {}
        for k, (unit, rule) in _SCALARS.get(sec, {}).items():
            if k not in node:
                raise ParameterError(f"missing key '{sec}.{k}'")
            out[k] = _leaf(f"{sec}.{k}", node[k], unit, rule)
        for k, (axes, unit, rule) in _MAPS.get(sec, {}).items():
            if k not in node:
                raise ParameterError(f"missing key '{sec}.{k}'")
            out[k] = _map(f"{sec}.{k}", node[k], axes, unit, rule)
        vals[sec] = out
    e, b = vals["engine"], vals["battery"]
    if e["omega_min"] >= e["omega_max"]:
        raise ParameterError("engine.omega_min: expected less than engine.omega_max")
    if b["SOC_min"] >= b["SOC_max"]:
        raise ParameterError("battery.SOC_min: expected less than battery.SOC_max")
    blob = json.dumps(d, sort_keys=True).encode()
    return Params(
        vehicle=Vehicle(**vals["vehicle"]),
        transmission=Transmission(**vals["transmission"]),
        engine=Engine(**vals["engine"]),
        mg1=Machine(**vals["motor_generator_1"]),
        mg2=Machine(**vals["motor_generator_2"]),
        battery=Battery(**vals["battery"]),
        rho_fuel=vals["fuel"]["rho_fuel"],
        source=source,
        sha256=hashlib.sha256(blob).hexdigest(),
        raw=d,
    )


def load_params(path: str | Path | None = None) -> Params:
    """Load a parameter file; ``None`` loads the thesis vehicle shipped with the package."""
    if path is None:
        # by this package's own name: inside an FMU the package is bundled under a unique name
        text = resources.files(__package__).joinpath("data/thesis_prius_phev.json").read_text()
        source = "phev_cosim/data/thesis_prius_phev.json"
    else:
        p = Path(path)
        try:
            text = p.read_text(encoding="utf-8")
        except OSError as e:
            raise ParameterError(f"{p}: cannot read ({e.strerror})") from None
        except UnicodeDecodeError as e:
            raise ParameterError(f"{p}: not a text file (byte {e.start} is not UTF-8); expected a JSON "
                                 f"parameter file") from None
        source = str(p)
    try:
        d = json.loads(text)
    except json.JSONDecodeError as e:
        raise ParameterError(f"{source}: line {e.lineno}: invalid JSON ({e.msg})") from None
    return params_from_dict(d, source)
