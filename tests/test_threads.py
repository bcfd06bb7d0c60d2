"""OpenMP: one and two threads give the same step, bit for bit.

Every per-particle sum in the core is taken by one thread in a fixed order (the
loops are split over cells, not over pairs) and the only reductions are min/max,
so the thread count cannot change a result; this checks it on a run where every
term acts (variable smoothing, artificial viscosity, Bingham friction), with and without walls,
and on the measurement sets' flume (open grid, box walls, k = 4.5: the pair sweeps' per-particle runs).
"""

import os

import numpy as np
import pytest

from pysph2d import core, prepare
from pysph2d.case import case_from_dict, load_case
from pysph2d.core import default_threads
from pysph2d.measurements import DEFAULT_CASE
from tests.helpers import incline_layer


def _run(threads: int, walls: bool = False) -> dict[str, np.ndarray]:
    # 1.5 mm spacing: 8978 particles, above the core's serial threshold (omp_min_n = 4096)
    data = incline_layer(
        numerics={"artificial_viscosity_alpha": 0.5, "artificial_viscosity_beta": 0.2, "particle_spacing_m": 0.0015}
    )
    data["release"]["thickness_m"] = 0.02
    if walls:  # a channel periodic in x between two walls: mirror particles in every sum
        for key in ("periodic_y_m", "periodic_y0_m"):
            data["numerics"].pop(key)
        data["walls"] = [
            {"x1_m": 0.0, "y1_m": 0.05, "x2_m": 0.4, "y2_m": 0.05},
            {"x1_m": 0.0, "y1_m": 0.15, "x2_m": 0.4, "y2_m": 0.15},
        ]
    sim = prepare(case_from_dict(data))
    assert sim.n > 4096
    sim.u[:] = np.random.default_rng(5).normal(0.0, 0.05, sim.n)
    sim.threads = threads
    for _ in range(20):
        sim.step(2e-3)
    return {k: getattr(sim, k).copy() for k in ("x", "y", "u", "v", "depth", "radius", "tau_b")}


@pytest.mark.parametrize("walls", [False, True])
def test_two_threads_give_the_serial_result_exactly(walls):
    one, two = _run(1, walls), _run(2, walls)
    assert np.max(np.abs(one["u"])) > 0.05  # moving: every term acts
    for name in one:
        assert np.array_equal(one[name], two[name]), name


def test_two_threads_give_the_serial_result_exactly_on_the_flume():
    def run(threads: int) -> dict[str, np.ndarray]:
        sim = prepare(load_case(DEFAULT_CASE).replace(numerics={"particle_spacing_m": 0.002}))
        assert sim.n > 4096
        sim.threads = threads
        for _ in range(30):
            sim.step(1e-3)
        return {k: getattr(sim, k).copy() for k in ("x", "y", "u", "v", "depth", "radius", "tau_b")}

    one, two = run(1), run(2)
    assert np.max(np.abs(one["u"])) > 0.05
    for name in one:
        assert np.array_equal(one[name], two[name]), name


def test_core_is_built_with_openmp():
    """The build links OpenMP (meson option openmp=auto finds it with gfortran): with no
    OMP_NUM_THREADS set, the core's loops use every core."""
    if os.environ.get("OMP_NUM_THREADS") or (os.cpu_count() or 1) < 2:
        pytest.skip("OMP_NUM_THREADS set or a single core: the default thread count says nothing")
    assert core.openmp_threads() == os.cpu_count()


def test_thread_count_from_environment(monkeypatch):
    monkeypatch.setenv("PYSPH2D_THREADS", "2")
    assert default_threads() == 2
    monkeypatch.setenv("PYSPH2D_THREADS", "")
    assert default_threads() == 0
    monkeypatch.setenv("PYSPH2D_THREADS", "two")
    with pytest.raises(ValueError, match="PYSPH2D_THREADS"):
        default_threads()
