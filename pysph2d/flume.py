"""The Cola et al. flume, its release box and its muds, defined once.

The apparatus (the paper's Testing Program, Fig. 4): a rough 30 deg incline, 1 m along the bed,
then a smooth horizontal plane, 1 m, both 0.5 m wide; the DEM on a 0.01 m grid. The release is the
Plexiglas box: a 7 cm vertical gate, a 14 cm floor on the bed, triangular sides 15 cm apart, filled
to a horizontal free surface (release kind "wedge", built by pysph2d.release): 636.5 cm3.

The muds (sample A) come from the paper's eqs (1)-(3) with an assumed specific gravity (see
pysph2d.materials). The paper gives no yield stress for a test, only the laws: eq. (1)
tau_c = 0.268 exp(17.5 c_v), eq. (3) c_v = 1/(1 + G_s W), W = 0.67 for test A-W=67 %, and it
never states G_s. With G_s = 2.70 the laws give 136.08 Pa (and 0.05149 Pa s, 1605.2 kg/m3);
G_s = 2.65 or 2.75 would give 146.7 or 126.4 Pa.

The TOML files that carry these values (examples/cola_A_W57.toml, cola_A_W67.toml and the
measurement sets' default case pysph2d/data/cola_flume.toml) print them rounded as `shipped_material`
does; tests/test_flume.py checks that every copy equals this module.
"""

from __future__ import annotations

from typing import Any

from .materials import GS_ASSUMED, mud

TERRAIN: dict[str, Any] = {
    "kind": "flume",
    "incline_deg": 30.0,
    "incline_length_m": 1.0,
    "runout_length_m": 1.0,
    "width_m": 0.5,
    "y0_m": -0.25,
    "grid_spacing_m": 0.01,
}
"""The flume's [terrain] table."""

RELEASE: dict[str, Any] = {
    "kind": "wedge",
    "gate_height_m": 0.07,
    "along_bed_length_m": 0.14,
    "box_width_m": 0.15,
    "centre_y_m": 0.0,
    "box_walls": True,
}
"""The release box's [release] table (the box walls stay after the gate is lifted)."""

WATER_CONTENTS = {"A-W57": 0.57, "A-W67": 0.67}
"""The two tests of sample A the paper simulates, by water content W (fraction)."""

SHIPPED_DECIMALS = {"density_kg_m3": 1, "yield_stress_pa": 1, "viscosity_pa_s": 4}
"""How the case files print the material: 0.1 kg/m3, 0.1 Pa, 1e-4 Pa s."""


def material(sample: str = "A-W67", specific_gravity: float = GS_ASSUMED) -> dict[str, Any]:
    """The [material] table of a sample-A mud from eqs (1)-(3), unrounded."""
    m = mud(WATER_CONTENTS[sample], specific_gravity)
    return {
        "rheology": "bingham",
        "density_kg_m3": m.density_kg_m3,
        "yield_stress_pa": m.yield_stress_pa,
        "viscosity_pa_s": m.viscosity_pa_s,
    }


def shipped_material(sample: str = "A-W67") -> dict[str, Any]:
    """`material(sample)` rounded as the case files print it (136.1 Pa, 0.0515 Pa s for A-W67)."""
    exact = material(sample)
    return {
        key: round(value, SHIPPED_DECIMALS[key]) if key in SHIPPED_DECIMALS else value for key, value in exact.items()
    }
