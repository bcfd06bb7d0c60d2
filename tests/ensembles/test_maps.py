"""pysph2d.ensembles.maps: the per-cell exceedance and quantile reduction of an ensemble's peak maps."""

from __future__ import annotations

import numpy as np

from pysph2d.ensembles.maps import exceedance_maps


def test_exceedance_maps_by_hand():
    peaks = [np.array([[0.0, 0.02], [0.01, np.nan]]), np.array([[0.005, 0.03], [0.0, 0.2]])]
    m = exceedance_maps(peaks, [0.001, 0.025])
    np.testing.assert_array_equal(m["p_exceed_0.001m"], [[0.5, 1.0], [0.5, 1.0]])
    np.testing.assert_array_equal(m["p_exceed_0.025m"], [[0.0, 0.5], [0.0, 1.0]])
    np.testing.assert_allclose(m["mean_m"], [[0.0025, 0.025], [0.005, 0.2]])
    np.testing.assert_allclose(m["p05_m"][0, 1], 0.0205)  # linear between 0.02 and 0.03
    np.testing.assert_allclose(m["p95_m"][0, 1], 0.0295)
    never = exceedance_maps([np.array([np.nan, 1.0])] * 2, [0.5])  # a cell no run reached stays NaN
    assert np.isnan(never["p_exceed_0.5m"][0]) and np.isnan(never["mean_m"][0]) and never["p95_m"][1] == 1.0
