"""Initial particles: a square plan-view lattice of columns of fixed volume.

A particle at plan position X carries the volume V = H(X) i^2 of the column
of vertical depth H above its lattice cell (i = particle spacing). H comes from
a horizontal free surface (a reservoir behind a gate), or from a uniform
bed-normal thickness h (H = h / cos(theta)).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .case import Case, ReleaseSpec, WallSpec
from .errors import CaseError, fmt_m
from .terrain import Terrain


@dataclass(frozen=True)
class Release:
    """Particles (plan positions x, y in m; volumes in m^3) and the walls the release adds."""

    x: np.ndarray
    y: np.ndarray
    volume: np.ndarray
    front_x_m: float  # the gate: origin of the tip distance
    centre_y_m: float  # the line along which distances along the bed are measured
    walls: tuple[WallSpec, ...] = ()


def make_release(case: Case, terrain: Terrain) -> Release:
    """Build the particles a case asks for and check they lie on the terrain."""
    spec = case.release
    d = case.numerics.particle_spacing_m
    if spec.kind == "box":
        rel = _box(spec, terrain, d)
    elif spec.kind == "disc":
        rel = _disc(spec, terrain, d)
    else:
        rel = _wedge(spec, terrain, d)
    if rel.x.size == 0:
        raise CaseError(
            "release",
            "contains no particle with positive depth: check its extent, "
            "free_surface_m / thickness_m and numerics.particle_spacing_m",
        )
    off = terrain.sample(rel.x, rel.y)["outside"]
    if off.any():
        k = int(np.argmax(off))
        raise CaseError(
            "release",
            f"lies outside the terrain: particle at (x={fmt_m(rel.x[k])} m, y={fmt_m(rel.y[k])} m) "
            f"is off the DEM x in [{fmt_m(terrain.x0)}, {fmt_m(terrain.x1)}] m, "
            f"y in [{fmt_m(terrain.y0)}, {fmt_m(terrain.y1)}] m",
        )
    return rel


def lattice(
    x_min: float, x_max: float, y_min: float, y_max: float, d: float, tile: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """Cell centres of a lattice of spacing d filling the rectangle (counts rounded).

    tile=True stretches the spacing (by at most d/2 over the side) so that the cells
    tile the rectangle exactly: no cell sticks out of it and none of it is left empty.
    """
    nx = max(1, round((x_max - x_min) / d))
    ny = max(1, round((y_max - y_min) / d))
    xs = x_min + (np.arange(nx) + 0.5) * cell_size(x_max - x_min, d, tile)
    ys = y_min + (np.arange(ny) + 0.5) * cell_size(y_max - y_min, d, tile)
    gx, gy = np.meshgrid(xs, ys)
    return gx.ravel(), gy.ravel()


def cell_size(length_m: float, d: float, tile: bool) -> float:
    """Lattice spacing along a side: d, or (tile) the side divided into round(length/d) cells."""
    return length_m / max(1, round(length_m / d)) if tile else d


def _depth(spec: ReleaseSpec, terrain: Terrain, x: np.ndarray, y: np.ndarray, surface: float) -> np.ndarray:
    """Vertical depth H at the lattice points: to a free surface, or from a uniform thickness."""
    if x.size == 0:  # a disc smaller than the spacing: no lattice point inside
        return np.zeros(0)
    s = terrain.sample(x, y)
    if not math.isnan(surface):
        return surface - s["b"]
    return spec.thickness_m * np.sqrt(1.0 + s["bx"] ** 2 + s["by"] ** 2)


def _keep(x: np.ndarray, y: np.ndarray, depth: np.ndarray, cell_area_m2: float) -> tuple[np.ndarray, ...]:
    ok = depth > 0.0
    return x[ok], y[ok], depth[ok] * cell_area_m2


def _box(spec: ReleaseSpec, terrain: Terrain, d: float) -> Release:
    x, y = lattice(spec.x_min_m, spec.x_max_m, spec.y_min_m, spec.y_max_m, d)
    x, y, vol = _keep(x, y, _depth(spec, terrain, x, y, spec.free_surface_m), d * d)
    front = spec.x_max_m if math.isnan(spec.front_x_m) else spec.front_x_m
    return Release(x, y, vol, front, 0.5 * (spec.y_min_m + spec.y_max_m))


def _disc(spec: ReleaseSpec, terrain: Terrain, d: float) -> Release:
    r = spec.radius_m
    x, y = lattice(spec.centre_x_m - r, spec.centre_x_m + r, spec.centre_y_m - r, spec.centre_y_m + r, d)
    inside = (x - spec.centre_x_m) ** 2 + (y - spec.centre_y_m) ** 2 <= r * r
    x, y = x[inside], y[inside]
    x, y, vol = _keep(x, y, _depth(spec, terrain, x, y, math.nan), d * d)
    front = spec.centre_x_m + r if math.isnan(spec.front_x_m) else spec.front_x_m
    return Release(x, y, vol, front, spec.centre_y_m)


def _wedge(spec: ReleaseSpec, terrain: Terrain, d: float) -> Release:
    """The Cola et al. box: floor along_bed_length_m on the bed from the back wall, a
    vertical gate of gate_height_m at its downslope end, mud filled to a horizontal free
    surface level with the gate's top, sides box_width_m apart, centred on centre_y_m."""
    yc = spec.centre_y_m
    back = terrain.x0 if math.isnan(spec.back_x_m) else spec.back_x_m
    gate = terrain.x_at_along_bed(back, spec.along_bed_length_m, yc)
    surface = float(terrain.sample(np.array([gate]), np.array([yc]))["b"][0]) + spec.gate_height_m
    half = 0.5 * spec.box_width_m
    # The cells tile the box exactly (spacing stretched by < d/2 over a side): no particle
    # outside the gate or the sides, and the midpoint sum of the (linear on a plane) depth
    # is the box's exact volume, 1/2 gate_height (gate - back) box_width (636.5 cm3 for Cola).
    x, y = lattice(back, gate, yc - half, yc + half, d, tile=True)
    cell = cell_size(gate - back, d, True) * cell_size(spec.box_width_m, d, True)
    x, y, vol = _keep(x, y, _depth(spec, terrain, x, y, surface), cell)
    walls: tuple[WallSpec, ...] = ()
    if spec.box_walls:
        walls = (
            WallSpec(back, yc - half, back, yc + half),
            WallSpec(back, yc - half, gate, yc - half),
            WallSpec(back, yc + half, gate, yc + half),
        )
    front = gate if math.isnan(spec.front_x_m) else spec.front_x_m
    return Release(x, y, vol, front, yc, walls)
