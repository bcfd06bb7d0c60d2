"""Rasters in and out: every orientation of a GeoTIFF read onto ascending nodes, CRS kept, clear refusals.

The expected elevations are those of a formula evaluated at the pixel centres the affine transform
defines (written with rasterio, read back through pysph2d), not values taken from the reader itself.
"""

import math

import numpy as np
import pytest
import rasterio
from rasterio.transform import Affine, from_origin

from pysph2d.case import TerrainSpec
from pysph2d.errors import CaseError
from pysph2d.georaster import RasterGrid, read_raster, write_raster
from pysph2d.terrain import make_terrain

UTM32N = "EPSG:32632"


def bed(x, y):
    """An elevation with no symmetry, so a flipped or transposed read cannot pass."""
    return 500.0 - 0.2 * (x - 400000.0) + 0.05 * (y - 5000000.0) + 1e-4 * (x - 400000.0) * (y - 5000000.0)


def _write(path, transform: Affine, shape, crs=UTM32N):
    rows, cols = np.indices(shape)
    xc, yc = transform @ (cols + 0.5, rows + 0.5)  # pixel centres
    data = bed(np.asarray(xc), np.asarray(yc))
    with rasterio.open(
        path, "w", driver="GTiff", width=shape[1], height=shape[0], count=1, dtype="float64",
        transform=transform, crs=crs,
    ) as dst:  # fmt: skip
        dst.write(data, 1)


ORIENTATIONS = {
    "north_up": Affine(5.0, 0.0, 400000.0, 0.0, -4.0, 5000120.0),
    "south_up": Affine(5.0, 0.0, 400000.0, 0.0, 4.0, 5000000.0),
    "mirrored_x": Affine(-5.0, 0.0, 400150.0, 0.0, -4.0, 5000120.0),
    "turned_90": Affine(0.0, 5.0, 400000.0, -4.0, 0.0, 5000120.0),  # rows run along x
}


@pytest.mark.parametrize("name", ORIENTATIONS)
def test_every_orientation_reads_onto_ascending_nodes(tmp_path, name):
    t = ORIENTATIONS[name]
    shape = (30, 30) if name == "turned_90" else (30, 30)
    _write(tmp_path / "dem.tif", t, shape)
    terrain = make_terrain(TerrainSpec(kind="dem_file", file="dem.tif"), tmp_path)
    x = terrain.x0 + terrain.dx * np.arange(terrain.nx)
    y = terrain.y0 + terrain.dy * np.arange(terrain.ny)
    assert terrain.dx == pytest.approx(5.0) and terrain.dy == pytest.approx(4.0)
    assert x[0] == pytest.approx(400002.5) and y[0] == pytest.approx(5000002.0)
    np.testing.assert_allclose(terrain.z, bed(x[None, :], y[:, None]), rtol=0, atol=1e-9)
    assert "32632" in terrain.crs_wkt or "UTM zone 32N" in terrain.crs_wkt


def test_non_square_grid_keeps_nx_and_ny(tmp_path):
    _write(tmp_path / "dem.tif", ORIENTATIONS["north_up"], (12, 31))  # 12 rows (y), 31 columns (x)
    terrain = make_terrain(TerrainSpec(kind="dem_file", file="dem.tif"), tmp_path)
    assert (terrain.ny, terrain.nx) == (12, 31)
    _write(tmp_path / "t.tif", ORIENTATIONS["turned_90"], (12, 31))  # 12 rows along x, 31 columns along y
    turned = make_terrain(TerrainSpec(kind="dem_file", file="t.tif"), tmp_path)
    assert (turned.ny, turned.nx) == (31, 12)


def test_a_raster_rotated_by_another_angle_is_resampled_north_up(tmp_path):
    """30 deg: nodes on a north-up grid of the pixel size over the footprint; inside it the elevation is the
    formula's at the node to the bilinear interpolation's error of its x y term (at most h^2/8 times the
    largest curvature, 2 x 1e-4 / m here: 0.7 mm with h = 5 m); outside, no data."""
    a = math.radians(30.0)
    t = Affine(5 * math.cos(a), -5 * math.sin(a), 400000.0, 5 * math.sin(a), 5 * math.cos(a), 5000000.0)
    _write(tmp_path / "rot.tif", t, (10, 12))
    r = read_raster(tmp_path / "rot.tif", "terrain.file")
    assert r.grid.dx == pytest.approx(5.0) and r.grid.dy == pytest.approx(5.0)
    x, y = np.meshgrid(r.grid.x, r.grid.y)
    ok = np.isfinite(r.values)
    assert np.allclose(r.values[ok], bed(x[ok], y[ok]), atol=25.0 / 8 * 2e-4)
    # the footprint holds 10 x 12 pixels of 25 m2: the nodes with data cover it but for a rim of one node
    assert 0.75 * 120 < ok.sum() <= 120
    assert r.grid.crs_wkt and "32632" in r.grid.crs_wkt
    terrain = make_terrain(TerrainSpec(kind="dem_file", file="rot.tif"), tmp_path)
    assert (terrain.ny, terrain.nx) == r.values.shape


def test_a_raster_without_georeferencing_is_refused(tmp_path):
    with rasterio.open(tmp_path / "raw.tif", "w", driver="GTiff", width=4, height=4, count=1, dtype="float64") as d:
        d.write(np.zeros((4, 4)), 1)
    with pytest.raises(CaseError, match="no georeferencing"):
        make_terrain(TerrainSpec(kind="dem_file", file="raw.tif"), tmp_path)


def test_nodata_is_read_as_missing_and_kept_in_a_dem(tmp_path):
    t = ORIENTATIONS["north_up"]
    with rasterio.open(
        tmp_path / "nd.tif", "w", driver="GTiff", width=5, height=4, count=1, dtype="float64",
        transform=t, crs=UTM32N, nodata=-32768.0,
    ) as dst:  # fmt: skip
        data = np.ones((4, 5))
        data[0, 4] = -32768.0  # top-right pixel: north-east corner
        dst.write(data, 1)
    raster = read_raster(tmp_path / "nd.tif", "terrain.file")
    assert raster.nodata == -32768.0 and np.isnan(raster.values[-1, -1]) and np.isfinite(raster.values).sum() == 19
    terrain = make_terrain(TerrainSpec(kind="dem_file", file="nd.tif"), tmp_path)
    assert terrain.nodata[-1, -1] and terrain.nodata.sum() == 1 and terrain.z[-1, -1] == 1.0
    # a point in the south-west cell is on clean terrain only if the cell and its slope stencil miss the hole
    assert not terrain.off_dem(np.array([400002.6]), np.array([5000106.1]))[0]
    assert terrain.off_dem(np.array([400020.0]), np.array([5000116.0]))[0]


def test_a_bands_scale_and_offset_make_its_heights_physical(tmp_path):
    """An int16 DEM in decimetres (scale 0.1, offset 100 m), as survey offices ship them: read in metres.
    Its raw integers were taken as metres (heights and slopes ten times too large, no warning)."""
    t = ORIENTATIONS["north_up"]
    with rasterio.open(
        tmp_path / "dm.tif", "w", driver="GTiff", width=5, height=4, count=1, dtype="int16",
        transform=t, crs=UTM32N, nodata=-32768,
    ) as dst:  # fmt: skip
        raw = np.arange(20, dtype=np.int16).reshape(4, 5) * 10 + 14000
        raw[0, 4] = -32768
        dst.write(raw, 1)
        dst.scales, dst.offsets = (0.1,), (100.0,)
    raster = read_raster(tmp_path / "dm.tif", "terrain.file")
    expect = raw[::-1].astype(float) * 0.1 + 100.0  # north-up file: rows south to north
    expect[-1, -1] = np.nan  # the no-data pixel stays missing, not -3176.8 m
    np.testing.assert_allclose(raster.values, expect, rtol=1e-12)
    assert np.isnan(raster.values[-1, -1]) and raster.values[0, 0] == pytest.approx(1500.0 + 0.1 * 150)


def test_a_raster_of_several_bands_is_refused(tmp_path):
    """An RGB orthophoto given as the DEM (georeferenced, in metres) ran on its red band's colour values as
    elevations until it went unstable (exit 3); a raster of more than one band is refused naming the count."""
    with rasterio.open(
        tmp_path / "ortho.tif", "w", driver="GTiff", width=5, height=4, count=3, dtype="uint8",
        transform=ORIENTATIONS["north_up"], crs=UTM32N,
    ) as dst:  # fmt: skip
        dst.write(np.arange(60, dtype=np.uint8).reshape(3, 4, 5))
    with pytest.raises(CaseError, match=r"^terrain.file: ortho.tif has 3 raster bands; pysph2d reads a raster of one"):
        make_terrain(TerrainSpec(kind="dem_file", file="ortho.tif"), tmp_path)


@pytest.mark.parametrize("suffix", [".tif", ".asc"])
def test_written_rasters_read_back_on_the_same_grid_and_crs(tmp_path, suffix):
    from rasterio.crs import CRS

    grid = RasterGrid(400002.5, 5000002.5, 5.0, 5.0, 7, 4, CRS.from_string(UTM32N).to_wkt())
    values = bed(grid.x[None, :], grid.y[:, None])
    values[1, 2] = np.nan
    path = write_raster(tmp_path / f"m{suffix}", grid, values)
    with rasterio.open(path) as src:  # the file itself: north-up, pixel corners, CRS
        assert src.crs == CRS.from_string(UTM32N)
        assert src.transform.c == pytest.approx(400000.0) and src.transform.f == pytest.approx(5000020.0)
        assert src.transform.e == pytest.approx(-5.0)
    back = read_raster(path, "x")
    assert back.grid.nx == 7 and back.grid.ny == 4
    assert back.grid.x0 == pytest.approx(grid.x0) and back.grid.y0 == pytest.approx(grid.y0)
    np.testing.assert_allclose(back.values, values, rtol=1e-9 if suffix == ".asc" else 0, equal_nan=True)


def test_esri_ascii_needs_square_cells(tmp_path):
    with pytest.raises(ValueError, match="square cells"):
        write_raster(tmp_path / "m.asc", RasterGrid(0.0, 0.0, 1.0, 2.0, 3, 3), np.zeros((3, 3)))


def _dem_in(path, crs, transform):
    """A small west-east ramp DEM in the CRS given."""
    with rasterio.open(path, "w", driver="GTiff", width=8, height=6, count=1, dtype="float64",
                       transform=transform, crs=crs) as dst:  # fmt: skip
        dst.write(np.tile(100.0 - np.arange(8.0), (6, 1)), 1)
    return path


@pytest.mark.parametrize(
    ("crs", "transform", "words"),
    [("EPSG:4326", from_origin(7.0, 46.5, 5e-5, 5e-5), "geographic"),
     ("EPSG:2229", from_origin(6.4e6, 1.8e6, 10.0, 10.0), "foot")],
)  # fmt: skip
def test_a_dem_not_in_metres_is_refused(tmp_path, crs, transform, words):
    """Degrees or feet read as metres would make nonsense of slopes and lengths: one line instead."""
    with pytest.raises(CaseError, match=words) as err:
        read_raster(_dem_in(tmp_path / "dem.tif", crs, transform), "terrain.file")
    assert err.value.field == "terrain.file"


def test_a_dem_in_metres_is_read(tmp_path):
    r = read_raster(_dem_in(tmp_path / "dem.tif", "EPSG:2056", from_origin(2.6e6, 1.2e6, 5.0, 5.0)), "terrain.file")
    assert r.grid.dx == 5.0
