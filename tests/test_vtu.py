"""pysph2d.vtu: a hand-made snapshot dict written as VTU + .pvd and read back with meshio."""

import xml.etree.ElementTree as ET

import meshio
import numpy as np
import pytest

from pysph2d.vtu import write_vtu_series

X0, Y0 = 400000.0, 5000000.0  # UTM-sized coordinates: float32 would lose the millimetres


def _snapshots() -> dict[str, np.ndarray]:
    """Two output times of three particles; particle 2 has left the DEM (NaN) at the second."""
    x = np.array([[X0 + 0.001, X0 + 1.0, X0 + 2.0], [X0 + 0.5, X0 + 1.5, np.nan]])
    y = np.array([[Y0 + 0.002, Y0 + 0.5, Y0 + 1.0], [Y0 + 0.1, Y0 + 0.6, np.nan]])
    return {
        "time_s": np.array([0.0, 0.25]),
        "x_m": x,
        "y_m": y,
        "z_m": np.array([[10.0, 9.5, 9.0], [9.75, 9.25, np.nan]]),
        "h_m": np.array([[0.05, 0.04, 0.03], [0.02, 0.01, np.nan]]),
        "u_m_s": np.array([[0.0, 3.0, 1.0], [0.5, 6.0, np.nan]]),
        "v_m_s": np.array([[0.0, 4.0, 0.0], [1.2, 8.0, np.nan]]),
        "volume_m3": np.array([[1e-3, 2e-3, 3e-3], [1e-3, 2e-3, 0.0]]),
        "radius_m": np.full((2, 3), 0.024),
        "tau_b_pa": np.array([[10.0, 20.0, 30.0], [40.0, 50.0, np.nan]]),
    }


def test_positions_and_point_data_read_back(tmp_path):
    """Each particle is a vertex at (x, y, z) in float64 with its fields; speed is |(u, v)| and the velocity
    vector (u, v, 0): 3-4-5 and 6-8-10 triangles, 0.5-1.2-1.3."""
    snap = _snapshots()
    paths = write_vtu_series(snap, tmp_path)
    assert paths[0] == tmp_path / "particles.pvd"
    assert paths[1:] == [tmp_path / "vtu" / "particles_0000.vtu", tmp_path / "vtu" / "particles_0001.vtu"]
    first = meshio.read(paths[1])
    assert first.points.dtype == np.float64
    np.testing.assert_array_equal(first.points[:, 0], snap["x_m"][0])
    np.testing.assert_array_equal(first.points[:, 1], snap["y_m"][0])
    np.testing.assert_array_equal(first.points[:, 2], snap["z_m"][0])
    for name in ("h_m", "u_m_s", "v_m_s", "volume_m3", "radius_m", "tau_b_pa"):
        np.testing.assert_array_equal(first.point_data[name], snap[name][0], err_msg=name)
    np.testing.assert_allclose(first.point_data["speed_m_s"], [0.0, 5.0, 1.0], rtol=1e-15)
    np.testing.assert_array_equal(first.point_data["velocity_m_s"], [[0.0, 0.0, 0.0], [3.0, 4.0, 0.0], [1.0, 0.0, 0.0]])
    assert [c.type for c in first.cells] == ["vertex"] and first.cells[0].data.ravel().tolist() == [0, 1, 2]


def test_a_particle_that_left_the_dem_is_left_out(tmp_path):
    """The NaN particle of the second time is not in its file; the other two are, with their values."""
    snap = _snapshots()
    second = meshio.read(write_vtu_series(snap, tmp_path)[2])
    assert second.points.shape == (2, 3)
    np.testing.assert_array_equal(second.points[:, 0], [X0 + 0.5, X0 + 1.5])
    np.testing.assert_array_equal(second.point_data["tau_b_pa"], [40.0, 50.0])
    np.testing.assert_allclose(second.point_data["speed_m_s"], [1.3, 10.0], rtol=1e-15)


def test_the_pvd_lists_each_time_and_its_file(tmp_path):
    snap = _snapshots()
    write_vtu_series(snap, tmp_path / "out", stem="run")
    root = ET.parse(tmp_path / "out" / "run.pvd").getroot()
    assert root.get("type") == "Collection"
    sets = root.findall("./Collection/DataSet")
    assert [float(d.get("timestep")) for d in sets] == pytest.approx([0.0, 0.25], abs=0)
    assert [d.get("file") for d in sets] == ["vtu/run_0000.vtu", "vtu/run_0001.vtu"]
    assert all((tmp_path / "out" / d.get("file")).is_file() for d in sets)  # relative to the .pvd


def test_on_a_terrain_the_velocity_follows_the_bed(tmp_path):
    """With the run's terrain the velocity is along the bed, as series.csv's speed and the maps' are (it was the
    plan velocity, (u, v, 0): 13 % slow on a 30 deg slope): on z = -x tan 30 deg a particle moving at u = 3 m/s
    downslope sinks at 3 tan 30 = 1.732 m/s and moves at 3 / cos 30 = 3.464 m/s; one moving across it (v only)
    keeps its height and its speed."""
    from pysph2d.terrain import from_arrays

    x, y = X0 + np.linspace(-1.0, 5.0, 61), Y0 + np.linspace(-1.0, 3.0, 41)
    slope = np.tan(np.radians(30.0))
    terrain = from_arrays(x, y, np.tile(-(x - X0) * slope, (y.size, 1)))
    snap = _snapshots()
    snap["u_m_s"][0] = [3.0, 0.0, 0.0]
    snap["v_m_s"][0] = [0.0, 2.0, 0.0]
    first = meshio.read(write_vtu_series(snap, tmp_path, terrain=terrain)[1])
    expected = [[3.0, 0.0, -3.0 * slope], [0.0, 2.0, 0.0], [0.0] * 3]  # to 1e-9: the DEM's slope is a node difference
    np.testing.assert_allclose(first.point_data["velocity_m_s"], expected, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(first.point_data["speed_m_s"], [3.0 / np.cos(np.radians(30.0)), 2.0, 0.0], rtol=1e-9)
