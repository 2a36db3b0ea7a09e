"""Drive cycles: built-in schedules and users' CSV files, checked and resampled (formulation §2).

A cycle file is CSV with optional ``#`` comment lines, a header ``time_s,<speed column>`` and
one row per sample. The speed column names its unit: ``speed_mps``, ``speed_kmh`` or
``speed_mph`` (or pass ``unit=``). A third column may give the road grade: ``grade`` (rise over
run), ``grade_pct`` (percent) or ``elevation_m`` (grade derived over distance); any other
column is named in a one-line warning (:class:`CycleWarning`) and not used. Timestamps off the
step's grid are resampled by a rule that conserves distance, and a gap between two samples
longer than ``max_gap_s`` is refused unless bridged (formulation §2). Every rejected input names
the file and the line.
"""
from __future__ import annotations

import csv
import math
import warnings
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from ..errors import InputError

MPH = 0.44704          # m/s per mph (C.1)
KMH = 1.0 / 3.6
METERS_PER_MILE = 1609.344
MAX_ACCEL = 10.0       # m/s^2: beyond this no road car goes; a unit or typing error
SPEED_UNITS = {"mps": 1.0, "m/s": 1.0, "kmh": KMH, "km/h": KMH, "mph": MPH}
BUILTIN = ("udds", "hwfet", "us06", "ftp75", "wltc_3b")
#: the grade columns a cycle file may carry, and their scale to rise over run (elevation: metres)
GRADE_COLUMNS = {"grade": 1.0, "grade_pct": 0.01, "elevation_m": None}
MAX_GRADE = 0.35       # rise over run: steeper than any public road; a unit or file error
GRADE_BASE_M = 10.0    # m of road at least over which a grade is derived from elevations
#: default longest interval between two samples (s) that is resampled without being asked to
DEFAULT_MAX_GAP = 10.0


class CycleError(InputError):
    """A drive-cycle file or argument is unusable; the message names file and line."""


class CycleWarning(UserWarning):
    """A cycle file holds something the tool does not use (a column); the message names it."""


@dataclass(frozen=True, eq=False)
class DriveCycle:
    """A speed trace ``speed[k]`` (m/s) at ``time[k] = k * dt`` (s), with the road's angle
    ``grade[k]`` (rad, > 0 uphill) over step ``k``, or ``grade = None`` for a flat road."""

    name: str
    speed: np.ndarray
    dt: float
    source: str
    grade: np.ndarray | None = None

    @property
    def time(self) -> np.ndarray:
        return np.arange(len(self.speed)) * self.dt

    @property
    def n_samples(self) -> int:
        return len(self.speed)

    @property
    def accel(self) -> np.ndarray:
        """Forward-difference acceleration, last value repeated (formulation §2, A.1)."""
        a = np.diff(self.speed) / self.dt
        return np.append(a, a[-1])

    @property
    def distance_m(self) -> float:
        """``sum(v) * dt``, the thesis's distance (B.1)."""
        return float(np.sum(self.speed) * self.dt)

    @property
    def distance_mi(self) -> float:
        return self.distance_m / METERS_PER_MILE

    @property
    def duration_s(self) -> float:
        return (len(self.speed) - 1) * self.dt

    @property
    def top_speed_mps(self) -> float:
        return float(np.max(self.speed))

    @property
    def step_distance_m(self) -> np.ndarray:
        """Distance of each step with the speed linear over it, ``(v[k] + v[k+1]) dt / 2``."""
        return 0.5 * (self.speed[:-1] + self.speed[1:]) * self.dt

    @property
    def elevation_m(self) -> np.ndarray:
        """Elevation at each sample relative to the first, ``sum step_distance * sin(grade)`` (the
        distance is along the road)."""
        if self.grade is None:
            return np.zeros(self.n_samples)
        return np.concatenate([[0.0], np.cumsum(self.step_distance_m * np.sin(self.grade[:-1]))])

    @property
    def elevation_gain_m(self) -> float:
        return float(np.sum(np.maximum(np.diff(self.elevation_m), 0.0)))

    @property
    def elevation_loss_m(self) -> float:
        return float(np.sum(np.maximum(-np.diff(self.elevation_m), 0.0)))

    def window(self, start: int, stop: int) -> DriveCycle:
        """Samples ``start..stop-1`` as a cycle of their own (for tests and short studies)."""
        if not 0 <= start < stop <= self.n_samples or stop - start < 2:
            raise CycleError(f"{self.name}: window [{start}, {stop}) must hold at least 2 of {self.n_samples} samples")
        return DriveCycle(f"{self.name}[{start}:{stop}]", self.speed[start:stop].copy(), self.dt, self.source,
                          None if self.grade is None else self.grade[start:stop].copy())

    def describe(self) -> dict:
        return {"name": self.name, "samples": self.n_samples, "dt_s": self.dt,
                "duration_s": self.duration_s, "distance_km": self.distance_m / 1000,
                "distance_mi": self.distance_mi, "top_speed_mps": self.top_speed_mps,
                "top_speed_kmh": self.top_speed_mps * 3.6, "top_speed_mph": self.top_speed_mps / MPH,
                "elevation_gain_m": self.elevation_gain_m, "elevation_loss_m": self.elevation_loss_m,
                "max_grade_pct": 0.0 if self.grade is None else float(np.max(np.abs(np.tan(self.grade[:-1])))) * 100,
                "source": self.source}


def _builtin_path(name: str):
    return resources.files("phev_cosim._cycles").joinpath(f"{name}.csv")


def _is_number(s: str) -> bool:
    try:
        float(s)
        return True
    except ValueError:
        return False


def _parse(text: str, source: str, unit: str | None, max_gap_s: float = DEFAULT_MAX_GAP,
           bridge_gaps: bool = False) -> tuple[np.ndarray, np.ndarray, str | None, np.ndarray | None]:
    """Rows of (time, speed) from a cycle file, and its grade column ``(name, values)`` if any
    (``name`` None without one). The speed unit comes from the header's column name
    (``speed_mps``, ``speed_kmh``, ``speed_mph``) or, for a file without a header or without a
    unit in it, from ``unit``; a ``unit`` that contradicts the header is refused. A step longer
    than ``max_gap_s`` is refused unless ``bridge_gaps``."""
    rows = [(i + 1, line) for i, line in enumerate(text.splitlines())
            if line.strip() and not line.lstrip().startswith("#")]
    if not rows:
        raise CycleError(f"{source}: no data (expected a header 'time_s,speed_mps' and one row per sample)")
    if unit is not None and unit not in SPEED_UNITS:
        raise CycleError(f"{source}: unit {unit!r} unknown, expected one of {sorted(SPEED_UNITS)}")
    hline, header = rows[0]
    cols = [c.strip().lower() for c in next(csv.reader([header]))]
    grade_col = None
    if len(cols) >= 2 and _is_number(cols[0]) and _is_number(cols[1]):     # no header line
        if unit is None:
            raise CycleError(f"{source}: line {hline}: no header, so the speed unit is unknown; add a header "
                             f"'time_s,speed_mps' (or speed_kmh, speed_mph) or give the unit (--cycle-unit)")
        if len(cols) > 2:
            warnings.warn(f"{source}: {len(cols) - 2} column(s) after time and speed have no header and are "
                          f"not used", CycleWarning, stacklevel=3)
        data = rows
    else:
        if len(cols) < 2 or cols[0] not in ("time_s", "time", "t"):
            raise CycleError(f"{source}: line {hline}: expected a header 'time_s,speed_<unit>', got {header.strip()!r}")
        col_unit = cols[1].removeprefix("speed").strip("_ ()[]")
        if col_unit in SPEED_UNITS:
            if unit is not None and SPEED_UNITS[unit] != SPEED_UNITS[col_unit]:
                raise CycleError(f"{source}: line {hline}: the header gives the speed in {col_unit} "
                                 f"(column {cols[1]!r}), but the unit {unit!r} was given; drop --cycle-unit")
            unit = col_unit
        elif unit is None:
            raise CycleError(f"{source}: line {hline}: speed unit unknown in column {cols[1]!r}; name it "
                             f"speed_mps, speed_kmh or speed_mph, or give the unit (--cycle-unit)")
        grades = [i for i, c in enumerate(cols) if c in GRADE_COLUMNS]
        if len(grades) > 1:
            raise CycleError(f"{source}: line {hline}: {len(grades)} grade columns "
                             f"({', '.join(cols[i] for i in grades)}); give one of {', '.join(GRADE_COLUMNS)}")
        grade_col = grades[0] if grades else None
        unused = [c or f"column {i + 1}" for i, c in enumerate(cols) if i >= 2 and i != grade_col]
        if unused:
            warnings.warn(f"{source}: line {hline}: column(s) {', '.join(unused)} not used (the tool reads "
                          f"time, speed and one of {', '.join(GRADE_COLUMNS)})", CycleWarning, stacklevel=3)
        data = rows[1:]
    scale = SPEED_UNITS[unit]
    t, v, g = [], [], []
    for lineno, line in data:
        fields = next(csv.reader([line]))
        if len(fields) < 2 or not fields[0].strip() or not fields[1].strip():
            raise CycleError(f"{source}: line {lineno}: expected two values (time, speed), got {line.strip()!r}")
        try:
            ti, vi = float(fields[0]), float(fields[1])
        except ValueError:
            raise CycleError(f"{source}: line {lineno}: non-numeric value in {line.strip()!r}") from None
        if not (math.isfinite(ti) and math.isfinite(vi)):
            raise CycleError(f"{source}: line {lineno}: NaN or infinite value in {line.strip()!r}")
        if vi < 0:
            raise CycleError(f"{source}: line {lineno}: negative speed {vi:g}")
        if t and ti <= t[-1]:
            raise CycleError(f"{source}: line {lineno}: time {ti:g} s is not after the previous {t[-1]:g} s")
        if t and ti - t[-1] > max_gap_s and not bridge_gaps:
            raise CycleError(f"{source}: line {lineno}: a gap of {ti - t[-1]:g} s in the samples (from t = "
                             f"{t[-1]:g} s to t = {ti:g} s) is longer than {max_gap_s:g} s; bridge it with a "
                             f"linear speed (--bridge-gaps) or allow longer gaps (--max-gap)")
        if t:
            a = (vi - v[-1]) * scale / (ti - t[-1])
            if abs(a) > MAX_ACCEL:
                raise CycleError(f"{source}: line {lineno}: acceleration {a:.1f} m/s^2 exceeds {MAX_ACCEL:g} m/s^2 "
                                 f"(check the speed unit: {unit})")
        if grade_col is not None:
            g.append(_grade_value(fields, grade_col, cols[grade_col], source, lineno))
        t.append(ti)
        v.append(vi)
    if len(t) < 2:
        raise CycleError(f"{source}: fewer than two samples ({len(t)})")
    name = None if grade_col is None else cols[grade_col]
    return np.array(t), np.array(v) * scale, name, None if name is None else np.array(g)


def _grade_value(fields: list[str], i: int, name: str, source: str, lineno: int) -> float:
    """The grade column's value on one line: a grade as rise over run, or an elevation in m."""
    text = fields[i].strip() if i < len(fields) else ""
    try:
        x = float(text)
    except ValueError:
        raise CycleError(f"{source}: line {lineno}: {name}: expected a number, got {text!r}") from None
    if not math.isfinite(x):
        raise CycleError(f"{source}: line {lineno}: {name}: NaN or infinite value")
    factor = GRADE_COLUMNS[name]
    if factor is None:
        return x
    if abs(x * factor) > MAX_GRADE:
        raise CycleError(f"{source}: line {lineno}: {name} {x:g} is steeper than {MAX_GRADE:g} rise over run "
                         f"({MAX_GRADE * 100:g}%; check the column: grade is a fraction, grade_pct percent)")
    return x * factor


def _cumulative_distance(t: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Distance at each sample with the speed linear between samples (the trapezoid rule)."""
    return np.concatenate([[0.0], np.cumsum(0.5 * (v[:-1] + v[1:]) * np.diff(t))])


def _distance_at(t: np.ndarray, v: np.ndarray, D: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Distance at times ``x`` (within ``[t[0], t[-1]]``) of the piecewise-linear speed."""
    i = np.clip(np.searchsorted(t, x, side="right") - 1, 0, len(t) - 2)
    tau = x - t[i]
    slope = (v[i + 1] - v[i]) / (t[i + 1] - t[i])
    return D[i] + v[i] * tau + 0.5 * slope * tau * tau


def _same_grid(t: np.ndarray, grid: np.ndarray) -> bool:
    """The samples are the grid already (a file on the step's grid is taken as it is)."""
    return len(grid) == len(t) and np.allclose(grid, t)


def resample_speed(t: np.ndarray, v: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """Speeds on ``grid`` (a step ``dt``, from ``t[0]``) that keep the trace's distance (formulation §2).

    With the speed linear between samples: where every sample time is a grid point, the speed
    at each grid point (linear interpolation reproduces the trace exactly); otherwise each grid
    point takes the mean speed over the cell of width ``dt`` centred on it (half a cell, inside
    the trace, at the first and last point): distance differences of a non-decreasing distance,
    so never negative, and the trapezoid distance of the result equals the trace's distance to
    the last grid point.
    """
    if _same_grid(t, grid):
        return v
    dt = grid[1] - grid[0]
    k = (t - grid[0]) / dt
    if np.allclose(k, np.round(k), rtol=0, atol=1e-9):
        return np.interp(grid, t, v)
    D = _cumulative_distance(t, v)
    edges = np.concatenate([[grid[0]], 0.5 * (grid[:-1] + grid[1:]), [grid[-1]]])
    cell = np.diff(_distance_at(t, v, D, edges))
    width = np.full(len(grid), dt)
    width[0] = width[-1] = 0.5 * dt
    return np.maximum(cell, 0.0) / width


def _grade_on_grid(t, v, name, values, grid, speed, dt, source) -> np.ndarray:
    """The road's angle over each step of the resampled trace (rad; formulation §2).

    ``grade``/``grade_pct``: the sample's grade, linear in time between samples. ``elevation_m``:
    the elevation as a function of the distance along the road (linear between samples; at a
    standstill the last sample's); each step's angle is ``asin`` of the rise over the step's
    road, widened about its middle to at least :data:`GRADE_BASE_M` (within the drive), so that
    a logged elevation's noise over a few centimetres of creeping is not read as a wall.
    """
    if GRADE_COLUMNS[name] is not None:
        return np.arctan(values if _same_grid(t, grid) else np.interp(grid, t, values))
    D = _cumulative_distance(t, v)
    # at a standstill the distance repeats: keep the last sample of each distance
    keep = np.append(D[1:] > D[:-1], True)
    s = np.concatenate([[0.0], np.cumsum(0.5 * (speed[:-1] + speed[1:]) * dt)])
    def z(x):
        return np.interp(x, D[keep], values[keep]) if keep.sum() > 1 else np.full(np.shape(x), values[-1])
    mid, half = 0.5 * (s[:-1] + s[1:]), 0.5 * np.maximum(np.diff(s), GRADE_BASE_M)
    lo, hi = np.maximum(mid - half, 0.0), np.minimum(mid + half, s[-1])
    ds, dz = hi - lo, z(hi) - z(lo)
    with np.errstate(divide="ignore", invalid="ignore"):
        rise = np.where(ds > 0, dz / ds, 0.0)
    steep = np.flatnonzero(np.abs(rise) > MAX_GRADE / math.sqrt(1 + MAX_GRADE ** 2))   # tan > MAX_GRADE
    if len(steep):
        k = int(steep[0])
        raise CycleError(f"{source}: elevation_m rises {dz[k]:+.2f} m over {ds[k]:.2f} m from t = {grid[k]:g} s, "
                         f"steeper than {MAX_GRADE * 100:g}%; smooth the elevation or give a grade column")
    return np.arcsin(np.append(rise, rise[-1] if len(rise) else 0.0))


def load_cycle(name_or_path: str | Path = "udds", unit: str | None = None, dt: float = 1.0,
               max_gap_s: float = DEFAULT_MAX_GAP, bridge_gaps: bool = False) -> DriveCycle:
    """Load a built-in cycle by name (``udds``, ``hwfet``, ``us06``, ``ftp75``, ``wltc_3b``;
    case-insensitive) or a CSV file, resampled to a step of ``dt`` s by :func:`resample_speed`.

    A gap of more than ``max_gap_s`` between two samples is refused, naming file, line and time,
    unless ``bridge_gaps`` (then the speed is linear across it, like between any two samples).
    """
    if not (isinstance(dt, (int, float)) and dt > 0 and math.isfinite(dt)):
        raise CycleError(f"dt: expected a positive number of seconds, got {dt!r}")
    if not (isinstance(max_gap_s, (int, float)) and max_gap_s > 0 and not math.isnan(max_gap_s)):
        raise CycleError(f"--max-gap {max_gap_s!r}: expected a positive number of seconds")
    key = str(name_or_path).lower().replace("-", "_")
    if key in BUILTIN and not Path(str(name_or_path)).suffix:
        if unit is not None:
            raise CycleError(f"built-in cycle {key!r}: its speed unit is part of it; a unit (--cycle-unit) "
                             f"applies only to a CSV file whose header does not name one")
        text = _builtin_path(key).read_text(encoding="utf-8-sig")
        source, name = f"built-in {key}", key
    else:
        path = Path(name_or_path)
        if not path.exists():
            raise CycleError(f"{path}: no such file, and not a built-in cycle ({', '.join(BUILTIN)})")
        try:
            text = path.read_text(encoding="utf-8-sig")
        except (OSError, UnicodeDecodeError) as e:
            raise CycleError(f"{path}: cannot read ({e})") from None
        source, name = str(path), path.stem
    t, v, gname, gvals = _parse(text, source, unit, max_gap_s, bridge_gaps)
    grid = t[0] + np.arange(int(math.floor((t[-1] - t[0]) / dt + 1e-9)) + 1) * dt
    if len(grid) < 2:
        raise CycleError(f"{source}: shorter than two steps of dt = {dt:g} s")
    speed = resample_speed(t, v, grid)
    grade = None if gname is None else _grade_on_grid(t, v, gname, gvals, grid, speed, float(dt), source)
    if grade is not None and not np.any(grade):
        grade = None                    # a flat road: the same cycle as without the column
    return DriveCycle(name, speed, float(dt), source, grade)
