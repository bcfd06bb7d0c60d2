"""pysph2d.quicklook: write_quicklook draws a PNG of hand-made terrain and hazard maps."""

import struct

import numpy as np
import pytest
import shapely

from pysph2d.georaster import RasterGrid
from pysph2d.maps import HazardMaps
from pysph2d.quicklook import write_quicklook
from pysph2d.terrain import Terrain
from tests.helpers import SITE_X0_M, SITE_Y0_M

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _inputs(nx: int, ny: int, wet: bool = True) -> tuple[Terrain, HazardMaps]:
    """A plane descending in +x on a 0.1 m grid at UTM coordinates, and maps with a round deposit of
    0.2 m at its centre (affected there) or, wet=False, dry everywhere."""
    dx = 0.1
    x = SITE_X0_M + dx * np.arange(nx)
    y = SITE_Y0_M + dx * np.arange(ny)
    z = np.tile(10.0 - 0.3 * (x - SITE_X0_M), (ny, 1))
    terrain = Terrain(SITE_X0_M, SITE_Y0_M, dx, dx, z)
    grid = RasterGrid(SITE_X0_M, SITE_Y0_M, dx, dx, nx, ny)
    xx, yy = np.meshgrid(x - x.mean(), y - y.mean())
    inside = np.hypot(xx, yy) < 0.3 * min(nx, ny) * dx if wet else np.zeros((ny, nx), bool)
    dep = np.where(inside, 0.2, 0.0)
    arrival = np.where(inside, 1.0, np.nan)
    return terrain, HazardMaps(grid, dep, np.where(inside, 2.0, 0.0), 1e3 * dep, dep, arrival, 0.01)


def _png_size(path) -> tuple[int, int]:
    """(width, height) from the PNG's IHDR chunk, read by hand."""
    data = path.read_bytes()
    assert data[:8] == PNG_SIGNATURE and data[12:16] == b"IHDR"
    return struct.unpack(">II", data[16:24])


def test_a_png_of_sensible_size_with_outline_release_and_path(tmp_path):
    """The deposit, its red affected outline, an orange release and a run-out path over the hillshade:
    a PNG a few hundred to two thousand pixels a side, in colour (the red outline is there)."""
    import matplotlib.image

    terrain, maps = _inputs(60, 30)
    release = shapely.box(SITE_X0_M + 1.0, SITE_Y0_M + 1.0, SITE_X0_M + 2.0, SITE_Y0_M + 2.0)
    run_path = shapely.LineString([(SITE_X0_M + 0.5, SITE_Y0_M + 1.5), (SITE_X0_M + 5.5, SITE_Y0_M + 1.5)])
    path = write_quicklook(tmp_path / "q.png", terrain, maps, release, run_path, "layer: deposit at t = 1 s")
    assert path == tmp_path / "q.png"
    width, height = _png_size(path)
    assert 300 <= width <= 2000 and 300 <= height <= 2000
    rgb = matplotlib.image.imread(path)[..., :3]
    red = (rgb[..., 0] > 0.9) & (rgb[..., 1] < 0.1) & (rgb[..., 2] < 0.1)
    assert red.sum() > 20  # the affected outline (and its legend entry)
    assert rgb.std() > 0.05  # not a blank canvas


# with nothing labelled there is no legend to draw (matplotlib warned about an empty one before)
@pytest.mark.filterwarnings("error")  # no legend without labelled artists (matplotlib warned)
def test_a_dry_run_without_release_or_path_still_draws(tmp_path):
    """Nothing affected, no release outline, no path: still a PNG (no contour of an empty mask)."""
    terrain, maps = _inputs(40, 40, wet=False)
    width, height = _png_size(write_quicklook(tmp_path / "dry.png", terrain, maps))
    assert width > 0 and height > 0


def test_a_taller_dem_gives_a_taller_image(tmp_path):
    """The figure follows the DEM's aspect (within bounds): a north-south strip is drawn taller than an
    east-west one of the same width in pixels."""
    wide = _png_size(write_quicklook(tmp_path / "wide.png", *_inputs(80, 20)))
    tall = _png_size(write_quicklook(tmp_path / "tall.png", *_inputs(20, 80)))
    assert wide[0] == tall[0]
    assert tall[1] > 1.5 * wide[1]


def test_the_dems_no_data_nodes_are_left_blank(tmp_path, monkeypatch):
    """A DEM's no-data nodes are filled with the nearest elevation for the slopes only; the hillshade drew that
    fill as striped terrain beyond the DEM's margin and the contours ran across it. Both leave them out."""
    import matplotlib.axes

    terrain, maps = _inputs(60, 30)
    hole = np.zeros(terrain.z.shape, bool)
    hole[:, 50:] = True  # the eastern margin: no data
    terrain = Terrain(terrain.x0, terrain.y0, terrain.dx, terrain.dy, terrain.z, nodata=hole)
    drawn: dict[str, list] = {"imshow": [], "contour": []}
    for name in drawn:
        original = getattr(matplotlib.axes.Axes, name)

        def spy(self, *args, _name=name, _original=original, **kwargs):
            drawn[_name].append(np.ma.asarray(args[-1] if _name == "contour" else args[0]))
            return _original(self, *args, **kwargs)

        monkeypatch.setattr(matplotlib.axes.Axes, name, spy)
    write_quicklook(tmp_path / "q.png", terrain, maps)
    shade = drawn["imshow"][0]  # north-up rows
    assert shade.shape == hole.shape and np.array_equal(np.ma.getmaskarray(shade), hole[::-1])
    relief = drawn["contour"][-1]  # the elevation contours (the affected outline's come first)
    assert np.array_equal(np.ma.getmaskarray(relief), hole)
