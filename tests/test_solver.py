"""The depth-integrated update: steep-slope gravity, yield arrest, conservation, failure reports."""

import math

import numpy as np
import pytest

from pysph2d import CaseError, SimulationError, prepare, simulate
from pysph2d.case import case_from_dict
from tests.helpers import incline_layer

G, RHO, THETA = 9.81, 1600.0, math.radians(30.0)


def test_frictionless_layer_accelerates_at_g_sin_theta_along_the_bed():
    r = simulate(case_from_dict(incline_layer(material={"rheology": "frictionless"})))
    t, speed = r.series["time_s"], r.series["max_speed_m_s"]
    assert np.allclose(speed, G * math.sin(THETA) * t, rtol=1e-10, atol=1e-12)


def test_layer_thinner_than_arrest_thickness_stays_exactly_at_rest():
    tau_y = 100.0
    h_c = tau_y / (RHO * G * math.sin(THETA))
    sim = prepare(case_from_dict(incline_layer(release={"thickness_m": 0.95 * h_c})))
    for _ in range(200):
        sim.step(0.005)
    assert np.all(sim.u == 0.0) and np.all(sim.v == 0.0)


def test_layer_slightly_thicker_than_arrest_thickness_moves():
    tau_y = 100.0
    h_c = tau_y / (RHO * G * math.sin(THETA))
    sim = prepare(case_from_dict(incline_layer(release={"thickness_m": 1.05 * h_c})))
    for _ in range(20):
        sim.step(0.005)
    assert np.all(sim.u > 0.0)


def test_uniform_bingham_layer_approaches_the_exact_terminal_speed():
    h, tau_y, mu = 0.03, 100.0, 2.0  # relaxation time ~ rho h^2/(3 mu) = 0.24 s
    r = simulate(
        case_from_dict(
            incline_layer(material={"viscosity_pa_s": mu}, numerics={"end_time_s": 3.0}),
        )
    )
    tau_b = RHO * G * h * math.sin(THETA)
    z = tau_y / tau_b
    exact = h * tau_b * (1 - z) ** 2 * (2 + z) / (6 * mu)
    assert r.series["max_speed_m_s"][-1] == pytest.approx(exact, rel=1e-3)


def test_volume_and_momentum_conserved_on_flat_frictionless_bed():
    data = incline_layer(
        terrain={"incline_deg": 0.0},
        material={"rheology": "frictionless"},
        release={"kind": "disc", "centre_x_m": 0.2, "centre_y_m": 0.1, "radius_m": 0.05, "thickness_m": 0.03},
        numerics={"periodic_x_m": 0.0, "periodic_y_m": 0.0, "end_time_s": 0.05},
    )
    sim = prepare(case_from_dict(data))
    rng = np.random.default_rng(1)
    sim.u[:] = rng.normal(0, 0.1, sim.n)
    sim.v[:] = rng.normal(0, 0.1, sim.n)
    p0 = np.array([np.sum(sim.volume * sim.u), np.sum(sim.volume * sim.v)])
    vol0 = sim.volume.sum()
    for _ in range(50):
        sim.step(1e-3)
    p1 = np.array([np.sum(sim.volume * sim.u), np.sum(sim.volume * sim.v)])
    assert np.max(np.abs(p1 - p0)) < 1e-14 * 50 and sim.volume.sum() == vol0


def test_non_finite_state_stops_with_time_particle_and_quantity(layer_case):
    sim = prepare(layer_case)
    sim.step(1e-3)
    sim.u[17] = np.nan
    with pytest.raises(SimulationError) as err:
        sim.step(1e-3)
    assert err.value.quantity in ("x position", "y position", "x velocity", "y velocity", "depth")
    assert err.value.particle is not None and "non-finite" in str(err.value)
    assert err.value.time_s == pytest.approx(2e-3)


def test_blow_up_above_the_stability_limit_stops_and_says_when_and_where():
    data = incline_layer(
        terrain={"incline_deg": 0.0},
        material={"rheology": "frictionless"},
        numerics={
            "time_step_s": 0.2,
            "allow_unstable_time_step": True,
            "end_time_s": 100.0,
            "artificial_viscosity_alpha": 0.0,
            "smoothing": "fixed",
        },
        output={"interval_s": 1.0},
    )
    data["release"]["thickness_m"] = 0.03
    case = case_from_dict(data)
    sim = prepare(case)
    sim.u[:] = np.random.default_rng(2).normal(0, 1e-3, sim.n)
    with pytest.raises(SimulationError) as err:
        for _ in range(5000):
            sim.step(0.2)
    assert err.value.quantity is not None and err.value.particle is not None
    assert "unstable at t =" in str(err.value) and err.value.time_s > 0
    assert sim.dt_limit_s < 0.2


def test_small_k_runs_with_fixed_smoothing_and_is_refused_with_variable():
    data = incline_layer(numerics={"smoothing_ratio": 0.5, "smoothing": "fixed"})
    sim = prepare(case_from_dict(data))
    # support smaller than the spacing: each particle sees itself only, h = V W(0) = 7.28 h0 (cubic)
    h0 = 0.03 / math.cos(THETA)
    assert np.allclose(sim.depth, h0 * 40 / (7 * math.pi) / 0.25, rtol=1e-12)
    with pytest.raises(CaseError, match="numerics.smoothing_ratio"):
        case_from_dict(incline_layer(numerics={"smoothing_ratio": 0.5}))


def test_release_outside_terrain_is_a_case_error():
    with pytest.raises(CaseError, match="release"):
        prepare(case_from_dict(incline_layer(release={"x_max_m": 0.7})))


def test_last_snapshot_only_keeps_the_series_and_the_final_state():
    # simulate(snapshots="last") (what compare.run_model uses): the same series bit for bit, and the
    # one snapshot is the final one of the full run
    case = case_from_dict(incline_layer(numerics={"end_time_s": 0.3}))
    full, last = simulate(case), simulate(case, snapshots="last")
    assert full.series.keys() == last.series.keys()
    assert all(np.array_equal(full.series[k], last.series[k]) for k in full.series)
    assert full.snapshots.keys() == last.snapshots.keys() and last.snapshots["time_s"].shape == (1,)
    assert all(np.array_equal(full.snapshots[k][-1], last.snapshots[k][0]) for k in full.snapshots)
    with pytest.raises(ValueError, match="snapshots"):
        simulate(case, snapshots="some")


def test_effects_that_are_not_effect_instances_are_refused():
    """A name, a class not instantiated, a table or one Effect outside a list was silently skipped (the
    base model ran) or a KeyError; each is a CaseError now."""
    from pysph2d.effects import REGISTRY, make_effect

    case = case_from_dict(incline_layer())
    for bad in ("coulomb_friction", [REGISTRY["coulomb_friction"]], [{"name": "coulomb_friction", "phi_deg": 5.0}],
                make_effect("coulomb_friction", phi_deg=5.0)):  # fmt: skip
        with pytest.raises(CaseError, match="simulate effects"):
            simulate(case, effects=bad)


def test_simulate_checks_the_size_of_a_case_as_run_does():
    """numerics.memory_limit_mb is honoured by simulate(), and an output grid the core cannot count is a
    CaseError (it was a segmentation fault of the interpreter)."""
    case = case_from_dict(incline_layer(numerics={"memory_limit_mb": 1e-3}))
    with pytest.raises(CaseError, match="numerics.memory_limit_mb"):
        simulate(case)
    import subprocess
    import sys

    code = (
        "from pysph2d import CaseError, simulate\n"
        "from pysph2d.case import case_from_dict\n"
        "from tests.helpers import incline_layer\n"
        "try:\n"
        "    simulate(case_from_dict(incline_layer(output={'grid_spacing_m': 1e-6})))\n"
        "except CaseError as exc:\n"
        "    print(exc.field)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and out.stdout.strip() == "output.grid_spacing_m", out.stderr[-500:]


def test_outputs_after_rest_repeat_the_state_at_rest_without_recomputing_it():
    """At an exact fixed point stop_at_rest stops stepping; every later output is that state again, so it
    is repeated, not recomputed (a run at rest from 0.5 s to 300 s took 1.3 s of sums for 6000 outputs):
    equal to what a fresh record of the final state gives, and no slower with a longer end time."""
    from pysph2d.observables import tip_and_width_of

    case = case_from_dict(incline_layer(release={"thickness_m": 0.01}, numerics={"end_time_s": 2.0}))
    res = simulate(case, snapshots="all")
    assert res.info["at_rest_since_s"] < 0.05
    snap = {k: v[-1] for k, v in res.snapshots.items()}
    sim = prepare(case)
    spacing = case.output.grid_spacing_m or 0.5 * min(case.numerics.particle_spacing_m, float(snap["radius_m"].min()))
    tip, width = tip_and_width_of(
        snap["x_m"], snap["y_m"], snap["volume_m3"], snap["radius_m"], case.numerics.kernel, sim.terrain, spacing,
        sim.release.front_x_m, sim.release.centre_y_m, case.output.thickness_threshold_m,
    )  # fmt: skip
    assert (res.series["tip_m"][-1], res.series["width_m"][-1]) == (tip, width)
    assert res.series["time_s"][-1] == 2.0 and np.all(res.series["max_speed_m_s"][2:] == 0.0)
    np.testing.assert_array_equal(res.snapshots["h_m"][-1], res.snapshots["h_m"][2])


def test_time_steps_takes_the_steps_asked_through_the_run_loop():
    """solver.time_steps (a sweep's cost pilot): the setup, one output and the first steps, timed; the
    steps are simulate's own (a run of the same case takes at least as many)."""
    from pysph2d.solver import time_steps

    case = case_from_dict(incline_layer(numerics={"end_time_s": 0.3}))
    t = time_steps(case, 5)
    assert t.steps == 5 and t.particles == prepare(case).n
    assert t.setup_s > 0 and t.record_s > 0 and t.step_s > 0 and t.dt_limit_initial_s == prepare(case).dt_limit_s
    assert simulate(case).info["steps"] >= 5


def _row_over_the_break(dem_m: float, dt_s: float, bed_curvature: str) -> tuple[float, float]:
    """A frictionless row released 0.19 m along the bed above the flume's 30 deg break, stepped at dt_s
    until it is 5 cm past the break: its mean along-bed speed there and the energy value sqrt(2 g drop)."""
    xb = math.cos(THETA)
    xr = xb - 0.19 * math.cos(THETA)
    data = {
        "name": "row",
        "terrain": {"kind": "flume", "grid_spacing_m": dem_m},
        "release": {"kind": "box", "x_min_m": xr - 0.005, "x_max_m": xr + 0.005, "y_min_m": -0.05, "y_max_m": 0.05,
                    "thickness_m": 0.002},
        "material": {"rheology": "frictionless", "density_kg_m3": RHO},
        "numerics": {"particle_spacing_m": 0.01, "time_step_s": dt_s, "allow_unstable_time_step": True,
                     "bed_curvature": bed_curvature},
    }  # fmt: skip
    sim = prepare(case_from_dict(data))
    z0 = float(np.mean(sim.terrain.sample(sim.x, sim.y)["b"]))
    while np.mean(sim.x) < xb + 0.05:
        sim.step(dt_s)
    z1 = float(np.mean(sim.terrain.sample(sim.x, sim.y)["b"]))
    return float(np.mean(sim.speed_along_bed())), math.sqrt(2.0 * G * (z0 - z1))


@pytest.mark.parametrize("dem_m, dt_s", [(0.001, 0.008), (0.001, 0.003), (0.002, 0.003), (0.01, 0.008)])
def test_a_bend_sharper_than_a_step_keeps_the_along_bed_speed(dem_m: float, dt_s: float) -> None:
    """The bed's normal reaction does no work: past the break the speed is the energy value, also where one
    step jumps the DEM's bend (with the curvature as an explicit force the row arrived 13 % slow on a 1 mm
    DEM at 3 and 8 ms: a step over the bend missed it, an impulsive kink)."""
    speed, energy = _row_over_the_break(dem_m, dt_s, "turn")
    assert abs(speed / energy - 1.0) < 0.01


def test_the_explicit_curvature_force_misses_a_bend_the_step_jumps() -> None:
    """The earlier scheme, kept as numerics.bed_curvature = "force": the case the turn mends."""
    speed, energy = _row_over_the_break(0.001, 0.008, "force")
    assert speed / energy - 1.0 < -0.1
