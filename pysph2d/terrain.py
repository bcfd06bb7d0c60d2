"""Terrain: a DEM on a regular grid, with slope, curvature and distance along the bed.

The Fortran core samples elevation and its nodal derivatives bilinearly
(sph2d_terrain); this class owns the arrays, builds the built-in geometries and
reads DEM files (GeoTIFF or ESRI ASCII grid through rasterio, pysph2d.georaster, with their
CRS; or .npz with x_m, y_m, z_m).
"""

from __future__ import annotations

import dataclasses
import math
import zipfile
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np

from . import core
from .case import TerrainSpec
from .errors import CaseError, fmt_m

DEM_SUFFIXES = (".tif", ".tiff", ".asc", ".npz")


@dataclass(frozen=True)
class Terrain:
    """Elevation z (ny, nx) on nodes x0 + i dx, y0 + j dy, with nodal derivatives."""

    x0: float
    y0: float
    dx: float
    dy: float
    z: np.ndarray  # (ny, nx), m
    slope_break_x_m: float = math.nan  # flume: x of the slope break
    derivs: tuple[np.ndarray, ...] = field(default=(), repr=False)
    crs_wkt: str = field(default="", repr=False)  # a georeferenced DEM's CRS (WKT); "" for the others
    # a raster DEM's no-data nodes (ny, nx), filled with the nearest valid elevation for the core; None: none
    nodata: np.ndarray | None = field(default=None, repr=False, compare=False)
    _arcs: dict[float, tuple[np.ndarray, np.ndarray]] = field(
        default_factory=dict, init=False, repr=False, compare=False
    )

    @property
    def nx(self) -> int:
        return self.z.shape[1]

    @property
    def ny(self) -> int:
        return self.z.shape[0]

    @property
    def x1(self) -> float:
        return self.x0 + (self.nx - 1) * self.dx

    @property
    def y1(self) -> float:
        return self.y0 + (self.ny - 1) * self.dy

    def flat(self) -> tuple[np.ndarray, ...]:
        """z, zx, zy, zxx, zxy, zyy flattened i + nx j, as the core wants them."""
        return (np.ascontiguousarray(self.z.ravel()),) + self.derivs

    @cached_property
    def dem(self) -> core.Dem:
        """The DEM as the core's routines take it (built once: every step and output passes it)."""
        z, zx, zy, zxx, zxy, zyy = self.flat()
        return core.Dem.of(
            self.nx, self.ny, self.x0, self.y0, self.dx, self.dy, z=z, zx=zx, zy=zy, zxx=zxx, zxy=zxy, zyy=zyy
        )

    def sample(self, x: np.ndarray, y: np.ndarray) -> dict[str, np.ndarray]:
        """Elevation, gradient and Hessian at points; 'outside' flags points off the DEM."""
        x = np.ascontiguousarray(x, dtype=float).ravel()
        y = np.ascontiguousarray(y, dtype=float).ravel()
        return core.dem_sample(dem=self.dem, x=x, y=y)._asdict()

    @cached_property
    def bad_cells(self) -> np.ndarray | None:
        """(ny - 1, nx - 1): cells whose bilinear samples (elevation and nodal slopes, which reach one node
        further) touch a no-data node; None when the DEM has none."""
        if self.nodata is None:
            return None
        from scipy.ndimage import binary_dilation

        near = binary_dilation(self.nodata, structure=np.ones((3, 3), bool))
        return near[:-1, :-1] | near[1:, :-1] | near[:-1, 1:] | near[1:, 1:]

    def off_dem(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Points outside the DEM or on a cell that touches its no-data nodes."""
        off = self.sample(x, y)["outside"]
        bad = self.bad_cells
        if bad is None:
            return off
        i = np.clip(((np.asarray(x) - self.x0) / self.dx).astype(int), 0, self.nx - 2)
        j = np.clip(((np.asarray(y) - self.y0) / self.dy).astype(int), 0, self.ny - 2)
        return off | bad[j, i]

    def cos_theta(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Cosine of the bed inclination, 1/sqrt(1 + |grad b|^2)."""
        s = self.sample(x, y)
        return 1.0 / np.sqrt(1.0 + s["bx"] ** 2 + s["by"] ** 2)

    def arc_table(self, y_line: float) -> tuple[np.ndarray, np.ndarray]:
        """(x, distance along the bed from the DEM's first column) at 4 points per cell along
        y = y_line; built once per line, since every output of a run asks for it."""
        key = float(y_line)
        if key not in self._arcs:
            xs = np.linspace(self.x0, self.x1, 4 * (self.nx - 1) + 1)
            s = self.sample(xs, np.full_like(xs, key))
            ds = np.sqrt(1.0 + s["bx"] ** 2)
            self._arcs[key] = (xs, np.concatenate([[0.0], np.cumsum(0.5 * (ds[1:] + ds[:-1]) * np.diff(xs))]))
        return self._arcs[key]

    def along_bed_m(self, x: np.ndarray, y_line: float) -> np.ndarray:
        """Distance along the bed, measured in +x from the DEM's first column along y = y_line."""
        xs, arc = self.arc_table(y_line)
        return np.interp(x, xs, arc)

    def x_at_along_bed(self, x_start: float, distance_m: float, y_line: float) -> float:
        """x of the point a given distance along the bed from x_start (inverse of along_bed_m)."""
        xs, arc = self.arc_table(y_line)
        target = float(np.interp(x_start, xs, arc)) + distance_m
        return float(np.interp(target, arc, xs))


TERRAIN_CACHE_SIZE = 16  # terrains kept by make_terrain (a diagnosis uses one or two)
_terrains: dict[tuple, Terrain] = {}


def rise_rate(bed: dict[str, np.ndarray], u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """dz/dt of a particle moving at plan velocity (u, v) on the bed (its slope bx, by from Terrain.sample):
    the vertical component of its velocity along the bed."""
    return bed["bx"] * u + bed["by"] * v


def speed_along_bed(bed: dict[str, np.ndarray], u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """|velocity| along the bed, m/s: the plan velocity (u, v) lifted onto the bed."""
    return np.sqrt(u**2 + v**2 + rise_rate(bed, u, v) ** 2)


def check_on_dem(terrain: Terrain, bounds: tuple[float, ...], where: str, name: str) -> None:
    """A file's extent must overlap the DEM: one wholly off it is in another CRS than the file says (a file
    without a CRS is read in the DEM's; degrees on a metre DEM land thousands of km away). CaseError naming
    `where`, both extents and the fix (a release polygon or raster, a measured map)."""
    x0, y0, x1, y1 = bounds
    if x1 < terrain.x0 or x0 > terrain.x1 or y1 < terrain.y0 or y0 > terrain.y1:
        raise CaseError(
            where,
            f"{name} lies wholly off the DEM (its x in [{x0:.6g}, {x1:.6g}], y in [{y0:.6g}, {y1:.6g}]; the DEM's "
            f"x in [{terrain.x0:.9g}, {terrain.x1:.9g}], y in [{terrain.y0:.9g}, {terrain.y1:.9g}] m): give the "
            "file its CRS (a file without one is read in the DEM's)",
        )


def make_terrain(spec: TerrainSpec, base_dir: str | Path = ".") -> Terrain:
    """The DEM a TerrainSpec describes, built once per process for each spec (and DEM file).

    A diagnosis runs hundreds of cases on one terrain, and prepare and reduce_result each asked
    for it: the nodal derivatives and the arc tables are now computed once. The same Terrain is
    returned to every caller, so its arrays are read-only; a DEM file is read again when its
    size or modification time changes."""
    key = _terrain_key(spec, base_dir)
    terrain = _terrains.get(key)
    if terrain is None:
        terrain = _read_only(_build_terrain(spec, base_dir))
        if len(_terrains) >= TERRAIN_CACHE_SIZE:
            _terrains.pop(next(iter(_terrains)))
        _terrains[key] = terrain
    return terrain


def _terrain_key(spec: TerrainSpec, base_dir: str | Path) -> tuple:
    """What a built terrain depends on: the spec, and for a DEM file its path, size and mtime."""
    if spec.kind in ("flume", "plane"):
        return (spec,)
    path = (Path(base_dir) / spec.file).resolve()
    try:
        st = path.stat()
    except OSError:
        return (spec, str(path), None)
    return (spec, str(path), st.st_size, st.st_mtime_ns)


def _read_only(terrain: Terrain) -> Terrain:
    """The terrain with its arrays made read-only (a shared, cached Terrain must not change)."""
    extra = () if terrain.nodata is None else (terrain.nodata,)
    for arr in (terrain.z, *terrain.derivs, *extra):
        arr.setflags(write=False)
    return terrain


def _build_terrain(spec: TerrainSpec, base_dir: str | Path) -> Terrain:
    """Build the DEM a TerrainSpec describes."""
    if spec.kind == "flume":
        return _with_derivs(*_flume(spec))
    if spec.kind == "plane":
        return _with_derivs(*_plane(spec))
    x0, y0, dx, dy, z, crs = _read_dem(Path(base_dir) / spec.file)
    nodata = None
    if spec.file.lower().endswith((".tif", ".tiff", ".asc")) and np.isnan(z).any():
        z, nodata = _filled(z, spec.file)
    x0, y0, dx, dy, z = _check_grid(x0 + dx * np.arange(z.shape[1]), y0 + dy * np.arange(z.shape[0]), z, "terrain.file")
    return dataclasses.replace(_with_derivs(x0, y0, dx, dy, z, math.nan), crs_wkt=crs, nodata=nodata)


def _filled(z: np.ndarray, name: str) -> tuple[np.ndarray, np.ndarray]:
    """A raster DEM's no-data nodes filled with the nearest valid elevation (for the core's slopes), and
    their mask: the flow may not enter a cell that touches them (Terrain.off_dem)."""
    from scipy.ndimage import distance_transform_edt

    nodata = np.isnan(z)
    if nodata.all():
        raise CaseError("terrain.file", f"{Path(name).name} holds no data at all")
    idx = distance_transform_edt(nodata, return_distances=False, return_indices=True)
    return z[tuple(idx)], nodata


def from_arrays(x_m: np.ndarray, y_m: np.ndarray, z_m: np.ndarray) -> Terrain:
    """Terrain from node coordinates (uniformly spaced) and elevations z[j, i]."""
    x0, y0, dx, dy, z = _check_grid(np.asarray(x_m, float), np.asarray(y_m, float), np.asarray(z_m, float), "terrain")
    return _with_derivs(x0, y0, dx, dy, z, math.nan)


def _with_derivs(x0: float, y0: float, dx: float, dy: float, z: np.ndarray, xb: float) -> Terrain:
    zf = np.ascontiguousarray(z.ravel(), dtype=float)
    derivs = core.dem_derivatives(nx=z.shape[1], ny=z.shape[0], dx=dx, dy=dy, z=zf)
    return Terrain(
        x0, y0, dx, dy, np.ascontiguousarray(z, dtype=float), xb, tuple(np.ascontiguousarray(d) for d in derivs)
    )


def _flume(spec: TerrainSpec) -> tuple:
    """The Cola et al. apparatus: incline (length along the bed) then a horizontal plane.

    x = 0 at the upper edge; the x spacing is adjusted (by < 1 %) so that the slope
    break falls on a node and the kink is represented exactly.
    """
    theta = math.radians(spec.incline_deg)
    xb = spec.incline_length_m * math.cos(theta)
    nb = max(1, round(xb / spec.grid_spacing_m))
    dx = xb / nb
    nx = nb + math.ceil(spec.runout_length_m / dx) + 1
    ny = max(2, round(spec.width_m / spec.grid_spacing_m) + 1)
    dy = spec.width_m / (ny - 1)
    x = np.arange(nx) * dx
    zrow = np.where(x < xb, (xb - x) * math.tan(theta), 0.0)
    return 0.0, spec.y0_m, dx, dy, np.tile(zrow, (ny, 1)), xb


def _plane(spec: TerrainSpec) -> tuple:
    """An inclined plane descending in +x: b = -(x - x0) tan(theta)."""
    theta = math.radians(spec.incline_deg)
    nx = max(2, round(spec.length_m / spec.grid_spacing_m) + 1)
    ny = max(2, round(spec.width_m / spec.grid_spacing_m) + 1)
    dx = spec.length_m / (nx - 1)
    dy = spec.width_m / (ny - 1)
    x = np.arange(nx) * dx
    return spec.x0_m, spec.y0_m, dx, dy, np.tile(-x * math.tan(theta), (ny, 1)), math.nan


def _read_dem(path: Path) -> tuple[float, float, float, float, np.ndarray, str]:
    """Read a GeoTIFF (.tif), an ESRI ASCII grid (.asc) or an .npz with x_m, y_m, z_m[j, i]; and the CRS (WKT)."""
    if not path.is_file():
        raise CaseError("terrain.file", f"no such DEM file: {path}")
    if path.suffix.lower() == ".npz":
        return (*_check_grid(*_read_npz(path), "terrain.file"), "")
    if path.suffix.lower() in (".tif", ".tiff", ".asc"):
        return _read_georaster(path)
    raise CaseError("terrain.file", f"unsupported DEM format {path.suffix!r}; use one of {', '.join(DEM_SUFFIXES)}")


def _read_npz(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """x_m, y_m, z_m of an .npz as float arrays; empty, garbage, object or string files are CaseErrors."""
    try:
        with np.load(path, allow_pickle=False) as data:
            if not hasattr(data, "files"):
                raise CaseError(
                    "terrain.file", f"{path.name} is a single array, not an .npz archive with x_m, y_m, z_m"
                )
            arrays = []
            for key in ("x_m", "y_m", "z_m"):
                if key not in data.files:
                    raise CaseError("terrain.file", f"{path.name} lacks the array {key!r} (needs x_m, y_m, z_m)")
                arr = data[key]
                if not (np.issubdtype(arr.dtype, np.floating) or np.issubdtype(arr.dtype, np.integer)):
                    raise CaseError("terrain.file", f"{path.name}: {key} must hold numbers, got dtype {arr.dtype}")
                arrays.append(arr.astype(float))
    except (ValueError, OSError, EOFError, zipfile.BadZipFile, KeyError) as exc:
        raise CaseError(
            "terrain.file",
            f"{path.name} is not a readable .npz archive of numbers "
            f"({type(exc).__name__}: {' '.join(str(exc).split())[:120]})",
        ) from None
    return arrays[0], arrays[1], arrays[2]


def _read_georaster(path: Path) -> tuple[float, float, float, float, np.ndarray, str]:
    """A GeoTIFF or ESRI ASCII DEM through rasterio (any orientation; pysph2d.georaster), and its CRS."""
    from .georaster import read_raster

    raster = read_raster(path, "terrain.file")
    g = raster.grid
    return g.x0, g.y0, g.dx, g.dy, raster.values, g.crs_wkt


def _check_grid(
    x: np.ndarray, y: np.ndarray, z: np.ndarray, where: str
) -> tuple[float, float, float, float, np.ndarray]:
    if x.ndim != 1 or y.ndim != 1 or z.shape != (y.size, x.size):
        raise CaseError(where, f"z_m must have shape (len(y_m), len(x_m)) = ({y.size}, {x.size}), got {z.shape}")
    if x.size < 2 or y.size < 2:
        raise CaseError(where, "the DEM needs at least 2 x 2 nodes")
    bad = np.argwhere(~np.isfinite(z))
    if bad.size:
        j, i = bad[0]
        raise CaseError(
            where,
            f"elevation is NaN/no-data at node (x={fmt_m(x[i])} m, y={fmt_m(y[j])} m); "
            f"{len(bad)} such nodes; every node must have a finite elevation",
        )
    for name, arr in (("x_m", x), ("y_m", y)):
        if not np.all(np.isfinite(arr)):
            raise CaseError(where, f"node coordinates {name} must be finite (found NaN or inf)")
    dx, dy = np.diff(x), np.diff(y)
    # uniform to 1e-9 of a step, or to the rounding of the coordinates themselves (UTM x ~ 5e5 m, 2 cm steps)
    tol_x = 1e-9 * dx[0] + 8 * np.finfo(float).eps * float(np.abs(x).max())
    tol_y = 1e-9 * dy[0] + 8 * np.finfo(float).eps * float(np.abs(y).max())
    if np.any(dx <= 0) or np.any(dy <= 0) or np.ptp(dx) > tol_x or np.ptp(dy) > tol_y:
        raise CaseError(where, "node coordinates must be increasing and uniformly spaced")
    return float(x[0]), float(y[0]), float(dx[0]), float(dy[0]), np.ascontiguousarray(z, float)
