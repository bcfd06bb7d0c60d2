"""Initial particles: a square plan-view lattice of columns of fixed volume.

A particle at plan position X carries the volume V = H(X) i^2 of the column
of vertical depth H above its lattice cell (i = particle spacing). H comes from
a horizontal free surface (a reservoir behind a gate), or from a uniform
bed-normal thickness h (H = h / cos(theta)).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from .case import Case, ReleaseSpec, WallSpec
from .errors import CaseError, fmt_m
from .terrain import Terrain, check_on_dem

MIN_PARTICLES = 10  # fewer columns than one kernel's neighbourhood (12 at k = 2) are no SPH flow


@dataclass(frozen=True)
class Release:
    """Particles (plan positions x, y in m; volumes in m^3) and the walls the release adds."""

    x: np.ndarray
    y: np.ndarray
    volume: np.ndarray
    front_x_m: float  # the gate: origin of the tip distance
    centre_y_m: float  # the line along which distances along the bed are measured
    walls: tuple[WallSpec, ...] = ()
    expected_volume_m3: float = math.nan  # polygon / raster: the volume the areas hold (thickness x bed area)
    outline: Any = field(default=None, compare=False)  # polygon / raster: the release area (shapely), plan view


def make_release(case: Case, terrain: Terrain) -> Release:
    """Build the particles a case asks for and check they lie on the terrain."""
    d = case.numerics.particle_spacing_m
    rel = _build(case, terrain, d)
    if rel.x.size == 0:
        raise CaseError(
            "release",
            "contains no particle with positive depth: check its extent, "
            "free_surface_m / thickness_m and numerics.particle_spacing_m",
        )
    if rel.x.size < MIN_PARTICLES:
        raise CaseError(
            "numerics.particle_spacing_m",
            f"must give the release at least {MIN_PARTICLES} particles, got {d:g} m: {rel.x.size} "
            f"particle{'s' if rel.x.size > 1 else ''} ({_finer_that_gives_enough(case, terrain, d)})",
        )
    off = terrain.off_dem(rel.x, rel.y)
    if off.any():
        k = int(np.argmax(off))
        at = f"particle at (x={fmt_m(rel.x[k])} m, y={fmt_m(rel.y[k])} m)"
        if not terrain.sample(rel.x[k : k + 1], rel.y[k : k + 1])["outside"][0]:
            raise CaseError("release", f"lies on a cell next to the DEM's no-data nodes: {at}")
        raise CaseError(
            "release",
            f"lies outside the terrain: {at} is off the DEM x in [{fmt_m(terrain.x0)}, {fmt_m(terrain.x1)}] m, "
            f"y in [{fmt_m(terrain.y0)}, {fmt_m(terrain.y1)}] m",
        )
    return rel


def plan_outline(case: Case, release: Release) -> Any:
    """The release area in plan view (shapely) for the quick-look: a polygon's or raster's own outline,
    a box's rectangle or a disc's circle (None for a wedge); shapely is imported only here."""
    spec = case.release
    if release.outline is not None or spec.kind not in ("box", "disc"):
        return release.outline
    from shapely.geometry import Point, box

    if spec.kind == "box":
        return box(spec.x_min_m, spec.y_min_m, spec.x_max_m, spec.y_max_m)
    return Point(spec.centre_x_m, spec.centre_y_m).buffer(spec.radius_m, quad_segs=32)


def _build(case: Case, terrain: Terrain, d: float) -> Release:
    """The release's particles at spacing d (no checks)."""
    spec = case.release
    if spec.kind == "box":
        return _box(spec, terrain, d)
    if spec.kind == "disc":
        return _disc(spec, terrain, d)
    if spec.kind == "polygon":
        return _polygon(spec, terrain, d, Path(case.base_dir))
    if spec.kind == "raster":
        return _raster(spec, terrain, d, Path(case.base_dir))
    return _wedge(spec, terrain, d)


def _finer_that_gives_enough(case: Case, terrain: Terrain, d: float) -> str:
    """'0.025 m gives 24': the first of d/2, d/4, ... (down to d/1024) that gives MIN_PARTICLES, for the message."""
    for k in range(1, 11):
        n = _build(case, terrain, d / 2**k).x.size
        if n >= MIN_PARTICLES:
            return f"{d / 2**k:g} m gives {n}"
    return f"even {d / 2**10:g} m gives fewer"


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


class WedgeBox(NamedTuple):
    """Where the Cola et al. box stands on a terrain (plan x of its back wall and gate, elevation of its free
    surface, half its width): the one box of the SPH release and of the grid method (verification.gridflow)."""

    back_x_m: float
    gate_x_m: float
    surface_z_m: float
    half_width_m: float


def wedge_box(spec: ReleaseSpec, terrain: Terrain) -> WedgeBox:
    """The box of a wedge release: floor along_bed_length_m on the bed from the back wall (back_x_m, default
    the terrain's start), a vertical gate of gate_height_m at its downslope end, mud filled to a horizontal free
    surface level with the gate's top, sides box_width_m apart, centred on centre_y_m."""
    yc = spec.centre_y_m
    back = terrain.x0 if math.isnan(spec.back_x_m) else spec.back_x_m
    gate = terrain.x_at_along_bed(back, spec.along_bed_length_m, yc)
    surface = float(terrain.sample(np.array([gate]), np.array([yc]))["b"][0]) + spec.gate_height_m
    return WedgeBox(back, gate, surface, 0.5 * spec.box_width_m)


def _wedge(spec: ReleaseSpec, terrain: Terrain, d: float) -> Release:
    """The Cola et al. box (wedge_box) filled with particles, and its walls."""
    yc = spec.centre_y_m
    back, gate, surface, half = wedge_box(spec, terrain)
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


def _on_lattice(terrain: Terrain, bounds: tuple[float, ...], d: float) -> tuple[np.ndarray, np.ndarray]:
    """Lattice points of spacing d covering bounds (x_min, y_min, x_max, y_max), the first half a cell in."""
    x0, y0, x1, y1 = bounds
    xs = x0 + (np.arange(max(1, math.ceil((x1 - x0) / d))) + 0.5) * d
    ys = y0 + (np.arange(max(1, math.ceil((y1 - y0) / d))) + 0.5) * d
    gx, gy = np.meshgrid(xs, ys)
    return gx.ravel(), gy.ravel()


def _sec(terrain: Terrain, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """1 / cos(theta) of the bed at the points (points off the DEM: 1; make_release refuses them)."""
    if x.size == 0:
        return np.zeros(0)
    s = terrain.sample(x, y)
    return np.sqrt(1.0 + s["bx"] ** 2 + s["by"] ** 2)


def _polygon(spec: ReleaseSpec, terrain: Terrain, d: float, base: Path) -> Release:
    """Particles tiling the polygon features of a file: a lattice cell belongs to the area holding its
    centre, its column the area's bed-normal thickness lifted to the vertical, H = h / cos(theta).

    The released volume is checked against sum_k h_k A_k <sec theta>_k (the areas' plan areas A_k on the
    bed): the lattice misses at most a cell's depth along each boundary, perimeter x d x h x sec theta,
    and a larger mismatch (an area too thin for the spacing) is refused."""
    import shapely

    from .polygons import feature_value, inside, read_polygons

    name = Path(spec.file).name
    features = read_polygons(base / spec.file, "release.file", terrain.crs_wkt)
    union = shapely.union_all([f.geometry for f in features])
    check_on_dem(terrain, union.bounds, "release.file", name)
    overlap = sum(f.geometry.area for f in features) - union.area
    if overlap > 1e-9 * union.area:
        raise CaseError("release.file", f"{name}: the release areas overlap by {overlap:.4g} m2; give disjoint areas")
    x, y = _on_lattice(terrain, union.bounds, d)
    xs, ys, vols = [], [], []
    expected, tolerance = 0.0, 0.0
    for k, feat in enumerate(features):
        h = (
            spec.thickness_m
            if spec.thickness_attribute == ""
            else feature_value(feat, spec.thickness_attribute, "release.thickness_attribute", f"{name} feature {k}")
        )
        ok = inside(feat.geometry, x, y)
        sec = _sec(terrain, x[ok], y[ok])
        xs.append(x[ok])
        ys.append(y[ok])
        vols.append(h * sec * d * d)
        mean_sec = float(sec.mean()) if sec.size else 1.0
        expected += h * feat.geometry.area * mean_sec
        tolerance += feat.geometry.length * d * h * (float(sec.max()) if sec.size else 1.0)
        x, y = x[~ok], y[~ok]
    rel = Release(
        np.concatenate(xs),
        np.concatenate(ys),
        np.concatenate(vols),
        union.bounds[2] if math.isnan(spec.front_x_m) else spec.front_x_m,
        0.5 * (union.bounds[1] + union.bounds[3]),
        expected_volume_m3=expected,
        outline=union,
    )
    return _volume_kept(rel, tolerance, d, name, "the areas")


def _volume_kept(rel: Release, tolerance: float, d: float, name: str, source: str) -> Release:
    """The release, when its particles hold the volume of `source` (the areas, the raster) within the
    lattice's tolerance (outline perimeter x spacing x thickness); else a CaseError: an area too thin for
    the spacing."""
    released = float(rel.volume.sum())
    if abs(released - rel.expected_volume_m3) > tolerance:
        raise CaseError(
            "release.file",
            f"{name}: the particles hold {released:.6g} m3 but {source} {rel.expected_volume_m3:.6g} m3, more than "
            f"the lattice's tolerance {tolerance:.3g} m3 (perimeter x spacing x thickness): an area is too thin "
            f"for numerics.particle_spacing_m = {d:g} m",
        )
    return rel


def _raster(spec: ReleaseSpec, terrain: Terrain, d: float, base: Path) -> Release:
    """Particles on the lattice over a thickness raster's extent, each column the thickness of the raster
    cell holding it (no data: none; a pixel's value holds over its whole cell, as AvaFrame reads it)
    lifted to the vertical; the expected volume is the raster's own sum of h x cell area x sec theta,
    and a mismatch beyond the lattice's tolerance (outline perimeter x spacing x thickness) is refused."""
    from .georaster import check_same_crs, read_raster
    from .polygons import outline_of

    name = Path(spec.file).name
    raster = read_raster(base / spec.file, "release.file")
    g = raster.grid
    check_same_crs(g.crs_wkt, terrain.crs_wkt, "release.file", name)
    check_on_dem(terrain, g.bounds, "release.file", name)
    h = np.where(np.isfinite(raster.values) & (raster.values > 0), raster.values, 0.0)
    if not h.any():
        raise CaseError("release.file", f"{name} holds no positive thickness")
    half_x, half_y = 0.5 * g.dx, 0.5 * g.dy
    x, y = _on_lattice(terrain, g.bounds, d)
    i = np.floor((x - (g.x0 - half_x)) / g.dx).astype(int)
    j = np.floor((y - (g.y0 - half_y)) / g.dy).astype(int)
    on = (i >= 0) & (i < g.nx) & (j >= 0) & (j < g.ny)
    hp = np.zeros(x.size)
    hp[on] = h[j[on], i[on]]
    keep = hp > 0
    x, y, hp = x[keep], y[keep], hp[keep]
    gx, gy = np.meshgrid(g.x, g.y)
    wet = h > 0
    expected = float(np.sum(h[wet] * _sec(terrain, gx[wet], gy[wet])) * g.dx * g.dy)
    outline = outline_of(wet, g.x0, g.y0, g.dx, g.dy)
    front = float(gx[wet].max()) if math.isnan(spec.front_x_m) else spec.front_x_m
    rel = Release(
        x,
        y,
        hp * _sec(terrain, x, y) * d * d,
        front,
        0.5 * float(gy[wet].min() + gy[wet].max()),
        expected_volume_m3=expected,
        outline=outline,
    )
    tolerance = outline.length * d * float(h.max()) * float(_sec(terrain, gx[wet], gy[wet]).max())
    return _volume_kept(rel, tolerance, d, name, "the raster")
