"""The observation operator: the fused thickness field against its definition, step by step."""

from __future__ import annotations

import math

import numpy as np

from pysph2d.observables import (
    depth_on_grid,
    stop_time,
    thickness_field,
    thickness_row,
    tip_and_width,
    tip_and_width_of,
)
from pysph2d.terrain import from_arrays


def test_thickness_field_is_depth_times_bed_cosine():
    # a curved bed (slopes vary in x and y) that the particles partly overhang, so grid points
    # off the DEM (cos taken as 1) and dry points (h = 0) both occur
    xs, ys = np.linspace(0.0, 1.0, 21), np.linspace(0.0, 0.4, 9)
    mx, my = np.meshgrid(xs, ys)
    terrain = from_arrays(xs, ys, 0.6 * (1.0 - mx) ** 2 + 0.2 * my * mx)
    rng = np.random.default_rng(5)
    x, y = rng.uniform(-0.05, 1.05, 300), rng.uniform(0.0, 0.45, 300)
    vol, rad = np.full(300, 1e-5), rng.uniform(0.01, 0.04, 300)
    f = thickness_field(x, y, vol, rad, "wendland_c2", terrain, 0.005)
    big = depth_on_grid(x, y, vol, rad, "wendland_c2", f.x, f.y)
    gx, gy = np.meshgrid(f.x, f.y)
    on = (gx >= terrain.x0) & (gx <= terrain.x1) & (gy >= terrain.y0) & (gy <= terrain.y1)
    cos = np.ones_like(big)
    cos[on] = terrain.cos_theta(gx[on], gy[on])
    assert (~on & (big > 0)).any() and (big == 0).any() and (cos < 0.9).any()
    np.testing.assert_allclose(f.h, big * cos, rtol=1e-14, atol=0.0)


def _curved_case(seed: int, n: int = 300):
    """A curved bed the particles partly overhang, and particles with radii varying 4x."""
    xs, ys = np.linspace(0.0, 1.0, 21), np.linspace(0.0, 0.4, 9)
    mx, my = np.meshgrid(xs, ys)
    terrain = from_arrays(xs, ys, 0.6 * (1.0 - mx) ** 2 + 0.2 * my * mx)
    rng = np.random.default_rng(seed)
    x, y = rng.uniform(-0.05, 1.05, n), rng.uniform(0.0, 0.45, n)
    vol, rad = rng.uniform(2e-6, 2e-5, n), rng.uniform(0.01, 0.04, n)
    return terrain, x, y, vol, rad


def test_wet_extent_equals_scanning_the_whole_field():
    # tip and width from the tiles near the wet region's edges (tip_and_width_of) against the scan of
    # the whole field they replace: equal, not close, at thresholds from "any mass" to "nothing wet"
    for seed in range(6):
        terrain, x, y, vol, rad = _curved_case(seed, 40 + 60 * seed)
        for kernel in ("cubic_spline", "wendland_c2"):
            for spacing in (0.003, 0.005, 0.011):
                f = thickness_field(x, y, vol, rad, kernel, terrain, spacing)
                for thr in (0.0, 1e-4, 1e-3, float(np.quantile(f.h, 0.9)), float(f.h.max()), 1.0):
                    full = tip_and_width(f, terrain, 0.3, 0.2, thr)
                    fast = tip_and_width_of(x, y, vol, rad, kernel, terrain, spacing, 0.3, 0.2, thr)
                    assert fast == full or (np.isnan(full[0]) and np.isnan(fast[0]) and fast[1] == full[1]), (
                        seed,
                        kernel,
                        spacing,
                        thr,
                        full,
                        fast,
                    )


def test_thickness_row_is_the_fields_row_bit_for_bit():
    terrain, x, y, vol, rad = _curved_case(11)
    for y_line in (-0.2, 0.13, 0.2, 0.9):
        f = thickness_field(x, y, vol, rad, "cubic_spline", terrain, 0.0025)
        gx, h = thickness_row(x, y, vol, rad, "cubic_spline", terrain, 0.0025, y_line)
        row = int(np.argmin(np.abs(f.y - y_line)))
        assert np.array_equal(gx, f.x) and np.array_equal(h, f.h[row])


def test_a_tip_still_moving_at_the_end_has_no_stop_time():
    """Only the last output within tolerance of the final tip: it had not settled (README: NaN)."""
    t = np.array([0.0, 1.0, 2.0, 3.0])
    assert math.isnan(stop_time(t, np.array([0.0, 0.1, 0.2, 0.3])))


def test_a_tip_that_settled_stops_at_the_first_settled_output():
    t = np.array([0.0, 1.0, 2.0, 3.0])
    assert stop_time(t, np.array([0.0, 0.1, 0.2, 0.2])) == 2.0
    assert stop_time(t, np.array([0.2, 0.2, 0.2, 0.2])) == 0.0


def test_stop_time_is_nan_when_the_final_tip_is_nan():
    """No cell thicker than the threshold at the end (a flow thinned out, still moving): the tip was never
    seen to stop, so the stop time is NaN, not the first output time."""
    times = np.array([0.0, 0.05, 0.1, 0.15, 0.2])
    assert math.isnan(stop_time(times, np.array([0.0, 0.02, 0.05, math.nan, math.nan])))
    assert math.isnan(stop_time(times, np.array([0.0, math.nan, 0.05, 0.05, 0.05]) * 0 + math.nan))
    # a NaN before the end counts as moving: settled only from the first finite run of outputs on
    assert stop_time(times, np.array([0.0, math.nan, 0.05, 0.05, 0.05])) == 0.1
