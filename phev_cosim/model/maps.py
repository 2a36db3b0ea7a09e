"""Table look-ups shared by every caller (formulation §5-§6).

Three rules for 2-D maps over (speed, torque):

- ``"nearest"``: the nearest grid node on each axis (ties to the upper node, as MATLAB's
  ``round``); a query outside an axis range returns ``outside``. This is what the thesis code
  means by ``interp2(..., '*nearest', outside)``.
- ``"matlab_star"``: what MATLAB before R2013a actually did with ``'*nearest'``: the axis is
  taken as equally spaced between its end points, ``u = 1 + (x - x_1)/(x_n - x_1)*(n - 1)``
  rounded half up, outside when ``u < 0.5`` or ``u >= n + 0.5`` (formulation §5).
- ``"linear"``: bilinear interpolation, clamped to the edges (the FMU's default); the caller
  gets a mask of the queries that were clamped so it can count them.
"""
from __future__ import annotations

import math
from bisect import bisect_right
from typing import Literal

import numpy as np

from .params import Map1D, Map2D

Lookup = Literal["nearest", "matlab_star", "linear"]
LOOKUPS: tuple[str, ...] = ("nearest", "matlab_star", "linear")


def nearest_index(axis: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Index of the nearest node of a sorted ``axis`` (ties upward) and an inside-range mask."""
    x = np.asarray(x, dtype=float)
    i = np.asarray(np.searchsorted(axis, x, side="left"))
    np.clip(i, 1, len(axis) - 1, out=i)
    lower = (x - axis[i - 1]) < (axis[i] - x)
    idx = i - lower
    inside = (x >= axis[0]) & (x <= axis[-1])
    return idx, inside


def star_index(axis: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """MATLAB pre-R2013a ``*nearest`` index: the axis assumed equally spaced (formulation §5)."""
    x = np.asarray(x, dtype=float)
    n = len(axis)
    with np.errstate(invalid="ignore"):
        u = 1.0 + (x - axis[0]) / (axis[-1] - axis[0]) * (n - 1)
        inside = (u >= 0.5) & (u < n + 0.5)
        idx = np.floor(np.where(inside, u, 1.0) + 0.5).astype(np.int64) - 1
    return np.clip(idx, 0, n - 1), inside


def _bracket(axis: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    xc = np.clip(x, axis[0], axis[-1])
    i = np.clip(np.searchsorted(axis, xc, side="right") - 1, 0, len(axis) - 2)
    w = (xc - axis[i]) / (axis[i + 1] - axis[i])
    inside = (x >= axis[0]) & (x <= axis[-1])
    return i, w, inside


def lookup2d(m: Map2D, speed: np.ndarray, torque: np.ndarray, rule: Lookup,
             outside: float) -> tuple[np.ndarray, np.ndarray]:
    """Look ``m`` up at (speed, torque). Returns (values, inside-mask).

    For the nearest rules a query outside the map gets ``outside``; for ``"linear"`` it is
    clamped to the edge (the mask says where).
    """
    if rule == "linear" and isinstance(speed, float) and isinstance(torque, float):
        return _linear_scalar(m, float(speed), float(torque))
    # each axis is searched at its own shape (the speed of a DDP step varies over fewer
    # dimensions than the torque), then the indices broadcast together
    speed = np.asarray(speed, dtype=float)
    torque = np.asarray(torque, dtype=float)
    if rule == "linear":
        i, wi, in_i = _bracket(m.speed, speed)
        j, wj, in_j = _bracket(m.torque, torque)
        z = m.z
        val = ((1 - wi) * ((1 - wj) * z[i, j] + wj * z[i, j + 1])
               + wi * ((1 - wj) * z[i + 1, j] + wj * z[i + 1, j + 1]))
        return val, in_i & in_j
    if rule == "nearest":
        (i, in_i), (j, in_j) = nearest_index(m.speed, speed), nearest_index(m.torque, torque)
    elif rule == "matlab_star":
        (i, in_i), (j, in_j) = star_index(m.speed, speed), star_index(m.torque, torque)
    else:
        raise ValueError(f"lookup rule: expected one of {LOOKUPS}, got {rule!r}")
    inside = in_i & in_j
    return np.where(inside, m.z.ravel()[i * m.z.shape[1] + j], outside), inside


def _bracket_scalar(axis: tuple, x: float) -> tuple[int, float, bool]:
    """:func:`_bracket` for one number, not NaN: by comparisons, as the FMU calls it per look-up."""
    a0, an = axis[0], axis[-1]
    inside = a0 <= x <= an
    xc = a0 if x < a0 else (an if x > an else x)
    i = bisect_right(axis, xc) - 1
    if i < 0:
        i = 0
    elif i > len(axis) - 2:
        i = len(axis) - 2
    return i, (xc - axis[i]) / (axis[i + 1] - axis[i]), inside


def _linear_scalar(m: Map2D, speed: float, torque: float) -> tuple[float, bool]:
    """The same bilinear rule as :func:`lookup2d` for one point, without array overhead."""
    if speed != speed or torque != torque:
        return float("nan"), False
    i, wi, a = _bracket_scalar(m.speed_list, speed)
    j, wj, b = _bracket_scalar(m.torque_list, torque)
    z = m.z_list
    val = ((1 - wi) * ((1 - wj) * z[i][j] + wj * z[i][j + 1])
           + wi * ((1 - wj) * z[i + 1][j] + wj * z[i + 1][j + 1]))
    return val, a and b


def interp1_scalar(m: Map1D, x: float) -> float:
    """:func:`interp1_clamped` for one Python float, with ``np.interp``'s arithmetic."""
    xs, zs = m.x_list, m.z_list
    if x != x:
        return math.nan
    if x <= xs[0]:
        return zs[0]
    if x >= xs[-1]:
        return zs[-1]
    j = bisect_right(xs, x) - 1
    slope = (zs[j + 1] - zs[j]) / (xs[j + 1] - xs[j])
    return slope * (x - xs[j]) + zs[j]


def interp1_clamped(m: Map1D, x: np.ndarray) -> np.ndarray:
    """Linear interpolation over a 1-D map, clamped at the map ends (formulation §5, pack maps)."""
    return np.interp(x, m.x, m.z)
