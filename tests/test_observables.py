"""The observation operator: the fused thickness field against its definition, step by step."""
from __future__ import annotations

import numpy as np

from pysph2d.observables import depth_on_grid, thickness_field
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
