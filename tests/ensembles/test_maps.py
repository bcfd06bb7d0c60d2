"""pysph2d.ensembles.maps: the per-cell exceedance and quantile reduction of an ensemble's peak maps."""

from __future__ import annotations

import numpy as np
import pytest

from pysph2d.ensembles.maps import PeakMaps, RunMap, exceedance_maps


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
    runs = [
        np.array([[[0.2, 0.0]], [[3.0, 0.5]], [[4.0e4, 500.0]]]),
        np.array([[[0.6, 0.1]], [[1.5, 0.0]], [[2.0e3, 0.0]]]),
    ]
    m = PeakMaps((0.5,), (1.0, 2.0), (1.0e3, 3.0e4)).combine([RunMap.of(r) for r in runs])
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


def test_a_run_map_keeps_the_box_it_reached_and_gives_the_whole_stack_back():
    layers = np.zeros((3, 6, 8), np.float32)
    layers[0, 2, 3], layers[2, 4, 5] = 0.5, 7.0  # two nodes reached, in different layers
    layers[:, 0, 0] = np.nan  # a no-data node outside the box: 0 in the box's stack, the DEM's mask marks it
    m = RunMap.of(layers)
    assert (m.row0, m.col0, m.values.shape) == (2, 3, (3, 3, 3)) and m.values.dtype == np.float32
    whole = layers.copy()
    whole[:, 0, 0] = 0.0
    np.testing.assert_array_equal(m.full(), whole)
    np.testing.assert_array_equal(m.rows(3, 6), whole[:, 3:6])  # rows that cut through the box
    np.testing.assert_array_equal(m.rows(0, 2), np.zeros((3, 2, 8)))  # rows above it
    again = RunMap.from_arrays(m.to_arrays("7"), "7")
    assert (again.shape, again.row0, again.col0) == (m.shape, 2, 3) and np.array_equal(again.values, m.values)
    empty = RunMap.of(np.zeros((3, 6, 8)))
    assert empty.values.size == 0 and not empty.full().any()


@pytest.mark.parametrize("block_bytes", [1, 10_000, 1 << 30])
def test_peak_maps_reduced_in_blocks_of_rows_equal_the_whole_grid_at_once(block_bytes):
    """combine stacks the runs' boxes a block of rows at a time (memory bounded by block_bytes, here down to one
    row); every map equals, bit for bit, the reduction of the full stacks at once (exceedance_maps), and the
    DEM's no-data nodes are NaN in all of them."""
    rng = np.random.default_rng(11)
    ny, nx, runs = 23, 17, 9
    stacks = []
    for _ in range(runs):
        full = np.zeros((3, ny, nx), np.float32)
        r0, c0 = rng.integers(0, ny - 5), rng.integers(0, nx - 5)
        r1, c1 = r0 + rng.integers(1, ny - r0), c0 + rng.integers(1, nx - c0)
        full[:, r0:r1, c0:c1] = rng.uniform(0.0, 2.0, (3, r1 - r0, c1 - c0)) * np.array([1.0, 3.0, 2e4])[:, None, None]
        stacks.append(full)
    nodata = np.zeros((ny, nx), bool)
    nodata[0, :4] = True
    reducer = PeakMaps((0.5, 1.0), (1.0,), (1e3, 3e4), block_bytes=block_bytes)
    got = reducer.combine([RunMap.of(s) for s in stacks], nodata)
    for k, (name, unit, ts) in enumerate((("thickness", "m", (0.5, 1.0)), ("speed", "m_s", (1.0,)),
                                          ("pressure", "pa", (1e3, 3e4)))):  # fmt: skip
        want = exceedance_maps([s[k] for s in stacks], ts, unit, "" if name == "thickness" else name)
        for key, layer in want.items():
            out = key if key.startswith("p_exceed") else f"peak_{name}_{key}"
            layer[nodata] = np.nan
            np.testing.assert_array_equal(got[out], layer, err_msg=out)
    assert np.isnan(got["p_exceed_0.5m"][0, :4]).all() and np.isfinite(got["p_exceed_0.5m"][1:]).all()
