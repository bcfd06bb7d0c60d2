"""Fixed benchmark problems: a periodic Bingham layer on a square lattice.

N particles (a side of round(sqrt(N)) lattice points, spacing d) on a 30 deg
plane, periodic in x and y so every particle has a full neighbourhood; the
kernel radius is k d (k = 2: 12 lattice neighbours within r <= R, k = 3: 28; those
exactly on the rim r = R have W = 0). The layer yields and
slides, so every term of the step (pressure, artificial viscosity, Bingham
friction) does real work.
"""

from __future__ import annotations

import math

import numpy as np

from pysph2d import prepare
from pysph2d.case import Case, case_from_dict
from pysph2d.solver import Simulation

SPACING_M = 0.01
DT_S = 1.0e-4


def lattice_case(n: int, k: float = 2.0, d: float = SPACING_M) -> Case:
    """The periodic layer with about n particles (exactly round(sqrt(n))^2)."""
    side = max(4, int(round(math.sqrt(n))))
    length = side * d
    data = {
        "name": f"lattice_{side * side}_k{k:g}",
        "terrain": {
            "kind": "plane",
            "incline_deg": 30.0,
            "length_m": length + 4 * d,
            "width_m": length + 4 * d,
            "x0_m": -2 * d,
            "y0_m": -2 * d,
            "grid_spacing_m": max(d, length / 200),
        },
        "release": {
            "kind": "box",
            "x_min_m": 0.0,
            "x_max_m": length,
            "y_min_m": 0.0,
            "y_max_m": length,
            "thickness_m": 0.02,
        },
        "material": {"rheology": "bingham", "density_kg_m3": 1600.0, "yield_stress_pa": 10.0, "viscosity_pa_s": 0.5},
        "numerics": {
            "particle_spacing_m": d,
            "smoothing_ratio": k,
            "end_time_s": 1.0,
            "time_step_s": DT_S,
            "periodic_x_m": length,
            "periodic_x0_m": 0.0,
            "periodic_y_m": length,
            "periodic_y0_m": 0.0,
        },
    }
    return case_from_dict(data)


def lattice_sim(n: int, k: float = 2.0, threads: int = 1, seed: int = 3) -> Simulation:
    """A prepared simulation of lattice_case(n, k), jiggled slightly so that no pair sits exactly
    at a kernel radius, with small random velocities so the artificial viscosity acts."""
    sim = prepare(lattice_case(n, k))
    rng = np.random.default_rng(seed)
    sim.x[:] = np.mod(sim.x + rng.uniform(-0.05, 0.05, sim.n) * SPACING_M, sim.case.numerics.periodic_x_m)
    sim.u[:] = rng.normal(0.0, 0.01, sim.n)
    sim.threads = threads
    return sim
