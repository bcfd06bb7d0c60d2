"""The Cola et al. flume test in numbers: the paper's data file, the release-box geometry,
readings of the paper's grid and particle counts, the arrest thickness, and the case builder.

Everything the paper states is read from verification/data/cola_paper.toml (quoted there
with its place); everything derived is computed here, so the report, the figures and the
tests share one set of numbers. Materials come from pysph2d.materials (eqs 1-3).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from pysph2d import flume
from pysph2d.case import Case, case_from_dict
from pysph2d.materials import GS_ASSUMED, Mud
from pysph2d.observables import depth_on_grid
from pysph2d.release import lattice

DATA_FILE = Path(__file__).resolve().parent / "data" / "cola_paper.toml"
G_M_S2 = 9.81
PAPER_TIME_STEP_S = 0.006
PAPER_SPACING_M = 0.005  # i, "initial spacing i = 0.005 m"
PAPER_KS = (0.5, 2.0, 10.0)
WATER_CONTENTS = flume.WATER_CONTENTS
GS_RANGE = (2.65, 2.70, 2.75)


@lru_cache(maxsize=1)
def paper() -> dict[str, Any]:
    """The paper's reported values (verification/data/cola_paper.toml)."""
    return tomllib.loads(DATA_FILE.read_text())


@dataclass(frozen=True)
class Wedge:
    """The release box's triangular side: a right triangle whose hypotenuse lies on the bed."""

    gate_height_m: float  # vertical leg (the gate)
    free_surface_m: float  # horizontal leg (the free surface, level with the gate's top)
    along_bed_m: float  # hypotenuse (the box floor on the bed)
    box_width_m: float
    bed_angle_deg: float  # angle of the hypotenuse: the incline the triangle fits

    @property
    def area_m2(self) -> float:
        return 0.5 * self.gate_height_m * self.free_surface_m

    @property
    def volume_m3(self) -> float:
        return self.area_m2 * self.box_width_m

    @property
    def gate_normal_thickness_m(self) -> float:
        """Bed-normal thickness at the gate, gate_height cos(theta)."""
        return self.gate_height_m * math.cos(math.radians(self.bed_angle_deg))


def wedge_from_bed(gate_height_m: float, along_bed_m: float, box_width_m: float) -> Wedge:
    """The wedge from the 7 cm gate and the 14 cm floor on the bed: the horizontal leg and the
    bed angle follow (sqrt(14^2 - 7^2) = 12.12 cm; asin(7/14) = 30 deg, the incline)."""
    horizontal = math.sqrt(along_bed_m**2 - gate_height_m**2)
    return Wedge(
        gate_height_m, horizontal, along_bed_m, box_width_m, math.degrees(math.asin(gate_height_m / along_bed_m))
    )


def wedge_from_legs(gate_height_m: float, free_surface_m: float, box_width_m: float) -> Wedge:
    """The wedge from the 7 cm gate and a 12 cm free surface taken literally (hypotenuse 13.9 cm)."""
    hyp = math.hypot(gate_height_m, free_surface_m)
    return Wedge(
        gate_height_m, free_surface_m, hyp, box_width_m, math.degrees(math.atan2(gate_height_m, free_surface_m))
    )


def grid_nodes(width_m: float, length_m: float, spacing_m: float) -> int:
    """Nodes of a regular grid (nodes on both edges) over a width x length rectangle."""
    return (round(width_m / spacing_m) + 1) * (round(length_m / spacing_m) + 1)


def factor_pairs(n: int) -> list[tuple[int, int]]:
    """All (a, b) with a * b = n and 1 < a <= b: the grid shapes a node count allows."""
    return [(a, n // a) for a in range(2, math.isqrt(n) + 1) if n % a == 0]


def lattice_count(length_m: float, width_m: float, spacing_m: float) -> int:
    """Particles of a cell-centred lattice of a given spacing over a rectangle (counts rounded)."""
    return max(1, round(length_m / spacing_m)) * max(1, round(width_m / spacing_m))


def eq12_time_step_s(space_step_m: float, h_max_m: float) -> float:
    """The paper's eq. (12) bound, dx / sqrt(g h_max)."""
    return space_step_m / math.sqrt(G_M_S2 * h_max_m)


def arrest_thickness_m(material: Mud, incline_deg: float = 30.0) -> float:
    """h_c = tau_c / (rho g sin(theta)): a uniform Bingham layer on the incline thinner than this
    cannot move (theory.md §2.1)."""
    return material.yield_stress_pa / (material.density_kg_m3 * G_M_S2 * math.sin(math.radians(incline_deg)))


def deposit_length_at_arrest_m(volume_m3: float, thickness_m: float, width_m: float) -> float:
    """Length of a deposit of given volume, uniform thickness and width (the mass-balance check)."""
    return volume_m3 / (thickness_m * width_m)


def flume_case(
    sample: str = "A-W67",
    k: float = 2.0,
    smoothing: str = "variable",
    spacing_m: float = PAPER_SPACING_M,
    time_step_s: float = PAPER_TIME_STEP_S,
    specific_gravity: float = GS_ASSUMED,
    allow_unstable: bool = False,
    end_time_s: float = 3.0,
    runout_length_m: float = 1.0,
    interval_s: float = 0.05,
) -> Case:
    """The Cola flume case (pysph2d.flume) for sample A at the water content of `sample`, material
    from eqs 1-3 unrounded.

    time_step_s = 0 means adaptive (courant 0.4 of the code's stability limit).
    """
    return case_from_dict(
        {
            "name": f"cola_{sample.replace('-', '_')}_k{k:g}_{smoothing}",
            "description": f"Cola et al. flume, {sample}, k = {k:g} ({smoothing} smoothing), i = {spacing_m:g} m",
            "terrain": {**flume.TERRAIN, "runout_length_m": runout_length_m},
            "release": dict(flume.RELEASE),
            "material": flume.material(sample, specific_gravity),
            "numerics": {
                "kernel": "cubic_spline",
                "particle_spacing_m": spacing_m,
                "smoothing_ratio": k,
                "smoothing": smoothing,
                "time_step_s": time_step_s,
                "allow_unstable_time_step": allow_unstable,
                "end_time_s": end_time_s,
            },
            "output": {"interval_s": interval_s},
        }
    )


def lone_depth_ratio(k: float, kernel: str = "cubic_spline") -> float:
    """Depth a particle with no neighbour gets, V W(0), over its column's true depth V/i^2, for a
    kernel radius R = k i (the code's own kernel sum): 1.8189/k^2 for the cubic spline."""
    spacing = 1.0
    grid = np.array([0.0, 1.0])
    depth = depth_on_grid(
        np.zeros(1), np.zeros(1), np.ones(1) * spacing**2, np.full(1, k * spacing), kernel, grid, grid
    )
    return float(depth[0, 0])


def square_lattice_volume_m3(wedge: Wedge, spacing_m: float) -> float:
    """Volume a square lattice of spacing i (counts rounded, cells not stretched to the box) holds
    in the wedge: the discretisation the box release used before its cells tiled the box."""
    x, _ = lattice(0.0, wedge.free_surface_m, -0.5 * wedge.box_width_m, 0.5 * wedge.box_width_m, spacing_m)
    depth = wedge.gate_height_m - (wedge.free_surface_m - x) * math.tan(math.radians(wedge.bed_angle_deg))
    return float(np.sum(np.clip(depth, 0.0, None)) * spacing_m**2)
