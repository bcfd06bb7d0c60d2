"""Terrain: the flume geometry, slopes, distance along the bed, DEM files."""

import math

import numpy as np
import pytest

from pysph2d.case import TerrainSpec
from pysph2d.terrain import make_terrain


def test_flume_slope_break_on_a_node_and_slopes():
    t = make_terrain(TerrainSpec(kind="flume"))
    xb = math.cos(math.radians(30))
    assert t.slope_break_x_m == pytest.approx(xb)
    assert np.min(np.abs(t.x0 + t.dx * np.arange(t.nx) - xb)) < 1e-12
    s = t.sample(np.array([0.3, 1.5]), np.array([0.0, 0.0]))
    assert s["bx"][0] == pytest.approx(-math.tan(math.radians(30)), rel=1e-12) and s["bx"][1] == 0.0
    assert s["b"][0] == pytest.approx((xb - 0.3) * math.tan(math.radians(30)), rel=1e-12)


def test_distance_along_the_bed():
    t = make_terrain(TerrainSpec(kind="flume"))
    xb = math.cos(math.radians(30))
    d = t.along_bed_m(np.array([0.0, xb, xb + 0.5]), 0.0)
    assert d[1] - d[0] == pytest.approx(1.0, abs=2e-3)  # the incline is 1 m along the bed
    assert d[2] - d[1] == pytest.approx(0.5, abs=2e-3)
    assert t.x_at_along_bed(0.0, 0.14, 0.0) == pytest.approx(0.14 * math.cos(math.radians(30)), abs=1e-4)


def test_esri_ascii_grid(tmp_path):
    z = np.arange(12.0).reshape(3, 4)
    text = "ncols 4\nnrows 3\nxllcorner 0\nyllcorner 0\ncellsize 0.5\nNODATA_value -9999\n"
    text += "\n".join(" ".join(str(v) for v in row) for row in z) + "\n"
    (tmp_path / "d.asc").write_text(text)
    t = make_terrain(TerrainSpec(kind="dem_file", file="d.asc"), tmp_path)
    assert t.z[0, 0] == 8.0 and t.z[2, 0] == 0.0  # rows run north to south
    assert t.x0 == 0.25 and t.dx == 0.5
    # a no-data node is kept as such (filled for the core's slopes with the nearest valid elevation)
    (tmp_path / "hole.asc").write_text(text.replace(" 5.0 ", " -9999 "))
    hole = make_terrain(TerrainSpec(kind="dem_file", file="hole.asc"), tmp_path)
    assert hole.nodata is not None and hole.nodata.sum() == 1 and hole.nodata[1, 1]  # row 2 of 3 from the top
    assert hole.z[1, 1] in (1.0, 4.0, 6.0, 9.0)  # one of its four nearest neighbours, not -9999
    assert hole.off_dem(np.array([0.5, 1.7]), np.array([0.5, 1.2])).tolist() == [True, True]  # every cell touches it


def test_terrain_is_built_once_per_spec_and_read_only(tmp_path):
    # make_terrain caches per spec (a diagnosis builds the same DEM for every run): the same
    # object comes back, its arrays cannot be changed, and a DEM file edited on disk is read again
    spec = TerrainSpec(kind="flume", runout_length_m=0.7)
    t = make_terrain(spec)
    assert make_terrain(TerrainSpec(kind="flume", runout_length_m=0.7)) is t
    assert make_terrain(TerrainSpec(kind="flume", runout_length_m=0.8)) is not t
    with pytest.raises(ValueError):
        t.z[0, 0] = 1.0
    with pytest.raises(ValueError):
        t.derivs[0][0] = 1.0
    text = "ncols 2\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 1\n0 1\n2 3\n"
    (tmp_path / "d.asc").write_text(text)
    first = make_terrain(TerrainSpec(kind="dem_file", file="d.asc"), tmp_path)
    assert make_terrain(TerrainSpec(kind="dem_file", file="d.asc"), tmp_path) is first
    (tmp_path / "d.asc").write_text(text.replace("0 1\n", "5 1 \n"))
    again = make_terrain(TerrainSpec(kind="dem_file", file="d.asc"), tmp_path)
    assert again.z[1, 0] == 5.0 and first.z[1, 0] == 0.0
