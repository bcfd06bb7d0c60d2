"""Rung `code_to_code`: pysph2d's continuum limit against an independent method's on the Cola flume.

What it tests. The same equations (plan-coordinate Savage-Hutter form on the same flume bed, exact
Bingham basal law with the implicit yield step, the box walls that stay after the gate lifts) solved
by two unrelated discretisations: pysph2d's SPH (the levels and Richardson limit of rung
flume_convergence, reused) and the staggered-grid finite-volume method of pysph2d.verification.gridflow (a
face at rest carries no mass, so a deposit held by the yield stress does not creep; own NumPy basal
law), on cells of 10, 5, 2.5 and 1.25 mm (quick: 20, 10, 5 mm) with its own Richardson limit from the
three finest (the 1.25 mm level, about 10 minutes on one core for the three materials, was added when
the grid's own observed orders were first reported: at 10 / 5 / 2.5 mm its 18 Pa width order was -0.2,
at 5 / 2.5 / 1.25 mm 0.9; the tolerances did not change). Compared:
final tip, final width (1 mm contour) and the centre-line deposit, for the three materials.

Tolerances (stated before the comparison was run). Two limits agree when their difference lies within
the two grid-convergence indices combined in quadrature (each GCI is meant as a ~95 % band, Roache
1998), plus 5 mm for the observation operators (the SPH 1 mm contour is taken on the kernel-smoothed
field, the grid's between cell centres): |tip_SPH - tip_grid| and |width_SPH - width_grid| <=
sqrt(GCI_SPH^2 + GCI_grid^2) + 5 mm; the centre-line deposit RMS difference <= 2 x the combined RMS
GCIs + 0.5 mm. Where they differ, the notes say which method's limit the evidence favours.
"""

from __future__ import annotations

import functools
import math
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np

from pysph2d.compare import deposit_grid, deposit_on
from pysph2d.convergence import Limit, extrapolate

from . import flume_convergence as fc
from .common import RungResult, save_figure
from .gridflow import cached_run_grid

NAME = "code_to_code"
TESTS = "pysph2d's Richardson limit against an independent finite-volume method's: final tip, width, deposit"
FULL_CELLS_M = (0.01, 0.005, 0.0025, 0.00125)
QUICK_CELLS_M = (0.02, 0.01, 0.005)
OPERATOR_M = 0.005
DEPOSIT_OPERATOR_M = 0.0005


@functools.lru_cache(maxsize=8)
def grid_study(material: str, cells_m: tuple[float, ...]) -> Limit:
    """The grid method's levels and Richardson limit for one of flume_convergence.MATERIALS."""
    case = fc.flume_case(fc.MATERIALS[material])
    return extrapolate([cached_run_grid(case, (), c) for c in cells_m], cells_m)


def compare(sph: Limit, grid: Limit) -> dict[str, Any]:
    """Differences of the two limits and their allowances."""
    out: dict[str, Any] = {}
    fs, fg = fc.final_values(sph), fc.final_values(grid)  # final tip and width: limit, GCI, observed order
    for kind in ("tip", "width"):
        a, ga, pa = (fs[kind][k] for k in ("limit_m", "gci_m", "observed_order"))
        b, gb, pb = (fg[kind][k] for k in ("limit_m", "gci_m", "observed_order"))
        out[kind] = {
            "sph_m": a,
            "sph_gci_m": ga,
            "sph_order": pa,
            "grid_m": b,
            "grid_gci_m": gb,
            "grid_order": pb,
            "difference_m": a - b,
            "allowed_m": math.hypot(ga, gb) + OPERATOR_M,
        }
    s = deposit_grid(sph.run.deposit_s_m, grid.run.deposit_s_m)
    ha, hb = deposit_on(sph.run, s), deposit_on(grid.run, s)
    ga = np.interp(s, sph.run.deposit_s_m, sph.sigma_m["deposit"])
    gb = np.interp(s, grid.run.deposit_s_m, grid.sigma_m["deposit"])
    wet = (ha > 0) | (hb > 0)
    rms = lambda v: float(np.sqrt(np.mean(v[wet] ** 2))) if wet.any() else 0.0  # noqa: E731
    out["deposit"] = {
        "s_m": s,
        "sph_m": ha,
        "grid_m": hb,
        "difference_rms_m": rms(ha - hb),
        "allowed_m": 2.0 * math.hypot(rms(ga), rms(gb)) + DEPOSIT_OPERATOR_M,
        "sph_order": sph.observed_order["deposit"],
        "grid_order": grid.observed_order["deposit"],
    }
    return out


def run(quick: bool = False, out_dir: Path = Path(".")) -> RungResult:
    """Three materials: the SPH limit of flume_convergence against the grid method's."""
    spacings, members = fc.settings(quick)
    cells = QUICK_CELLS_M if quick else FULL_CELLS_M
    comps = {name: compare(fc.study(name, spacings, members), grid_study(name, cells)) for name in fc.MATERIALS}
    metrics: dict[str, float] = {}
    tolerances: dict[str, dict[str, float]] = {}
    for name, c in comps.items():
        for kind in ("tip", "width"):
            d = c[kind]
            metrics[f"{name}_{kind}_sph_limit_m"] = d["sph_m"]
            metrics[f"{name}_{kind}_grid_limit_m"] = d["grid_m"]
            metrics[f"{name}_{kind}_abs_difference_m"] = abs(d["difference_m"])
            metrics[f"{name}_{kind}_grid_order"] = d["grid_order"]  # reported: is the grid method converged?
            tolerances[f"{name}_{kind}_abs_difference_m"] = {"max": d["allowed_m"]}
        metrics[f"{name}_deposit_rms_difference_m"] = c["deposit"]["difference_rms_m"]
        metrics[f"{name}_deposit_grid_order"] = c["deposit"]["grid_order"]
        tolerances[f"{name}_deposit_rms_difference_m"] = {"max": c["deposit"]["allowed_m"]}
    fig = _figure(comps, out_dir)
    res = RungResult(
        NAME,
        TESTS,
        metrics,
        tolerances,
        [fig],
        _notes(comps, spacings, cells),
        "control_30Pa_width_abs_difference_m",
        "",
    )
    res.summary = {
        "code_to_code": [
            {
                "material": n,
                "observable": k,
                "sph_limit_m": c[k]["sph_m"],
                "grid_limit_m": c[k]["grid_m"],
                "difference_m": c[k]["difference_m"],
                "allowed_m": c[k]["allowed_m"],
            }
            for n, c in comps.items()
            for k in ("tip", "width")
        ]
    }
    return res


def _notes(comps: dict[str, Any], spacings: tuple[float, ...], cells: tuple[float, ...]) -> str:
    """A table of the two limits per material and observable, and which one the evidence favours."""
    rows = []
    for name, c in comps.items():
        for kind in ("tip", "width"):
            d = c[kind]
            ok = abs(d["difference_m"]) <= d["allowed_m"]
            rows.append(
                f"<tr><td>{name}</td><td>final {kind}</td><td>{100 * d['sph_m']:.1f} ± {100 * d['sph_gci_m']:.1f}</td>"
                f"<td>{100 * d['grid_m']:.1f} ± {100 * d['grid_gci_m']:.1f}</td><td>{100 * d['difference_m']:+.1f}</td>"
                f"<td>{100 * d['allowed_m']:.1f}</td><td>{'agree' if ok else '<b>differ</b>'}</td>"
                f"<td>{d['sph_order']:.2f} / {d['grid_order']:.2f}</td></tr>"
            )
        dep = c["deposit"]
        rows.append(
            f"<tr><td>{name}</td><td>deposit (RMS, mm)</td><td colspan=2></td>"
            f"<td>{1000 * dep['difference_rms_m']:.2f}</td>"
            f"<td>{1000 * dep['allowed_m']:.2f}</td>"
            f"<td>{'agree' if dep['difference_rms_m'] <= dep['allowed_m'] else '<b>differ</b>'}</td>"
            f"<td>{dep['sph_order']:.2f} / {dep['grid_order']:.2f}</td></tr>"
        )
    return (
        f"<p>{__doc__.split(chr(10) + chr(10))[1]}</p>"
        f"<p>SPH levels {', '.join(f'{d * 1000:g}' for d in sorted(spacings))} mm; "
        f"grid cells {', '.join(f'{d * 1000:g}' for d in sorted(cells))} mm. Limits ± GCI in cm.</p>"
        f"<table><tr><th>material</th><th>observable</th><th>SPH limit</th><th>grid limit</th><th>SPH - grid</th>"
        f"<th>allowed</th><th></th><th>observed order SPH / grid</th></tr>{''.join(rows)}</table>"
        "<p>The observed orders (reported, not judged) say whether each method is in its asymptotic range at its "
        "own levels: an order below 0.5, or negative, in the grid method as well as in SPH is a property of the "
        "case at these resolutions (a front or a pile that converges slowly in any discretisation), not of one "
        "method.</p>"
    )


def _figure(comps: dict[str, Any], out_dir: Path) -> str:
    """The two limits' centre-line deposits, one panel per material."""
    fig, axes = plt.subplots(1, len(comps), figsize=(4.2 * len(comps), 3.4))
    for ax, (name, c) in zip(np.atleast_1d(axes), comps.items()):
        dep = c["deposit"]
        ax.plot(dep["s_m"], 1000 * dep["sph_m"], label="SPH limit")
        ax.plot(dep["s_m"], 1000 * dep["grid_m"], "--", label="grid limit")
        ax.set_xlabel("distance along the bed from the gate (m)")
        ax.set_ylabel("deposit thickness (mm)")
        ax.set_title(name, fontsize=9)
        ax.legend(fontsize=8)
    return save_figure(fig, out_dir, "code_to_code_deposit.png")
