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


def test_peak_maps_combine_each_quantity_under_its_own_names():
    """PeakMaps' per-run stack is (thickness, speed, pressure); each is reduced on its own thresholds and named
    with its unit: counted by hand on two runs of two cells."""
    from pysph2d.ensembles.maps import PeakMaps

    runs = [
        np.array([[[0.2, 0.0]], [[3.0, 0.5]], [[4.0e4, 500.0]]]),
        np.array([[[0.6, 0.1]], [[1.5, 0.0]], [[2.0e3, 0.0]]]),
    ]
    m = PeakMaps((0.5,), (1.0, 2.0), (1.0e3, 3.0e4)).combine(runs)
    np.testing.assert_array_equal(m["p_exceed_0.5m"], [[0.5, 0.0]])
    np.testing.assert_array_equal(m["p_exceed_speed_1m_s"], [[1.0, 0.0]])
    np.testing.assert_array_equal(m["p_exceed_speed_2m_s"], [[0.5, 0.0]])
    np.testing.assert_array_equal(m["p_exceed_pressure_1000pa"], [[1.0, 0.0]])
    np.testing.assert_array_equal(m["p_exceed_pressure_30000pa"], [[0.5, 0.0]])
    np.testing.assert_allclose(m["peak_pressure_mean_pa"], [[2.1e4, 250.0]])
    np.testing.assert_allclose(m["peak_speed_mean_m_s"], [[2.25, 0.25]])
    np.testing.assert_allclose(m["peak_thickness_mean_m"], [[0.4, 0.05]])
    assert set(m) == {
        "p_exceed_0.5m", "p_exceed_speed_1m_s", "p_exceed_speed_2m_s", "p_exceed_pressure_1000pa",
        "p_exceed_pressure_30000pa",
        *(f"peak_{q}_{s}_{u}" for q, u in (("thickness", "m"), ("speed", "m_s"), ("pressure", "pa"))
          for s in ("mean", "p05", "p95")),
    }  # fmt: skip
