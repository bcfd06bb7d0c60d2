"""Pre-flight: the size of a case (particles, grids, outputs, memory) estimated before any work.

A spacing of 1e-5 m asks for 1e8 particles; an output interval of 1e-9 s for 1e9 snapshots. Such
cases are refused at once with one line (CaseError) instead of dying of MemoryError later. The
limit is numerics.memory_limit_mb, or half of this machine's memory when that key is 0.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

from .case import Case
from .errors import CaseError

BYTES_PER_PARTICLE = 400  # state, model arrays, cell lists and work arrays of the core
BYTES_PER_SNAPSHOT_VALUE = 80  # 10 float64 arrays per particle and output time
BYTES_PER_NODE = 80  # elevation and its 6 nodal derivatives, plus copies
BYTES_PER_GRID_CELL = 40  # thickness field, depth sum, wet mask
MAX_COUNT = 2.0**31 - 1  # the Fortran core counts with 32-bit integers


@dataclass(frozen=True)
class Estimate:
    """What a case will hold at once: counts and bytes."""

    particles: float
    terrain_nodes: float
    grid_cells: float
    outputs: float

    @property
    def bytes(self) -> float:
        return (
            self.particles * (BYTES_PER_PARTICLE + BYTES_PER_SNAPSHOT_VALUE * self.outputs)
            + self.terrain_nodes * BYTES_PER_NODE
            + self.grid_cells * BYTES_PER_GRID_CELL
        )


def machine_memory_bytes() -> float:
    """Physical memory of this machine (8 GB when the OS does not say)."""
    try:
        return float(os.sysconf("SC_PHYS_PAGES")) * float(os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return 8e9


def memory_limit_bytes(case: Case) -> tuple[float, str]:
    """The limit and how it was set."""
    mb = case.numerics.memory_limit_mb
    if mb > 0:
        return mb * 1e6, "numerics.memory_limit_mb"
    return 0.5 * machine_memory_bytes(), "half of this machine's memory; raise it with numerics.memory_limit_mb"


def _terrain_extent(case: Case) -> tuple[float, float, float]:
    """(length along x, width along y, number of nodes) of the terrain."""
    t = case.terrain
    if t.kind == "dem_file":
        from .terrain import make_terrain

        ter = make_terrain(t, case.base_dir)
        return ter.x1 - ter.x0, ter.y1 - ter.y0, float(ter.nx * ter.ny)
    if t.kind == "flume":
        length = t.incline_length_m * math.cos(math.radians(t.incline_deg)) + t.runout_length_m
    else:
        length = t.length_m
    nodes = (length / t.grid_spacing_m + 2.0) * (t.width_m / t.grid_spacing_m + 2.0)
    return length, t.width_m, nodes


def _lattice_points(case: Case) -> float:
    """Points of the release's lattice (before the empty ones are dropped)."""
    r, d = case.release, case.numerics.particle_spacing_m
    if r.kind == "box":
        return max(1.0, (r.x_max_m - r.x_min_m) / d) * max(1.0, (r.y_max_m - r.y_min_m) / d)
    if r.kind == "disc":
        return max(1.0, 2.0 * r.radius_m / d) ** 2
    if r.kind in ("polygon", "raster"):
        x0, y0, x1, y1 = _file_bounds(case)
        return max(1.0, (x1 - x0) / d) * max(1.0, (y1 - y0) / d)
    return max(1.0, r.along_bed_length_m / d) * max(1.0, r.box_width_m / d)


def _file_bounds(case: Case) -> tuple[float, float, float, float]:
    """The plan bounds of a polygon or raster release (read from its file; CaseErrors name release.file)."""
    return _release_file(case)[0]


def _release_file(case: Case) -> tuple[tuple[float, float, float, float], float]:
    """A polygon or raster release file's plan bounds and the largest thickness it gives a column (m), from
    one reading of the file (CaseErrors name release.file)."""
    from pathlib import Path

    import numpy as np

    r = case.release
    path = Path(case.base_dir) / r.file
    if r.kind == "raster":
        from .georaster import read_raster

        raster = read_raster(path, "release.file")
        g = raster.grid
        thickest = float(np.nanmax(np.where(np.isfinite(raster.values), raster.values, 0.0)))
        return (g.x0, g.y0, g.x0 + g.nx * g.dx, g.y0 + g.ny * g.dy), thickest
    import shapely

    from .polygons import feature_value, read_polygons

    feats = read_polygons(path, "release.file")
    bounds = tuple(shapely.union_all([f.geometry for f in feats]).bounds)
    if not r.thickness_attribute:
        return bounds, r.thickness_m
    key = r.thickness_attribute
    thickest = max(feature_value(f, key, "release.thickness_attribute", path.name) for f in feats)
    return bounds, thickest


def _release_thickest(case: Case) -> tuple[float, float] | None:
    """(the thickest column's thickness, the narrower side of the release's plan extent), m, from the case and
    its release file (a reservoir's depth needs the terrain: None)."""
    r = case.release
    if r.kind in ("box", "disc") and not math.isfinite(r.thickness_m):
        return None
    if r.kind == "box":
        return r.thickness_m, min(r.x_max_m - r.x_min_m, r.y_max_m - r.y_min_m)
    if r.kind == "disc":
        return r.thickness_m, 2.0 * r.radius_m
    if r.kind == "wedge":
        return r.gate_height_m, min(r.along_bed_length_m, r.box_width_m)
    (x0, y0, x1, y1), thickest = _release_file(case)
    return thickest, min(x1 - x0, y1 - y0)


def release_note(case: Case) -> str | None:
    """A note when the release is thicker than it is wide: the depth-integrated equations hold for a layer much
    thinner than its extent, and such a thickness is most often one in mm or cm given in m."""
    found = _release_thickest(case)
    if found is None or not found[1] > 0.0 or found[0] <= found[1]:
        return None
    h, w = found
    return (
        f"note: the release is up to {h:.4g} m thick on an extent {w:.4g} m across ({h / w:.3g} times thicker than "
        f"wide); the depth-integrated model holds for a layer much thinner than it is wide: is a thickness in "
        f"mm or cm given in m?"
    )


def estimate(case: Case) -> Estimate:
    """Particles, terrain nodes, output-grid cells and output times of a case."""
    nm, out = case.numerics, case.output
    length, width, nodes = _terrain_extent(case)
    support = 2.0 * nm.smoothing_ratio * nm.particle_spacing_m
    spacing = out.grid_spacing_m or 0.5 * min(nm.particle_spacing_m, 0.5 * support)
    cells = ((length + 2.0 * support) / spacing + 2.0) * ((width + 2.0 * support) / spacing + 2.0)
    return Estimate(_lattice_points(case), nodes, cells, nm.end_time_s / out.interval_s + 2.0)


def _gb(n_bytes: float) -> str:
    return f"{n_bytes / 1e9:.3g} GB"


def _grid_key(case: Case) -> str:
    """The key that sets the output grid (the particle spacing when it is automatic)."""
    return "output.grid_spacing_m" if case.output.grid_spacing_m else "numerics.particle_spacing_m"


def check_resources(case: Case) -> Estimate:
    """Refuse a case whose particles, grids or outputs cannot be held (CaseError naming the key)."""
    est = estimate(case)
    parts = (
        (est.particles, "particles", "numerics.particle_spacing_m", est.particles * BYTES_PER_PARTICLE),
        (est.terrain_nodes, "terrain nodes", "terrain.grid_spacing_m", est.terrain_nodes * BYTES_PER_NODE),
        (est.grid_cells, "output-grid cells", _grid_key(case), est.grid_cells * BYTES_PER_GRID_CELL),
        (est.outputs, "output times", "output.interval_s", est.particles * BYTES_PER_SNAPSHOT_VALUE * est.outputs),
    )
    for count, noun, key, _ in parts:
        if count > MAX_COUNT:
            raise CaseError(
                key, f"asks for {count:.3g} {noun}, above the {MAX_COUNT:.3g} the core can count; coarsen it"
            )
    limit, how = memory_limit_bytes(case)
    if est.bytes > limit:
        key = max(parts, key=lambda p: p[3])[2]
        raise CaseError(
            key,
            f"the case needs about {_gb(est.bytes)} ({est.particles:.3g} particles, "
            f"{est.terrain_nodes:.3g} terrain nodes, {est.grid_cells:.3g} output-grid cells, "
            f"{est.outputs:.3g} output times), above the limit {_gb(limit)} ({how})",
        )
    return est


def input_files(case_path: str | Path, case: Case) -> list[Path]:
    """The files a run reads: the case file, its DEM file and its effects' plug-in files."""
    files = [Path(case_path)]
    if case.terrain.kind == "dem_file":
        files.append(Path(case.base_dir) / case.terrain.file)
    if case.release.kind in ("polygon", "raster"):
        files.append(Path(case.base_dir) / case.release.file)
    if case.output.path_file:
        files.append(Path(case.base_dir) / case.output.path_file)
    files += [Path(case.base_dir) / e.plugin for e in case.effects if e.plugin]
    return files
