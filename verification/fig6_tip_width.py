"""Paper Fig. 6-like: tip displacement and tongue width against time (A-W = 67 %).

The experimental curves are not in the text; drawn are the values the text states: the
maximum tip displacement 77.2 cm, the stop "in about 1 s" / "about 2 s", and the width
growing "from 15 to 24-25 cm".
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib.pyplot as plt

from . import cola
from .common import save_figure
from .paper_runs import Run

FILE = "paper_fig6_tip_width.png"


def plot(runs: Sequence[Run], out_dir: Path) -> str:
    """Write the figure for the given (successful) runs; returns its file name."""
    exp = cola.paper()["experiment_A_W67"]
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 5.2))
    for run in runs:
        if not run.ok:
            continue
        s = run.result.series
        ax.plot(s["time_s"], s["tip_m"] * 100, label=run.label)
        bx.plot(s["time_s"], s["width_m"] * 100, label=run.label)
    ax.axhline(exp["max_tip_displacement_m"] * 100, color="k", ls="--", lw=1, label="experiment: max 77.2 cm")
    ax.axvspan(*exp["stop_time_s"], color="0.9", label="experiment stops 'in about 1 s' ... '2 s'")
    bx.axhline(exp["width_initial_m"] * 100, color="k", ls=":", lw=1, label="experiment: from 15 cm")
    bx.axhspan(
        exp["width_final_m"][0] * 100, exp["width_final_m"][1] * 100, color="0.85", label="experiment: to 24-25 cm"
    )
    ax.set_ylabel("tip displacement from the gate (cm, along the bed)")
    bx.set_ylabel("tongue width (cm)")
    for a in (ax, bx):
        a.set_xlabel("time (s)")
        a.grid(alpha=0.3)
        a.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=2, frameon=False)  # off the data
    fig.suptitle("A-W = 67 %: this code against the values the paper's text gives", fontsize=10)
    return save_figure(fig, out_dir, FILE)
