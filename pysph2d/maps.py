"""Hazard maps of a run on the DEM's own grid: peak thickness, speed and pressure, deposit, arrival time.

Every map is read from the SPH fields through the same kernel sums as the observables
(pysph2d.observables): the bed-normal thickness h on the DEM nodes, and the flow speed there as
the depth-weighted mean of the particles' speeds along the bed, v = sum V_j W_j s_j / sum V_j W_j.
After every step (simulate(case, peaks=True), what `pysph2d run` does for a DEM case: GeoClaw's fgmax)
or, from a finished Result, at each output time (its snapshots), a node is wet where
h > output.thickness_threshold_m:

    peak_thickness_m    max over time of h
    peak_speed_m_s      max over time of v where wet
    peak_pressure_pa    max over time of rho v^2 where wet (AvaFrame's ppr)
    deposit_thickness_m h at the end (0 beyond every particle's kernel radius; values below
                        output.thickness_threshold_m are kept as computed, as in the peak maps)
    arrival_time_s      the first time (step or output time) at which the node is wet (no data where never wet)

Nodes never wet hold 0 in the peak maps. The maps are written as GeoTIFF and ESRI ASCII in the
DEM's CRS (pysph2d.georaster), so GIS tools overlay them on the DEM they came from.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import core
from .case import Case
from .core import GridAxes
from .georaster import RasterGrid, write_raster
from .solver import Result, Simulation
from .terrain import Terrain, make_terrain, speed_along_bed

MAP_NAMES = ("peak_thickness_m", "peak_speed_m_s", "peak_pressure_pa", "deposit_thickness_m", "arrival_time_s")
MAP_FORMATS = (".tif", ".asc")


@dataclass(frozen=True)
class HazardMaps:
    """The five maps (ny, nx) on the DEM's nodes, rows south to north; arrival_time_s NaN where never wet."""

    grid: RasterGrid
    peak_thickness_m: np.ndarray
    peak_speed_m_s: np.ndarray
    peak_pressure_pa: np.ndarray
    deposit_thickness_m: np.ndarray
    arrival_time_s: np.ndarray
    threshold_m: float

    def layers(self) -> dict[str, np.ndarray]:
        return {name: getattr(self, name) for name in MAP_NAMES}

    @property
    def affected(self) -> np.ndarray:
        """Nodes wet at some output time (the impact area)."""
        return np.isfinite(self.arrival_time_s)


def terrain_grid(terrain: Terrain) -> RasterGrid:
    """The DEM's node grid and CRS."""
    return RasterGrid(terrain.x0, terrain.y0, terrain.dx, terrain.dy, terrain.nx, terrain.ny, terrain.crs_wkt)


def _window(terrain: Terrain, x: np.ndarray, y: np.ndarray, reach: float) -> tuple[slice, slice]:
    """The DEM nodes within `reach` of the particles' bounding box (column and row slices)."""
    i0 = max(0, int(np.floor((x.min() - reach - terrain.x0) / terrain.dx)))
    i1 = min(terrain.nx, int(np.ceil((x.max() + reach - terrain.x0) / terrain.dx)) + 1)
    j0 = max(0, int(np.floor((y.min() - reach - terrain.y0) / terrain.dy)))
    j1 = min(terrain.ny, int(np.ceil((y.max() + reach - terrain.y0) / terrain.dy)) + 1)
    return slice(j0, max(j1, j0 + 1)), slice(i0, max(i1, i0 + 1))


def fields_at(
    terrain: Terrain, snap: dict[str, np.ndarray], kernel: str
) -> tuple[tuple[slice, slice], np.ndarray, np.ndarray]:
    """(window, h, v) of one snapshot: bed-normal thickness and depth-weighted speed along the bed on
    the DEM nodes near the particles."""
    x, y, vol, rad = snap["x_m"], snap["y_m"], snap["volume_m3"], snap["radius_m"]
    keep = np.isfinite(x) & (vol > 0)  # a removed particle (on_leave = "remove") is NaN
    x, y, vol, rad = x[keep], y[keep], vol[keep], rad[keep]
    rows, cols = _window(terrain, x, y, float(rad.max()))
    axes = GridAxes(
        terrain.x0 + terrain.dx * np.arange(cols.start, cols.stop),
        terrain.y0 + terrain.dy * np.arange(rows.start, rows.stop),
    )
    speed = speed_along_bed(terrain.sample(x, y), snap["u_m_s"][keep], snap["v_m_s"][keep])
    f = core.map_fields_on_grid(
        x=x, y=y, volume=vol, weight=speed, radius=rad, kernel=kernel, grid=axes, dem=terrain.dem
    )  # fmt: skip
    with np.errstate(invalid="ignore", divide="ignore"):
        vbar = np.where(f.depth_m > 0, f.weighted_m / f.depth_m, 0.0)
    return (rows, cols), f.thickness_m, vbar


class PeakRecorder:
    """The maps sampled after every step of a run (simulate(case, peaks=True) calls update), as GeoClaw's
    fgmax does: peaks and arrival times at the step's resolution, the deposit at the last step."""

    def __init__(self, terrain: Terrain, case: Case) -> None:
        shape = (terrain.ny, terrain.nx)
        self.terrain, self.case = terrain, case
        self.peak_h, self.peak_v, self.peak_p, self.last_h = (np.zeros(shape) for _ in range(4))
        self.arrival = np.full(shape, np.nan)
        self.last_window: tuple[slice, slice] = (slice(0, 0), slice(0, 0))  # where last_h was written

    def update(self, sim: Simulation) -> None:
        """Fold the current state of the run into the maps."""
        snap = {"x_m": sim.x, "y_m": sim.y, "volume_m3": sim.volume, "radius_m": sim.radius, "u_m_s": sim.u,
                "v_m_s": sim.v}  # fmt: skip
        window, h, v = fields_at(self.terrain, snap, self.case.numerics.kernel)
        _fold(self, window, h, v, sim.t_s)

    def maps(self) -> HazardMaps:
        """The maps so far (deposit: the last state folded in)."""
        return _finish(self.terrain, self.case, self.peak_h, self.peak_v, self.peak_p, self.last_h, self.arrival)


def _fold(acc: PeakRecorder, window: tuple[slice, slice], h: np.ndarray, v: np.ndarray, t_s: float) -> None:
    """Fold one state's thickness h and speed v on a window into the peaks, arrival and last thickness, in
    place on the window's views (after every step: the whole grid is touched only to clear the last window)."""
    case = acc.case
    wet = h > case.output.thickness_threshold_m
    rho = case.material.density_kg_m3
    v_wet = np.where(wet, v, 0.0)
    np.maximum(acc.peak_h[window], h, out=acc.peak_h[window])
    np.maximum(acc.peak_v[window], v_wet, out=acc.peak_v[window])
    np.maximum(acc.peak_p[window], rho * v_wet * v_wet, out=acc.peak_p[window])
    arrival = acc.arrival[window]
    arrival[wet & np.isnan(arrival)] = t_s
    acc.last_h[acc.last_window] = 0.0
    acc.last_h[window] = h
    acc.last_window = window


def _finish(
    terrain: Terrain, case: Case, peak_h: np.ndarray, peak_v: np.ndarray, peak_p: np.ndarray, deposit: np.ndarray,
    arrival: np.ndarray,
) -> HazardMaps:  # fmt: skip
    """HazardMaps from the accumulated arrays (copies; the DEM's no-data nodes no data)."""
    h, v, p, d = (a.copy() for a in (peak_h, peak_v, peak_p, deposit))
    if terrain.nodata is not None:  # the DEM's no-data nodes stay no data in its maps
        for layer in (h, v, p, d):
            layer[terrain.nodata] = np.nan
    return HazardMaps(terrain_grid(terrain), h, v, p, d, arrival.copy(), case.output.thickness_threshold_m)


def hazard_maps(result: Result, terrain: Terrain | None = None) -> HazardMaps:
    """The five maps of a run: those sampled every step if it ran with simulate(..., peaks=True), else
    from its snapshots at every output time (simulate(..., snapshots="all")). A run that kept only its
    last snapshot has no peaks to read (they would be those of the last time): a ValueError."""
    if result.maps is not None:
        return result.maps
    case = result.case
    terrain = terrain or make_terrain(case.terrain, case.base_dir)
    snaps = result.snapshots
    if not snaps or snaps["time_s"].size < len(result.series.get("time_s", ())):
        raise ValueError(
            "the result kept particle snapshots at fewer times than its outputs: simulate with "
            "snapshots='all' or peaks=True for its hazard maps"
        )
    acc = PeakRecorder(terrain, case)
    times = snaps["time_s"]
    for k in range(times.size):
        snap = {key: snaps[key][k] for key in ("x_m", "y_m", "volume_m3", "radius_m", "u_m_s", "v_m_s")}
        window, h, v = fields_at(terrain, snap, case.numerics.kernel)
        _fold(acc, window, h, v, float(times[k]))
    return acc.maps()


def write_maps(maps: HazardMaps, out_dir: str | Path) -> list[Path]:
    """Each map as NAME.tif (GeoTIFF) and NAME.asc (ESRI ASCII, with its .prj when the DEM has a CRS),
    no data = -9999; the ESRI ASCII copies need the DEM's square cells and are skipped otherwise."""
    return write_layers(maps.grid, maps.layers(), out_dir)


def write_layers(grid: RasterGrid, layers: Mapping[str, np.ndarray], out_dir: str | Path) -> list[Path]:
    """Named layers (ny, nx) on one grid as NAME.tif and NAME.asc (as write_maps: the run's maps, and a
    sweep's per-cell maps, pysph2d.ensembles.maps)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    files = []
    square = abs(grid.dx - grid.dy) <= 1e-6 * grid.dx  # GeoTIFF steps are often float32-rounded
    for name, values in layers.items():
        for suffix in MAP_FORMATS:
            if suffix == ".asc" and not square:
                continue
            files.append(write_raster(out / f"{name}{suffix}", grid, values))
    return files
