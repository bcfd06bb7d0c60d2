"""What every rung returns, and small helpers shared by rungs and report sections."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")


@dataclass
class RungResult:
    """A verification rung's outcome: metrics, their tolerances, figures and a plain statement.

    tolerances maps a metric name to {"max": v} (metric must be <= v) or {"min": v}
    (metric must be >= v); a metric without a tolerance is reported only.
    """

    name: str
    tests: str  # what the rung tests, one line
    metrics: dict[str, float]
    tolerances: dict[str, dict[str, float]]
    figures: list[str] = field(default_factory=list)  # file names in the output directory
    notes: str = ""  # HTML paragraph(s): setup, why the tolerances, findings
    error_metric: str = ""  # the headline error shown in the summary table
    order_metric: str = ""  # the headline observed order, if any
    summary: dict[str, Any] = field(default_factory=dict)  # keys the rung adds to summary.json

    def check(self, key: str) -> bool:
        """Whether one metric meets its tolerance (NaN never does)."""
        value, tol = self.metrics.get(key, math.nan), self.tolerances[key]
        if not math.isfinite(value):
            return False
        return ("max" not in tol or value <= tol["max"]) and ("min" not in tol or value >= tol["min"])

    @property
    def passed(self) -> bool:
        return all(self.check(k) for k in self.tolerances)

    def summary_line(self) -> str:
        """One line: PASS or FAIL, then each judged metric with its tolerance (FAIL where it misses it)."""
        bits = [
            f"{k}={self.metrics[k]:.4g} ({_bound(self.tolerances[k])}{'' if self.check(k) else ', FAIL'})"
            for k in self.tolerances
        ]
        return f"{self.name:18s} {'PASS' if self.passed else 'FAIL'}  " + ", ".join(bits)

    def to_json(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "tests": self.tests,
            "passed": self.passed,
            "metrics": {k: _finite_or_none(v) for k, v in self.metrics.items()},
            "tolerances": self.tolerances,
            "figures": self.figures,
        }


def _bound(tol: dict[str, float]) -> str:
    """A tolerance as text: '<= 0.03', '>= 1.5' or 'in [0.5, 2]'."""
    if "max" in tol and "min" in tol:
        return f"in [{tol['min']:.4g}, {tol['max']:.4g}]"
    return f"<= {tol['max']:.4g}" if "max" in tol else f">= {tol['min']:.4g}"


def _finite_or_none(v: float) -> float | None:
    return float(v) if isinstance(v, (int, float)) and math.isfinite(v) else None


def observed_order(errors: list[float], spacings: list[float]) -> float:
    """Least-squares slope of log(error) against log(spacing)."""
    import numpy as np

    e, h = np.log(np.asarray(errors, float)), np.log(np.asarray(spacings, float))
    return float(np.polyfit(h, e, 1)[0])


def plot_profiles(ax: Any, times_s: Any, profiles: Any, spacing_m: float) -> list[Any]:
    """SPH profiles (solid, x100: cm) against the exact ones (dashed, same colour) at each time, with
    the legend; profiles yields (x, h_sph, h_exact, ...). Returns the line colours, for further panels."""
    colours = []
    for t, (x, h, he, *_) in zip(times_s, profiles):
        (line,) = ax.plot(x, h * 100, lw=1.5, label=f"SPH t = {t} s")
        ax.plot(x, he * 100, "--", color=line.get_color(), lw=1)
        colours.append(line.get_color())
    ax.legend(title=f"dashed: exact; i = {spacing_m * 1000:g} mm", fontsize=8)
    return colours


def save_figure(
    fig: Any, out_dir: Path, name: str, rect: tuple[float, float, float, float] = (0.0, 0.0, 1.0, 1.0)
) -> str:
    """Lay out (the axes inside rect, figure coordinates: room for a legend outside them), write
    out_dir/name as PNG, close the figure; returns the file name for RungResult.figures."""
    import matplotlib.pyplot as plt

    fig.tight_layout(rect=rect)
    fig.savefig(out_dir / name, dpi=110)
    plt.close(fig)
    return name


def write_json(path: Path, data: Any) -> None:
    path.write_text(json.dumps(data, indent=2, allow_nan=False))
