"""Paper Fig. 10's legends: below their panels, clear of each other and inside the figure, with the labels
of the quick report's runs (two columns of them had run into the other panel's legend and off the page)."""

from __future__ import annotations

from io import BytesIO
from types import SimpleNamespace

import matplotlib
import numpy as np

from pysph2d.verification import cola, fig10_k_effect
from pysph2d.verification.paper_runs import Run

matplotlib.use("Agg")

LABELS = (  # (label, k, smoothing, final tip in m; None: failed at 0.77 s)
    ("k=0.5 fixed R, dt=0.006", 0.5, "fixed", None),
    ("k=0.5 fixed R, adaptive dt, 40 m run-out plane", 0.5, "fixed", 23.447),
    ("k=2 fixed R, dt=0.006", 2.0, "fixed", 1.234),
    ("k=10 fixed R, dt=0.006", 10.0, "fixed", 0.224),
    ("k=2 variable R, dt=0.006", 2.0, "variable", 0.201),
    ("k=2 variable R, adaptive dt", 2.0, "variable", 0.201),
    ("k=10 variable R, dt=0.006", 10.0, "variable", 0.218),
)


def _run(label: str, k: float, smoothing: str, tip_m: float | None) -> Run:
    run = Run(label, "A-W67", k, smoothing, 0.01, 0.006, cola.flume_case("A-W67", k, smoothing, 0.02))
    t = np.linspace(0.0, 3.0, 31)
    if tip_m is None:
        run.failure_time_s, run.partial = 0.77, (t[:8], np.linspace(0.0, 1.6, 8))
    else:
        run.result = SimpleNamespace(  # type: ignore[assignment]
            series={"time_s": t, "tip_m": np.minimum(t, tip_m)}, final_tip_m=tip_m, stop_time_s=16.5
        )
    return run


def _text_spans(fig) -> list[list[tuple[float, float]]]:
    """Each panel's legend texts as (x0, x1) in pixels, as drawn (the legend's own box can be stale)."""
    renderer = fig.canvas.get_renderer()
    return [
        [(e.x0, e.x1) for e in (t.get_window_extent(renderer) for t in ax.get_legend().get_texts())] for ax in fig.axes
    ]


def test_the_legends_are_clear_of_each_other_and_inside_the_figure():
    fig = fig10_k_effect.figure([_run(*spec) for spec in LABELS])
    fig.tight_layout()  # as save_figure lays it out
    fig.savefig(BytesIO(), dpi=110)  # as save_figure writes it
    left, right = _text_spans(fig)
    handle = 3 * 7 * fig.dpi / 72  # the line sample and its pad before each text, 3 em at 7 pt
    assert max(x1 for _, x1 in left) + handle < min(x0 for x0, _ in right)
    assert all(0 <= x0 and x1 <= fig.bbox.x1 for x0, x1 in left + right)  # nothing off the page
