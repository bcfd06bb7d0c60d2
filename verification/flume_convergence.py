"""Rung `flume_convergence`: the Cola flume run converges to a continuum limit under refinement.

What it tests. The flume and release box of the measurement sets (pysph2d/data/cola_flume.toml) with
three materials spanning the shipped sets and the paper (tau_y = 18, 30 and 136 Pa), run with the
numerics of that default case (the diagnosis's model: cubic spline, k = 4.5) at particle spacings
halving from 10 mm down to 0.3125 mm (quick: 10, 5 and 2.5 mm, one lattice each). Each level is the
mean of three initial lattices (SPH particle paths are chaotic), the finest of three as well here (one
lattice at 0.3125 mm takes 14-21 minutes of one core: the full rung is about two hours).
Richardson extrapolation of the final tip, the final width and the centre-line deposit
(pysph2d.convergence): the observed order from the three finest levels, the limit and its
grid-convergence index (GCI, Roache's factor 1.25).

Why the width converged slowly, and what changed. (1) At k = R/i = 2 (the paper's) the cubic spline has
12 lattice neighbours and unstable pairing modes (theory.md section 4), and the grad-h factor Omega
fell to 0.6-0.8 in the thinning layer: the width converged at order ~0.3. (2) At fixed k the front
lags its bulk where the flow stretches along its travel; k = 4.5 removes it (docs/front_check.md).
(3) What remained is the observation of a thin deposit: the 18 Pa mud comes to rest as a layer of
median thickness 2.2 mm whose widest point is on the incline, with rim particles 1.5-2 mm thick at
the radius clip 4 R0 (9 cm at 5 mm). The 1 mm contour of the kernel-smoothed field lies outside the
outermost particles by a halo of order R: 5.1 / 2.75 / 1.4 / 0.5 cm at 5 / 2.5 / 1.25 / 0.625 mm (one
lattice), first order in i with a large constant, so down to 1.25 mm the width's levels differ by
2.1-2.6 cm per halving and the three-level limit of 5 / 2.5 / 1.25 mm, with its order clipped at 0.5,
over-extrapolated by centimetres. With the 0.625 mm level the 18 Pa width's last halving moves it by
0.3 cm (33.1 / 30.75 / 28.6 / 28.3 cm at 5 / 2.5 / 1.25 / 0.625 mm, three lattices), the observed
order is above the formal 1 and clipped to it, and the GCI uses the larger of the finest difference
and the next one scaled to the finest (convergence.richardson), 1.25 x 2.1 cm / 2. The operator is
kept (it is the measurement's definition: 1 mm of thickness); the finest level is what changed. The
0.3125 mm level added since moves the 18 Pa width by 0.42 cm more, a larger step than the one before it
(below).

Tolerances and why (stated before the full run). Per material: the observed order of the final width
and of the deposit >= 0.5 (theory.md section 3 expects about 1 for fronts; below 0.5 the limit is not
trusted); the GCI of the final tip and width <= 3 cm (the diagnosis carries the GCI in its sigma, so it
must stay below the 5-20 cm signatures of the effects it looks for). The tip's order is reported only:
the tip is the farthest particle above 1 mm, so its level differences are dominated by lattice noise.

Quick tolerances (10, 5, 2.5 mm, one lattice each; issue 17: the quick run is judged by its own stated
limits). The quick levels are the full run's three coarsest, where the two runny materials are not yet
in the asymptotic range (numbers of the k = 3 runs with which these limits were stated; at k = 4.5
the 18 Pa widths are 33.1 / 30.75 cm at 5 / 2.5 mm, module docstring above): the full run's 30 Pa
widths 33.8 / 31.1 / 28.3 cm at 10 / 5 / 2.5 mm differ by
2.7 and 2.8 cm (order about 0), and the order 0.8 appears only with the 1.25 mm level; one quick lattice
gives 32.5 / 30.0 / 27.75 cm (order 0.15; 18 Pa: 34.5 / 32.5 / 30.5, order 0), and their GCIs (6-7 cm
width, 15-19 cm tip, with the order clipped at 0.5) say only that. So at quick resolution: the 136 Pa
mud (order 1.2 at these levels) is judged like the full run, with the GCI limit carried from the full
run's finest 1.25 mm to 2.5 mm at the least accepted order 0.5, 3 cm x (2.5/1.25)^0.5 = 4.2 cm, and its
orders >= 0.5; the 18 and 30 Pa materials are judged only on what these levels can show, that the final
width falls under refinement (from above, as in the full run: width_falls_under_refinement = 1), and
their GCIs and orders are reported without a tolerance. The full-resolution tolerances are unchanged.

What the sixth level showed, and what still fails (docs/continuum.md sections 10 and 21). Down to 0.625 mm the
centre-line deposit of the 18 and 30 Pa muds converged at order 0.38 and -0.23 (the grid method's at 0.37 and
0.21) and the 30 Pa tip's GCI was 5.3 cm, and section 10 read that as the case's pile at the slope break. The
0.3125 mm level (three lattices, added on 2026-12-18 whatever it would show) corrects that reading: from 1.25
/ 0.625 / 0.3125 mm the deposit orders are 1.14 and 1.84 and the 30 Pa tip 83.6 / 85.3 / 85.4 cm (GCI 1.1 cm),
so those were the pre-asymptotic range. What fails now is the 18 Pa final width's order: 28.64 / 28.34 / 27.92
cm, differences 0.30 then 0.42 cm (order -0.47, where the levels down to 0.625 mm gave 2.8); the three
lattices at 0.3125 mm agree to 0.02 mm, so it is not lattice noise. Read apart (width_parts; the table's two
"of which" rows, docs/continuum.md section 25), the width is the particles' own lateral extent plus a halo on
each side where the 1 mm contour of the kernel-smoothed field lies beyond the outermost particles. The halo
falls monotonically, about first order (18 Pa, per side: 2.06 / 1.21 / 0.57 / 0.18 / 0.08 cm at 5 / 2.5 / 1.25
/ 0.625 / 0.3125 mm; three lattices at 1.25 and 0.625 mm, one at the others). The particles' extent does not:
28.69 / 28.29 / 27.49 / 27.97 / 27.73 cm, its differences from 2.5 mm on alternating in sign with sizes
falling 0.80, 0.48, 0.24 cm. That is oscillatory convergence, which an observed order built from the sizes of
two differences cannot see: its last two differences, of opposite sign, make the width's sum step 0.30 then
0.42 cm. The oscillation arises between 0.3 and 0.5 s, while the widest section moves down the incline from
10-14 cm past the gate (horizontally) to 22-25 cm: at 0.3 s the extent still falls monotonically (26.70 /
26.02 / 25.82 cm from 1.25 mm, one lattice). With a halo of 0.08 cm left, the particles' extent at the two
finest levels (27.97, 27.73 cm) lies within the grid method's width 27.7 +- 0.5 cm. The rim particles' radius
clip (RADIUS_BOUNDS, 4 R0) moves the extent by up to 0.7 cm and not smoothly; with the clip at 3 or 6 R0 the
width falls monotonically to 0.3125 mm at order 2 (one lattice, exploratory; section 25). The width's GCI, 1.3
cm, is within the 3 cm. The tolerances were not widened.
"""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np

from pysph2d import flume
from pysph2d.case import Case, load_case
from pysph2d.convergence import Limit, extrapolate, level_runs, observed_order, richardson, zone_orders
from pysph2d.measurements import DEFAULT_CASE

from .common import RungResult, save_figure

NAME = "flume_convergence"
TESTS = "the Cola flume converges to a Richardson limit: tip, width, deposit for three materials"
MATERIALS: dict[str, dict[str, float]] = {
    "soft_18Pa": {"density_kg_m3": 1605.0, "yield_stress_pa": 18.0, "viscosity_pa_s": 0.04},
    "control_30Pa": {"density_kg_m3": 1620.0, "yield_stress_pa": 30.0, "viscosity_pa_s": 0.05},
    "paper_136Pa": {k: v for k, v in flume.shipped_material("A-W67").items() if k != "rheology"},
}
FULL_SPACINGS_M = (0.01, 0.005, 0.0025, 0.00125, 0.000625, 0.0003125)
QUICK_SPACINGS_M = (0.01, 0.005, 0.0025)
FULL_MEMBERS, QUICK_MEMBERS = 3, 1
END_S = 2.5
ORDER_MIN = 0.5
GCI_MAX_M = 0.03
QUICK_JUDGED = ("paper_136Pa",)  # in the asymptotic range at the quick levels (module docstring)
# carried from 1.25 mm, the full run's finest level when it was stated; kept when the 0.625 and 0.3125 mm
# levels were added (carried from the finer ones it would widen: 6 cm from 0.625 mm)
QUICK_GCI_FROM_M = 0.00125
QUICK_GCI_MAX_M = GCI_MAX_M * (QUICK_SPACINGS_M[-1] / QUICK_GCI_FROM_M) ** ORDER_MIN  # 4.2 cm at 2.5 mm


def flume_case(material: dict[str, float], end_s: float = END_S) -> Case:
    """The measurement sets' flume and box (and numerics) with a material."""
    return load_case(DEFAULT_CASE).replace(
        material=material, numerics={"end_time_s": end_s}, output={"interval_s": 0.05}
    )


@functools.lru_cache(maxsize=8)
def study(material: str, spacings_m: tuple[float, ...], members: int) -> Limit:
    """The levels and their Richardson limit for one of MATERIALS (cached: code_to_code reuses it); one
    progress line per level (the finest takes the better part of an hour)."""
    case = flume_case(MATERIALS[material])
    return extrapolate(level_runs(case, spacings_m, members=members, label=material), spacings_m)


def settings(quick: bool) -> tuple[tuple[float, ...], int]:
    """The spacings and lattices per level of a full or quick run."""
    return (QUICK_SPACINGS_M, QUICK_MEMBERS) if quick else (FULL_SPACINGS_M, FULL_MEMBERS)


def final_values(lim: Limit) -> dict[str, Any]:
    """Final tip and width per level (finest first), their extrapolation, and the deposit's."""
    out: dict[str, Any] = {}
    ratio = lim.spacings_m[1] / lim.spacings_m[0]
    for kind, attr in (("tip", "tip_m"), ("width", "width_m")):
        vals = [np.array([getattr(r, attr)[-1]]) for r in lim.runs]
        ex = richardson(vals, ratio)
        out[kind] = {
            "levels_m": [float(v[0]) for v in vals],
            "limit_m": float(ex.limit[0]),
            "gci_m": float(ex.gci[0]),
            "observed_order": ex.observed_order,
            "order": ex.order,
        }
    out["width_parts"] = width_parts(lim)
    out["deposit"] = {
        "observed_order": lim.observed_order["deposit"],
        "order": lim.order["deposit"],
        "gci_rms_m": float(np.sqrt(np.mean(lim.sigma_m["deposit"] ** 2))),
        "peak_limit_m": float(lim.run.deposit_h_m.max()),
        "zone_orders": zone_orders(lim),
    }
    return out


def width_parts(lim: Limit) -> dict[str, dict[str, Any]]:
    """The final width read apart per level (finest first): the particles' own lateral extent and the halo
    per side, half the width beyond it (the 1 mm contour of the kernel-smoothed field lies outside the
    outermost particles by about R); each with its Richardson order, reported only (module docstring)."""
    ratio = lim.spacings_m[1] / lim.spacings_m[0]
    particles = [r.particle_width_m for r in lim.runs]
    halo = [0.5 * (r.width_m[-1] - p) for r, p in zip(lim.runs, particles)]
    out: dict[str, dict[str, Any]] = {}
    for kind, vals in (("particles", particles), ("halo", halo)):
        fine, coarse = vals[0] - vals[1], vals[1] - vals[2]  # the observed order reads their sizes only
        out[kind] = {
            "levels_m": [float(v) for v in vals],
            "observed_order": observed_order(np.array([coarse]), np.array([fine]), ratio),
            "oscillates": float(fine * coarse < 0.0),
        }
    return out


def run(quick: bool = False, out_dir: Path = Path(".")) -> RungResult:
    """Three materials, four (quick: three) spacings; the metrics, tolerances and two figures."""
    spacings, members = settings(quick)
    limits = {name: study(name, spacings, members) for name in MATERIALS}
    finals = {name: final_values(lim) for name, lim in limits.items()}
    metrics: dict[str, float] = {}
    tolerances: dict[str, dict[str, float]] = {}
    convergence: list[dict[str, Any]] = []
    for name, f in finals.items():
        for kind in ("tip", "width"):
            metrics[f"{name}_{kind}_order"] = f[kind]["observed_order"]
            metrics[f"{name}_{kind}_limit_m"] = f[kind]["limit_m"]
            metrics[f"{name}_{kind}_gci_m"] = f[kind]["gci_m"]
            for d, v in zip(limits[name].spacings_m, f[kind]["levels_m"]):
                metrics[f"{name}_{kind}_{d * 1000:g}mm_m"] = v
            if not quick:
                tolerances[f"{name}_{kind}_gci_m"] = {"max": GCI_MAX_M}
            elif name in QUICK_JUDGED:
                tolerances[f"{name}_{kind}_gci_m"] = {"max": QUICK_GCI_MAX_M}
            convergence.append(
                {
                    "material": name,
                    "observable": f"final_{kind}_m",
                    "order": f[kind]["observed_order"],
                    "limit": f[kind]["limit_m"],
                    "limit_sigma": f[kind]["gci_m"],
                }
            )
        for part, v in f["width_parts"].items():  # reported: the width's two parts (width_parts)
            metrics[f"{name}_width_{part}_order"] = v["observed_order"]
            metrics[f"{name}_width_{part}_oscillates"] = v["oscillates"]
            for d, level in zip(limits[name].spacings_m, v["levels_m"]):
                metrics[f"{name}_width_{part}_{d * 1000:g}mm_m"] = level
        metrics[f"{name}_deposit_order"] = f["deposit"]["observed_order"]
        metrics[f"{name}_deposit_gci_rms_m"] = f["deposit"]["gci_rms_m"]
        for zone, p in f["deposit"]["zone_orders"].items():  # reported: where along the bed it converges slowly
            metrics[f"{name}_deposit_order_{zone.replace(' ', '_')}"] = p
        widths = f["width"]["levels_m"]  # finest first
        metrics[f"{name}_width_falls_under_refinement"] = float(all(a < b for a, b in zip(widths, widths[1:])))
        if not quick or name in QUICK_JUDGED:
            tolerances[f"{name}_width_order"] = {"min": ORDER_MIN}
            tolerances[f"{name}_deposit_order"] = {"min": ORDER_MIN}
        else:
            tolerances[f"{name}_width_falls_under_refinement"] = {"min": 1.0}
        convergence.append(
            {
                "material": name,
                "observable": "deposit_centre_line_m",
                "order": f["deposit"]["observed_order"],
                "limit": f["deposit"]["peak_limit_m"],
                "limit_sigma": f["deposit"]["gci_rms_m"],
            }
        )
    figs = [_levels_figure(limits, out_dir), _finals_figure(finals, spacings, out_dir)]
    notes = _notes(finals, spacings, members) + (_quick_note() if quick else "")
    res = RungResult(
        NAME, TESTS, metrics, tolerances, figs, notes, "control_30Pa_width_gci_m", "control_30Pa_width_order"
    )
    res.summary = {"convergence": convergence}
    return res


def _notes(finals: dict[str, Any], spacings: tuple[float, ...], members: int) -> str:
    """The set-up and a table of the finals per level with the limits."""
    head = "".join(f"<th>{d * 1000:g} mm</th>" for d in sorted(spacings))
    rows = []
    for name, f in finals.items():
        for kind in ("tip", "width"):
            cells = "".join(f"<td>{100 * v:.1f}</td>" for v in f[kind]["levels_m"])
            rows.append(
                f"<tr><td>{name}</td><td>final {kind} (cm)</td>{cells}<td>{f[kind]['observed_order']:.2f}</td>"
                f"<td>{100 * f[kind]['limit_m']:.1f} ± {100 * f[kind]['gci_m']:.1f}</td></tr>"
            )
        for part, label in (("particles", "the particles' lateral extent"), ("halo", "halo per side")):
            v = f["width_parts"][part]
            cells = "".join(f"<td>{100 * x:.2f}</td>" for x in v["levels_m"])
            rows.append(
                f"<tr><td>{name}</td><td>&nbsp;of which {label} (cm)</td>{cells}<td>{v['observed_order']:.2f}</td>"
                f"<td>reported{'; the two finest differences of opposite sign' * bool(v['oscillates'])}</td></tr>"
            )
        zones = ", ".join(f"{z} {p:.2f}" for z, p in f["deposit"]["zone_orders"].items())
        rows.append(
            f"<tr><td>{name}</td><td>deposit</td><td colspan={len(spacings)}>observed order by zone (reported): "
            f"{zones}</td><td>{f['deposit']['observed_order']:.2f}</td>"
            f"<td>peak {1000 * f['deposit']['peak_limit_m']:.2f} mm, GCI RMS {1000 * f['deposit']['gci_rms_m']:.2f} mm"
            "</td></tr>"
        )
    mats = "; ".join(
        f"{n}: ρ = {m['density_kg_m3']:g} kg/m³, τ_y = {m['yield_stress_pa']:g} Pa, μ = {m['viscosity_pa_s']:g} Pa s"
        for n, m in MATERIALS.items()
    )
    nm = flume_case(next(iter(MATERIALS.values()))).numerics
    num = f"{nm.kernel}, k = {nm.smoothing_ratio:g}, {nm.smoothing} smoothing, courant {nm.courant:g}"
    return (
        f"<p>{__doc__.split(chr(10) + chr(10))[2]}</p><p>Materials: {mats}. Numerics: {num}; {members} lattice(s) "
        f"per level; {END_S:g} s.</p><table><tr><th>material</th><th>observable</th>{head}<th>observed order</th>"
        f"<th>limit ± GCI</th></tr>{''.join(rows)}</table><p>Whether a slow order is this method's or the "
        "case's: rung code_to_code reports the independent grid method's observed orders at its own levels.</p>"
        f"<p>{__doc__.split(chr(10) + chr(10))[5]}</p>"
    )


def _quick_note() -> str:
    """What the quick run judges, and why (module docstring)."""
    others = ", ".join(n for n in MATERIALS if n not in QUICK_JUDGED)
    return (
        f"<p>Quick resolution judges {', '.join(QUICK_JUDGED)} with the GCI limit carried to the quick finest "
        f"spacing, {100 * GCI_MAX_M:g} cm x ({QUICK_SPACINGS_M[-1] * 1000:g}/{QUICK_GCI_FROM_M * 1000:g})"
        f"^{ORDER_MIN:g} = {100 * QUICK_GCI_MAX_M:.1f} cm, and orders &gt;= {ORDER_MIN:g}; {others} only on their "
        f"width falling under refinement: at these levels they are not yet in the asymptotic range (the full "
        f"run's order comes from its finer levels), so their GCIs and orders are reported only.</p>"
    )


def _levels_figure(limits: dict[str, Limit], out_dir: Path) -> str:
    """tip(t) and width(t) per level and the limit with its GCI band, one column per material."""
    fig, axes = plt.subplots(2, len(limits), figsize=(4.2 * len(limits), 6.4), sharex=True)
    for col, (name, lim) in enumerate(limits.items()):
        for row, (kind, attr) in enumerate((("tip", "tip_m"), ("width", "width_m"))):
            ax = axes[row, col]
            for d, r in zip(lim.spacings_m, lim.runs):
                ax.plot(r.time_s, 100 * getattr(r, attr), lw=1, label=f"i = {d * 1000:g} mm")
            t, f, s = lim.run.time_s, getattr(lim.run, attr), lim.sigma_m[kind]
            ax.plot(t, 100 * f, "k--", lw=1.5, label="Richardson limit")
            ax.fill_between(t, 100 * (f - s), 100 * (f + s), color="0.8", label="± GCI")
            ax.set_ylabel(f"{kind} (cm)")
            ax.set_title(f"{name}: {kind}", fontsize=9)
            if row == 1:
                ax.set_xlabel("time (s)")
        axes[0, col].legend(fontsize=7, loc="lower right")
    return save_figure(fig, out_dir, "flume_convergence_levels.png")


def _finals_figure(finals: dict[str, Any], spacings: tuple[float, ...], out_dir: Path) -> str:
    """|f(i) - f(i/2)| of the final tip and width against the coarser spacing i of each pair (log-log), with
    a first-order slope: the differences between levels, which the limit (extrapolated from the same levels,
    so that its distance to the two finest is r^p apart by construction) cannot show."""
    fig, ax = plt.subplots(figsize=(6, 4))
    d = np.array(sorted(spacings)) * 1000  # finest first, as the levels
    for name, f in finals.items():
        for kind, mark in (("tip", "o"), ("width", "s")):
            step = np.abs(np.diff(np.array(f[kind]["levels_m"]))) * 100
            ax.loglog(d[1:], np.maximum(step, 1e-3), mark + "-", label=f"{name} {kind}")
    ax.loglog(d[1:], 2.0 * d[1:] / d[1], "k:", label="first order")
    ax.set_xlabel("coarser particle spacing i of the pair (mm)")
    ax.set_ylabel("|final value at i - at i/2| (cm)")
    ax.legend(fontsize=7)
    ax.set_title("Change of the final values under each halving")
    return save_figure(fig, out_dir, "flume_convergence_finals.png")
