"""Small cases shared by the tests (plain data, to modify)."""

from __future__ import annotations

import copy
from typing import Any


def incline_layer(**overrides: Any) -> dict[str, Any]:
    """A small periodic uniform Bingham layer on a 30 deg plane (plain data, to modify)."""
    data = {
        "name": "layer",
        "terrain": {
            "kind": "plane",
            "incline_deg": 30.0,
            "length_m": 0.4,
            "width_m": 0.2,
            "x0_m": 0.0,
            "y0_m": 0.0,
            "grid_spacing_m": 0.01,
        },
        "release": {
            "kind": "box",
            "x_min_m": 0.1,
            "x_max_m": 0.3,
            "y_min_m": 0.05,
            "y_max_m": 0.15,
            "thickness_m": 0.03,
        },
        "material": {"rheology": "bingham", "density_kg_m3": 1600.0, "yield_stress_pa": 100.0, "viscosity_pa_s": 0.5},
        "numerics": {
            "particle_spacing_m": 0.01,
            "smoothing_ratio": 2.4,
            "end_time_s": 0.2,
            "periodic_x_m": 0.2,
            "periodic_x0_m": 0.1,
            "periodic_y_m": 0.1,
            "periodic_y0_m": 0.05,
        },
        "output": {"interval_s": 0.05},
    }
    for section, values in overrides.items():
        if isinstance(values, dict):
            data[section] = {**data.get(section, {}), **values}
        else:
            data[section] = values
    return copy.deepcopy(data)


SITE_X0_M, SITE_Y0_M = 400000.0, 5000000.0  # a UTM 32N origin: real-world coordinates, not 0
SITE_CRS = "EPSG:32632"


def write_plane_tif(path: Any, slope_deg: float = 0.0, nx: int = 101, ny: int = 51, spacing_m: float = 0.02) -> Any:
    """A north-up GeoTIFF DEM in UTM 32N: a plane descending in +x at slope_deg, nodes at
    SITE_X0_M + i spacing, SITE_Y0_M + j spacing (pixel centres)."""
    import math

    import numpy as np
    import rasterio
    from rasterio.transform import from_origin

    x = spacing_m * np.arange(nx)
    z = 10.0 - x * math.tan(math.radians(slope_deg))
    data = np.tile(z, (ny, 1))
    transform = from_origin(SITE_X0_M - 0.5 * spacing_m, SITE_Y0_M + (ny - 0.5) * spacing_m, spacing_m, spacing_m)
    with rasterio.open(
        path, "w", driver="GTiff", width=nx, height=ny, count=1, dtype="float64", transform=transform, crs=SITE_CRS
    ) as dst:
        dst.write(data, 1)
    return path


def plane_site_case(dem: str, **overrides: Any) -> dict[str, Any]:
    """A small Bingham disc on the GeoTIFF plane of write_plane_tif (plain data, to modify)."""
    data = {
        "name": "site",
        "terrain": {"kind": "dem_file", "file": dem},
        "release": {
            "kind": "disc",
            "centre_x_m": SITE_X0_M + 0.5,
            "centre_y_m": SITE_Y0_M + 0.5,
            "radius_m": 0.2,
            "thickness_m": 0.05,
        },
        "material": {"rheology": "bingham", "density_kg_m3": 1600.0, "yield_stress_pa": 20.0, "viscosity_pa_s": 0.5},
        "numerics": {"particle_spacing_m": 0.04, "smoothing_ratio": 2.4, "end_time_s": 0.3},
        "output": {"interval_s": 0.1},
    }
    for section, values in overrides.items():
        data[section] = {**data.get(section, {}), **values} if isinstance(values, dict) else values
    return copy.deepcopy(data)


def write_geojson(
    path: Any,
    rings: list[list[tuple[float, float]]],
    props: list[dict] | None = None,
    crs: str = "urn:ogc:def:crs:EPSG::32632",
) -> Any:
    """A GeoJSON of polygons (one outer ring each), written with json (not with the code under test)."""
    import json

    feats = [
        {
            "type": "Feature",
            "properties": (props or [{}] * len(rings))[k],
            "geometry": {"type": "Polygon", "coordinates": [[list(p) for p in ring] + [list(ring[0])]]},
        }
        for k, ring in enumerate(rings)
    ]
    doc = {"type": "FeatureCollection", "features": feats}
    if crs:
        doc["crs"] = {"type": "name", "properties": {"name": crs}}
    path.write_text(json.dumps(doc))
    return path


class _Parsed(Exception):
    """Raised in place of parse_args, carrying the parser a command line built."""

    def __init__(self, parser: Any) -> None:
        self.parser = parser


def parser_of(main: Any, monkeypatch: Any) -> Any:
    """The argparse parser a module's main() builds (main stops at parse_args, nothing runs)."""
    import argparse

    def stop(self: argparse.ArgumentParser, *args: Any, **kwargs: Any) -> None:
        raise _Parsed(self)

    monkeypatch.setattr(argparse.ArgumentParser, "parse_args", stop)
    try:
        main([])
    except _Parsed as parsed:
        return parsed.parser
    raise AssertionError(f"{main} did not parse its command line")


def undocumented_options(parser: Any) -> list[str]:
    """The options and positionals of a parser shown in --help without a help text."""
    return [a.option_strings[0] if a.option_strings else a.dest for a in parser._actions if not a.help]
