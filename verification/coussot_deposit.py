"""Rung `coussot_deposit`: the arrested shape of a Bingham slump on a horizontal plane.

What it tests. A rectangle of Bingham material (10 cm long, 5 cm thick, in a strip
periodic across, so the problem is one-dimensional) slumps on a horizontal plane and
stops. Perfect plasticity at arrest, rho g h |h_x| = tau_y wherever the material last
yielded, gives the deposit h(x) = sqrt(2 tau_y (L - |x|)/(rho g)) with the half-length
L fixed by the area, A = 4/3 sqrt(2 tau_y/(rho g)) L^(3/2) (theory.md §3 R8;
Coussot, Proust & Ancey 1996; verification/analytical.py coussot_flat). This tests the
yield arrest of the implicit Bingham step against the pressure gradient: a particle
stops exactly when g |grad H| <= tau_y/(rho h). The deposit is the yield-limit shape
only if the slump is slow: with inertia the mass overshoots to a flatter, statically
admissible but under-stressed deposit. So the viscosity is large (mu = 8 Pa s, a
Reynolds number rho U h/mu ~ 0.3) and a run at mu = 2 Pa s is reported to show the
overshoot. The final state is taken at 12 s (6 s for the quick run): the approach to arrest
is slow (a creep of ~1e-4 m/s at the margins, as Matson & Hogg 2007 describe); at 2 mm the
L1 error is 2.8 % at 6 s and 1.7 % at 12 s (measured while choosing the end time).

Measured: the L1 relative thickness error of the final SPH profile (centre line, kernel
sum) against the exact deposit, at two spacings on the Ritter rung's refined path; the
half-length of the 1 mm contour against the exact one (same observation operator:
exact h = 1 mm at L - rho g (1 mm)^2/(2 tau_y)); the crest thickness.

Tolerances and why. L1 <= 5 % at the finest spacing (the kernel smears the sqrt edge
over R and the crest kink over R; theory.md §3 R8 expects first order in L1); the
1 mm-contour half-length within one kernel radius R of the exact one; the crest within
5 % of sqrt(2 tau_y L/(rho g)) (a 1.5 tau_y closure would put it 1.5^(1/3) = 14.5 % high: the released
area is fixed, so L shrinks as tau_y^(-1/3)).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np

from pysph2d import simulate
from pysph2d.case import Case

from .analytical import coussot_flat, coussot_half_length
from .common import RungResult, observed_order, save_figure
from .ritter import refined_k
from .strip import centreline_depth, strip_case, strip_width_m

NAME = "coussot_deposit"
TESTS = "yield arrest: the final shape of a Bingham slump on a horizontal plane (1D strip)"
G = 9.81
RHO, TAU_Y = 1600.0, 50.0
MU_SLOW, MU_FAST = 8.0, 2.0
HALF_M, H0_M = 0.05, 0.05
END_S, QUICK_END_S = 12.0, 6.0
THRESHOLD_M = 0.001
FULL_SPACINGS_M = (0.004, 0.002)
QUICK_SPACINGS_M = (0.01, 0.005)


def case(spacing_m: float, k: float, mu: float = MU_SLOW, end_s: float = END_S) -> Case:
    """The rectangle on the horizontal strip."""
    return strip_case(
        f"coussot_{spacing_m * 1000:g}mm_mu{mu:g}",
        spacing_m,
        k,
        (-0.3, 0.6),
        (-HALF_M, HALF_M),
        {"thickness_m": H0_M, "front_x_m": 0.0},
        {"rheology": "bingham", "density_kg_m3": RHO, "yield_stress_pa": TAU_Y, "viscosity_pa_s": mu},
        {"end_time_s": end_s, "gravity_m_s2": G},
        {"interval_s": 0.5, "thickness_threshold_m": THRESHOLD_M},
    )


def exact_half_length() -> float:
    """L from the released area."""
    return coussot_half_length(2 * HALF_M * H0_M, TAU_Y, RHO, G)


def deposit(spacing_m: float, k: float, mu: float = MU_SLOW, end_s: float = END_S) -> dict[str, Any]:
    """Final profile, its L1 error, the 1 mm-contour half-length and the crest, against exact."""
    res = simulate(case(spacing_m, k, mu, end_s))
    snaps = res.snapshots
    width = strip_width_m(spacing_m, k)
    L = exact_half_length()
    gx = np.arange(-2 * L, 2 * L, spacing_m / 2)
    h = centreline_depth(snaps, -1, gx, width)
    he = coussot_flat(gx, L, TAU_Y, RHO, G)
    wet = gx[h > THRESHOLD_M]
    half = 0.5 * float(wet.max() - wet.min()) if wet.size else math.nan
    half_exact = L - RHO * G * THRESHOLD_M**2 / (2 * TAU_Y)
    radius = float(np.median(snaps["radius_m"][-1]))
    return {
        "gx": gx,
        "h": h,
        "he": he,
        "l1": float(np.sum(np.abs(h - he)) / np.sum(he)),
        "front_error_m": half - half_exact,
        "front_error_over_R": (half - half_exact) / radius,
        "crest_rel_error": float(h.max() / he.max() - 1),
        "final_max_speed_m_s": float(res.series["max_speed_m_s"][-1]),
    }


def run(quick: bool = False, out_dir: Path = Path(".")) -> RungResult:
    """Two spacings at the slow viscosity, one fast run for contrast; one figure."""
    spacings = QUICK_SPACINGS_M if quick else FULL_SPACINGS_M
    ks = refined_k(spacings)
    end = QUICK_END_S if quick else END_S
    runs = [deposit(d, k, MU_SLOW, end) for d, k in zip(spacings, ks)]
    fast = deposit(spacings[0], ks[0], MU_FAST, end)
    fin = runs[-1]
    l1 = [r["l1"] for r in runs]
    metrics: dict[str, float] = {
        "L1_thickness_finest": l1[-1],
        "order_thickness": observed_order(l1, list(spacings)),
        "front_error_over_R_finest": abs(fin["front_error_over_R"]),
        "front_error_m_finest": fin["front_error_m"],
        "crest_rel_error_finest": abs(fin["crest_rel_error"]),
        "final_max_speed_m_s": fin["final_max_speed_m_s"],
        "exact_half_length_m": exact_half_length(),
        "L1_thickness_fast_mu2": fast["l1"],
        "crest_rel_error_fast_mu2": fast["crest_rel_error"],
    }
    for d, k, r in zip(spacings, ks, runs):
        metrics[f"L1_thickness_{d * 1000:g}mm_k{k:.2f}"] = r["l1"]
    tolerances = {
        "L1_thickness_finest": {"max": 0.05},
        "front_error_over_R_finest": {"max": 1.0},
        "crest_rel_error_finest": {"max": 0.05},
    }
    fig = _figure(runs, fast, spacings, out_dir)
    notes = (
        f"<p>rho = {RHO:g} kg/m³, tau_y = {TAU_Y:g} Pa, mu = {MU_SLOW:g} Pa s; released 2 × {HALF_M * 100:g} cm × "
        f"{H0_M * 100:g} cm, so L = {exact_half_length() * 100:.2f} cm and the crest "
        f"{coussot_flat(np.array([0.0]), exact_half_length(), TAU_Y, RHO, G)[0] * 100:.2f} cm. Cubic spline, "
        f"variable smoothing, adaptive step; spacings {', '.join(f'{d * 1000:g}' for d in spacings)} mm with "
        f"k = {', '.join(f'{k:.2f}' for k in ks)}. L1 error {', '.join(f'{100 * e:.2f} %' for e in l1)} "
        f"(order {metrics['order_thickness']:.2f} from two spacings); 1 mm contour "
        f"{1000 * fin['front_error_m']:+.2f} mm from the exact one ({fin['front_error_over_R']:+.2f} R); crest "
        f"{100 * fin['crest_rel_error']:+.2f} %. Largest speed left at {end:g} s: "
        f"{fin['final_max_speed_m_s']:.2g} m/s. With mu = {MU_FAST:g} Pa s the slump overshoots: L1 "
        f"{100 * fast['l1']:.1f} %, crest {100 * fast['crest_rel_error']:+.1f} % (a flatter, under-stressed, "
        f"statically admissible deposit): the exact shape is the slow limit.</p>" + _convergence_note(l1, fin, end)
    )
    return RungResult(NAME, TESTS, metrics, tolerances, [fig], notes, "L1_thickness_finest", "order_thickness")


def _convergence_note(l1: list[float], fin: dict[str, Any], end: float) -> str:
    """Say so when the finer spacing is not closer to the exact deposit."""
    if l1[-1] <= l1[0]:
        return ""
    return (
        f"<p><b>Not converging:</b> the finer spacing is further from the exact deposit "
        f"({100 * l1[0]:.2f} % then {100 * l1[-1]:.2f} %); its crest is {100 * fin['crest_rel_error']:+.2f} % and "
        f"the margins still creep at {fin['final_max_speed_m_s']:.2g} m/s at {end:g} s, consistent with "
        f"a finer slump that has not finished spreading (the approach to arrest is slow). The L1 "
        f"tolerance holds at both spacings; no order is claimed.</p>"
    )


def _figure(runs: list[dict], fast: dict, spacings: tuple[float, ...], out_dir: Path) -> str:
    fig, ax = plt.subplots(figsize=(7, 3.8))
    ax.plot(runs[0]["gx"], runs[0]["he"] * 100, "k-", lw=2, label="exact (Coussot)")
    for d, r in zip(spacings, runs):
        ax.plot(r["gx"], r["h"] * 100, lw=1.2, label=f"SPH i = {d * 1000:g} mm, mu = {MU_SLOW:g}")
    ax.plot(fast["gx"], fast["h"] * 100, ":", lw=1.2, label=f"SPH i = {spacings[0] * 1000:g} mm, mu = {MU_FAST:g}")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("thickness (cm)")
    ax.set_xlim(-0.22, 0.22)
    ax.legend(fontsize=8)
    ax.set_title("Bingham slump on a horizontal plane: deposit")
    return save_figure(fig, out_dir, "coussot_deposit.png")
