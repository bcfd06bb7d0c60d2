"""Particles to VTU for ParaView (meshio): one file per output time and a .pvd index of their times.

Each particle is a vertex at its plan position on the bed (x, y, z_bed; coordinates in the DEM's CRS,
float64), with its thickness, velocity, speed, volume, kernel radius and basal stress as point data.
The velocity is the particle's along the bed, (u, v, u b_x + v b_y) with the bed's slope (b_x, b_y)
under it, and the speed its length: the speed of series.csv's max_speed_m_s and of the hazard maps.
Particles removed off the DEM (terrain.on_leave = "remove") are left out of the files after they left.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING
from xml.sax.saxutils import quoteattr

import numpy as np

from .terrain import rise_rate, speed_along_bed

if TYPE_CHECKING:
    from .terrain import Terrain

VTU_DIR, VTU_STEM = "vtu", "particles"  # out/particles.pvd and out/vtu/particles_NNNN.vtu
POINT_FIELDS = ("h_m", "u_m_s", "v_m_s", "volume_m3", "radius_m", "tau_b_pa")


def write_vtu_series(
    snapshots: dict[str, np.ndarray], out_dir: str | Path, stem: str = VTU_STEM, terrain: Terrain | None = None
) -> list[Path]:
    """out_dir/STEM.pvd and out_dir/vtu/STEM_NNNN.vtu, one per snapshot time; returns the paths. The velocity
    follows the bed of `terrain` (the run's; without it the bed is taken as level: the plan velocity)."""
    import meshio

    out = Path(out_dir)
    (out / VTU_DIR).mkdir(parents=True, exist_ok=True)
    files, entries = [], []
    for k, t in enumerate(snapshots["time_s"]):
        keep = np.isfinite(snapshots["x_m"][k])
        pts = np.column_stack([snapshots["x_m"][k][keep], snapshots["y_m"][k][keep], snapshots["z_m"][k][keep]])
        data = {name: snapshots[name][k][keep] for name in POINT_FIELDS if name in snapshots}
        u, v = data["u_m_s"], data["v_m_s"]
        level = {"bx": np.zeros_like(u), "by": np.zeros_like(u)}
        bed = terrain.sample(pts[:, 0], pts[:, 1]) if terrain is not None and u.size else level
        data["velocity_m_s"] = np.column_stack([u, v, rise_rate(bed, u, v)])
        data["speed_m_s"] = speed_along_bed(bed, u, v)
        cells = [meshio.CellBlock("vertex", np.arange(pts.shape[0]).reshape(-1, 1))]
        name = f"{VTU_DIR}/{stem}_{k:04d}.vtu"
        meshio.write(out / name, meshio.Mesh(pts, cells, point_data=data), file_format="vtu")
        files.append(out / name)
        entries.append(f'    <DataSet timestep="{float(t):.9g}" part="0" file={quoteattr(name)}/>')
    pvd = out / f"{stem}.pvd"
    pvd.write_text(
        '<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1">\n  <Collection>\n'
        + "\n".join(entries)
        + "\n  </Collection>\n</VTKFile>\n",
        encoding="utf-8",
    )
    return [pvd, *files]
