"""Rung `mangeney_slope`: dam break on a 30 degree incline with Coulomb friction (delta = 20 degrees).

What it tests. Mangeney, Heinrich & Roche (2000): a reservoir of uniform bed-normal
thickness h0 = 5 cm behind a dam on a plane of angle theta, with basal Coulomb friction
tan(delta), collapses as Ritter's fan in a frame accelerating at
m = g (sin theta - cos theta tan delta); the reservoir behind slides at u = m t
(theory.md §3 R4; verification/analytical.py mangeney). Gravity along the slope, the
normal stress g cos(theta) in the pressure and in the friction, and the implicit
Coulomb step are tested together: a wrong slope factor shows up as a t^2 drift of the
whole profile. The model runs in plan coordinates over the plane; its along-bed
coordinate is s = (x - x_dam)/cos(theta), its thickness h = H cos(theta) is bed-normal,
its along-bed speed is u/cos(theta). Coulomb friction is an effect that sets the
per-particle tan_phi (the Fortran loop applies it with the exact implicit step);
the material is otherwise frictionless. A strip periodic across the slope makes the
flow one-dimensional; the reservoir (0.6 m along the bed) is long enough that its rear
edge does not reach the measuring window by t = 0.3 s.

Measured at t = 0.1, 0.2, 0.3 s: the L1 relative error of the bed-normal thickness
(centre line, kernel sum) in the window m t^2/2 - 1.5 c0 t <= s <= m t^2/2 + 3 c0 t; the
along-bed speed of the particles in the fan; and the speed of the particles deep in the
sliding reservoir (the middle third of the exact undisturbed stretch between the head of
the fan and the head of the rear edge's rarefaction, both of which SPH smears over
several R) against m t. Three spacings on the Ritter rung's refined path (k = 2.4 growing as
i^(-1/3)).

Tolerances and why. L1 thickness error <= 5 % at the finest spacing and order >= 0.6,
as for Ritter (the same fan and dry front, moved by the frame); the sliding reservoir
is a uniform layer whose pressure sum cancels by symmetry, so its speed must equal m t
to 1e-6 relative (the implicit Coulomb step is exact for a constant drive), checked at
t = 0.1 s while the undisturbed stretch is long (the t = 0.3 s value is reported).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np

from pysph2d import simulate
from pysph2d.case import Case
from pysph2d.effects import Effect, ParticleState

from .analytical import mangeney
from .common import RungResult, observed_order, plot_profiles, save_figure
from .ritter import refined_k
from .strip import centreline_depth, strip_case, strip_width_m

NAME = "mangeney_slope"
TESTS = "gravity along the slope with Coulomb friction: dam break on a 30° incline (1D strip)"
G = 9.81
THETA_DEG, DELTA_DEG = 30.0, 20.0
H0_M = 0.05
RESERVOIR_M = 0.6  # along the bed
TIMES_S = (0.1, 0.2, 0.3)
FULL_SPACINGS_M = (0.004, 0.002, 0.001)
QUICK_SPACINGS_M = (0.008, 0.004)
X_DAM_M = 0.0


class Coulomb(Effect):
    """Effect: basal Coulomb friction tan(delta) on every particle."""

    def __init__(self, delta_deg: float) -> None:
        super().__init__()
        self.tan_phi = math.tan(math.radians(delta_deg))

    def before_step(self, sim: ParticleState, t_s: float, dt_s: float) -> None:
        """Add the friction coefficient the next step uses (to the reset term: 0)."""
        sim.tan_phi[:] += self.tan_phi


def angles() -> tuple[float, float]:
    """Slope and friction angles, rad."""
    return math.radians(THETA_DEG), math.radians(DELTA_DEG)


def case(spacing_m: float, k: float) -> Case:
    """The reservoir of bed-normal thickness h0 behind the dam at x = 0, on the plane."""
    th, _ = angles()
    rear = X_DAM_M - RESERVOIR_M * math.cos(th)
    return strip_case(
        f"mangeney_{spacing_m * 1000:g}mm",
        spacing_m,
        k,
        (rear - 0.2, 1.4),
        (rear, X_DAM_M),
        {"thickness_m": H0_M},
        {"rheology": "frictionless", "density_kg_m3": 1000.0},
        {"end_time_s": TIMES_S[-1], "gravity_m_s2": G, "courant": 0.4},
        {"interval_s": TIMES_S[0]},
        incline_deg=THETA_DEG,
    )


def measure(snaps: dict[str, np.ndarray], spacing_m: float, k: float) -> dict[str, Any]:
    """Thickness and fan-speed L1 errors and the reservoir speed error at each of TIMES_S."""
    th, de = angles()
    cos = math.cos(th)
    m = G * (math.sin(th) - cos * math.tan(de))
    c0 = math.sqrt(G * H0_M * cos)
    width = strip_width_m(spacing_m, k)
    out: dict[str, list] = {"eh": [], "eu": [], "reservoir": [], "profiles": []}
    for t in TIMES_S:
        snap = int(np.argmin(np.abs(snaps["time_s"] - t)))
        shift = 0.5 * m * t * t
        gs = np.arange(shift - 1.5 * c0 * t, shift + 3 * c0 * t, spacing_m / 2)  # along the bed
        h = centreline_depth(snaps, snap, X_DAM_M + gs * cos, width) * cos  # bed-normal
        he, _ = mangeney(gs, t, H0_M, th, de, G)
        out["eh"].append(float(np.sum(np.abs(h - he)) / np.sum(he)))
        s = (snaps["x_m"][snap] - X_DAM_M) / cos
        u = snaps["u_m_s"][snap] / cos
        fan = (s >= shift - c0 * t) & (s <= shift + 2 * c0 * t)
        _, ue = mangeney(s[fan], t, H0_M, th, de, G)
        out["eu"].append(float(np.sum(np.abs(u[fan] - ue)) / np.sum(np.abs(ue))))
        lo, hi = -RESERVOIR_M + shift + c0 * t, shift - c0 * t  # undisturbed between the two heads
        deep = (s > lo + (hi - lo) / 3) & (s < hi - (hi - lo) / 3)
        out["reservoir"].append(float(np.max(np.abs(u[deep] / (m * t) - 1))) if deep.any() else math.nan)
        out["profiles"].append((gs, h, he))
    return out


def run(quick: bool = False, out_dir: Path = Path(".")) -> RungResult:
    """Three spacings on the refined path; thickness and speed errors; one figure."""
    spacings = QUICK_SPACINGS_M if quick else FULL_SPACINGS_M
    ks = refined_k(spacings)
    results = [
        measure(simulate(case(d, k), effects=[Coulomb(DELTA_DEG)]).snapshots, d, k) for d, k in zip(spacings, ks)
    ]
    eh = [float(np.mean(r["eh"])) for r in results]
    eu = [float(np.mean(r["eu"])) for r in results]
    res_err = float(np.nanmax([r["reservoir"][0] for r in results]))  # t = 0.1 s
    res_late = float(np.nanmax([r["reservoir"][-1] for r in results]))  # t = 0.3 s
    metrics: dict[str, float] = {
        "L1_thickness_finest": eh[-1],
        "order_thickness": observed_order(eh, list(spacings)),
        "L1_speed_finest": eu[-1],
        "order_speed": observed_order(eu, list(spacings)),
        "reservoir_speed_max_rel_error": res_err,
        "reservoir_speed_max_rel_error_t0.3": res_late,
    }
    for d, k, a, b in zip(spacings, ks, eh, eu):
        metrics[f"L1_thickness_{d * 1000:g}mm_k{k:.2f}"] = a
        metrics[f"L1_speed_{d * 1000:g}mm_k{k:.2f}"] = b
    tolerances = {
        "L1_thickness_finest": {"max": 0.05},
        "order_thickness": {"min": 0.6},
        "reservoir_speed_max_rel_error": {"max": 1e-6},
    }
    fig = _figure(results[-1], spacings[-1], out_dir)
    th, de = angles()
    m = G * (math.sin(th) - math.cos(th) * math.tan(de))
    notes = (
        f"<p>theta = {THETA_DEG:g}°, delta = {DELTA_DEG:g}°, m = {m:.4f} m/s², h0 = {H0_M * 100:g} cm, "
        f"c0 = sqrt(g h0 cos theta) = {math.sqrt(G * H0_M * math.cos(th)):.4f} m/s. Cubic spline, variable "
        f"smoothing, adaptive step (Courant 0.4), AV alpha = 0.1; spacings (plan) "
        f"{', '.join(f'{d * 1000:g}' for d in spacings)} mm with k = {', '.join(f'{k:.2f}' for k in ks)}. "
        f"Mean over t = {', '.join(str(t) for t in TIMES_S)} s: L1 thickness error "
        f"{', '.join(f'{100 * e:.2f} %' for e in eh)} (order {metrics['order_thickness']:.2f}); fan speed "
        f"{', '.join(f'{100 * e:.2f} %' for e in eu)} (order {metrics['order_speed']:.2f}). The sliding "
        f"reservoir moves at m t to {res_err:.2g} at t = 0.1 s: the drive along the bed is g sin(theta) and "
        f"the Coulomb stress rho g cos(theta) h tan(delta), exactly. By t = 0.3 s the undisturbed stretch has "
        f"shrunk to about 17 R and the smeared heads of the two rarefactions reach its middle third at the "
        f"{res_late:.2g} level (reported, not a tolerance: it is the SPH precursor of a rarefaction, not the "
        f"slope terms).</p>"
    )
    return RungResult(NAME, TESTS, metrics, tolerances, [fig], notes, "L1_thickness_finest", "order_thickness")


def _figure(res: dict[str, Any], spacing: float, out_dir: Path) -> str:
    fig, ax = plt.subplots(figsize=(7, 4))
    plot_profiles(ax, TIMES_S, res["profiles"], spacing)
    ax.set_xlabel("distance along the bed from the dam (m)")
    ax.set_ylabel("bed-normal thickness h (cm)")
    ax.set_title(f"Dam break on {THETA_DEG:g}° with Coulomb friction {DELTA_DEG:g}° (Mangeney et al. 2000)")
    return save_figure(fig, out_dir, "mangeney_slope.png")
