"""Paper Fig. 3 from its eqs (1)-(2): Bingham yield stress and viscosity against solid concentration.

The paper's figure shows rheometer data (not in the text); this one draws the fitted laws over
the stated c_v range 20-35 %, shades the stated ranges (10-140 Pa, 0.002-0.08 Pa s), and marks
the two simulated samples for G_s = 2.65, 2.70, 2.75 (G_s is not given in the paper).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from pysph2d.materials import mud, viscosity_pa_s, yield_stress_pa

from . import cola
from .common import save_figure

FILE = "paper_fig3_rheology.png"


def plot(out_dir: Path) -> str:
    """Write the figure; returns its file name."""
    rheo = cola.paper()["rheology"]
    cv = np.linspace(0.18, 0.42, 200)
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    laws = (
        (yield_stress_pa, "tau_c_range_pa", "yield stress τc (Pa), eq. (1)"),
        (viscosity_pa_s, "mu_b_range_pa_s", "viscosity μb (Pa s), eq. (2)"),
    )
    lo_cv, hi_cv = (c / 100 for c in rheo["solid_concentration_range_percent"])
    for ax, (law, key, title) in zip(axes, laws):
        ax.semilogy(cv, [law(c) for c in cv], "k-", label="eq. fit")
        ax.axvspan(lo_cv, hi_cv, color="0.9", label="stated c_v range 20-35 %")
        ax.axhspan(*rheo[key], color="tab:blue", alpha=0.12, label=f"stated range {rheo[key][0]:g}-{rheo[key][1]:g}")
        for sample, colour in (("A-W57", "tab:red"), ("A-W67", "tab:green")):
            muds = [mud(cola.WATER_CONTENTS[sample], gs) for gs in cola.GS_RANGE]
            xs = [m.solid_fraction for m in muds]
            ys = [law(m.solid_fraction) for m in muds]
            ax.plot(xs, ys, "o-", color=colour, ms=4, label=f"{sample}, G_s 2.65-2.75")
        ax.set_xlabel("solid concentration c_v (fraction), eq. (3)")
        ax.set_title(title)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=7)
    return save_figure(fig, out_dir, FILE)
