"""Georeferenced rasters in and out (GeoTIFF, ESRI ASCII grid) through rasterio.

A raster is read onto the package's node grid: values z[j, i] at pixel centres
x0 + i dx, y0 + j dy with dx, dy > 0 (x east, y north), whatever the file's orientation:
north-up (negative y step, the usual), south-up, mirrored in x, or turned by a right
angle (the rows running along x) are read as they are. A raster turned by another angle is
resampled (bilinear, on a north-up grid over its footprint with the smaller pixel size; nodes
outside the footprint have no data): the only case in which the values read are not the file's.
The CRS (as WKT) and the no-data value are kept, and the maps a run writes go back on the same grid
in the same CRS.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .errors import CaseError

RASTER_SUFFIXES = {".tif": "GTiff", ".tiff": "GTiff", ".asc": "AAIGrid"}
NODATA_OUT = -9999.0  # the no-data value of the rasters pysph2d writes
ASC_DIGITS = 10  # significant digits of the ESRI ASCII grids written (relative error 1e-10)


@dataclass(frozen=True)
class RasterGrid:
    """A node grid: values at x0 + i dx (i < nx), y0 + j dy (j < ny), dx, dy > 0; its CRS as WKT ("" if none)."""

    x0: float
    y0: float
    dx: float
    dy: float
    nx: int
    ny: int
    crs_wkt: str = ""

    @property
    def x(self) -> np.ndarray:
        return self.x0 + self.dx * np.arange(self.nx)

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """(x_min, y_min, x_max, y_max) of the cells around the nodes (each node at its cell's centre)."""
        return (
            self.x0 - 0.5 * self.dx,
            self.y0 - 0.5 * self.dy,
            self.x0 + (self.nx - 0.5) * self.dx,
            self.y0 + (self.ny - 0.5) * self.dy,
        )

    @property
    def y(self) -> np.ndarray:
        return self.y0 + self.dy * np.arange(self.ny)

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """(x_min, x_max, y_min, y_max) of the cells: matplotlib's imshow extent, each node at its cell's centre."""
        x_min, y_min, x_max, y_max = self.bounds
        return x_min, x_max, y_min, y_max


@dataclass(frozen=True)
class Raster:
    """Values (ny, nx), rows from south to north, NaN where the file has no data; nodata: the file's value."""

    grid: RasterGrid
    values: np.ndarray
    nodata: float | None = None


def _orient(data: np.ndarray, t: tuple[float, ...], name: str, where: str) -> tuple[np.ndarray, RasterGrid]:
    """data[row, col] under the affine x = a col + b row + c, y = d col + e row + f (pixel corners) as
    values at ascending node coordinates (pixel centres)."""
    a, b, c, d, e, f = t
    if not all(math.isfinite(v) for v in t):
        raise CaseError(where, f"{name} has a non-finite geotransform {t} (cell size or origin)")
    tol = 1e-12 * max(abs(a), abs(b), abs(d), abs(e))
    if abs(b) <= tol and abs(d) <= tol:
        sx, sy = a, e
        arr = data
    elif abs(a) <= tol and abs(e) <= tol:  # turned by a right angle: x follows the row, y the column
        sx, sy = b, d
        arr = data.T
    else:
        return _resample_rotated(data, t, name, where)
    if sx == 0 or sy == 0 or not (math.isfinite(sx) and math.isfinite(sy)):
        raise CaseError(where, f"{name} has a zero or non-finite pixel size ({sx:g}, {sy:g})")
    ny, nx = arr.shape
    # pixel-centre coordinates along each axis of arr (first index: y, second: x)
    x_first = c + 0.5 * (a + b)
    y_first = f + 0.5 * (d + e)
    if sx < 0:
        arr = arr[:, ::-1]
        x_first += sx * (nx - 1)
    if sy < 0:
        arr = arr[::-1, :]
        y_first += sy * (ny - 1)
    return np.ascontiguousarray(arr), RasterGrid(x_first, y_first, abs(sx), abs(sy), nx, ny)


def _resample_rotated(data: np.ndarray, t: tuple[float, ...], name: str, where: str) -> tuple[np.ndarray, RasterGrid]:
    """A raster turned by an angle that is not a right angle, resampled onto a north-up node grid over its
    footprint: spacing the smaller pixel size, values bilinear in the file's pixel-centre index space
    (exact for an elevation linear in x and y), NaN outside the footprint and next to no-data pixels."""
    from scipy.ndimage import map_coordinates

    a, b, c, d, e, f = t
    det = a * e - b * d
    if not math.isfinite(det) or abs(det) <= 1e-12 * max(a * a + d * d, b * b + e * e):
        raise CaseError(where, f"{name} has a singular geotransform {t} (its pixels have no area)")
    ny_in, nx_in = data.shape
    h = min(math.hypot(a, d), math.hypot(b, e))
    cols, rows = np.array([0.0, nx_in, 0.0, nx_in]), np.array([0.0, 0.0, ny_in, ny_in])
    xs, ys = a * cols + b * rows + c, d * cols + e * rows + f
    nx = max(int(math.floor((xs.max() - xs.min()) / h)), 2)
    ny = max(int(math.floor((ys.max() - ys.min()) / h)), 2)
    grid = RasterGrid(float(xs.min() + 0.5 * h), float(ys.min() + 0.5 * h), h, h, nx, ny)
    x, y = np.meshgrid(grid.x - c, grid.y - f)
    col = (e * x - b * y) / det - 0.5  # pixel-centre indices of the file's array
    row = (-d * x + a * y) / det - 0.5
    inside = (col >= -1e-9) & (col <= nx_in - 1 + 1e-9) & (row >= -1e-9) & (row <= ny_in - 1 + 1e-9)
    values = map_coordinates(data, [row.ravel(), col.ravel()], order=1, mode="nearest").reshape(ny, nx)
    return np.ascontiguousarray(np.where(inside, values, np.nan)), grid


def read_raster(path: str | Path, where: str) -> Raster:
    """The band of a one-band GeoTIFF or ESRI ASCII grid (anything GDAL reads) on ascending node
    coordinates, with its CRS and no-data value; every problem is a CaseError on `where`."""
    import rasterio
    from rasterio.errors import NotGeoreferencedWarning, RasterioIOError

    path = Path(path)
    if not path.is_file():
        raise CaseError(where, f"no such raster file: {path}")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error", NotGeoreferencedWarning)
            # ESRI ASCII is read as float32 unless asked: elevations of 1e5 m would lose their millimetres
            with rasterio.Env(AAIGRID_DATATYPE="Float64"), rasterio.open(path) as src:
                if src.count != 1:  # band 1 of an orthophoto's three ran as a DEM of colour values
                    raise CaseError(
                        where,
                        f"{path.name} has {src.count or 'no'} raster bands; pysph2d reads a raster of one band "
                        "(elevation or thickness; an RGB image is none): write the band you mean to its own file "
                        "(gdal_translate -b N)",
                    )
                masked = src.read(1, masked=True)
                # a band's scale and offset (an int16 DEM in decimetres: scale 0.1) make its values physical
                scale, offset = float(src.scales[0] or 1.0), float(src.offsets[0] or 0.0)
                t = tuple(float(v) for v in tuple(src.transform)[:6])
                crs = src.crs.to_wkt() if src.crs is not None else ""
                _check_metres(src.crs, path.name, where)
                nodata = None if src.nodata is None else float(src.nodata)
                if src.driver == "AAIGrid":
                    _check_asc_rows(path, src.width, src.height, where)
    except NotGeoreferencedWarning:
        raise CaseError(
            where, f"{path.name} has no georeferencing (no geotransform): give it one, or use .npz with x_m, y_m"
        ) from None
    except RasterioIOError as exc:
        reason = " ".join(str(exc).split())[:160]
        raise CaseError(where, f"{path.name} is not a raster GDAL can read ({reason})") from None
    values = np.ma.filled(masked.astype(float) * scale + offset, np.nan)
    if values.ndim != 2 or min(values.shape) < 2:
        raise CaseError(where, f"{path.name}: a raster of at least 2 x 2 nodes is needed, got shape {values.shape}")
    arr, grid = _orient(values, t, path.name, where)
    grid = RasterGrid(grid.x0, grid.y0, grid.dx, grid.dy, grid.nx, grid.ny, crs)
    return Raster(grid, arr, nodata)


def check_same_crs(raster_wkt: str, dem_wkt: str, where: str, name: str) -> None:
    """A raster read on the DEM's nodes (a release thickness, a measured map) must be in the DEM's CRS: its
    coordinates are taken as they are; reproject it first. A raster or DEM without a CRS is taken as in it."""
    if not (raster_wkt and dem_wkt):
        return
    from rasterio.crs import CRS

    if CRS.from_wkt(raster_wkt) != CRS.from_wkt(dem_wkt):
        raise CaseError(
            where,
            f"{name} is in {CRS.from_wkt(raster_wkt).to_string()}, not in the DEM's "
            f"{CRS.from_wkt(dem_wkt).to_string()}; reproject it onto the DEM (e.g. gdalwarp -t_srs)",
        )


def _check_metres(crs: Any, name: str, where: str) -> None:
    """Refuse a raster whose CRS is not in metres: the model reads its coordinates as metres (a DEM in
    degrees would be a slope of thousands, in feet lengths 3.28 times too long)."""
    if crs is None:
        return
    if crs.is_geographic:
        raise CaseError(
            where,
            f"{name} is in a geographic CRS ({crs.to_string()}, degrees); pysph2d needs a projected CRS in "
            "metres: reproject it first (e.g. gdalwarp -t_srs EPSG:<UTM zone>)",
        )
    if crs.is_projected:
        unit, factor = crs.linear_units_factor
        if abs(factor - 1.0) > 1e-12:
            raise CaseError(
                where, f"{name} is in a CRS measured in {unit} ({crs.to_string()}); pysph2d needs metres: reproject it"
            )


def _check_asc_rows(path: Path, ncols: int, nrows: int, where: str) -> None:
    """Refuse an ESRI ASCII grid laid out as ncols rows of nrows values (ncols and nrows swapped): GDAL
    reads the values in sequence and would take it silently."""
    lines = path.read_bytes().decode("latin-1").splitlines()
    counts = [len(ln.split()) for ln in lines if ln.strip() and not ln.split()[0][0].isalpha()]
    if ncols != nrows and len(counts) == ncols and all(c == nrows for c in counts):
        raise CaseError(
            where,
            f"{path.name}: the data have {ncols} rows of {nrows} values but the header says "
            f"ncols = {ncols}, nrows = {nrows}: ncols and nrows look swapped",
        )


def driver_of(path: Path) -> str:
    """The GDAL driver for a raster file name (.tif/.tiff GeoTIFF, .asc ESRI ASCII)."""
    try:
        return RASTER_SUFFIXES[path.suffix.lower()]
    except KeyError:
        allowed = ", ".join(RASTER_SUFFIXES)
        raise ValueError(f"unsupported raster suffix {path.suffix!r}; use one of {allowed}") from None


def write_raster(path: str | Path, grid: RasterGrid, values: np.ndarray, nodata: float = NODATA_OUT) -> Path:
    """Write values (ny, nx; rows south to north, NaN = no data) north-up on the grid's pixels, in its CRS.

    ESRI ASCII needs square cells; its CRS goes into the .prj beside it (GDAL writes it)."""
    import rasterio
    from rasterio.transform import from_origin

    path = Path(path)
    driver = driver_of(path)
    if values.shape != (grid.ny, grid.nx):
        raise ValueError(f"values of shape {values.shape} for a grid of {grid.ny} x {grid.nx} nodes")
    if driver == "AAIGrid" and abs(grid.dx - grid.dy) > 1e-6 * grid.dx:
        raise ValueError(f"ESRI ASCII needs square cells, got dx = {grid.dx:g}, dy = {grid.dy:g}")
    data = np.where(np.isfinite(values), values, nodata)[::-1].astype(np.float64)
    y_top = grid.y0 + (grid.ny - 0.5) * grid.dy
    dy = grid.dx if driver == "AAIGrid" else grid.dy  # ESRI ASCII: one cellsize (steps equal to 1e-6)
    transform = from_origin(grid.x0 - 0.5 * grid.dx, y_top, grid.dx, dy)
    profile = {
        "driver": driver,
        "width": grid.nx,
        "height": grid.ny,
        "count": 1,
        "dtype": "float64",
        "transform": transform,
        "nodata": nodata,
    }
    if grid.crs_wkt:
        profile["crs"] = rasterio.crs.CRS.from_wkt(grid.crs_wkt)
    if driver == "GTiff":
        profile["compress"] = "deflate"
    else:
        profile["significant_digits"] = ASC_DIGITS
    with rasterio.open(path, "w", **profile) as dst:
        dst.write(data, 1)
    return path
