"""The verification report: runs the ladder (and the report sections) and writes
report/index.html (self-contained, PNG figures beside it) and report/summary.json.

summary.json: {"rungs": [{name, passed, metrics, tolerances, ...}], <section keys>,
"provenance": {...}}. A failing rung is shown as failing, never hidden.
"""
from __future__ import annotations

import html
import importlib
import math
import platform
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from . import registry
from .common import RungResult, write_json

# Report sections beyond the ladder, in page order: modules in verification/ with
# build(out_dir: Path, quick: bool) -> Section.
SECTIONS: tuple[str, ...] = ("paper", "measurements", "bench")


@dataclass
class Section:
    """A report section: HTML body, figures, and what it adds to summary.json."""
    title: str
    html: str
    summary: dict[str, Any] = field(default_factory=dict)


def build_report(out_dir: Path, quick: bool = False) -> dict[str, Any]:
    """Run every rung and section; write index.html and summary.json into out_dir."""
    out_dir.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    rungs: list[RungResult] = []
    for name in registry.RUNGS:
        t0 = time.perf_counter()
        res = registry.rung_module(name).run(quick=quick, out_dir=out_dir)
        res.metrics.setdefault("wall_time_s", time.perf_counter() - t0)
        print(res.summary_line(), flush=True)
        rungs.append(res)
    sections = []
    for mod in SECTIONS:
        t0 = time.perf_counter()
        sec = importlib.import_module(f"{__package__}.{mod}").build(out_dir, quick)
        print(f"section {mod}: {time.perf_counter() - t0:.1f} s", flush=True)
        sections.append(sec)
    prov = provenance(quick, time.perf_counter() - started)
    summary: dict[str, Any] = {"rungs": [r.to_json() for r in rungs]}
    for r in rungs:
        summary.update(r.summary)
    for sec in sections:
        summary.update(sec.summary)
    summary["provenance"] = prov
    write_json(out_dir / "summary.json", summary)
    (out_dir / "index.html").write_text(render(rungs, sections, prov))
    print(f"report written to {out_dir / 'index.html'}")
    return summary


def _fmt(v: float | None) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "n/a"
    return f"{v:.4g}"


def _tol_text(tol: dict[str, float]) -> str:
    return " and ".join((f"≤ {v:g}" if k == "max" else f"≥ {v:g}") for k, v in tol.items())


def render(rungs: list[RungResult], sections: list[Section], prov: dict[str, Any]) -> str:
    """The HTML page."""
    esc = html.escape
    rows = []
    for r in rungs:
        err = r.metrics.get(r.error_metric) if r.error_metric else None
        order = r.metrics.get(r.order_metric) if r.order_metric else None
        tols = "; ".join(f"{esc(k)} {_tol_text(t)}" for k, t in r.tolerances.items())
        status = '<td class="pass">PASS</td>' if r.passed else '<td class="fail">FAIL</td>'
        rows.append(f"<tr><td><a href='#{esc(r.name)}'>{esc(r.name)}</a></td><td>{esc(r.tests)}</td>"
                    f"<td>{esc(r.error_metric)} = {_fmt(err)}</td><td>{_fmt(order)}</td><td>{tols}</td>{status}</tr>")
    body = ["<h1>pysph2d verification report</h1>",
            f"<p>{sum(r.passed for r in rungs)} of {len(rungs)} rungs pass"
            f"{' (quick resolution)' if prov.get('quick') else ''}. Every number below is computed by the "
            f"code in this repository at the commit given at the bottom, or quoted from the paper with its place.</p>",
            "<h2>Summary</h2><table><tr><th>rung</th><th>what it tests</th><th>error</th><th>order</th>"
            "<th>tolerance</th><th>result</th></tr>" + "".join(rows) + "</table>"]
    for r in rungs:
        metric_rows = "".join(
            f"<tr><td>{esc(k)}</td><td>{_fmt(v)}</td><td>{_tol_text(r.tolerances[k]) if k in r.tolerances else ''}</td>"
            f"<td>{'' if k not in r.tolerances else ('pass' if r.check(k) else '<b>FAIL</b>')}</td></tr>"
            for k, v in r.metrics.items())
        figs = "".join(f"<figure><img src='{esc(f)}' alt='{esc(f)}'></figure>" for f in r.figures)
        body.append(f"<h2 id='{esc(r.name)}'>Rung {esc(r.name)}: {'PASS' if r.passed else 'FAIL'}</h2>"
                    f"<p><i>{esc(r.tests)}</i></p>{r.notes}<table><tr><th>metric</th><th>value</th>"
                    f"<th>tolerance</th><th></th></tr>{metric_rows}</table>{figs}")
    for sec in sections:
        body.append(f"<h2>{esc(sec.title)}</h2>{sec.html}")
    prov_rows = "".join(f"<tr><td>{esc(k)}</td><td><code>{esc(str(v))}</code></td></tr>" for k, v in prov.items())
    body.append(f"<h2>Provenance</h2><table>{prov_rows}</table>")
    style = ("body{font-family:sans-serif;max-width:1100px;margin:auto;padding:1em;line-height:1.4}"
             "table{border-collapse:collapse;margin:0.5em 0}td,th{border:1px solid #ccc;padding:3px 8px;"
             "text-align:left;vertical-align:top}.pass{background:#d8f5d8}.fail{background:#f8d0d0;font-weight:bold}"
             "img{max-width:100%}code{font-size:90%}")
    return (f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>pysph2d report</title>"
            f"<style>{style}</style></head><body>{''.join(body)}</body></html>\n")


def _run(cmd: list[str]) -> str:
    try:
        return subprocess.run(cmd, capture_output=True, text=True, check=False,
                              cwd=Path(__file__).resolve().parent.parent).stdout.strip()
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
        "compiler": (_run([gfortran, "--version"]).splitlines() or ["unknown"])[0] if gfortran else "gfortran not found",
        "fortran_flags": "-O3 -funroll-loops -fno-finite-math-only, OpenMP when available (meson.build), "
                         "buildtype=release",
        "python": sys.version.split()[0], "numpy": numpy.__version__, "scipy": scipy.__version__,
        "matplotlib": matplotlib.__version__, "platform": platform.platform(),
        "quick": quick, "wall_time_s": round(wall_time_s, 1),
        "generated": time.strftime("%Y-%m-%d %H:%M:%S %Z"),
    }
