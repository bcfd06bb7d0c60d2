"""Paper Fig. 9: the terrain mesh of the flume and the initial particles in the release box.

Left: plan view of the DEM (every 5th grid line drawn) with the particles and the box walls.
Right: the box's triangular side in the bed-normal section (7 cm gate, 14 cm floor, 12.1 cm
free surface) with the particles' initial vertical depth.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from pysph2d.release import make_release
from pysph2d.terrain import make_terrain

from . import cola
from .common import save_figure

FILE = "paper_fig9_mesh.png"


def plot(out_dir: Path, spacing_m: float = cola.PAPER_SPACING_M) -> str:
    """Write the figure; returns its file name."""
    case = cola.flume_case(spacing_m=spacing_m)
    terrain = make_terrain(case.terrain)
    rel = make_release(case, terrain)
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(12, 4.2), gridspec_kw={"width_ratios": [2.2, 1]})
    xs = terrain.x0 + terrain.dx * np.arange(terrain.nx)
    ys = terrain.y0 + terrain.dy * np.arange(terrain.ny)
    for x in xs[::5]:
        ax.plot([x, x], [ys[0], ys[-1]], color="0.8", lw=0.4)
    for y in ys[::5]:
        ax.plot([xs[0], xs[-1]], [y, y], color="0.8", lw=0.4)
    ax.axvline(terrain.slope_break_x_m, color="k", ls="--", lw=0.8, label="slope break")
    ax.plot(rel.x, rel.y, "o", ms=1.2, color="tab:brown", label=f"{rel.x.size} particles, i = {spacing_m * 1000:g} mm")
    for w in rel.walls:
        ax.plot([w.x1_m, w.x2_m], [w.y1_m, w.y2_m], color="tab:blue", lw=1.5)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m, horizontal, downslope)")
    ax.set_ylabel("y (m)")
    ax.set_title(
        f"DEM {terrain.nx} x {terrain.ny} = {terrain.nx * terrain.ny} nodes "
        f"(dx = {terrain.dx * 100:.3f} cm, every 5th line)",
        fontsize=9,
    )
    ax.legend(fontsize=7, loc="upper right")
    wedge = cola.wedge_from_bed(case.release.gate_height_m, case.release.along_bed_length_m, case.release.box_width_m)
    gate = rel.front_x_m
    bed = terrain.sample(np.array([0.0, gate]), np.zeros(2))["b"]
    bx.fill([0.0, gate, gate], [bed[0], bed[1], bed[1] + wedge.gate_height_m], color="tab:brown", alpha=0.25)
    mid = np.abs(rel.y - rel.y[np.argmin(np.abs(rel.y))]) < 1e-9
    depth = rel.volume[mid] / (
        spacing_m * case.release.box_width_m / max(1, round(case.release.box_width_m / spacing_m))
    )
    bottom = terrain.sample(rel.x[mid], rel.y[mid])["b"]
    bx.vlines(rel.x[mid], bottom, bottom + depth, color="tab:brown", lw=1)
    bx.plot([0, gate], bed, "k-")
    bx.annotate(f"gate {wedge.gate_height_m * 100:g} cm", (gate, bed[1] + 0.035), fontsize=8)
    bx.annotate(f"floor on the bed {wedge.along_bed_m * 100:g} cm", (0.01, bed[1] + 0.012), fontsize=8, rotation=-27)
    bx.annotate(f"free surface {wedge.free_surface_m * 100:.2f} cm", (0.01, bed[1] + 0.073), fontsize=8)
    bx.set_title(
        f"box side: {wedge.area_m2 * 1e4:.2f} cm² x {wedge.box_width_m * 100:g} cm = {wedge.volume_m3 * 1e6:.1f} cm³",
        fontsize=9,
    )
    bx.set_aspect("equal")
    bx.set_xlabel("x (m)")
    bx.set_ylabel("z (m)")
    return save_figure(fig, out_dir, FILE)
