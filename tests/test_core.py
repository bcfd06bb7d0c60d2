"""pysph2d.core: the core's error flag is not dropped, its constants come from the Fortran, and
the thread count a block sets is given back."""

import os

import numpy as np
import pytest

from pysph2d import core, reference
from pysph2d.core import Periodic


def test_depth_sum_refuses_a_periodic_box_shorter_than_two_radii():
    x = np.array([0.0, 0.05, 0.1])
    args = {"x": x, "y": np.zeros(3), "volume": np.ones(3), "radius": np.full(3, 0.1), "kernel": "cubic_spline"}
    assert np.all(core.depth_sum(**args, periodic=Periodic()) > 0)
    with pytest.raises(ValueError, match="periodic length"):
        core.depth_sum(**args, periodic=Periodic(lx=0.15))


def test_constants_are_the_fortran_ones_and_the_twin_uses_them():
    assert core.OMEGA_MIN == 0.1 and reference.OMEGA_MIN is core.OMEGA_MIN
    assert core.KERNEL_IDS == {"cubic_spline": 1, "wendland_c2": 2}
    assert core.OMP_MIN_N == 4096


def test_threads_limited_gives_the_count_back(monkeypatch):
    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    before = core.openmp_threads()
    with core.threads_limited(1):
        assert core.openmp_threads() == 1
    assert core.openmp_threads() == before
    assert "OMP_NUM_THREADS" not in os.environ
