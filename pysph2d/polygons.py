"""Polygons in and out (GeoJSON, shapefile, GeoPackage through pyogrio and shapely).

Release areas, measured deposit outlines and the outlines a run writes are polygon files: each
feature a Polygon or MultiPolygon, with attributes (a release's thickness, AvaFrame's convention).
A file in another CRS than the DEM is reprojected into the DEM's (rasterio.warp); a file without a
CRS is taken to be in the DEM's. Every problem is a CaseError naming the field.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .errors import CaseError

POLYGON_SUFFIXES = (".geojson", ".json", ".shp", ".gpkg")


@dataclass(frozen=True)
class Feature:
    """One polygon feature: its geometry (a shapely Polygon or MultiPolygon) and its attributes."""

    geometry: Any
    attributes: dict[str, Any]


def read_vector(path: str | Path, where: str, what: str) -> tuple[dict[str, Any], Any, Any]:
    """(meta, WKB geometries, attribute columns) of a vector file through pyogrio, or a CaseError at
    `where` when it is missing or unreadable (`what` names the file's role in the message)."""
    import pyogrio
    from pyogrio.errors import DataLayerError, DataSourceError

    path = Path(path)
    if not path.is_file():
        raise CaseError(where, f"no such {what} file: {path}")
    try:
        layers = [str(name) for name, _ in pyogrio.list_layers(path)]
        read = pyogrio.raw.read(path) if len(layers) == 1 else None
    except (DataSourceError, DataLayerError, OSError, ValueError) as exc:
        reason = " ".join(str(exc).split())[:160]
        raise CaseError(where, f"{path.name} is not a {what} file pyogrio can read ({reason})") from None
    if read is None:  # pyogrio read the first of several with a warning: maybe another of a project's layers
        raise CaseError(
            where,
            f"{path.name} holds {len(layers)} layers ({', '.join(layers)}); pysph2d reads a {what} file of one "
            "layer: write the one you mean to a file of its own (e.g. ogr2ogr OUT.gpkg IN.gpkg LAYER)",
        )
    meta, _, wkb, values = read
    return meta, wkb, values


def read_polygons(path: str | Path, where: str, crs_wkt: str = "") -> list[Feature]:
    """The polygon features of a file, in the CRS crs_wkt (if given and the file has another)."""
    import shapely

    path = Path(path)
    meta, wkb, values = read_vector(path, where, "polygon")
    names = [str(n) for n in meta["fields"]]
    out = []
    from shapely.errors import ShapelyError

    for k, blob in enumerate(wkb):
        try:
            geom = shapely.from_wkb(blob) if blob is not None else None
        except ShapelyError as exc:  # GEOS refusing the geometry (an unclosed ring, ...)
            raise CaseError(where, f"{path.name}: feature {k} is no valid geometry ({exc})") from None
        if geom is None or geom.is_empty:
            raise CaseError(where, f"{path.name}: feature {k} has no geometry")
        if geom.geom_type not in ("Polygon", "MultiPolygon"):
            raise CaseError(where, f"{path.name}: feature {k} is a {geom.geom_type}; release areas must be polygons")
        if not geom.is_valid:
            raise CaseError(where, f"{path.name}: feature {k} is not a valid polygon ({shapely.is_valid_reason(geom)})")
        attrs = {n: (v[k].item() if hasattr(v[k], "item") else v[k]) for n, v in zip(names, values)}
        out.append(Feature(geom, attrs))
    if not out:
        raise CaseError(where, f"{path.name} holds no feature")
    file_crs = meta.get("crs") or ""
    if crs_wkt and file_crs:
        try:
            out = _reprojected(out, file_crs, crs_wkt)
        except ValueError as exc:
            raise CaseError(where, f"{path.name}: {exc}") from None
    return out


def _reprojected(features: list[Feature], src: str, dst: str) -> list[Feature]:
    """The features moved from CRS src into dst (no change when the two are the same CRS)."""
    import shapely
    from rasterio.crs import CRS
    from rasterio.warp import transform_geom

    a, b = CRS.from_user_input(src), CRS.from_user_input(dst)
    if a == b:
        return features
    try:
        return [
            Feature(shapely.geometry.shape(transform_geom(a, b, shapely.geometry.mapping(f.geometry))), f.attributes)
            for f in features
        ]
    # GDAL's errors (rasterio._err.CPLE_*: PROJ refusing the coordinates) have no public base class
    except Exception as exc:  # noqa: BLE001
        raise ValueError(
            f"cannot reproject from {a.to_string() or 'its CRS'} to the DEM's {b.to_string()} "
            f"({' '.join(str(exc).split())[:100]}); a GeoJSON without a crs member is WGS 84 "
            "longitude/latitude (RFC 7946): write the CRS of projected coordinates into it"
        ) from None


def feature_value(feature: Feature, key: str, where: str, name: str) -> float:
    """A feature's numeric attribute (a release's thickness), finite and > 0."""
    if key not in feature.attributes:
        raise CaseError(where, f"{name}: a feature has no attribute {key!r} (it has {', '.join(feature.attributes)})")
    value = feature.attributes[key]
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise CaseError(where, f"{name}: attribute {key!r} must be a number, got {value!r}") from None
    if not (math.isfinite(number) and 0 < number <= 1e4):
        raise CaseError(where, f"{name}: attribute {key!r} must be a thickness in (0, 1e4] m, got {value!r}")
    return number


def inside(geometry: Any, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Which points lie inside (or on the boundary of) the geometry."""
    import shapely

    return np.asarray(shapely.intersects_xy(geometry, x, y), bool)


def write_polygons(path: str | Path, geometries: list[Any], crs_wkt: str, fields: dict[str, list[Any]]) -> Path:
    """Write polygons with their attribute columns (GeoJSON, shapefile or GeoPackage by the suffix)."""
    import pyogrio
    import shapely

    path = Path(path)
    driver = {".geojson": "GeoJSON", ".json": "GeoJSON", ".shp": "ESRI Shapefile", ".gpkg": "GPKG"}[path.suffix]
    wkb = np.array([shapely.to_wkb(g) for g in geometries], dtype=object)
    names = list(fields)
    columns = [np.asarray(fields[n]) for n in names]
    pyogrio.raw.write(path, wkb, columns, names, geometry_type="Unknown", crs=crs_wkt or None, driver=driver)
    return path


def outline_of(mask: np.ndarray, x0: float, y0: float, dx: float, dy: float) -> Any:
    """The outline (a shapely MultiPolygon) of the nodes where mask is true, each node its dx x dy cell."""
    import shapely
    from rasterio.features import shapes
    from rasterio.transform import from_origin

    ny, _ = mask.shape
    transform = from_origin(x0 - 0.5 * dx, y0 + (ny - 0.5) * dy, dx, dy)
    flipped = np.ascontiguousarray(mask[::-1].astype(np.uint8))
    parts = [shapely.geometry.shape(g) for g, v in shapes(flipped, mask=flipped.astype(bool), transform=transform)]
    return shapely.MultiPolygon([p for g in parts for p in (g.geoms if g.geom_type == "MultiPolygon" else [g])])
