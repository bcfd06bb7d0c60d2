"""Observables, defined once: thickness field, tip, width, stop time.

All are read from the SPH thickness field (the kernel sum evaluated on a grid,
times cos(theta) to make it bed-normal), so model output and exact solutions
are compared through the same observation operator.
  tip   = the farthest point of the mass where the thickness exceeds the
          threshold (1 mm), measured along the bed from the release front (gate);
  width = the lateral (y) extent of the region where the thickness exceeds it.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import _core
from .terrain import Terrain

KERNEL_IDS = {"cubic_spline": 1, "wendland_c2": 2}


@dataclass(frozen=True)
class ThicknessField:
    """Bed-normal thickness h[j, i] (m) at grid points (x[i], y[j])."""
    x: np.ndarray
    y: np.ndarray
    h: np.ndarray


def _steps(gx: np.ndarray, gy: np.ndarray) -> tuple[float, float]:
    """The grid's uniform steps (1 along an axis with a single point)."""
    return (float(gx[1] - gx[0]) if gx.size > 1 else 1.0, float(gy[1] - gy[0]) if gy.size > 1 else 1.0)


def depth_on_grid(x: np.ndarray, y: np.ndarray, volume: np.ndarray, radius: np.ndarray, kernel: str,
                  gx: np.ndarray, gy: np.ndarray) -> np.ndarray:
    """Vertical depth sum_j V_j W(|X - x_j|, R_j) on the uniform grid gx x gy, shape (len(gy), len(gx))."""
    gdx, gdy = _steps(gx, gy)
    hg = _core.depth_on_grid(x, y, volume, radius, KERNEL_IDS[kernel], float(gx[0]), float(gy[0]),
                             gdx, gdy, gx.size, gy.size)
    return hg.reshape(gy.size, gx.size)


def thickness_field(x: np.ndarray, y: np.ndarray, volume: np.ndarray, radius: np.ndarray, kernel: str,
                    terrain: Terrain, spacing_m: float) -> ThicknessField:
    """Bed-normal thickness on a grid covering the particles and their kernel support: the depth
    sum times cos(theta) of the bed, in one core call (every output of every run makes one)."""
    rmax = float(np.max(radius))
    gx = np.arange(x.min() - rmax, x.max() + rmax + spacing_m, spacing_m)
    gy = np.arange(y.min() - rmax, y.max() + rmax + spacing_m, spacing_m)
    gdx, gdy = _steps(gx, gy)
    zx, zy = terrain.derivs[:2]
    h = _core.thickness_on_grid(x, y, volume, radius, KERNEL_IDS[kernel], gx, gy, gdx, gdy,
                                terrain.nx, terrain.ny, terrain.x0, terrain.y0, terrain.dx, terrain.dy, zx, zy)
    return ThicknessField(gx, gy, h.reshape(gy.size, gx.size))


def tip_and_width(field: ThicknessField, terrain: Terrain, front_x_m: float, centre_y_m: float,
                  threshold_m: float) -> tuple[float, float]:
    """Tip (m along the bed from the front) and width (m) of the region thicker than threshold."""
    wet = field.h > threshold_m
    if not wet.any():
        return float("nan"), 0.0
    cols = np.flatnonzero(wet.any(axis=0))
    rows = np.flatnonzero(wet.any(axis=1))
    x_far = float(field.x[cols[-1]])
    s = terrain.along_bed_m(np.array([x_far, front_x_m]), centre_y_m)
    width = float(field.y[rows[-1]] - field.y[rows[0]])
    return float(s[0] - s[1]), width


def stop_time(times_s: np.ndarray, tip_m: np.ndarray, tolerance_m: float = 0.001) -> float:
    """First time after which the tip stays within tolerance of its final value (NaN if it never settles)."""
    tip = np.asarray(tip_m, float)
    moving = np.abs(tip - tip[-1]) > tolerance_m
    if not moving.any():
        return float(times_s[0])
    last = int(np.flatnonzero(moving)[-1])
    if last + 1 >= len(times_s):
        return float("nan")
    return float(times_s[last + 1])
