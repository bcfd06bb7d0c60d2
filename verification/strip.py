"""The periodic strip shared by the 1D rungs (ritter, stoker, mangeney_slope, coussot_deposit,
huppert): a plane, a box release spanning the strip, periodic across (y), so the flow is 1D."""

from __future__ import annotations

from typing import Any

import numpy as np

from pysph2d.case import Case, case_from_dict
from pysph2d.observables import depth_on_grid


def strip_particles(k: float) -> int:
    """Particles across the periodic strip: 2 R_max (R may grow 4-fold) must fit in the width."""
    return int(np.ceil(8 * k)) + 2


def strip_width_m(spacing_m: float, k: float) -> float:
    """Width of the periodic strip, m."""
    return strip_particles(k) * spacing_m


def strip_case(
    name: str,
    spacing_m: float,
    k: float,
    terrain_x_m: tuple[float, float],
    release_x_m: tuple[float, float],
    fill: dict[str, float],
    material: dict[str, Any],
    numerics: dict[str, Any],
    output: dict[str, Any],
    incline_deg: float = 0.0,
) -> Case:
    """A box release over [release_x_m] spanning the strip, on a plane over terrain_x_m = (x0, length)
    one spacing wider than the strip on each side; `fill` is free_surface_m or thickness_m (and front_x_m)."""
    width = strip_width_m(spacing_m, k)
    return case_from_dict(
        {
            "name": name,
            "terrain": {
                "kind": "plane",
                "incline_deg": incline_deg,
                "x0_m": terrain_x_m[0],
                "length_m": terrain_x_m[1],
                "y0_m": -spacing_m,
                "width_m": width + 2 * spacing_m,
                "grid_spacing_m": 0.01,
            },
            "release": {
                "kind": "box",
                "x_min_m": release_x_m[0],
                "x_max_m": release_x_m[1],
                "y_min_m": 0.0,
                "y_max_m": width,
                **fill,
            },
            "material": material,
            "numerics": {
                "particle_spacing_m": spacing_m,
                "smoothing_ratio": k,
                "periodic_y_m": width,
                "periodic_y0_m": 0.0,
                **numerics,
            },
            "output": output,
        }
    )


def centreline_depth(snaps: dict[str, np.ndarray], s: int, gx: np.ndarray, width_m: float) -> np.ndarray:
    """SPH vertical depth along the centre line of the strip at snapshot s (periodic images included)."""
    x, y, vol, rad = snaps["x_m"][s], snaps["y_m"][s], snaps["volume_m3"][s], snaps["radius_m"][s]
    return depth_on_grid(
        np.tile(x, 3),
        np.concatenate([y - width_m, y, y + width_m]),
        np.tile(vol, 3),
        np.tile(rad, 3),
        "cubic_spline",
        gx,
        np.array([0.5 * width_m]),
    )[0]
