"""Report section "Real terrain": the example site (examples/valley.toml) run as `pysph2d run` runs it,
its hazard maps, and the model against the site's measurement set (compare and, at full resolution,
diagnose through pysph2d.site_compare).

The set is SPH-made (examples/valley/make_valley.py, a run at a finer spacing with a hidden effect,
examples/valley/measurements/truth.json): it shows the workflow and that the comparison can tell the
effect, it is no check of the model against nature.
"""

from __future__ import annotations

import html
import json
from pathlib import Path
from typing import Any

from .captions import figure_html
from .report import Section

ROOT = Path(__file__).resolve().parent.parent
CASE = ROOT / "examples" / "valley.toml"
SET = ROOT / "examples" / "valley" / "measurements" / "measurements.toml"
CONTROL = ROOT / "examples" / "valley" / "measurements_control" / "measurements.toml"


def planned_steps(quick: bool) -> tuple[int, bool]:
    return (3 if quick else 5), False


def _row(cells: list[str]) -> str:
    return "<tr>" + "".join(f"<td>{c}</td>" for c in cells) + "</tr>"


def _run_site(out: Path) -> tuple[dict[str, Any], list[str]]:
    """Run the case and write its outputs (maps, quick-look, site.json) into out/site_run."""
    from pysph2d.case import load_case
    from pysph2d.output import write_result
    from pysph2d.solver import simulate

    result = simulate(load_case(CASE), peaks=True)
    run_dir = write_result(result, out / "site_run")
    site = json.loads((run_dir / "site.json").read_text())
    files = sorted(p.name for p in run_dir.iterdir() if p.suffix in (".tif", ".asc"))
    return site, files


def build(out_dir: Path, quick: bool = False) -> Section:
    """Run the example site, draw its quick-look, compare it with its set (and diagnose at full resolution)."""
    import shutil

    from pysph2d.effects import make_effect
    from pysph2d.measurements import load_measurements
    from pysph2d.progress import step
    from pysph2d.site_compare import SITE_CANDIDATES, compare_site, diagnose_site, plot_site_comparison

    site, files = _run_site(out_dir)
    step("example site run")
    from pysph2d.quicklook import QUICKLOOK_FILE

    shutil.copy(out_dir / "site_run" / QUICKLOOK_FILE, out_dir / "site_quicklook.png")
    mset = load_measurements(SET)
    truth = json.loads((SET.parent / "truth.json").read_text())["effect"]
    hidden = make_effect(truth["name"], **{k: v for k, v in truth.items() if k != "name"})
    comps = [("model", compare_site(mset)), (f"model + {hidden.describe()}", compare_site(mset, [hidden]))]
    step("compare, base and with the hidden effect")
    plot_site_comparison(comps, out_dir, "site")
    step("figures")
    diag = control = None
    if not quick:
        diag = diagnose_site(mset, SITE_CANDIDATES)
        step("diagnose")
        control = diagnose_site(load_measurements(CONTROL), SITE_CANDIDATES)
        step("diagnose the control set")
    obs_rows = "".join(
        _row([html.escape(k), "–" if v is None else f"{v:.6g}"]) for k, v in site.items() if not isinstance(v, list)
    )
    term_rows = ""
    for label, c in comps:
        for t in c.terms:
            j = t.to_json()
            term_rows += _row(
                [html.escape(label), j["name"], f"{t.value:.4g} {j['unit']}", f"{t.sigma:g}", f"{t.z:+.3g}"]
            )
        term_rows += _row([html.escape(label), "<b>chi2</b>", f"{c.chi2:.3g}", "", ""])
    body = (
        "<p><code>pysph2d run examples/valley.toml</code>: a synthetic valley DEM (GeoTIFF, EPSG:32633, 5 m "
        "nodes), two release polygons with a thickness attribute (GeoJSON), Bingham mud; built by "
        "<code>examples/valley/make_valley.py</code>. Every DEM run writes the five maps as GeoTIFF and ESRI "
        f"ASCII on the DEM's grid and CRS ({html.escape(', '.join(files))}), site.json, a quick-look PNG and "
        "the particles as VTU with a .pvd index.</p>"
        + figure_html("site_quicklook.png")
        + "<table><tr><th>site observable</th><th>value (SI)</th></tr>"
        + obs_rows
        + "</table>"
        + "<p>The measurement set (an outline, a deposit-thickness raster with 5 cm noise, the affected area and "
        "the run-out along the thalweg) was made by pysph2d at a finer spacing with a hidden "
        f"{html.escape(truth['name'])} "
        "(truth.json). Misfit terms, z = value / sigma:</p>"
        + "<table><tr><th>run</th><th>term</th><th>value</th><th>sigma</th><th>z</th></tr>"
        + term_rows
        + "</table>"
        + figure_html("site_site.png")
    )
    summary: dict[str, Any] = {
        "site": {
            "observables": site,
            "compare": {label: c.to_json() for label, c in comps},
            "diagnosis": diag.to_json() if diag else None,
        }
    }
    if diag is not None:
        right = diag.named == truth["name"]
        body += (
            f"<p><b>Diagnosis</b> (pysph2d.site_compare.diagnose_site; no continuum correction): "
            f"{html.escape(diag.named or 'no effect named')}: {html.escape(diag.reason)}. The hidden effect was "
            f"{html.escape(truth['name'])}: {'named' if right else 'NOT named'}.</p>"
        )
        summary["site"]["diagnosis_right"] = right
    if control is not None:
        body += (
            "<p>On the control set (the same truth run with no effect, another noise draw): "
            f"{html.escape(control.named or 'no effect named')}: {html.escape(control.reason)}.</p>"
        )
        summary["site"]["control_diagnosis"] = control.to_json()
        summary["site"]["control_right"] = not control.named
    else:
        body += "<p>The diagnosis runs at full resolution only (<code>pysph2d report</code> without --quick).</p>"
    return Section("Real terrain: hazard maps and a site's measurements", body, summary, anchor="site_maps")
