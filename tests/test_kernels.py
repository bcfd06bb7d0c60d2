"""Kernels: normalisation, compact support, derivative against finite differences."""

import numpy as np
import pytest
from scipy.integrate import quad

from pysph2d import core
from pysph2d.reference import kernel


@pytest.mark.parametrize("kid", sorted(core.KERNEL_IDS.values()))
def test_kernel_integrates_to_one_over_its_support(kid):
    radius = 0.013
    total, _ = quad(
        lambda r: 2 * np.pi * r * core.kernel_values(kernel_id=kid, r=np.array([r]), radius=radius).w[0], 0, radius
    )
    assert abs(total - 1.0) < 1e-10


@pytest.mark.parametrize("kid", sorted(core.KERNEL_IDS.values()))
def test_kernel_vanishes_at_and_beyond_support(kid):
    w, dw = core.kernel_values(kernel_id=kid, r=np.array([1.0, 1.5, 7.0]), radius=1.0)
    assert np.all(w == 0.0) and np.all(dw == 0.0)


@pytest.mark.parametrize("kid", sorted(core.KERNEL_IDS.values()))
def test_derivative_matches_finite_difference(kid):
    r = np.linspace(0.01, 0.99, 97)
    _, dw = core.kernel_values(kernel_id=kid, r=r, radius=1.0)
    eps = 1e-6
    wp, _ = core.kernel_values(kernel_id=kid, r=r + eps, radius=1.0)
    wm, _ = core.kernel_values(kernel_id=kid, r=r - eps, radius=1.0)
    assert np.max(np.abs(dw - (wp - wm) / (2 * eps))) < 1e-6


def test_central_values_are_the_textbook_ones():
    w, _ = core.kernel_values(kernel_id=core.KERNEL_IDS["cubic_spline"], r=np.array([0.0]), radius=1.0)
    assert w[0] == pytest.approx(40 / (7 * np.pi))  # cubic: W(0) = 1.8189 / R^2
    w, _ = core.kernel_values(kernel_id=core.KERNEL_IDS["wendland_c2"], r=np.array([0.0]), radius=1.0)
    assert w[0] == pytest.approx(7 / np.pi)  # Wendland C2: 2.2282 / R^2


@pytest.mark.parametrize("kid", sorted(core.KERNEL_IDS.values()))
def test_numpy_twin_kernel_is_the_same(kid):
    r = np.linspace(0, 1.2, 50)
    w, dw = core.kernel_values(kernel_id=kid, r=r, radius=1.0)
    w2, dw2 = kernel(kid, r, np.ones_like(r))
    assert np.allclose(w, w2, rtol=1e-14, atol=1e-14) and np.allclose(dw, dw2, rtol=1e-14, atol=1e-14)
