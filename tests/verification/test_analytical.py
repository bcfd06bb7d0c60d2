"""Exact solutions: known values and limits."""

import numpy as np
import pytest

from pysph2d.verification.analytical import (
    bingham_arrest_thickness,
    bingham_plug_thickness,
    bingham_profile,
    bingham_terminal_velocity,
    coussot_flat,
    coussot_half_length,
    huppert_eta_n,
    huppert_front,
    mangeney,
    ritter,
    stoker,
    stoker_state,
    thacker,
)


def test_ritter_known_values():
    h0, g, t = 0.06, 9.81, 0.2
    c0 = np.sqrt(g * h0)
    h, u = ritter(np.array([-1.0, 0.0, 2 * c0 * t + 1e-9, -c0 * t]), t, h0, g)
    assert h[0] == h0 and u[0] == 0.0  # undisturbed reservoir
    assert h[1] == pytest.approx(4 * h0 / 9) and u[1] == pytest.approx(2 * c0 / 3)  # at the dam
    assert h[2] == 0.0  # dry ahead of the front
    assert h[3] == pytest.approx(h0) and u[3] == pytest.approx(0.0, abs=1e-12)  # rarefaction head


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


def test_stoker_state_known_value_and_rankine_hugoniot():
    g, h0, h1 = 9.81, 0.06, 0.006
    hm, um, s = stoker_state(h0, h1, g)
    assert hm / h0 == pytest.approx(0.3962, abs=5e-5)  # theory.md §3 R3 / SWASHES
    assert um == pytest.approx(2 * (np.sqrt(g * h0) - np.sqrt(g * hm)), rel=1e-12)
    assert s * (hm - h1) == pytest.approx(hm * um, rel=1e-10)  # mass jump
    assert s == pytest.approx(np.sqrt(g * hm * (hm + h1) / (2 * h1)), rel=1e-10)


def test_stoker_tends_to_ritter_as_the_downstream_depth_vanishes():
    g, h0, t = 9.81, 0.06, 0.2
    x = np.linspace(-0.3, 0.1, 101)
    h, u = stoker(x, t, h0, 1e-9, g)
    hr, ur = ritter(x, t, h0, g)
    assert np.max(np.abs(h - hr)) < 1e-3 * h0 and np.max(np.abs(u - ur)) < 1e-2


def test_stoker_profile_conserves_volume():
    g, h0, h1, t = 9.81, 0.06, 0.006, 0.3
    x = np.linspace(-1, 1, 400001)
    h, _ = stoker(x, t, h0, h1, g)
    assert np.trapezoid(h, x) == pytest.approx(h0 * 1.0 + h1 * 1.0, rel=1e-5)


def test_bingham_uniform_known_values_and_limits():
    rho, g, th, tau_y, mu = 1600.0, 9.81, np.radians(30.0), 100.0, 2.0
    hc = bingham_arrest_thickness(tau_y, rho, th, g)
    assert hc == pytest.approx(100.0 / (1600 * 9.81 * 0.5))
    assert bingham_terminal_velocity(0.8 * hc, tau_y, mu, rho, th, g) == 0.0
    assert bingham_terminal_velocity(hc, tau_y, mu, rho, th, g) == 0.0
    h = 3 * hc  # zeta = 1/3: (2/3)^2 (7/3) = 28/27
    tau_b = rho * g * h * 0.5
    assert bingham_terminal_velocity(h, tau_y, mu, rho, th, g) == pytest.approx(h * tau_b * 28 / 27 / (6 * mu))
    newton = rho * g * 0.5 * h**2 / (3 * mu)  # tau_y -> 0: U = rho g sin(theta) h^2 / (3 mu)
    assert bingham_terminal_velocity(h, 1e-9, mu, rho, th, g) == pytest.approx(newton, rel=1e-8)


def test_bingham_profile_averages_to_the_terminal_velocity_and_has_a_plug():
    rho, g, th, tau_y, mu, h = 1600.0, 9.81, np.radians(30.0), 100.0, 2.0, 0.04
    tau_b = rho * g * h * np.sin(th)
    z = np.linspace(0, h, 200001)
    u = bingham_profile(z, h, tau_b, tau_y, mu)
    assert np.trapezoid(u, z) / h == pytest.approx(bingham_terminal_velocity(h, tau_y, mu, rho, th, g), rel=1e-8)
    hp = bingham_plug_thickness(h, tau_b, tau_y)
    assert hp == pytest.approx(bingham_arrest_thickness(tau_y, rho, th, g))
    plug = z >= h - hp
    assert np.ptp(u[plug]) == 0.0 and u[0] == 0.0
    dudz = np.gradient(u, z)  # Bingham law in the sheared layer: tau = tau_y + mu du/dz
    sheared = (z > 0.01 * h) & (z < 0.99 * (h - hp))
    assert np.allclose(tau_y + mu * dudz[sheared], tau_b * (1 - z[sheared] / h), rtol=1e-4)


def test_mangeney_reduces_to_ritter_without_slope_and_front_accelerates():
    g, h0, t = 9.81, 0.05, 0.25
    x = np.linspace(-0.5, 0.5, 1001)
    h, u = mangeney(x, t, h0, 0.0, 0.0, g)
    hr, ur = ritter(x, t, h0, g)
    assert np.allclose(h, hr) and np.allclose(u, ur)
    th, de = np.radians(30.0), np.radians(20.0)
    m = g * (np.sin(th) - np.cos(th) * np.tan(de))
    c0 = np.sqrt(g * h0 * np.cos(th))
    h, u = mangeney(np.array([-1.0, 0.5 * m * t * t, 0.5 * m * t * t + 2 * c0 * t + 1e-9]), t, h0, th, de, g)
    assert h[0] == h0 and u[0] == pytest.approx(m * t)  # the reservoir slides at m t
    assert h[1] == pytest.approx(4 * h0 / 9)  # the moving dam
    assert h[2] == 0.0


def test_coussot_deposit_area_and_yield_balance():
    rho, g, tau_y, area = 1600.0, 9.81, 50.0, 0.005
    L = coussot_half_length(area, tau_y, rho, g)
    x = np.linspace(-L, L, 400001)
    h = coussot_flat(x, L, tau_y, rho, g)
    assert np.trapezoid(h, x) == pytest.approx(area, rel=1e-4)
    inner = (np.abs(x) < 0.9 * L) & (np.abs(x) > 0.01 * L)  # away from the crest kink and the edge
    assert np.allclose(rho * g * h[inner] * np.abs(np.gradient(h, x)[inner]), tau_y, rtol=1e-3)


def test_thacker_volume_is_constant_and_velocity_uniform():
    g, h0, a, eta0 = 9.81, 0.05, 0.5, 0.1
    xs = np.linspace(-0.7, 0.7, 701)
    gx, gy = np.meshgrid(xs, xs)
    dA = (xs[1] - xs[0]) ** 2
    vols = [np.sum(thacker(gx, gy, t, h0, a, eta0, g)[0]) * dA for t in (0.0, 0.3, 0.7)]
    assert np.ptp(vols) < 1e-3 * vols[0]
    assert vols[0] == pytest.approx(np.pi * h0 * a**2 / 2, rel=2e-3)  # paraboloidal lens of radius a
    h, u, v = thacker(gx, gy, 0.0, h0, a, eta0, g)
    assert np.allclose(u[h > 0], 0.0) and np.allclose(v[h > 0], eta0 * np.sqrt(2 * g * h0) / a)


def test_huppert_constant_and_similarity_exponent():
    assert huppert_eta_n() == pytest.approx(1.411, abs=5e-4)
    x1, x2 = huppert_front(np.array([1.0, 32.0]), 0.01, 10.0, 1000.0)
    assert x2 / x1 == pytest.approx(2.0)
