"""Report section "Speed": shows the last `make bench` results (report/bench.json)
and never runs the benchmarks itself (they take minutes and want a quiet machine).

bench.json is a list of entries {name, n_particles, us_per_particle_step,
ratio_vs_numpy (Fortran step over the NumPy twin, same run), numpy_units,
ratio_vs_baseline, ...}; see tests/benchmarks/conftest.py.
"""
from __future__ import annotations

import html
import json
from pathlib import Path
from typing import Any

from .report import Section

REPO_REPORT = Path(__file__).resolve().parent.parent / "report"
COLUMNS = (("name", "benchmark"), ("n_particles", "N"), ("k", "k"), ("threads", "threads"),
           ("us_per_particle_step", "µs / particle / step"), ("ratio_vs_numpy", "× faster than NumPy twin"),
           ("ratio_vs_baseline", "vs stored baseline"), ("note", "note"))


def load_entries(out_dir: Path) -> tuple[list[dict[str, Any]], Path | None]:
    """The bench.json beside the report, else the repository's report/bench.json."""
    for path in (out_dir / "bench.json", REPO_REPORT / "bench.json"):
        if path.is_file():
            return json.loads(path.read_text()), path
    return [], None


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return f"{value:.4g}"
    return html.escape(str(value))


def table_html(entries: list[dict[str, Any]]) -> str:
    """One row per benchmark entry."""
    head = "".join(f"<th>{html.escape(title)}</th>" for _, title in COLUMNS)
    rows = "".join("<tr>" + "".join(f"<td>{_cell(e.get(key))}</td>" for key, _ in COLUMNS) + "</tr>"
                   for e in entries)
    return f"<table><tr>{head}</tr>{rows}</table>"


def build(out_dir: Path, quick: bool = False) -> Section:
    """The speed section from the last make bench (or a pointer to it)."""
    entries, path = load_entries(out_dir)
    if not entries:
        return Section("Speed", "<p>No benchmark results yet: run <code>make bench</code> (it writes "
                                "report/bench.json and report/bench.md; this report does not run it).</p>",
                       {"bench": None})
    intro = (f"<p>From <code>{html.escape(str(path))}</code>, written by <code>make bench</code> (not re-run by "
             f"this report). Times are the fastest of several rounds; ratios are measured in the same run. "
             f"“vs stored baseline” compares the cost in units of the NumPy twin's step (10⁴ particles, k = 2) "
             f"with tests/benchmarks/baseline.json (&gt; 1: slower).</p>")
    return Section("Speed", intro + table_html(entries), {"bench": entries})
