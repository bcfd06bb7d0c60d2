"""Exact solutions: known values and limits."""
import numpy as np
import pytest

from verification.analytical import ritter


def test_ritter_known_values():
    h0, g, t = 0.06, 9.81, 0.2
    c0 = np.sqrt(g * h0)
    h, u = ritter(np.array([-1.0, 0.0, 2 * c0 * t + 1e-9, -c0 * t]), t, h0, g)
    assert h[0] == h0 and u[0] == 0.0                       # undisturbed reservoir
    assert h[1] == pytest.approx(4 * h0 / 9) and u[1] == pytest.approx(2 * c0 / 3)   # at the dam
    assert h[2] == 0.0                                       # dry ahead of the front
    assert h[3] == pytest.approx(h0) and u[3] == pytest.approx(0.0, abs=1e-12)   # rarefaction head


def test_ritter_conserves_volume_and_satisfies_mass_balance():
    h0, g, t = 0.06, 9.81, 0.3
    x = np.linspace(-1, 1, 200001)
    h, u = ritter(x, t, h0, g)
    assert np.trapezoid(h, x) == pytest.approx(h0 * 1.0, rel=1e-6)
    dt = 1e-6
    hp, _ = ritter(x, t + dt, h0, g)
    hm, _ = ritter(x, t - dt, h0, g)
    flux = h * u
    resid = (hp - hm) / (2 * dt) + np.gradient(flux, x)
    fan = (x > -0.2) & (x < 0.4)
    assert np.max(np.abs(resid[fan])) < 1e-4
