"""Site observables against values computed by hand on a plane (maps built by hand, no run)."""

import math

import numpy as np
import pytest
import shapely

from pysph2d.case import TerrainSpec
from pysph2d.maps import HazardMaps, terrain_grid
from pysph2d.site import release_top, runout_along, site_observables
from pysph2d.terrain import make_terrain
from tests.helpers import SITE_X0_M, SITE_Y0_M, write_plane_tif

X0, Y0 = SITE_X0_M, SITE_Y0_M  # node coordinates carry the GeoTIFF's rounding, ~1e-9 m: tolerances 1e-6 m
SLOPE = 20.0
TAN = math.tan(math.radians(SLOPE))


def _plane(tmp_path):
    write_plane_tif(tmp_path / "dem.tif", slope_deg=SLOPE, nx=101, ny=51)  # 2 m x 1 m, 2 cm nodes
    return make_terrain(TerrainSpec(kind="dem_file", file="dem.tif"), tmp_path)


def _maps(terrain, hit, dep, h=0.1):
    shape = (terrain.ny, terrain.nx)
    arrival = np.where(hit, 0.5, np.nan)
    deposit = np.where(dep, h, 0.0)
    return HazardMaps(terrain_grid(terrain), deposit, np.zeros(shape), np.zeros(shape), deposit, arrival, 0.001)


def test_path_runout_travel_angle_area_and_deposit_on_a_plane(tmp_path):
    terrain = _plane(tmp_path)
    i, j = np.meshgrid(np.arange(terrain.nx), np.arange(terrain.ny))
    hit = (i >= 10) & (i <= 80) & (j >= 15) & (j <= 35)  # x in [0.2, 1.6] m, y in [0.3, 0.7] m from the origin
    dep = (i >= 60) & (i <= 80) & (j >= 20) & (j <= 30)  # x in [1.2, 1.6], y in [0.4, 0.6]
    maps = _maps(terrain, hit, dep)
    path = shapely.LineString([(X0 + 0.1, Y0 + 0.5), (X0 + 1.9, Y0 + 0.5)])
    top = (X0 + 0.2, Y0 + 0.5, 10.0 - 0.2 * TAN)
    obs = site_observables(maps, terrain, top, path)
    assert obs.runout_m == pytest.approx(1.6 - 0.1, abs=1e-6)
    assert obs.deposit_runout_m == pytest.approx(1.6 - 0.1, abs=1e-6)
    # the farthest affected node from the top: a far corner, (1.6, 0.3) or (1.6, 0.7)
    length = math.hypot(1.4, 0.2)
    assert obs.L_m == pytest.approx(length, abs=1e-6)
    assert obs.H_m == pytest.approx(1.4 * TAN, abs=1e-6)
    assert obs.travel_angle_deg == pytest.approx(math.degrees(math.atan(1.4 * TAN / length)), abs=1e-6)
    assert obs.affected_area_m2 == pytest.approx(71 * 21 * 0.02**2, rel=1e-6)
    # deposit: 21 x 11 nodes of 10 cm bed-normal on the 20 deg plane, centred on (1.4, 0.5)
    assert obs.deposit_area_m2 == pytest.approx(21 * 11 * 0.02**2, rel=1e-6)
    assert obs.deposit_volume_m3 == pytest.approx(0.1 * 21 * 11 * 0.02**2 / math.cos(math.radians(SLOPE)), rel=1e-6)
    assert obs.deposit_centroid_x_m == pytest.approx(X0 + 1.4, abs=1e-6)
    assert obs.deposit_centroid_y_m == pytest.approx(Y0 + 0.5, abs=1e-6)
    assert obs.deposit_centroid_z_m == pytest.approx(10.0 - 1.4 * TAN, abs=1e-6)


def test_runout_along_a_bent_path():
    # an L: 1 m east, then 0.8 m north; the point (0.9, 0.6) projects onto the second leg at 1.0 + 0.5
    path = shapely.LineString([(0.0, 0.1), (1.0, 0.1), (1.0, 0.9)])
    assert runout_along(path, np.array([0.9, 0.3]), np.array([0.6, 0.12])) == pytest.approx(1.5, abs=1e-12)
    assert math.isnan(runout_along(path, np.array([]), np.array([])))


def test_release_top_is_the_highest_bed_point(tmp_path):
    terrain = _plane(tmp_path)
    x, y = np.array([X0 + 0.5, X0 + 0.3, X0 + 0.9]), np.array([Y0 + 0.5, Y0 + 0.2, Y0 + 0.8])
    top = release_top(terrain, x, y)
    assert top[:2] == (X0 + 0.3, Y0 + 0.2) and top[2] == pytest.approx(10.0 - 0.3 * TAN, abs=1e-6)


def _write_lines(path, lines, geometry_type):
    import pyogrio

    wkb = np.array([shapely.to_wkb(g) for g in lines], dtype=object)
    pyogrio.raw.write(path, wkb, [], [], geometry_type=geometry_type, crs="EPSG:32632", driver="GPKG")
    return path


def test_a_run_out_path_is_one_line_as_gis_tools_write_it(tmp_path):
    """QGIS writes a line layer to a GeoPackage as MultiLineString: the thalweg was refused ('must be a
    LineString'). A path in two features had its second piece dropped without a word (the run-out was measured
    along the first alone). One feature of one line, or of parts that join end to start, is the path."""
    from pysph2d.errors import CaseError
    from pysph2d.site import read_path

    legs = [[(X0, Y0 + 0.1), (X0 + 1.0, Y0 + 0.1)], [(X0 + 1.0, Y0 + 0.1), (X0 + 1.0, Y0 + 0.9)]]  # an L, 1.8 m
    whole = shapely.LineString(legs[0] + legs[1][1:])
    for name, geometry in (
        ("one.gpkg", shapely.MultiLineString([whole])),
        ("joined.gpkg", shapely.MultiLineString(legs)),
    ):
        line = read_path(_write_lines(tmp_path / name, [geometry], "MultiLineString"), "output.path_file")
        assert line.geom_type == "LineString" and line.equals(whole), name
        # the point (0.9, 0.6) projects onto the second leg at 1.0 + 0.5 m from the first vertex
        assert runout_along(line, np.array([X0 + 0.9]), np.array([Y0 + 0.6])) == pytest.approx(1.5, abs=1e-9)
    pieces = _write_lines(tmp_path / "pieces.gpkg", [shapely.LineString(leg) for leg in legs], "LineString")
    with pytest.raises(CaseError, match=r"^output.path_file: pieces.gpkg holds 2 features; the run-out path is one"):
        read_path(pieces, "output.path_file")
    apart = shapely.MultiLineString([legs[0], [(X0 + 1.5, Y0 + 0.1), (X0 + 1.5, Y0 + 0.9)]])
    with pytest.raises(CaseError, match=r"^output.path_file: apart.gpkg: the path's 2 parts do not join end to start"):
        read_path(_write_lines(tmp_path / "apart.gpkg", [apart], "MultiLineString"), "output.path_file")
