"""Basal stress laws: the exact Bingham cubic, its limits, and the implicit friction update."""

import numpy as np
import pytest

from pysph2d import core
from pysph2d.reference import friction


def bingham(s, h, tau_y, mu):
    one = np.ones_like(s)
    return core.basal_stress(speed=s, h=h * one, tau_y=tau_y * one, consistency=mu * one, hb_n=one)


def test_stress_is_the_root_of_the_uniform_flow_cubic():
    s = np.logspace(-6, 1, 200)
    h, tau_y, mu = 0.01, 136.0, 0.05
    tau = bingham(s, h, tau_y, mu)
    residual = 2 * tau**3 - 3 * (tau_y + 2 * mu * s / h) * tau**2 + tau_y**3
    assert np.max(np.abs(residual) / tau**3) < 1e-11
    # the physical root lies in the bracket tau_y + 2 mu s/h <= tau <= 3/2 tau_y + 3 mu s/h
    assert np.all(tau >= tau_y + 2 * mu * s / h - 1e-9) and np.all(tau <= 1.5 * tau_y + 3 * mu * s / h + 1e-9)


def test_limits_newtonian_and_plug():
    s = np.array([1e-9, 1e4])
    tau = bingham(s, 0.01, 136.0, 0.05)
    assert tau[0] == pytest.approx(136.0 + np.sqrt(2 * 0.05 * 1e-9 * 136.0 / 0.01), rel=1e-6)  # small-a asymptote
    # large a: tau -> 3/2 tau_y + 3 mu s/h (theory.md §2.4), approached from below
    assert tau[1] == pytest.approx(1.5 * 136.0 + 3 * 0.05 * 1e4 / 0.01, rel=1e-4)
    assert tau[1] < 1.5 * 136.0 + 3 * 0.05 * 1e4 / 0.01
    newt = bingham(np.array([0.3]), 0.02, 0.0, 0.1)
    assert newt[0] == pytest.approx(3 * 0.1 * 0.3 / 0.02, rel=1e-12)


def test_speed_from_stress_matches_the_depth_averaged_profile():
    # U = h tau_b (1 - z)^2 (2 + z) / (6 mu), z = tau_y / tau_b  (theory.md §2.1)
    h, tau_y, mu = 0.03, 100.0, 0.5
    for tau_b in (120.0, 200.0, 800.0):
        z = tau_y / tau_b
        u = h * tau_b * (1 - z) ** 2 * (2 + z) / (6 * mu)
        assert bingham(np.array([u]), h, tau_y, mu)[0] == pytest.approx(tau_b, rel=1e-12)


def test_herschel_bulkley_index_one_is_bingham():
    s = np.array([0.2, 1.0])
    one = np.ones(2)
    hb = core.basal_stress(speed=s, h=0.01 * one, tau_y=50 * one, consistency=0.05 * one, hb_n=1.0 * one)
    assert np.allclose(hb, bingham(s, 0.01, 50.0, 0.05), rtol=1e-12)


def test_shear_thinning_gives_lower_stress_than_newtonian_at_same_consistency():
    s = np.array([1.0])
    one = np.ones(1)
    t05 = core.basal_stress(speed=s, h=0.01 * one, tau_y=0 * one, consistency=0.05 * one, hb_n=0.5 * one)
    t10 = core.basal_stress(speed=s, h=0.01 * one, tau_y=0 * one, consistency=0.05 * one, hb_n=1.0 * one)
    # HB with tau_y = 0: U = n/(n+1)(tau/K)^(1/n) h [1 - n/(2n+1)] -> tau = K (U (2n+1)/(n h))^n
    assert t05[0] == pytest.approx(0.05 * (1.0 * 2 / (0.5 * 0.01)) ** 0.5, rel=1e-10)
    assert t10[0] == pytest.approx(3 * 0.05 * 1.0 / 0.01, rel=1e-12)


def _update(s_star, h, gain, tau_y=136.0, mu=0.05, n=1.0, tau_c=0.0, c_t=0.0):
    m = len(s_star)
    one = np.ones(m)
    return core.friction_step(
        speed_star=np.asarray(s_star, float),
        h=h * one,
        gain=gain * one,
        tau_y=tau_y * one,
        consistency=mu * one,
        hb_n=n * one,
        tau_c=tau_c * one,
        c_t=c_t * one,
    )


def test_friction_stops_but_never_reverses():
    s_star = np.linspace(0, 2, 101)
    s_new, tau_b = _update(s_star, 0.01, 0.006 / (1600 * 0.01))
    assert np.all(s_new >= 0) and np.all(s_new <= s_star)
    gain = 0.006 / (1600 * 0.01)
    stopped = s_star <= gain * 136.0
    assert np.all(s_new[stopped] == 0.0) and np.all(s_new[~stopped] > 0.0)


def test_friction_update_solves_backward_euler():
    s_star = np.array([0.5, 1.5, 3.0])
    h, gain = 0.01, 0.006 / (1600 * 0.01)
    s_new, tau_b = _update(s_star, h, gain, tau_c=10.0, c_t=1600 * 9.81 / 500)
    visc = bingham(s_new, h, 136.0, 0.05)
    assert np.allclose(s_new + gain * (visc + 10.0 + 1600 * 9.81 / 500 * s_new**2), s_star, rtol=1e-12)
    assert np.allclose(tau_b, visc + 10.0 + 1600 * 9.81 / 500 * s_new**2, rtol=1e-12)


def test_numpy_twin_friction_agrees():
    s_star = np.linspace(0.01, 3, 40)
    one = np.ones_like(s_star)
    args = (0.01 * one, 0.001 * one, 136.0 * one, 0.05 * one, one, 5.0 * one, 20.0 * one)
    s1, t1 = core.friction_step(
        speed_star=s_star,
        h=args[0],
        gain=args[1],
        tau_y=args[2],
        consistency=args[3],
        hb_n=args[4],
        tau_c=args[5],
        c_t=args[6],
    )
    s2, t2 = friction(s_star, *args)
    assert np.allclose(s1, s2, rtol=1e-12, atol=1e-14) and np.allclose(t1, t2, rtol=1e-12)


def test_friction_near_yield_agrees_with_the_twin():
    """Columns barely above yield (s_star = gain (tau_y + tau_c) (1 + eps)), where the moving
    Bingham columns' vectorised Newton starts far from a root close to tau_y: the core's update
    against the twin's independent bisection. The stress agrees to round-off everywhere; the speed
    s ~ (tau - tau_y)^2 is ill-conditioned there (any tau carries an error of ~1e-16 tau), so it is
    compared relative to s_star."""
    eps = np.logspace(-12, 1, 27)
    h, gain, tau_y, tau_c = 0.02, 1e-4 / (1600 * 0.02), 10.0, 2.0
    s_star = gain * (tau_y + tau_c) * (1 + eps)
    one = np.ones_like(s_star)
    args = (h * one, gain * one, tau_y * one, 0.5 * one, one, tau_c * one, 0.0 * one)
    s1, t1 = _update(s_star, h, gain, tau_y=tau_y, mu=0.5, tau_c=tau_c)
    s2, t2 = friction(s_star, *args)
    assert np.all(s1 > 0) and np.all(s1 <= s_star)
    assert np.allclose(t1, t2, rtol=1e-14, atol=0)
    assert np.allclose(s1, s2, rtol=1e-8, atol=1e-12 * s_star.min())


def test_friction_columns_do_not_depend_on_their_neighbours():
    """The core solves columns in chunks side by side: a mixed chunk (Bingham moving and at rest,
    Herschel-Bulkley, Coulomb and Voellmy alone, no yield stress) gives each column, bit for bit,
    what the column alone gives."""
    rng = np.random.default_rng(5)
    m = 37
    s_star = rng.uniform(0.0, 2.0, m)
    h = rng.uniform(0.005, 0.05, m)
    gain = 1e-3 / (1600 * h)
    tau_y = rng.choice([0.0, 10.0, 136.0], m)
    kc = rng.choice([0.0, 0.05, 0.5], m)
    n = rng.choice([1.0, 1.0, 0.6], m)
    tau_c = rng.choice([0.0, 5.0], m)
    c_t = rng.choice([0.0, 30.0], m)
    cols = (s_star, h, gain, tau_y, kc, n, tau_c, c_t)
    names = ("speed_star", "h", "gain", "tau_y", "consistency", "hb_n", "tau_c", "c_t")
    s_all, t_all = core.friction_step(**dict(zip(names, cols)))
    for p in range(m):
        s1, t1 = core.friction_step(**{k: c[p : p + 1] for k, c in zip(names, cols)})
        assert s1[0] == s_all[p] and t1[0] == t_all[p], p


def _friction_core(sstar, h, gain, tau_y, kc, n, tau_c=0.0, c_t=0.0):
    one = np.ones_like(sstar)
    return core.friction_step(
        speed_star=sstar, h=h * one, gain=gain * one, tau_y=tau_y * one, consistency=kc * one, hb_n=n * one,
        tau_c=tau_c * one, c_t=c_t * one,
    )  # fmt: skip


@pytest.mark.parametrize("n", [1.0, 0.5])
def test_a_layer_without_viscosity_moves_on_its_yield_stress(n):
    """Zero consistency (an effect may scale it to 0): the moving layer is a plug whose basal stress is its
    yield stress plus Coulomb and drag, the limit of the law as the consistency goes to zero. It was 0
    (the yield stress dropped as soon as the layer moved) and the basal stress law returned 2e61."""
    sstar = np.array([0.5, 0.2, 0.01])
    h, gain, tau_y, tau_c, c_t = 0.01, 0.002 / (1600 * 0.01), 10.0, 2.0, 3.0
    got = _friction_core(sstar, h, gain, tau_y, 0.0, n, tau_c, c_t)
    # backward Euler: s + gain (tau_y + tau_c + c_t s^2) = s_star, with 0 < s < s_star
    s = got.speed
    assert np.all((s > 0) & (s < sstar))
    assert np.allclose(s + gain * (tau_y + tau_c + c_t * s**2), sstar, rtol=1e-14, atol=0)
    assert np.allclose(got.tau_b, tau_y + tau_c + c_t * s**2, rtol=1e-14)
    # continuous in the consistency K: a tiny one adds about the plug's small-K term, at most
    # sqrt(2 K s tau_y / h) for Bingham (test_limits_newtonian_and_plug's asymptote), less for n < 1
    k_tiny = 1e-12
    tiny = _friction_core(sstar, h, gain, tau_y, k_tiny, n, tau_c, c_t)
    assert np.all(np.abs(tiny.tau_b - got.tau_b) <= np.sqrt(2 * k_tiny * sstar * tau_y / h))
    # (the speed to 1e-7 only: at so small a K, s(tau) is so steep that the stress's last digit moves it)
    assert np.allclose(tiny.speed, got.speed, rtol=1e-7, atol=0)
    # the twin agrees
    one = np.ones_like(sstar)
    s_tw, tau_tw = friction(sstar, h * one, gain * one, tau_y * one, 0.0 * one, n * one, tau_c * one, c_t * one)
    assert np.allclose(s_tw, got.speed, rtol=1e-12) and np.allclose(tau_tw, got.tau_b, rtol=1e-12)
    one = np.ones(2)
    law = core.basal_stress(speed=np.array([0.0, 0.3]), h=h * one, tau_y=tau_y * one, consistency=0 * one, hb_n=n * one)
    assert np.array_equal(law, [tau_y, tau_y])
