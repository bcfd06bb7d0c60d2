"""Paper Fig. 11: tongue outlines (thickness = 1 mm, the observables' threshold) at several
instants, for A-W = 57 % and 67 %, in plan view.

One row per sample, one column per kernel-radius choice (variable, fixed), panels sized to the
flow's extent (equal axes), each titled with its own run; the slope break is drawn dashed and
named in the legend, which sits below the panels, off the outlines.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.lines import Line2D

from pysph2d.observables import thickness_field
from pysph2d.terrain import make_terrain

from .common import save_figure
from .paper_runs import Run

FILE = "paper_fig11_outlines.png"
TIMES_S = (0.0, 0.1, 0.2, 0.4, 1.0)
Y_HALF_M = 0.25  # the flume's half-width
PANEL_WIDTH_IN = 5.4


def title(run: Run) -> str:
    """The panel's title: sample, k, kernel radius and time step of the run it shows."""
    step = "adaptive dt" if run.time_step_s <= 0 else f"dt = {run.time_step_s:g} s"
    return f"{run.sample}: k = {run.k:g}, {run.smoothing} R, {step}, i = {run.spacing_m * 1000:g} mm"


def layout(runs: Sequence[Run]) -> tuple[list[str], list[str]]:
    """Rows (samples) and columns (smoothings) in the order the runs first name them."""
    rows = list(dict.fromkeys(r.sample for r in runs))
    cols = list(dict.fromkeys(r.smoothing for r in runs))
    return rows, cols


def plot(runs: Sequence[Run], out_dir: Path) -> str:
    """One panel per run (a failed run's panel says so); returns the file name."""
    rows, cols = layout(runs)
    ok = [r for r in runs if r.ok]
    x_max = max([0.5] + [float(r.result.snapshots["x_m"][-1].max()) + 0.05 for r in ok if r.result is not None])
    panel_h = PANEL_WIDTH_IN * (2 * Y_HALF_M) / x_max + 0.55  # equal axes plus the title
    fig, axes = plt.subplots(
        len(rows),
        len(cols),
        figsize=(PANEL_WIDTH_IN * len(cols) + 0.8, panel_h * len(rows) + 1.1),
        squeeze=False,
        sharex=True,
        sharey=True,
    )
    colours = plt.cm.viridis(np.linspace(0, 0.9, len(TIMES_S) + 1))
    slope_break = None
    for ax in axes.flat:
        ax.set_visible(False)
    for run in runs:
        ax = axes[rows.index(run.sample), cols.index(run.smoothing)]
        ax.set_visible(True)
        slope_break = _panel(ax, run, colours) if run.ok else slope_break
        if not run.ok:
            ax.text(
                0.5,
                0.5,
                f"failed at t = {run.failure_time_s:.2f} s",
                transform=ax.transAxes,
                ha="center",
                va="center",
                fontsize=9,
            )
        ax.set_xlim(0.0, x_max)
        ax.set_ylim(-Y_HALF_M, Y_HALF_M)
        ax.set_aspect("equal")
        ax.set_title(title(run), fontsize=9)
        ax.grid(alpha=0.25)
    for ax in axes[-1, :]:
        ax.set_xlabel("x (m, horizontal, downslope from the back wall)")
    for ax in axes[:, 0]:
        ax.set_ylabel("y (m)")
    handles = [Line2D([], [], color=c, lw=1.2) for c in colours]
    labels = [f"t ≈ {t:g} s" for t in TIMES_S] + ["end of the run"]
    if slope_break is not None:
        handles.append(Line2D([], [], color="k", ls="--", lw=0.8))
        labels.append(f"slope break at x = {slope_break:.3f} m: incline to the left, horizontal plane to the right")
    fig.legend(handles, labels, loc="lower center", ncol=4, fontsize=8, frameon=False)
    fig.suptitle("Tongue outlines, 1 mm thickness contour", fontsize=10)
    return save_figure(fig, out_dir, FILE, rect=(0.0, 0.6 / fig.get_figheight(), 1.0, 1.0))


def _panel(ax: plt.Axes, run: Run, colours: np.ndarray) -> float:
    """The outlines of one run at TIMES_S (nearest output) and at its end; returns the slope break x."""
    res = run.result
    assert res is not None
    case = res.case
    terrain = make_terrain(case.terrain)
    snap = res.snapshots
    times = snap["time_s"]
    picks = [int(np.argmin(np.abs(times - t))) for t in TIMES_S] + [len(times) - 1]
    for idx, colour in zip(picks, colours):
        f = thickness_field(
            snap["x_m"][idx],
            snap["y_m"][idx],
            snap["volume_m3"][idx],
            snap["radius_m"][idx],
            case.numerics.kernel,
            terrain,
            0.0025,
        )
        if np.nanmax(f.h) > case.output.thickness_threshold_m:
            ax.contour(f.x, f.y, f.h, levels=[case.output.thickness_threshold_m], colors=[colour], linewidths=1)
    ax.axvline(terrain.slope_break_x_m, color="k", ls="--", lw=0.8)
    return float(terrain.slope_break_x_m)
