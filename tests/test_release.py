"""release: the particles a case asks for, refused when too few, and the release area in plan view."""

import math

import pytest

from pysph2d.case import case_from_dict
from pysph2d.release import MIN_PARTICLES, make_release, plan_outline
from pysph2d.terrain import make_terrain
from tests.helpers import incline_layer


def _released(case):
    return make_release(case, make_terrain(case.terrain, case.base_dir))


def test_a_box_and_a_discs_plan_outline_is_their_area():
    """The quick-look draws the release area: a box's rectangle and a disc's circle (not only polygons')."""
    case = case_from_dict(incline_layer())
    spec = case.release
    assert spec.kind == "box"
    box = plan_outline(case, _released(case))
    assert box.area == pytest.approx((spec.x_max_m - spec.x_min_m) * (spec.y_max_m - spec.y_min_m))
    disc = case.replace(release={"kind": "disc", "centre_x_m": 0.2, "centre_y_m": 0.1, "radius_m": 0.05,
                                 "thickness_m": 0.03})  # fmt: skip
    circle = plan_outline(disc, _released(disc))
    assert circle.area == pytest.approx(math.pi * 0.05**2, rel=1e-3)
    assert circle.centroid.x == pytest.approx(0.2) and circle.centroid.y == pytest.approx(0.1)


def test_fewer_particles_than_the_minimum_are_refused_naming_the_spacing():
    from pysph2d.errors import CaseError

    case = case_from_dict(incline_layer())
    spec = case.release
    coarse = 0.6 * min(spec.x_max_m - spec.x_min_m, spec.y_max_m - spec.y_min_m)
    with pytest.raises(
        CaseError, match=rf"^numerics.particle_spacing_m: must give the release at least {MIN_PARTICLES}"
    ):
        _released(case.replace(numerics={"particle_spacing_m": coarse}))


def test_a_thickness_raster_release_keeps_its_volume_on_a_finer_lattice(tmp_path):
    """Each pixel's thickness holds over its whole cell: at half the raster's cell size the particles carry
    the volume of a raster cropped to the release (bilinear between pixel centres lost its outer half-cell
    rim, -28 % here, unrefused)."""
    import numpy as np

    from pysph2d.georaster import RasterGrid, write_raster
    from tests.helpers import SITE_X0_M, SITE_Y0_M, plane_site_case, write_plane_tif

    write_plane_tif(tmp_path / "dem.tif", slope_deg=20.0)
    h = np.full((5, 10), 0.06)  # 10 x 5 cells of 4 cm, wet up to the raster's edges: 0.08 m2
    write_raster(tmp_path / "h.tif", RasterGrid(SITE_X0_M + 0.1, SITE_Y0_M + 0.1, 0.04, 0.04, 10, 5), h)
    data = plane_site_case("dem.tif")
    data["release"] = {"kind": "raster", "file": "h.tif"}
    data["numerics"]["particle_spacing_m"] = 0.02
    rel = _released(case_from_dict(data, base_dir=tmp_path))
    sec = 1.0 / math.cos(math.radians(20.0))
    assert rel.expected_volume_m3 == pytest.approx(0.06 * 0.08 * sec, rel=1e-9)
    assert rel.volume.sum() == pytest.approx(rel.expected_volume_m3, rel=1e-6)
    assert rel.x.size == 200


def test_a_release_whose_particles_miss_its_volume_is_refused():
    """The lattice's tolerance (perimeter x spacing x thickness) for polygon and raster releases alike: within
    it the release is kept, beyond it one line naming the file, the source and the spacing."""
    from types import SimpleNamespace

    import numpy as np

    from pysph2d.errors import CaseError
    from pysph2d.release import _volume_kept

    rel = SimpleNamespace(volume=np.full(10, 1.0), expected_volume_m3=10.5)
    assert _volume_kept(rel, 0.6, 2.5, "h.tif", "the raster") is rel  # type: ignore[arg-type]
    words = (
        r"^release.file: h.tif: the particles hold 10 m3 but the raster 10.5 m3, more than the lattice's "
        r"tolerance 0.4 m3 .* numerics.particle_spacing_m = 2.5 m$"
    )
    with pytest.raises(CaseError, match=words):
        _volume_kept(rel, 0.4, 2.5, "h.tif", "the raster")  # type: ignore[arg-type]


@pytest.mark.filterwarnings("ignore:.crs. was not provided")
@pytest.mark.parametrize("kind", ["polygon", "raster"])
def test_a_release_file_in_degrees_without_a_crs_is_refused_as_off_the_dem(tmp_path, kind):
    """A shapefile (no .prj) or raster (no CRS) in lon/lat on a metre DEM is read in the DEM's CRS and lands
    thousands of km away: it was refused as "no particle with positive depth"; now it is said to lie off the
    DEM, both extents and the hint named (terrain.check_on_dem, as a measured map is)."""
    import numpy as np
    import pyogrio
    import shapely

    from pysph2d.errors import CaseError
    from pysph2d.georaster import RasterGrid, write_raster
    from tests.helpers import plane_site_case, write_plane_tif

    write_plane_tif(tmp_path / "dem.tif", slope_deg=20.0)
    data = plane_site_case("dem.tif")
    if kind == "polygon":  # a square of about 20 x 20 m near 14.5 E, 46.1 N, written without a .prj
        wkb = np.array([shapely.to_wkb(shapely.box(14.5, 46.1, 14.5003, 46.1002))], dtype=object)
        pyogrio.raw.write(tmp_path / "deg.shp", wkb, [], [], geometry_type="Polygon", crs=None, driver="ESRI Shapefile")
        data["release"] = {"kind": "polygon", "file": "deg.shp", "thickness_m": 0.05}
    else:
        write_raster(tmp_path / "deg.tif", RasterGrid(14.5, 46.1, 1e-5, 1e-5, 10, 5), np.full((5, 10), 0.05))
        data["release"] = {"kind": "raster", "file": "deg.tif"}
    name = "deg.shp" if kind == "polygon" else "deg.tif"
    with pytest.raises(CaseError) as err:
        _released(case_from_dict(data, base_dir=tmp_path))
    text = str(err.value)
    assert err.value.field == "release.file" and f"{name} lies wholly off the DEM (its x in [14.5" in text
    assert "the DEM's x in [" in text and "give the file its CRS" in text and "positive depth" not in text


def test_a_thickness_raster_in_another_crs_is_refused_naming_both(tmp_path):
    """A thickness raster in UTM 33N on a UTM 32N DEM (the same numbers, another place) was refused without
    saying in which CRS either is; the line names both, as for a measured raster."""
    import numpy as np
    from rasterio.crs import CRS

    from pysph2d.errors import CaseError
    from pysph2d.georaster import RasterGrid, write_raster
    from tests.helpers import SITE_X0_M, SITE_Y0_M, plane_site_case, write_plane_tif

    write_plane_tif(tmp_path / "dem.tif", slope_deg=20.0)  # EPSG:32632
    wkt = CRS.from_epsg(32633).to_wkt()
    write_raster(tmp_path / "h.tif", RasterGrid(SITE_X0_M + 0.1, SITE_Y0_M + 0.1, 0.04, 0.04, 10, 5, wkt),
                 np.full((5, 10), 0.06))  # fmt: skip
    data = plane_site_case("dem.tif")
    data["release"] = {"kind": "raster", "file": "h.tif"}
    with pytest.raises(CaseError, match=r"^release.file: h.tif is in EPSG:32633, not in the DEM's EPSG:32632; repro"):
        _released(case_from_dict(data, base_dir=tmp_path))
