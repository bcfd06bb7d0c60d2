"""Observables of a run on real terrain (not a flume's): read from the hazard maps (pysph2d.maps).

A node is affected when it was wet (h > output.thickness_threshold_m) at some output time, and part
of the deposit when it is wet at the last one. From these, with plan (horizontal) distances:

    runout_m            along a user polyline (output.path_file): the largest distance along the path,
                        from its first vertex, of an affected node projected onto it (AvaFrame's
                        run-out along a thalweg); deposit_runout_m the same for the deposit
    travel_angle_deg    atan(H/L) of the affected node farthest (in plan) from the top of the release,
                        H the drop from the release's highest point to it, L the plan distance (the
                        "Fahrboeschung"); H_m, L_m with it
    affected_area_m2    plan area of the affected nodes (each its dx dy cell)
    deposit_volume_m3   sum of h sec(theta) dx dy over the deposit (bed-normal h over the bed's area)
    deposit_centroid_*  the deposit's volume-weighted centre (x, y in the DEM's CRS, z on the bed)
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .errors import CaseError
from .maps import HazardMaps
from .terrain import Terrain


@dataclass(frozen=True)
class SiteObservables:
    """What a back-analysis of a real event compares: reach, angle, area, volume, centre."""

    runout_m: float
    deposit_runout_m: float
    travel_angle_deg: float
    H_m: float
    L_m: float
    affected_area_m2: float
    deposit_area_m2: float
    deposit_volume_m3: float
    deposit_centroid_x_m: float
    deposit_centroid_y_m: float
    deposit_centroid_z_m: float

    def to_json(self) -> dict[str, float | None]:
        return {k: (v if math.isfinite(v) else None) for k, v in asdict(self).items()}

    def lines(self) -> list[str]:
        """The run's summary lines (coordinates in full)."""
        out = []
        if math.isfinite(self.runout_m):
            out.append(f"run-out along the path {self.runout_m:.3f} m (deposit {self.deposit_runout_m:.3f} m)")
        out.append(
            f"travel angle {self.travel_angle_deg:.3f} deg (H/L = {self.H_m:.3f} m / {self.L_m:.3f} m); "
            f"affected area {self.affected_area_m2:.6g} m2"
        )
        out.append(
            f"deposit {self.deposit_volume_m3:.6g} m3 over {self.deposit_area_m2:.6g} m2, centroid "
            f"x = {self.deposit_centroid_x_m:.3f} m, y = {self.deposit_centroid_y_m:.3f} m, "
            f"z = {self.deposit_centroid_z_m:.3f} m"
        )
        return out


def read_path(path: str | Path, where: str, crs_wkt: str = "") -> Any:
    """A polyline (shapely LineString) from a vector file of one feature (GeoJSON, shapefile, ...): a
    LineString, or a MultiLineString whose parts join into one (what QGIS writes to a GeoPackage)."""
    import shapely

    from .polygons import read_vector

    path = Path(path)
    meta, wkb, _ = read_vector(path, where, "path")
    if len(wkb) == 0 or wkb[0] is None:
        raise CaseError(where, f"{path.name} holds no feature")
    if len(wkb) > 1:  # the first alone was read: a path in pieces measured the run-out along its first piece
        raise CaseError(
            where, f"{path.name} holds {len(wkb)} features; the run-out path is one line: merge them into one"
        )
    from shapely.errors import ShapelyError

    try:
        line = shapely.from_wkb(wkb[0])
    except ShapelyError as exc:
        raise CaseError(where, f"{path.name}: the path is no valid geometry ({exc})") from None
    if line.geom_type == "MultiLineString":  # one LineString when its parts join end to start, in their order
        merged = shapely.line_merge(line, directed=True)
        if merged.geom_type != "LineString":
            raise CaseError(
                where, f"{path.name}: the path's {len(line.geoms)} parts do not join end to start into one line"
            )
        line = merged
    if line.geom_type != "LineString" or line.length <= 0:
        raise CaseError(where, f"{path.name}: the path must be a LineString of positive length, got {line.geom_type}")
    if crs_wkt and meta.get("crs"):
        from .polygons import Feature, _reprojected

        try:
            line = _reprojected([Feature(line, {})], meta["crs"], crs_wkt)[0].geometry
        except ValueError as exc:
            raise CaseError(where, f"{path.name}: {exc}") from None
    return line


def node_xy(maps: HazardMaps) -> tuple[np.ndarray, np.ndarray]:
    """Plan coordinates of every node, (ny, nx) each."""
    gx, gy = np.meshgrid(maps.grid.x, maps.grid.y)
    return gx, gy


def runout_along(path: Any, x: np.ndarray, y: np.ndarray) -> float:
    """The largest distance along the polyline (from its first vertex) of the points projected onto it."""
    import shapely

    if x.size == 0:
        return math.nan
    return float(np.max(shapely.line_locate_point(path, shapely.points(x, y))))


def travel_angle(
    top_xyz: tuple[float, float, float], x: np.ndarray, y: np.ndarray, z: np.ndarray
) -> tuple[float, float, float]:
    """(angle_deg, H_m, L_m) of the point farthest in plan from the top: H the drop, L the plan distance."""
    if x.size == 0:
        return math.nan, math.nan, math.nan
    d = np.hypot(x - top_xyz[0], y - top_xyz[1])
    k = int(np.argmax(d))
    h, length = float(top_xyz[2] - z[k]), float(d[k])
    return math.degrees(math.atan2(h, length)), h, length


def release_top(terrain: Terrain, x: np.ndarray, y: np.ndarray) -> tuple[float, float, float]:
    """The highest bed point under the released particles."""
    z = terrain.sample(x, y)["b"]
    k = int(np.argmax(z))
    return float(x[k]), float(y[k]), float(z[k])


def site_observables(
    maps: HazardMaps, terrain: Terrain, top_xyz: tuple[float, float, float], path: Any = None
) -> SiteObservables:
    """The observables of a run from its maps, the top of its release and (optionally) a path."""
    gx, gy = node_xy(maps)
    cell = maps.grid.dx * maps.grid.dy
    hit = maps.affected
    dep = maps.deposit_thickness_m > maps.threshold_m
    z = terrain.z
    sec = np.sqrt(1.0 + terrain.derivs[0].reshape(z.shape) ** 2 + terrain.derivs[1].reshape(z.shape) ** 2)
    vol = np.where(dep, maps.deposit_thickness_m * sec * cell, 0.0)
    total = float(vol.sum())
    cx, cy, cz = (float((vol * a).sum() / total) if total > 0 else math.nan for a in (gx, gy, z))
    angle, h, length = travel_angle(top_xyz, gx[hit], gy[hit], z[hit])
    runout = runout_along(path, gx[hit], gy[hit]) if path is not None else math.nan
    dep_runout = runout_along(path, gx[dep], gy[dep]) if path is not None else math.nan
    return SiteObservables(
        runout, dep_runout, angle, h, length, float(hit.sum() * cell), float(dep.sum() * cell), total, cx, cy, cz
    )


def observe_site(result: Any) -> tuple[Terrain, HazardMaps, Any, tuple[float, float, float], SiteObservables]:
    """A DEM run's terrain, hazard maps, path (output.path_file, or None), release top and site
    observables: what `pysph2d run` writes as site.json and what a sweep's rows carry."""
    from .maps import hazard_maps
    from .terrain import make_terrain

    case = result.case
    terrain = make_terrain(case.terrain, case.base_dir)
    maps = hazard_maps(result, terrain)
    path_file = case.output.path_file
    path = read_path(Path(case.base_dir) / path_file, "output.path_file", terrain.crs_wkt) if path_file else None
    snap = result.snapshots
    top = release_top(terrain, snap["x_m"][0], snap["y_m"][0])
    return terrain, maps, path, top, site_observables(maps, terrain, top, path)
