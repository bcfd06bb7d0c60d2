"""The Fortran step and its NumPy twin agree to 1e-10 after 50 steps (with and without walls)."""

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from pysph2d import load_case, prepare, reference
from pysph2d.case import case_from_dict, to_dict
from pysph2d.solver import Simulation
from tests.helpers import incline_layer

ROOT = Path(__file__).resolve().parents[1]


def _twin_pair(data):
    case = case_from_dict(data)
    a, b = prepare(case), prepare(case)
    rng = np.random.default_rng(7)
    # disturb the lattice and the velocities so every term (pressure, AV, curvature) acts
    for sim in (a, b):
        sim.x += rng.uniform(-1e-3, 1e-3, sim.n) if sim is a else 0.0
    b.x[:] = a.x
    rng = np.random.default_rng(8)
    du = rng.normal(0.0, 0.05, a.n)
    a.u[:] = du
    b.u[:] = du
    return a, b


@pytest.mark.parametrize("smoothing,kernel", [("variable", "cubic_spline"), ("fixed", "wendland_c2")])
def test_fortran_and_numpy_agree_after_50_steps(smoothing, kernel):
    data = incline_layer(
        numerics={
            "smoothing": smoothing,
            "kernel": kernel,
            "artificial_viscosity_alpha": 0.5,
            "artificial_viscosity_beta": 0.2,
        }
    )
    data["release"]["thickness_m"] = 0.02  # above h_c: the layer moves and yields
    a, b = _twin_pair(data)
    for _ in range(50):
        a.step(2e-3)
        reference.step(b, 2e-3)
    for name in ("x", "y", "u", "v", "depth", "radius", "tau_b"):
        fa, fb = getattr(a, name), getattr(b, name)
        scale = max(np.max(np.abs(fb)), 1e-30)
        assert np.max(np.abs(fa - fb)) <= 1e-10 * max(scale, 1.0), name
    assert np.max(np.abs(a.u)) > 0.1  # the comparison is not of a state at rest


def open_flume(data: dict) -> dict:
    """The case dict on a small non-periodic flume (incline, slope break, plane) with a box release:
    curved, open terrain for the twin comparisons."""
    data["terrain"] = {
        "kind": "flume",
        "incline_deg": 30.0,
        "incline_length_m": 0.3,
        "runout_length_m": 0.3,
        "width_m": 0.2,
        "y0_m": -0.1,
        "grid_spacing_m": 0.01,
    }
    data["release"] = {
        "kind": "box",
        "x_min_m": 0.2,
        "x_max_m": 0.3,
        "y_min_m": -0.04,
        "y_max_m": 0.04,
        "thickness_m": 0.02,
    }
    data["numerics"] = {"particle_spacing_m": 0.005, "smoothing_ratio": 2.0, "end_time_s": 0.1}
    return data


def test_twin_on_curved_open_terrain():
    """Non-periodic, a DEM with curvature (the flume's slope break), Coulomb and drag terms on."""
    data = open_flume(incline_layer())
    a, b = _twin_pair(data)
    for sim in (a, b):
        sim.rheo["tan_phi"][:] = np.tan(np.radians(5.0))
        sim.rheo["xi_inv"][:] = 1.0 / 500.0
    for _ in range(50):
        a.step(1e-3)
        reference.step(b, 1e-3)
    for name in ("x", "y", "u", "v", "depth"):
        assert np.allclose(getattr(a, name), getattr(b, name), rtol=0, atol=1e-10), name


@pytest.mark.parametrize("open_terrain", [False, True])
@pytest.mark.parametrize("start", [0.5, 0.8, 1.6])
def test_in_step_radius_update_from_inconsistent_radii(open_terrain, start):
    """The step makes a variable R consistent with the current positions before its sweeps, on
    the cells it built for the radii passed in: radii far from consistent (start x R0) make the
    new R outgrow those cells (the grid is sorted again) or change the per-cell reach of an open
    grid; either way one step matches the twin."""
    data = incline_layer(numerics={"artificial_viscosity_alpha": 0.5, "artificial_viscosity_beta": 0.2})
    data["release"]["thickness_m"] = 0.02
    if open_terrain:
        data = open_flume(data)
    a, b = _twin_pair(data)
    rng = np.random.default_rng(9)
    scale = start * rng.uniform(0.9, 1.1, a.n)  # uneven radii: the reach varies from cell to cell
    for sim in (a, b):
        sim.radius[:] = scale * sim.radius0
    expected = reference._consistent_radius(b, 1 if b.case.numerics.kernel == "cubic_spline" else 2)
    assert np.max(np.abs(expected / a.radius - 1.0)) > 0.15  # the update moves R a lot
    a.step(1e-3)
    reference.step(b, 1e-3)
    for name in ("x", "y", "u", "v", "depth", "radius", "tau_b"):
        fa, fb = getattr(a, name), getattr(b, name)
        assert np.max(np.abs(fa - fb)) <= 1e-10 * max(np.max(np.abs(fb)), 1.0), name


def _twin_walls(case_data: dict[str, Any], steps: int, dt: float) -> tuple[Simulation, Simulation]:
    """The Fortran step and its NumPy twin from the same disturbed state, `steps` steps on."""
    a, b = prepare(case_from_dict(case_data)), prepare(case_from_dict(case_data))
    rng = np.random.default_rng(7)
    a.x += rng.uniform(-1e-3, 1e-3, a.n)
    b.x[:] = a.x
    a.u[:] = rng.normal(0.0, 0.05, a.n)
    a.v[:] = rng.normal(0.0, 0.05, a.n)
    b.u[:], b.v[:] = a.u, a.v
    for _ in range(steps):
        a.step(dt)
        reference.step(b, dt)
    return a, b


def _assert_twins(a: Simulation, b: Simulation) -> None:
    for name in ("x", "y", "u", "v", "depth", "radius", "tau_b"):
        fa, fb = getattr(a, name), getattr(b, name)
        assert np.max(np.abs(fa - fb)) <= 1e-10 * max(np.max(np.abs(fb)), 1.0), name


@pytest.mark.parametrize("smoothing,kernel", [("variable", "cubic_spline"), ("fixed", "wendland_c2")])
def test_twin_with_walls_in_a_periodic_channel(smoothing, kernel):
    """Walls along a channel periodic in x (ghosts wrapped into the periodic interval)."""
    data = incline_layer(
        numerics={
            "smoothing": smoothing,
            "kernel": kernel,
            "artificial_viscosity_alpha": 0.5,
            "artificial_viscosity_beta": 0.2,
        }
    )
    data["release"]["thickness_m"] = 0.02
    for key in ("periodic_y_m", "periodic_y0_m"):
        data["numerics"].pop(key)
    data["walls"] = [
        {"x1_m": 0.0, "y1_m": 0.05, "x2_m": 0.4, "y2_m": 0.05},
        {"x1_m": 0.0, "y1_m": 0.15, "x2_m": 0.4, "y2_m": 0.15},
    ]
    a, b = _twin_walls(data, 50, 2e-3)
    _assert_twins(a, b)
    assert np.max(np.abs(a.u)) > 0.1


@pytest.mark.parametrize("k", [2.0, 3.0, 4.5])
def test_twin_in_the_cola_box(k):
    """The release box's back wall, sides (free ends at the gate) and two corners, flow leaving it.
    k = 4.5 (the measurement sets' default case): blocks of 96 slots and more, which both pair sweeps
    read per particle over the runs of their rows within reach (sph2d_neighbours row_window)."""
    data = to_dict(load_case(ROOT / "examples" / "cola_A_W67.toml"))
    data["numerics"].update(
        {
            "particle_spacing_m": 0.01,
            "smoothing_ratio": k,
            "artificial_viscosity_alpha": 0.5,
            "artificial_viscosity_beta": 0.2,
        }
    )
    a, b = _twin_walls(data, 60, 2e-3)
    _assert_twins(a, b)
    assert np.max(np.abs(a.u)) > 0.5


@pytest.mark.parametrize("start", [0.5, 1.6])
def test_twin_when_the_radius_outgrows_the_ghosts(start):
    """Radii far from consistent: the new R exceeds the reach the ghosts were made for (start 0.5:
    they are made again) or falls well below it; one step matches the twin either way."""
    data = to_dict(load_case(ROOT / "examples" / "cola_A_W67.toml"))
    data["numerics"].update({"particle_spacing_m": 0.01})
    a, b = _twin_walls(data, 0, 1e-3)
    for sim in (a, b):
        sim.radius[:] = start * sim.radius0
    a.step(1e-3)
    reference.step(b, 1e-3)
    _assert_twins(a, b)
