"""The verification report: runs the ladder (and the report sections) and writes
report/index.html (self-contained, PNG figures beside it) and report/summary.json.

summary.json: {"rungs": [{name, passed, metrics, tolerances, ...}], <section keys>,
"provenance": {...}}. A failing rung is shown as failing, never hidden.
"""

from __future__ import annotations

import hashlib
import html
import importlib
import json
import math
import platform
import re
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pysph2d import progress

from . import registry
from .captions import figure_html
from .common import RungResult, write_json

# Report sections beyond the ladder, in page order: modules in verification/ with
# build(out_dir: Path, quick: bool) -> Section.
SECTIONS: tuple[str, ...] = ("paper", "against_measurements", "site_maps", "bench")


@dataclass
class Section:
    """A report section: HTML body, figures, and what it adds to summary.json."""

    title: str
    html: str
    summary: dict[str, Any] = field(default_factory=dict)
    anchor: str = ""  # the id the table of contents links to (default: the module's name)


def _log(text: str) -> None:
    """A progress line of the report (stderr, plain, also when it is not a terminal)."""
    print(text, file=sys.stderr, flush=True)


def _section_steps(module: Any, quick: bool) -> tuple[int | None, bool]:
    """(steps, upper bound?) a section announces, from its optional planned_steps(quick)."""
    planned = getattr(module, "planned_steps", None)
    return planned(quick) if planned else (None, False)


def build_report(out_dir: Path, quick: bool = False) -> dict[str, Any]:
    """Run every rung and section; write index.html and summary.json into out_dir.

    Prints a progress line (stderr) as each rung and section starts and ends, and for each step of a
    long section: which part, k of n, the time it took and the time since the report started."""
    out_dir.mkdir(parents=True, exist_ok=True)
    before = _stamps(out_dir)
    started = time.perf_counter()
    n_parts = len(registry.RUNGS) + len(SECTIONS)

    def since() -> str:
        return progress.elapsed_text(time.perf_counter() - started)

    rungs: list[RungResult] = []
    for k, name in enumerate(registry.RUNGS, 1):
        _log(f"[{k}/{n_parts}] rung {name}: started ({since()} since the report started)")
        t0 = time.perf_counter()
        res = registry.run_rung(name, quick=quick, out_dir=out_dir)
        res.metrics.setdefault("wall_time_s", time.perf_counter() - t0)
        print(res.summary_line(), flush=True)
        _log(
            f"[{k}/{n_parts}] rung {name}: {'PASS' if res.passed else 'FAIL'} in "
            f"{progress.elapsed_text(time.perf_counter() - t0)} ({since()} since the report started)"
        )
        rungs.append(res)
    sections = []
    for k, mod in enumerate(SECTIONS, len(registry.RUNGS) + 1):
        module = importlib.import_module(f"{__package__}.{mod}")
        steps, upper = _section_steps(module, quick)
        _log(
            f"[{k}/{n_parts}] section {mod}: started"
            + (f", {'up to ' if upper else ''}{steps} steps" if steps else "")
            + f" ({since()} since the report started)"
        )
        t0 = time.perf_counter()
        with progress.stage(f"section {mod}", steps, upper):
            sec = module.build(out_dir, quick)
        sec.anchor = sec.anchor or mod
        _log(
            f"[{k}/{n_parts}] section {mod}: done in {progress.elapsed_text(time.perf_counter() - t0)} "
            f"({since()} since the report started)"
        )
        sections.append(sec)
    prov = provenance(quick, time.perf_counter() - started)
    summary: dict[str, Any] = {"rungs": [r.to_json() for r in rungs]}
    for r in rungs:
        summary.update(r.summary)
    for sec in sections:
        summary.update(sec.summary)
    summary["provenance"] = prov
    write_json(out_dir / "summary.json", summary)
    page = render(rungs, sections, prov)
    (out_dir / "index.html").write_text(page)
    stale, changed = drop_stale(out_dir, before, page)
    if stale:
        print(f"removed the files of an earlier report that this one did not write ({_names(stale)})")
    if changed:
        print(f"kept the files of an earlier report that are no longer as it wrote them ({_names(changed)})")
    print(f"report written to {out_dir / 'index.html'}")
    return summary


MANIFEST = ".report_files.json"  # the files the last report wrote into its folder, with size and sha256 (drop_stale)
BENCH_FILES = ("bench.json", "bench.md")  # make bench's (tests/benchmarks/conftest.py), never a report's


def _names(files: list[str]) -> str:
    """A count and the first three names, for one line."""
    return f"{len(files)}: " + ", ".join(files[:3]) + (", ..." if len(files) > 3 else "")


def _stamps(out_dir: Path) -> dict[str, int]:
    """Every file under out_dir (relative path) with its modification time, ns."""
    return {p.relative_to(out_dir).as_posix(): p.stat().st_mtime_ns for p in out_dir.rglob("*") if p.is_file()}


def _content(path: Path) -> dict[str, Any]:
    """A file's size and sha256, as MANIFEST keeps them: a file with these bytes is the one the report wrote."""
    with path.open("rb") as fh:
        return {"size": path.stat().st_size, "sha256": hashlib.file_digest(fh, "sha256").hexdigest()}


def _earlier_files(out_dir: Path) -> dict[str, dict[str, Any]]:
    """The files the earlier report's MANIFEST lists, each with its size and sha256; an older MANIFEST (a
    list of names) records no content: {} for each, so none of its files is taken for the report's."""
    try:
        data = json.loads((out_dir / MANIFEST).read_text())
    except (OSError, ValueError):
        return {}
    if isinstance(data, list):
        return {k: {} for k in data if isinstance(k, str)}
    if isinstance(data, dict):
        return {k: v for k, v in data.items() if isinstance(v, dict)}
    return {}


def drop_stale(out_dir: Path, before: dict[str, int], page: str) -> tuple[list[str], list[str]]:
    """Remove the files an earlier report wrote (its MANIFEST) that this one neither wrote nor links to and
    that still hold the bytes it wrote, so a folder holds one report (a quick one over a full one kept the
    full one's figures beside it); files no report wrote (make bench's BENCH_FILES, a user's) stay, and so does
    a file the user edited or replaced since, but for a user's file changed while the report ran (taken for the
    report's). Writes this report's MANIFEST; returns (the files removed, the earlier report's files kept
    because their content changed)."""
    after = _stamps(out_dir)
    # a file changed while the report ran is taken for its own, but make bench's (run meanwhile) never is
    written = sorted(k for k, t in after.items() if before.get(k) != t and k not in (MANIFEST, *BENCH_FILES))
    earlier = _earlier_files(out_dir)
    kept = {k for k in after if k in written or Path(k).name in page}
    left = [k for k in earlier if k in after and k not in kept and before.get(k) == after[k]]
    stale = [k for k in left if earlier[k] and _content(out_dir / k) == earlier[k]]
    for k in stale:
        (out_dir / k).unlink()
    manifest = {k: _content(out_dir / k) for k in written}
    (out_dir / MANIFEST).write_text(json.dumps(manifest, indent=1, sort_keys=True) + "\n")
    return stale, [k for k in left if k not in stale]


def _fmt(v: float | None) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "n/a"
    return f"{v:.4g}"


def _tol_text(tol: dict[str, float]) -> str:
    return " and ".join((f"≤ {v:g}" if k == "max" else f"≥ {v:g}") for k, v in tol.items())


def failing_metrics(r: RungResult) -> list[str]:
    """The metrics of a rung that miss their tolerance, in the rung's order."""
    return [k for k in r.tolerances if not r.check(k)]


def headline_cell(r: RungResult) -> str:
    """The summary row's "error" cell: on a FAIL the failing metrics with their tolerances (the
    headline error may well pass), otherwise the rung's headline error metric."""
    esc = html.escape
    failing = failing_metrics(r)
    if failing:
        return "<br>".join(
            f"<b>{esc(k)} = {_fmt(r.metrics.get(k))}</b> (needs {_tol_text(r.tolerances[k])})" for k in failing
        )
    if not r.error_metric:
        return ""
    return f"{esc(r.error_metric)} = {_fmt(r.metrics.get(r.error_metric))}"


def _slug(text: str) -> str:
    return re.sub(r"[^a-z0-9]+", "-", html.unescape(re.sub(r"<[^>]+>", "", text)).lower()).strip("-") or "part"


def _with_subsection_ids(anchor: str, body: str) -> tuple[str, list[tuple[str, str]]]:
    """The section's <h3> headings given ids (anchor-slug) and listed as (id, heading HTML)."""
    found: list[tuple[str, str]] = []

    def name(m: re.Match[str]) -> str:
        sid = f"{anchor}-{_slug(m[1])}"
        while sid in (i for i, _ in found):
            sid += "-2"
        found.append((sid, m[1]))
        return f"<h3 id='{sid}'>{m[1]}</h3>"

    return re.sub(r"<h3>(.*?)</h3>", name, body), found


def resolution_text(rung_name: str, quick: bool) -> str:
    """The spacings a rung runs at (from its module's FULL_/QUICK_ constants), or "" when it has none."""
    try:
        module = registry.rung_module(rung_name)
    except Exception:  # noqa: BLE001 -- a made-up rung (tests) has no module
        return ""
    prefix = "QUICK" if quick else "FULL"
    for kind, noun in (("SPACINGS_M", "i"), ("CELLS_M", "grid cells")):
        values = getattr(module, f"{prefix}_{kind}", None)
        if values:
            return f"{noun} = {', '.join(f'{1000 * v:g}' for v in values)} mm"
    return ""


def _summary_sentence(rungs: list[RungResult], quick: bool) -> str:
    n_pass = sum(r.passed for r in rungs)
    failing = [r.name for r in rungs if not r.passed]
    what = (
        f"{n_pass} of {len(rungs)} rungs pass"
        + (f"; failing: {', '.join(html.escape(n) for n in failing)}" if failing else "")
        + ". "
    )
    if quick:
        what += (
            "<b>Quick resolution</b> (<code>--quick</code>): each rung ran at its own coarse spacings (the "
            "‘resolution’ column; those the tests use), not the full ones, and is judged by the tolerances "
            "its own code applies at that resolution (the ‘tolerance’ column). The paper and measurement "
            "sections also ran at coarser spacings and smaller fit budgets. "
        )
    else:
        what += "Full resolution: each rung at its full spacings (the ‘resolution’ column). "
    return what


def render(rungs: list[RungResult], sections: list[Section], prov: dict[str, Any]) -> str:
    """The HTML page: title, table of contents, summary, one part per rung and section, provenance."""
    esc = html.escape
    quick = bool(prov.get("quick"))
    rows = []
    for r in rungs:
        order = r.metrics.get(r.order_metric) if r.order_metric else None
        tols = "; ".join(f"{esc(k)} {_tol_text(t)}" for k, t in r.tolerances.items())
        status = '<td class="pass">PASS</td>' if r.passed else '<td class="fail">FAIL</td>'
        rows.append(
            f"<tr><td><a href='#{esc(r.name)}'>{esc(r.name)}</a></td><td>{esc(r.tests)}</td>"
            f"<td>{esc(resolution_text(r.name, quick) or 'one set-up, in its notes')}</td>"
            f"<td>{headline_cell(r)}</td><td>{_fmt(order)}</td><td>{tols}</td>{status}</tr>"
        )
    toc_rungs = "".join(
        f"<li><a href='#{esc(r.name)}'>{esc(r.name)}</a>: {'PASS' if r.passed else 'FAIL'}</li>" for r in rungs
    )
    section_parts, toc_sections = [], []
    for sec in sections:
        anchor = sec.anchor or _slug(sec.title)
        body_html, subs = _with_subsection_ids(anchor, sec.html)
        sub_list = (
            "<ol>" + "".join(f"<li><a href='#{sid}'>{head}</a></li>" for sid, head in subs) + "</ol>" if subs else ""
        )
        toc_sections.append(f"<li><a href='#{esc(anchor)}'>{esc(sec.title)}</a>{sub_list}</li>")
        section_parts.append(f"<h2 id='{esc(anchor)}'>{esc(sec.title)}</h2>{body_html}")
    toc = (
        "<nav id='contents'><h2>Contents</h2><ol><li><a href='#summary'>Summary</a></li>"
        f"<li><a href='#ladder'>The verification ladder</a><ol>{toc_rungs}</ol></li>"
        + "".join(toc_sections)
        + "<li><a href='#provenance'>Provenance</a></li></ol></nav>"
    )
    body = [
        "<h1>pysph2d verification report</h1>",
        f"<p>{_summary_sentence(rungs, quick)}Every number in the tables and the metrics below is computed by the "
        f"code in this repository at the commit given at the bottom, or quoted from the paper with its place; the "
        f"notes that explain a rung's design also quote numbers of the runs that led to it (its module "
        f"docstring), which are not recomputed here.</p>",
        toc,
        "<h2 id='summary'>Summary</h2><table><tr><th>rung</th><th>what it tests</th><th>resolution</th>"
        "<th>error (on a FAIL: the failing metrics)</th><th>order</th><th>tolerance</th><th>result</th></tr>"
        + "".join(rows)
        + "</table>",
        "<h2 id='ladder'>The verification ladder</h2><p>One part per rung, in the summary's order: what it "
        "tests, its set-up and findings, every metric with its tolerance, and its figures.</p>",
    ]
    for r in rungs:
        metric_rows = "".join(
            f"<tr><td>{esc(k)}</td><td>{_fmt(v)}</td><td>{_tol_text(r.tolerances[k]) if k in r.tolerances else ''}</td>"
            f"<td>{'' if k not in r.tolerances else ('pass' if r.check(k) else '<b>FAIL</b>')}</td></tr>"
            for k, v in r.metrics.items()
        )
        figs = "".join(figure_html(f) for f in r.figures)
        body.append(
            f"<h3 id='{esc(r.name)}'>Rung {esc(r.name)}: {'PASS' if r.passed else 'FAIL'}</h3>"
            f"<p><i>{esc(r.tests)}</i></p>{r.notes}<table><tr><th>metric</th><th>value</th>"
            f"<th>tolerance</th><th></th></tr>{metric_rows}</table>{figs}"
        )
    body += section_parts
    prov_rows = "".join(f"<tr><td>{esc(k)}</td><td><code>{esc(str(v))}</code></td></tr>" for k, v in prov.items())
    body.append(f"<h2 id='provenance'>Provenance</h2><table>{prov_rows}</table>")
    style = (
        "body{font-family:sans-serif;max-width:1100px;margin:auto;padding:1em;line-height:1.4}"
        "table{border-collapse:collapse;margin:0.5em 0}td,th{border:1px solid #ccc;padding:3px 8px;"
        "text-align:left;vertical-align:top}.pass{background:#d8f5d8}.fail{background:#f8d0d0;font-weight:bold}"
        "img{max-width:100%}code{font-size:90%}figure{margin:1em 0}"
        "figcaption{font-size:90%;color:#333;max-width:900px}nav ol{margin:0.2em 0}"
    )
    return (
        f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>pysph2d report</title>"
        f"<style>{style}</style></head><body>{''.join(body)}</body></html>\n"
    )


def _run(cmd: list[str]) -> str:
    try:
        return subprocess.run(
            cmd, capture_output=True, text=True, check=False, cwd=Path(__file__).resolve().parent.parent
        ).stdout.strip()
    except OSError:
        return "unavailable"


def provenance(quick: bool, wall_time_s: float) -> dict[str, Any]:
    """Git commit and state, compiler and flags, library versions, machine."""
    import matplotlib
    import numpy
    import scipy

    dirty = _run(["git", "status", "--porcelain", "--untracked-files=no"])
    gfortran = shutil.which("gfortran")
    return {
        "git_commit": _run(["git", "rev-parse", "HEAD"]) or "unknown",
        "git_dirty": bool(dirty),
        "compiler": (
            (_run([gfortran, "--version"]).splitlines() or ["unknown"])[0] if gfortran else "gfortran not found"
        ),
        "fortran_flags": "-O3 -funroll-loops -fno-finite-math-only, OpenMP when available (meson.build), "
        "buildtype=release",
        "python": sys.version.split()[0],
        "numpy": numpy.__version__,
        "scipy": scipy.__version__,
        "matplotlib": matplotlib.__version__,
        "platform": platform.platform(),
        "quick": quick,
        "wall_time_s": round(wall_time_s, 1),
        "generated": time.strftime("%Y-%m-%d %H:%M:%S %Z"),
    }
