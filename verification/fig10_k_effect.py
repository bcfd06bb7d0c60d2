"""Paper Fig. 10: tip displacement against time for k = 0.5, 2 and 10 (A-W = 67 %).

Two panels: the kernel radius fixed at R = k i (the paper's h' = k i read literally) and
the code's default variable R = k sqrt(V/H). k = 0.5 exists only with a fixed R. A run
that blew up or left the flume ends with a cross at that time; the k = 0.5 runs on their long run-out
plane (paper.K05_RUNOUT_M) leave the frame, their legend gives where and when they stop. Drawn from the paper: the
experimental maximum 77.2 cm and its SPH k = 2 value 84 cm, both stopping at about 2 s.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib.pyplot as plt
from matplotlib.figure import Figure

from . import cola
from .common import save_figure
from .paper_runs import Run

FILE = "paper_fig10_k_effect.png"
FRAME_S, FRAME_CM = 3.2, 250.0  # the flume's frame: the k = 0.5 runs on their long plane leave it (legend says)


def plot(runs: Sequence[Run], out_dir: Path) -> str:
    """Write the figure; runs are split into panels by their smoothing; returns the file name."""
    return save_figure(figure(runs), out_dir, FILE)


def figure(runs: Sequence[Run], ncol: int = 1) -> Figure:
    """The two panels, each with its legend below it in ncol columns (two ran into each other)."""
    ref = cola.paper()
    fig, axes = plt.subplots(1, 2, figsize=(11, 6.4), sharey=True)
    for ax, smoothing in zip(axes, ("fixed", "variable")):
        for run in (r for r in runs if r.smoothing == smoothing):
            _curve(ax, run)
        ax.plot(
            [2.0],
            [ref["sph_A_W67"]["max_tip_displacement_k2_m"] * 100],
            "k*",
            ms=10,
            label="paper SPH k = 2: 84 cm, stop ~2 s",
        )
        ax.axhline(
            ref["experiment_A_W67"]["max_tip_displacement_m"] * 100,
            color="k",
            ls="--",
            lw=1,
            label="experiment: 77.2 cm",
        )
        ax.set_title(
            f"kernel radius {'fixed, R = k i' if smoothing == 'fixed' else 'variable, R = k sqrt(V/H)'}", fontsize=9
        )
        ax.set_xlabel("time (s)")
        ax.grid(alpha=0.3)
        ax.set_xlim(0.0, FRAME_S)
        ax.set_ylim(0.0, FRAME_CM)
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=ncol, frameon=False)  # off the data
    axes[0].set_ylabel("tip displacement from the gate (cm)")
    return fig


def _curve(ax: plt.Axes, run: Run) -> None:
    if run.ok:
        s = run.result.series
        tip = run.result.final_tip_m
        off = (
            f"\n(off the frame: rests at {tip:.1f} m, {run.result.stop_time_s:.1f} s)"
            if tip * 100 > FRAME_CM or s["time_s"][-1] > FRAME_S
            else ""
        )
        ax.plot(s["time_s"], s["tip_m"] * 100, label=run.label + off)
        return
    if run.partial is not None and run.partial[1].size:
        t, tip = run.partial
        (line,) = ax.plot(t, tip * 100, label=f"{run.label} (until it fails at {run.failure_time_s:.2f} s)")
        ax.plot([t[-1]], [tip[-1] * 100], "x", ms=8, color=line.get_color())
        return
    ax.plot([run.failure_time_s], [0.0], "x", ms=8, label=f"{run.label}: failed at {run.failure_time_s:.2f} s")
