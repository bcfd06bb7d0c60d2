"""The Saltelli/Jansen estimator against the Ishigami function's exact indices (an analytical result
from the function's ANOVA decomposition, Ishigami & Homma 1990: a check by another method)."""

from __future__ import annotations

import numpy as np
import pytest

from pysph2d.ensembles.sobol import saltelli_design, sobol_indices

A, B = 7.0, 0.1


def ishigami(x: np.ndarray) -> np.ndarray:
    return np.sin(x[:, 0]) + A * np.sin(x[:, 1]) ** 2 + B * x[:, 2] ** 4 * np.sin(x[:, 0])


def exact() -> tuple[np.ndarray, np.ndarray]:
    """Partial variances of the Ishigami function for x ~ U(-pi, pi)^3, written out term by term."""
    v1 = B * np.pi**4 / 5 + B**2 * np.pi**8 / 50 + 0.5
    v2 = A**2 / 8
    v13 = 8 * B**2 * np.pi**8 / 225
    var = A**2 / 8 + B * np.pi**4 / 5 + B**2 * np.pi**8 / 18 + 0.5  # the total variance, independently
    assert v1 + v2 + v13 == pytest.approx(var)
    return np.array([v1, v2, 0.0]) / var, np.array([v1 + v13, v2, v13]) / var


def test_exact_values_are_the_published_ones():
    first, total = exact()
    np.testing.assert_allclose(first, [0.3139, 0.4424, 0.0], atol=1e-4)
    np.testing.assert_allclose(total, [0.5576, 0.4424, 0.2437], atol=1e-4)


def test_ishigami_indices_within_their_intervals_and_close():
    d, n = 3, 2**13
    u = saltelli_design(d, n, seed=3)
    assert u.shape == (n * (d + 2), d)
    f = ishigami(-np.pi + 2 * np.pi * u)
    idx = sobol_indices(f, d, bootstrap=100, seed=1)
    first, total = exact()
    np.testing.assert_allclose(idx.first, first, atol=0.03)
    np.testing.assert_allclose(idx.total, total, atol=0.03)
    assert idx.used == n
    # the bootstrap intervals are a real statement: they hold the exact values (widened by 0.01 for the
    # intervals' own sampling) and are narrow
    assert np.all(idx.first_ci[:, 0] - 0.01 <= first) and np.all(first <= idx.first_ci[:, 1] + 0.01)
    assert np.all(idx.total_ci[:, 1] - idx.total_ci[:, 0] < 0.1)


def test_failed_runs_drop_their_group_only():
    d, n = 3, 2**10
    u = saltelli_design(d, n, seed=3)
    f = ishigami(-np.pi + 2 * np.pi * u)
    f[[5, n + 7, 2 * n + 9]] = np.nan  # one failure in A, one in B, one in AB_1: three groups lost
    idx = sobol_indices(f, d, bootstrap=10)
    assert idx.used == n - 3
    assert np.all(np.isfinite(idx.first)) and np.all(np.isfinite(idx.total))


def test_design_columns_come_from_a_and_b():
    d, n = 2, 8
    u = saltelli_design(d, n, seed=0)
    a, b = u[:n], u[n : 2 * n]
    np.testing.assert_array_equal(u[2 * n : 3 * n, 0], b[:, 0])
    np.testing.assert_array_equal(u[2 * n : 3 * n, 1], a[:, 1])
    np.testing.assert_array_equal(u[3 * n :, 1], b[:, 1])
    with pytest.raises(ValueError):
        sobol_indices(np.zeros(7), d)
