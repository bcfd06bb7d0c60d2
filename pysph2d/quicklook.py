"""A run's quick-look PNG: hillshade of the DEM, the deposit thickness, the affected outline, the release
area and the run-out path, in the DEM's coordinates (what one looks at before opening a GIS)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .maps import HazardMaps
from .terrain import Terrain

QUICKLOOK_FILE = "quicklook.png"  # the name a run's quick-look is written under


def _rings(geometry: Any) -> list[np.ndarray]:
    """The outer rings of a (Multi)Polygon as (n, 2) arrays."""
    if geometry is None or geometry.is_empty:
        return []
    parts = geometry.geoms if geometry.geom_type == "MultiPolygon" else [geometry]
    return [np.asarray(p.exterior.coords) for p in parts]


def draw_hillshade(ax: Any, terrain: Terrain) -> None:
    """The DEM's hillshade on its cells (each node at its cell's centre), under what a figure draws on it;
    its no-data nodes blank (their filled elevations are no terrain: they drew as striped slopes)."""
    from matplotlib.colors import LightSource

    from .maps import terrain_grid

    # north-up rows, as LightSource takes an image (its azimuth 315: light from the north-west)
    shade = LightSource(azdeg=315, altdeg=45).hillshade(terrain.z[::-1], dx=terrain.dx, dy=terrain.dy)
    if terrain.nodata is not None:
        shade = np.ma.masked_where(terrain.nodata[::-1], shade)
    ax.imshow(shade, cmap="gray", extent=terrain_grid(terrain).extent, origin="upper", vmin=0, vmax=1)


def write_quicklook(
    path: str | Path, terrain: Terrain, maps: HazardMaps, release_outline: Any = None, run_path: Any = None,
    title: str = "",
) -> Path:  # fmt: skip
    """Draw the quick-look PNG at path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    g = maps.grid
    extent = g.extent
    aspect = (extent[3] - extent[2]) / (extent[1] - extent[0])
    fig, ax = plt.subplots(figsize=(8.0, max(3.0, min(10.0, 8.0 * aspect)) + 0.8))
    draw_hillshade(ax, terrain)
    dep = np.ma.masked_less_equal(maps.deposit_thickness_m, maps.threshold_m)
    im = ax.imshow(dep, cmap="viridis", extent=extent, origin="lower", alpha=0.85)
    fig.colorbar(im, ax=ax, shrink=0.8, label="deposit thickness (m)")
    if maps.affected.any():
        ax.contour(g.x, g.y, maps.affected.astype(float), levels=[0.5], colors="red", linewidths=1.0)
        ax.plot([], [], color="red", lw=1.0, label="affected area")
    for k, ring in enumerate(_rings(release_outline)):
        ax.plot(ring[:, 0], ring[:, 1], color="orange", lw=1.5, label="release" if k == 0 else None)
    if run_path is not None:
        xy = np.asarray(run_path.coords)
        ax.plot(xy[:, 0], xy[:, 1], "--", color="white", lw=1.0, label="run-out path")
    z = terrain.z if terrain.nodata is None else np.ma.masked_where(terrain.nodata, terrain.z)
    ax.contour(g.x, g.y, z, levels=12, colors="k", linewidths=0.3, alpha=0.5)
    ax.set_xlabel("x (m, DEM CRS)")
    ax.set_ylabel("y (m, DEM CRS)")
    ax.ticklabel_format(useOffset=False, style="plain")
    if ax.get_legend_handles_labels()[0]:  # a dry run with no release or path drawn has nothing to list
        ax.legend(loc="upper right", fontsize=8)
    ax.set_title(title or "deposit, affected area and release")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return Path(path)
