"""Polygon releases: particles tile the areas, and the released volume is the areas' thickness x bed area."""

import math

import numpy as np
import pytest

from pysph2d.case import case_from_dict
from pysph2d.errors import CaseError
from pysph2d.release import make_release
from pysph2d.terrain import make_terrain
from tests.helpers import SITE_X0_M, SITE_Y0_M, plane_site_case, write_geojson, write_plane_tif

X0, Y0 = SITE_X0_M, SITE_Y0_M
SLOPE = 20.0
SEC = 1.0 / math.cos(math.radians(SLOPE))


def _release(tmp_path, **release):
    write_plane_tif(tmp_path / "dem.tif", slope_deg=SLOPE)
    data = plane_site_case("dem.tif")
    data["release"] = {"kind": "polygon", "file": "rel.geojson", **release}
    case = case_from_dict(data, base_dir=tmp_path)
    return make_release(case, make_terrain(case.terrain, case.base_dir))


def _square(x, y, a):
    return [(x, y), (x + a, y), (x + a, y + a), (x, y + a)]


def test_two_squares_on_the_lattice_hold_exactly_their_volume(tmp_path):
    # two 0.4 m squares, 10 x 10 cells of 4 cm each, thickness 5 and 8 cm from the attribute:
    # on a plane V = sum h A / cos(theta) exactly (the cells tile the squares)
    write_geojson(
        tmp_path / "rel.geojson",
        [_square(X0 + 0.2, Y0 + 0.2, 0.4), _square(X0 + 1.0, Y0 + 0.4, 0.4)],
        [{"h": 0.05}, {"h": 0.08}],
    )
    rel = _release(tmp_path, thickness_attribute="h")
    expected = (0.05 + 0.08) * 0.16 * SEC
    assert rel.x.size == 200
    assert rel.volume.sum() == pytest.approx(expected, rel=1e-9)
    assert rel.expected_volume_m3 == pytest.approx(expected, rel=1e-9)
    assert rel.outline.area == pytest.approx(0.32, rel=1e-9)


def test_a_triangle_holds_its_volume_to_the_lattice_tolerance(tmp_path):
    ring = [(X0 + 0.13, Y0 + 0.11), (X0 + 1.37, Y0 + 0.29), (X0 + 0.55, Y0 + 0.93)]
    write_geojson(tmp_path / "rel.geojson", [ring])
    rel = _release(tmp_path, thickness_m=0.05)
    (ax, ay), (bx, by), (cx, cy) = ((p[0] - X0, p[1] - Y0) for p in ring)
    area = 0.5 * abs((bx - ax) * (cy - ay) - (cx - ax) * (by - ay))  # by hand: (1.24 * 0.82 - 0.42 * 0.18) / 2
    perimeter = sum(math.dist(ring[k], ring[(k + 1) % 3]) for k in range(3))
    assert area == pytest.approx(0.4706, rel=1e-9)
    tolerance = perimeter * 0.04 * 0.05 * SEC  # a cell's depth along the boundary
    assert abs(rel.volume.sum() - 0.05 * area * SEC) < tolerance
    assert abs(rel.volume.sum() / (0.05 * area * SEC) - 1) < 0.05


def test_a_polygon_in_lon_lat_is_reprojected_to_the_dem(tmp_path):
    from rasterio.crs import CRS
    from rasterio.warp import transform

    xs, ys = [X0 + 0.2, X0 + 0.6, X0 + 0.6, X0 + 0.2], [Y0 + 0.2, Y0 + 0.2, Y0 + 0.6, Y0 + 0.6]
    lon, lat = transform(CRS.from_epsg(32632), CRS.from_epsg(4326), xs, ys)
    write_geojson(tmp_path / "rel.geojson", [list(zip(lon, lat))], crs="urn:ogc:def:crs:OGC:1.3:CRS84")
    rel = _release(tmp_path, thickness_m=0.05)
    assert rel.outline.area == pytest.approx(0.16, rel=1e-6)
    assert rel.x.min() == pytest.approx(X0 + 0.22, abs=1e-6) and rel.y.max() == pytest.approx(Y0 + 0.58, abs=1e-6)


def test_bad_release_polygons_are_refused_naming_the_field(tmp_path):
    write_geojson(tmp_path / "rel.geojson", [_square(X0 + 0.2, Y0 + 0.2, 0.4), _square(X0 + 0.4, Y0 + 0.4, 0.4)])
    with pytest.raises(CaseError, match="release.file: .*overlap"):
        _release(tmp_path, thickness_m=0.05)
    write_geojson(tmp_path / "rel.geojson", [_square(X0 + 0.2, Y0 + 0.2, 0.4)], [{"h": 0.05}])
    with pytest.raises(CaseError, match="release.thickness_attribute: .*no attribute 'depth'"):
        _release(tmp_path, thickness_attribute="depth")
    with pytest.raises(CaseError, match="exactly one of thickness_m"):
        _release(tmp_path, thickness_attribute="h", thickness_m=0.05)
    write_geojson(tmp_path / "rel.geojson", [_square(X0 + 0.2, Y0 + 0.2, 0.01)])
    with pytest.raises(CaseError, match="no particle"):
        _release(tmp_path, thickness_m=0.05)  # a 1 cm square, a quarter of a cell: no particle in it


def test_a_thickness_raster_release(tmp_path):
    from pysph2d.georaster import RasterGrid, write_raster

    write_plane_tif(tmp_path / "dem.tif", slope_deg=SLOPE)
    h = np.zeros((10, 20))
    h[2:7, 3:13] = 0.06  # 10 x 5 cells of 4 cm: 0.08 m2
    grid = RasterGrid(X0 + 0.02, Y0 + 0.02, 0.04, 0.04, 20, 10)
    write_raster(tmp_path / "h.tif", grid, h)
    data = plane_site_case("dem.tif")
    data["release"] = {"kind": "raster", "file": "h.tif"}
    case = case_from_dict(data, base_dir=tmp_path)
    rel = make_release(case, make_terrain(case.terrain, case.base_dir))
    assert rel.expected_volume_m3 == pytest.approx(0.06 * 0.08 * SEC, rel=1e-9)
    assert rel.outline.area == pytest.approx(0.08, rel=1e-9)
    assert rel.volume.sum() == pytest.approx(rel.expected_volume_m3, rel=0.1)


def test_a_geojson_of_projected_coordinates_without_crs_is_refused_saying_why(tmp_path):
    # RFC 7946: a GeoJSON without a crs member is WGS 84 lon/lat; UTM numbers there cannot be reprojected
    write_geojson(tmp_path / "rel.geojson", [_square(X0 + 0.2, Y0 + 0.2, 0.4)], crs="")
    with pytest.raises(CaseError, match="release.file: rel.geojson: cannot reproject .*RFC 7946"):
        _release(tmp_path, thickness_m=0.05)


@pytest.mark.parametrize("suffix", [".shp", ".gpkg"])
def test_shapefile_and_geopackage_releases(tmp_path, suffix):
    import shapely
    from rasterio.crs import CRS

    from pysph2d.polygons import write_polygons

    squares = [shapely.Polygon(_square(X0 + 0.2, Y0 + 0.2, 0.4)), shapely.Polygon(_square(X0 + 1.0, Y0 + 0.4, 0.4))]
    write_polygons(tmp_path / f"rel{suffix}", squares, CRS.from_epsg(32632).to_wkt(), {"thick": [0.05, 0.08]})
    write_plane_tif(tmp_path / "dem.tif", slope_deg=SLOPE)
    data = plane_site_case("dem.tif")
    data["release"] = {"kind": "polygon", "file": f"rel{suffix}", "thickness_attribute": "thick"}
    case = case_from_dict(data, base_dir=tmp_path)
    rel = make_release(case, make_terrain(case.terrain, case.base_dir))
    assert rel.volume.sum() == pytest.approx((0.05 + 0.08) * 0.16 * SEC, rel=1e-9)


def test_a_geopackage_of_several_layers_is_refused_naming_them(tmp_path):
    """A project GeoPackage with a layer of scars before the release layer: pyogrio read the first layer with a
    Python warning and the run released the scars (9 cm thick) without a word; refused, naming both layers."""
    import shapely
    from rasterio.crs import CRS

    from pysph2d.polygons import write_polygons

    crs = CRS.from_epsg(32632).to_wkt()
    gpkg = tmp_path / "project.gpkg"
    write_polygons(gpkg, [shapely.Polygon(_square(X0 + 1.0, Y0 + 0.4, 0.4))], crs, {"thick": [0.09]})
    import pyogrio  # a second layer, as GIS projects keep several in one file

    wkb = np.array([shapely.to_wkb(shapely.Polygon(_square(X0 + 0.2, Y0 + 0.2, 0.4)))], dtype=object)
    pyogrio.raw.write(gpkg, wkb, [np.array([0.05])], ["thick"], layer="release", geometry_type="Polygon", crs=crs,
                      driver="GPKG")  # fmt: skip
    assert len(pyogrio.list_layers(gpkg)) == 2
    write_plane_tif(tmp_path / "dem.tif", slope_deg=SLOPE)
    data = plane_site_case("dem.tif")
    data["release"] = {"kind": "polygon", "file": "project.gpkg", "thickness_attribute": "thick"}
    case = case_from_dict(data, base_dir=tmp_path)
    with pytest.raises(CaseError, match=r"^release.file: project.gpkg holds 2 layers \(project, release\); pysph2d"):
        make_release(case, make_terrain(case.terrain, case.base_dir))
