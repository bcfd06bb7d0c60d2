"""pysph2d.convergence: Richardson extrapolation checked on data with a known limit and order
(made by a formula, not by the code), and the level bookkeeping of extrapolate()."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pysph2d.compare import ModelRun
from pysph2d.convergence import ORDER_BOUNDS, SAFETY_FACTOR, extrapolate, observed_order, richardson, zone_orders


def levels(limit: np.ndarray, c: float, p: float, spacings: list[float]) -> list[np.ndarray]:
    """f(h) = limit + c h^p, finest first."""
    return [limit + c * h**p for h in sorted(spacings)]


def test_exact_power_law_gives_the_limit_and_the_order():
    lim = np.array([0.8, 0.3, 0.01])
    for p in (0.7, 1.0):
        ex = richardson(levels(lim, 2.0, p, [0.01, 0.005, 0.0025]), 2.0)
        assert ex.observed_order == pytest.approx(p, rel=1e-9)
        np.testing.assert_allclose(ex.limit, lim, rtol=1e-9)
        assert ex.converging


def test_order_above_the_formal_one_is_not_used():
    """Levels converging at 1.6 look better than fronts can be: extrapolated at order 1, GCI from the
    coarser difference scaled to order 1 (which is larger than the finest one)."""
    f = levels(np.array([0.5]), 2.0, 1.6, [0.01, 0.005, 0.0025])
    ex = richardson(f, 2.0)
    assert ex.observed_order == pytest.approx(1.6, rel=1e-9) and ex.order == 1.0
    assert ex.gci[0] == pytest.approx(SAFETY_FACTOR * abs(f[1][0] - f[2][0]) / 2.0, rel=1e-9)


def test_gci_is_roache_factor_times_the_estimated_error():
    f = levels(np.array([1.0]), 1.0, 1.0, [0.04, 0.02, 0.01])
    ex = richardson(f, 2.0)
    # fine - limit = 0.01 exactly; GCI = 1.25 |f1 - f2| / (2^1 - 1) = 1.25 * 0.01
    assert ex.gci[0] == pytest.approx(SAFETY_FACTOR * 0.01, rel=1e-9)


def test_oscillating_levels_use_the_cautious_lower_order():
    f = [np.array([1.00]), np.array([1.02]), np.array([1.01])]  # differences grow under refinement
    ex = richardson(f, 2.0)
    assert ex.observed_order < 0 and not ex.converging
    assert ex.order == ORDER_BOUNDS[0]
    assert ex.gci[0] == pytest.approx(SAFETY_FACTOR * 0.02 / (2**0.5 - 1), rel=1e-9)


def test_two_levels_need_an_order():
    with pytest.raises(ValueError):
        richardson([np.array([1.0]), np.array([1.1])], 2.0)
    ex = richardson([np.array([1.0]), np.array([1.1])], 2.0, order=1.0)
    assert ex.limit[0] == pytest.approx(0.9) and math.isnan(ex.observed_order)


def test_observed_order_of_vanishing_differences_is_nan():
    assert math.isnan(observed_order(np.zeros(3), np.ones(3), 2.0))


def _run(tip: float, width: float, dep: float) -> ModelRun:
    t = np.linspace(0.0, 1.0, 5)
    s = np.round(np.arange(0.0, 0.1, 0.0025), 6)
    return ModelRun(t, tip * t, width + 0 * t, 0 * t, s, dep + 0 * s, 0.86)


def test_extrapolate_sorts_levels_and_needs_a_constant_ratio():
    spacings = [0.005, 0.01, 0.0025]  # any order
    runs = [_run(1 + h, 0.3 + 2 * h, 0.004 + h) for h in spacings]
    lim = extrapolate(runs, spacings)
    assert lim.spacings_m == (0.0025, 0.005, 0.01)
    assert lim.run.width_m[-1] == pytest.approx(0.3, rel=1e-9)
    assert lim.run.tip_m[-1] == pytest.approx(1.0, rel=1e-9)
    assert lim.observed_order["width"] == pytest.approx(1.0, rel=1e-9)
    np.testing.assert_allclose(lim.sigma_on("width", np.array([0.5])), SAFETY_FACTOR * 2 * 0.0025, rtol=1e-9)
    with pytest.raises(ValueError):
        extrapolate(runs[:2] + [_run(1, 0.3, 0.004)], [0.005, 0.01, 0.003])


def test_zone_orders_locate_the_slowly_converging_part_of_the_deposit():
    # deposit error h^1 on the incline (s < break - 5 cm), h^0.5 beyond it, break at 0.86 m: formula levels
    s = np.round(np.arange(0.0, 1.2, 0.0025), 6)
    t = np.linspace(0.0, 1.0, 5)

    def run(h: float) -> ModelRun:
        dep = 0.003 + np.where(s < 0.81, 0.1 * h, 0.01 * np.sqrt(h)) * (1.0 + s)
        return ModelRun(t, t, 0.3 + 0 * t, 0 * t, s, dep, 0.86)

    spacings = [0.0025, 0.005, 0.01]
    orders = zone_orders(extrapolate([run(h) for h in spacings], spacings))
    assert orders["incline"] == pytest.approx(1.0, rel=1e-9)
    assert orders["slope break"] == pytest.approx(0.5, rel=1e-9)  # the break zone starts at 0.81 m
    assert orders["horizontal plane"] == pytest.approx(0.5, rel=1e-9)


def test_zone_orders_need_three_levels():
    lim = extrapolate([_run(1, 0.3, 0.004), _run(1.1, 0.32, 0.005)], [0.005, 0.01], order=1.0)
    assert all(math.isnan(v) for v in zone_orders(lim).values())
