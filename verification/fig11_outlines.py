"""Paper Fig. 11: tongue outlines (thickness = 1 mm, the observables' threshold) at several
instants, for A-W = 57 % and 67 %, in plan view."""
from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from pysph2d.observables import thickness_field
from pysph2d.terrain import make_terrain

from .common import save_figure
from .paper_runs import Run

FILE = "paper_fig11_outlines.png"
TIMES_S = (0.0, 0.1, 0.2, 0.4, 1.0)


def plot(runs: Sequence[Run], out_dir: Path) -> str:
    """One panel per run (successful ones), outlines at TIMES_S and at the end; returns the file name."""
    runs = [r for r in runs if r.ok]
    fig, axes = plt.subplots(len(runs), 1, figsize=(10, 2.6 * len(runs)), squeeze=False)
    x_max = max(0.5, max(float(r.result.snapshots["x_m"][-1].max()) for r in runs) + 0.05)
    for ax, run in zip(axes[:, 0], runs):
        _panel(ax, run)
        ax.set_xlim(0.0, x_max)
    axes[-1, 0].set_xlabel("x (m, horizontal, downslope)")
    return save_figure(fig, out_dir, FILE)


def _panel(ax: plt.Axes, run: Run) -> None:
    res = run.result
    case = res.case
    terrain = make_terrain(case.terrain)
    snap = res.snapshots
    times = snap["time_s"]
    picks = sorted({int(np.argmin(np.abs(times - t))) for t in TIMES_S} | {len(times) - 1})
    colours = plt.cm.viridis(np.linspace(0, 0.9, len(picks)))
    for idx, colour in zip(picks, colours):
        f = thickness_field(snap["x_m"][idx], snap["y_m"][idx], snap["volume_m3"][idx], snap["radius_m"][idx],
                            case.numerics.kernel, terrain, 0.0025)
        ax.contour(f.x, f.y, f.h, levels=[case.output.thickness_threshold_m], colors=[colour], linewidths=1)
        ax.plot([], [], color=colour, label=f"t = {times[idx]:.2f} s")
    ax.axvline(terrain.slope_break_x_m, color="k", ls="--", lw=0.8)
    ax.set_ylim(-0.25, 0.25)
    ax.set_aspect("equal")
    ax.set_ylabel("y (m)")
    ax.set_title(run.label, fontsize=9)
    ax.legend(fontsize=7, loc="upper right", ncol=2)
