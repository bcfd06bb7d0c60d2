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
