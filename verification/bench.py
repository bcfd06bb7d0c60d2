"""Report section "Speed": shows the last `make bench` results (report/bench.json)
and never runs the benchmarks itself (they take minutes and want a quiet machine).

bench.json is a list of entries {name, n_particles, us_per_particle_step,
ratio_vs_numpy (Fortran step over the NumPy twin, same run), numpy_units,
ratio_vs_baseline, ...}; see tests/benchmarks/conftest.py.
"""

from __future__ import annotations

import html
import json
import time
from pathlib import Path
from typing import Any

from .report import Section

REPO_REPORT = Path(__file__).resolve().parent.parent / "report"
COLUMNS = (
    ("name", "benchmark"),
    ("n_particles", "N"),
    ("k", "k"),
    ("threads", "threads"),
    ("us_per_particle_step", "µs / particle / step"),
    ("ratio_vs_numpy", "× faster than NumPy twin"),
    ("ratio_vs_baseline", "vs stored baseline"),
    ("note", "note"),
)


def candidates(out_dir: Path) -> list[Path]:
    """Where bench.json is looked for: beside the report, then the repository's report/ (make bench)."""
    paths = [out_dir / "bench.json", REPO_REPORT / "bench.json"]
    return [p for i, p in enumerate(paths) if p.absolute() not in (q.absolute() for q in paths[:i])]


def load_entries(out_dir: Path) -> tuple[list[dict[str, Any]], Path | None]:
    """The first readable bench.json of `candidates`; a file that is not a list of entries is skipped."""
    for path in candidates(out_dir):
        if not path.is_file():
            continue
        try:
            entries = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            continue
        if isinstance(entries, list) and all(isinstance(e, dict) for e in entries):
            return entries, path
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
    rows = "".join("<tr>" + "".join(f"<td>{_cell(e.get(key))}</td>" for key, _ in COLUMNS) + "</tr>" for e in entries)
    return f"<table><tr>{head}</tr>{rows}</table>"


def build(out_dir: Path, quick: bool = False) -> Section:
    """The speed section from the last make bench (or how to make it)."""
    entries, path = load_entries(out_dir)
    if not entries:
        paths = [f"<code>{html.escape(str(p))}</code>" for p in candidates(out_dir)]
        looked = ("neither " if len(paths) > 1 else "") + " nor ".join(paths)
        return Section(
            "Speed",
            "<p>No benchmark results: " + looked + " exists (or holds a list of "
            "entries). Run <code>make bench</code> in the repository (a few minutes; a quiet "
            "machine helps): it writes report/bench.json and report/bench.md, and the next "
            "report shows them here. The report never runs the benchmarks itself.</p>",
            {"bench": None},
            anchor="bench",
        )
    written = time.strftime("%Y-%m-%d %H:%M", time.localtime(path.stat().st_mtime)) if path else "?"
    intro = (
        f"<p>From <code>{html.escape(str(path))}</code> (written {written}), made by <code>make bench</code> "
        f"(not re-run by this report; run it again to refresh). Times are the fastest of several rounds; "
        f"ratios are measured in the same run. "
        f"“vs stored baseline” compares the cost in units of the NumPy twin's step (10⁴ particles, k = 2) "
        f"with tests/benchmarks/baseline.json (&gt; 1: slower).</p>"
    )
    return Section("Speed", intro + table_html(entries), {"bench": entries}, anchor="bench")
