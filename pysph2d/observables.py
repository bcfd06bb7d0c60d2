"""Observables, defined once: thickness field, tip, width, stop time.

All are read from the SPH thickness field (the kernel sum evaluated on a grid,
times cos(theta) to make it bed-normal), so model output and exact solutions
are compared through the same observation operator.
  tip   = the farthest point of the mass where the thickness exceeds the
          threshold (1 mm), measured along the bed from the release front (gate);
  width = the lateral (y) extent of the region where the thickness exceeds it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import core
from .core import GridAxes
from .terrain import Terrain


@dataclass(frozen=True)
class ThicknessField:
    """Bed-normal thickness h[j, i] (m) at grid points (x[i], y[j])."""

    x: np.ndarray
    y: np.ndarray
    h: np.ndarray


def depth_on_grid(
    x: np.ndarray, y: np.ndarray, volume: np.ndarray, radius: np.ndarray, kernel: str, gx: np.ndarray, gy: np.ndarray
) -> np.ndarray:
    """Vertical depth sum_j V_j W(|X - x_j|, R_j) on the uniform grid gx x gy, shape (len(gy), len(gx))."""
    return core.depth_on_grid(x=x, y=y, volume=volume, radius=radius, kernel=kernel, grid=GridAxes(gx, gy))


def thickness_grid(x: np.ndarray, y: np.ndarray, radius: np.ndarray, spacing_m: float) -> tuple[np.ndarray, np.ndarray]:
    """The grid points (gx, gy) of the thickness field: the particles and their kernel support,
    at spacing_m. One definition, so every evaluation of the field (whole, rows, wet extent) is on
    the same points."""
    rmax = float(np.max(radius))
    gx = np.arange(x.min() - rmax, x.max() + rmax + spacing_m, spacing_m)
    gy = np.arange(y.min() - rmax, y.max() + rmax + spacing_m, spacing_m)
    return gx, gy


def thickness_field(
    x: np.ndarray,
    y: np.ndarray,
    volume: np.ndarray,
    radius: np.ndarray,
    kernel: str,
    terrain: Terrain,
    spacing_m: float,
) -> ThicknessField:
    """Bed-normal thickness on a grid covering the particles and their kernel support: the depth
    sum times cos(theta) of the bed, in one core call."""
    gx, gy = thickness_grid(x, y, radius, spacing_m)
    h = core.thickness_on_grid(
        x=x, y=y, volume=volume, radius=radius, kernel=kernel, grid=GridAxes(gx, gy), dem=terrain.dem
    )
    return ThicknessField(gx, gy, h)


def thickness_row(
    x: np.ndarray,
    y: np.ndarray,
    volume: np.ndarray,
    radius: np.ndarray,
    kernel: str,
    terrain: Terrain,
    spacing_m: float,
    y_line_m: float,
) -> tuple[np.ndarray, np.ndarray]:
    """(gx, h): the row of thickness_field's grid nearest y = y_line_m, equal to that row of the
    whole field bit for bit (the same sums in the same order) at the cost of one row: a deposit
    profile along a line needs no more."""
    gx, gy = thickness_grid(x, y, radius, spacing_m)
    row = int(np.argmin(np.abs(gy - y_line_m))) + 1
    h = core.thickness_on_rows(
        x=x,
        y=y,
        volume=volume,
        radius=radius,
        kernel=kernel,
        grid=GridAxes(gx, gy),
        dem=terrain.dem,
        first_row=row,
        last_row=row,
    )
    return gx, h


def tip_and_width(
    field: ThicknessField, terrain: Terrain, front_x_m: float, centre_y_m: float, threshold_m: float
) -> tuple[float, float]:
    """Tip (m along the bed from the front) and width (m) of the region thicker than threshold."""
    wet = field.h > threshold_m
    if not wet.any():
        return float("nan"), 0.0
    cols = np.flatnonzero(wet.any(axis=0))
    rows = np.flatnonzero(wet.any(axis=1))
    return _tip_width(field.x, field.y, int(cols[-1]), int(rows[0]), int(rows[-1]), terrain, front_x_m, centre_y_m)


def tip_and_width_of(
    x: np.ndarray,
    y: np.ndarray,
    volume: np.ndarray,
    radius: np.ndarray,
    kernel: str,
    terrain: Terrain,
    spacing_m: float,
    front_x_m: float,
    centre_y_m: float,
    threshold_m: float,
) -> tuple[float, float]:
    """tip_and_width(thickness_field(...), ...) without the whole field, equal to it bit for bit.

    The tip and the width read only the wet region's last column and first and last rows; the core
    (thickness_wet_extent) evaluates the field exactly only on the tiles of the grid near them that
    could be wet, a fraction of the grid (every output of every run asks for these two numbers,
    and the whole field was half the cost of a diagnosis's small runs)."""
    gx, gy = thickness_grid(x, y, radius, spacing_m)
    a_last, c_first, c_last = core.thickness_wet_extent(
        x=x,
        y=y,
        volume=volume,
        radius=radius,
        kernel=kernel,
        grid=GridAxes(gx, gy),
        dem=terrain.dem,
        threshold_m=threshold_m,
    )
    if a_last == 0:
        return float("nan"), 0.0
    return _tip_width(gx, gy, a_last - 1, c_first - 1, c_last - 1, terrain, front_x_m, centre_y_m)


def _tip_width(
    gx: np.ndarray,
    gy: np.ndarray,
    col_last: int,
    row_first: int,
    row_last: int,
    terrain: Terrain,
    front_x_m: float,
    centre_y_m: float,
) -> tuple[float, float]:
    """Tip and width from the wet region's last column and first and last rows (0-based)."""
    s = terrain.along_bed_m(np.array([float(gx[col_last]), front_x_m]), centre_y_m)
    return float(s[0] - s[1]), float(gy[row_last] - gy[row_first])


def stop_time(times_s: np.ndarray, tip_m: np.ndarray, tolerance_m: float = 0.001) -> float:
    """First time after which the tip stays within tolerance of its final value (NaN if it never settles,
    or when the final tip is NaN: nothing is thicker than the threshold, so no tip was seen to stop)."""
    tip = np.asarray(tip_m, float)
    if not math.isfinite(float(tip[-1])):
        return float("nan")
    moving = ~(np.abs(tip - tip[-1]) <= tolerance_m)  # a NaN tip (no wet cell) is not a settled one
    if not moving.any():
        return float(times_s[0])
    last = int(np.flatnonzero(moving)[-1])
    if last + 2 >= len(times_s):  # only the last output is within tolerance: it had not settled by the end
        return float("nan")
    return float(times_s[last + 1])
