"""Rung `stoker`: Stoker's wet-bed dam break (h1/h0 = 0.1) on a horizontal frictionless bed.

What it tests. The reservoir h0 = 6 cm in x < 0 meets still water h1 = 6 mm in x > 0
(a strip periodic across, so the flow is one-dimensional). The exact solution
(theory.md §3 R3; verification/analytical.py stoker) is Ritter's fan, a plateau
h_m = 0.3962 h0 moving at u_m, and a shock into the still water at speed s. This
exercises the pressure term through a shock, and the artificial viscosity that captures
it: alpha = 0.1 (the code's default) with Monaghan's quadratic term beta = 2 (his
standard value; the code's default is beta = 0, see below). The release box covers both
sides on the lattice i; the effect Tailwater re-lays the particles in x > 0 as the still
water on columns a i apart (rows i apart, as the reservoir's), volume h1 a i^2, radius
k sqrt(V/h1) = k sqrt(a) i (solver.prepare starts from it), before the first step, with
a = min(h_m/h1, (k/1.9)^2) = 1.60, 2.53, 3.96 at k = 2.4, 3.02, 3.81 (why: below).

Measured at t = 0.1, 0.2, 0.3 s (quick: 0.1, 0.2 s): the L1 relative depth error in the window
-1.5 c0 t <= x <= s t + 3 R (sampled on the centre line with the kernel sum, as in
the Ritter rung); the plateau depth (mean SPH depth over the middle half of the
exact plateau) against h_m; and the shock position, where the SPH depth first drops
below (h_m + h1)/2 downstream of the plateau, against s t. Three spacings on the
refined path of the Ritter rung (k = 2.4 growing as i^(-1/3)) give the order.

Tolerances and why. Plateau depth within 2 % of h_m (the plateau is a constant
state: only the shock's AV wake and particle noise perturb it); shock position within
one kernel radius R of s t at the finest spacing (AV spreads a shock over a few
smoothing lengths l = R/2 and the mid-height crossing sits near its centre); L1 depth
error <= 5 % at the finest spacing (as Ritter), and observed order >= 0.5 (L1 across
a shock is at most first order, theory.md §3 rule 4).
Quick tolerances (spacings 8, 4 mm, k = 2.4, 3.02): L1 <= 10 % at 4 mm, the full 5 % at 1 mm carried
to 4 mm at the least order the rung accepts, 5 % (4/1)^0.5; order >= 0.5, plateau <= 2 % and shock
<= 1 R as at full resolution, unscaled: the shock is measured in R (which scales with i) and the
plateau is a constant state whose error does not shrink with i (0.1-1.4 % at 4 to 1 mm below).
Measured, quick (8, 4 mm): L1 3.99/2.05 %, order 0.96, plateau 1.35 %, shock 0.07 R (passes).
Full (4, 2, 1 mm): L1 2.21/1.04/0.71 %, order 0.82, plateau 0.12 %, shock 0.07 R at 1 mm (passes;
before issue 17: plateau 2.36 %, shock 2.0 R). The comparison run with beta = 0 at 2 mm: L1 3.67 %,
plateau 4.8 %, shock 3.0 R, largest depth behind the shock +31 % of h_m.

What failed, and what was adopted (issue 17). With beta = 0 and the tailwater on the reservoir's
lattice (volume h1 i^2) the rung failed: at 1 mm plateau 2.36 % off, shock 2.0 R; quick plateau
6.21 %, order 0.60. Plotting the particles at 2 mm, t = 0.01-0.1 s showed two things. (1) The
tailwater particles that cross the shock overshoot it: their speed reaches 1.0-1.2 m/s, twice u_m
= 0.57 m/s, i.e. particles interpenetrate at the shock, which the linear AV term (alpha = 0.1)
does not stop; the depth rings behind the shock and its mid-height crossing lags (-1.2 R at 4 mm).
(2) The shock compresses the tailwater along x only, 3.96-fold, into columns i/4 apart with rows
still i apart, and R = k sqrt(V/H) falls to 0.5 k i, the lower clip bound (1.5 row spacings across
at k = 3), next to reservoir particles with ten times their volume: the spike at the contact
(+19 to +29 % of h_m at 4 mm). The kernel-sum depth, Omega and the radius there are all
consequences of that compressed, anisotropic arrangement. Treatments, measured (plateau max |error|,
shock max |error| / R, mean L1 over t = 0.1, 0.2 s; at 4 mm, k = 3.02, and at 2 mm, k = 3.02, to 0.3 s):
  baseline (beta 0, lattice i):          4 mm 6.21 %, 1.18 R, 4.48 %
  stretched tailwater only (beta 0):     4 mm 4.00 %, 1.81 R, 5.59 % (removes the contact spike, not
                                         the interpenetration: still fails)
  beta = 2 only (lattice i):             4 mm 1.42 %, 0.14 R, 1.99 %; 2 mm 1.41 %, 0.59 R, 1.27 %,
                                         contact spike still +17 to +23 %
  beta = 2 and stretched, a = h_m/h1:   4 mm 1.57 %, 0.13 R, 2.04 %; 2 mm 0.29 %, 0.28 R, 1.08 %,
                                         largest depth behind the shock +6 to +11 %
  beta = 2 and a = min(h_m/h1, (k/1.9)^2): 4 mm 1.35 %, 0.07 R, 2.05 %; 2 mm 0.55 %, 0.14 R, 1.04 %,
                                         largest depth behind the shock +13 to +18 % (adopted)
  (beta = 0.5 and 1 behave like 2 within 0.2 % and 0.2 R; 2 is Monaghan's standard value.)
The beta term is Monaghan's (1992) remedy for interpenetration at strong shocks (quadratic in the
approach speed, so it acts at the shock and hardly in smooth flow); it is the main fix. The
stretched tailwater removes the stated cause of the spike: with a = h_m/h1 the shock compresses it
into the reservoir's square lattice i x i with R = k i (consistent with V/H, no clip), and the volume
ratio at the contact drops from 10 to h0/h_m = 2.52 (the reservoir's own expansion). It is a choice
of initial particle arrangement only (same h1, same problem, no knob in the scheme). Its limit: the
still water ahead of the shock then has R = k/sqrt(a) column spacings, and the kernel sum of that
still lattice (at 4 mm) is h1 x 1.216, 1.023, 1.000 at R/column = 1.21, 1.52, 1.91 (k = 2.4, 3.02,
3.81 with a = 3.96; 1.005 at 1.70, 1.000 at 1.91 and 2.14; 1.147 at 8 mm, k = 2.4): at the small k of
the coarse levels the tailwater would be 15-22 % too deep, which inflates the coarse error and the order.
So a is capped where R spans 1.9 columns, a = (k/1.9)^2: the still water's kernel sum is within
0.2 % of h1 at every level and stays at rest (|u| <= 1e-4 m/s at 2 mm to 0.3 s), and at the finest
level (k = 3.81) a = h_m/h1.
The code's default beta = 0 is kept (flume flows have no shocks; flume_convergence); the rung reports
a comparison run with beta = 0 at the middle spacing. A smooth self-similar start (the exact
solution at t0 > 0) was not needed and not tried.

Releases tried earlier against the contact spike (beta = 0; not adopted), measured at i = 2 mm,
k = 3.02, t = 0.1/0.2/0.3 s. (a) Equal volume: the tailwater on its own
lattice of spacing sqrt(h0/h1) i (R = k sqrt(V/H) consistent from the start): plateau +3.4/+3.0/+0.9 %,
shock -1.5/-2.0/-2.8 R, L1 4.4/3.3/2.6 %; worse, since behind the shock the coarse tailwater is
compressed 4:1 along x only (cells 0.8 i x 3.2 i) and rings. (b) Columns graded geometrically (1.1 per
column) to i sqrt(h1/h0) and i sqrt(h0/h1) on either side of x = 0, equal volume at the contact:
plateau +1.6/-2.7/-1.7 %, shock -1.7/-0.5/-1.1 R, L1 5.1/2.8/1.9 %; at quick resolution (8, 4 mm)
L1 order -0.24. Neither passed at 2 mm; the 1 mm run of (b) was not finished in the session.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np

from pysph2d import simulate
from pysph2d.case import Case
from pysph2d.effects import Effect, ParticleState

from .analytical import stoker, stoker_state
from .common import RungResult, observed_order, plot_profiles, save_figure
from .ritter import refined_k
from .strip import centreline_depth, strip_case, strip_width_m

NAME = "stoker"
TESTS = "shock capturing and AV: dam break onto still water, h1/h0 = 0.1 (1D strip)"
G = 9.81
H0_M, RATIO = 0.06, 0.1
TIMES_S = (0.1, 0.2, 0.3)
QUICK_TIMES_S = (0.1, 0.2)
FULL_SPACINGS_M = (0.004, 0.002, 0.001)
QUICK_SPACINGS_M = (0.008, 0.004)
AV_BETA = 2.0  # Monaghan's (1992) quadratic AV term, his standard beta = 2 (the code's default is 0)
DEFAULT_BETA = 0.0  # a reported comparison run at the middle spacing with the default beta (full only)
COMPRESSION = stoker_state(H0_M, RATIO * H0_M, G)[0] / (RATIO * H0_M)  # h_m / h1 = 3.962, across the shock
R_OVER_COLUMN_MIN = 1.9  # tailwater columns at most R / 1.9 apart: the still water's kernel sum within 0.1 % of h1


def stretch(k: float) -> float:
    """The tailwater's column spacing over i: the shock's compression h_m/h1, or less where the kernel
    R = k sqrt(stretch) i would span fewer than R_OVER_COLUMN_MIN columns (module docstring)."""
    return float(min(COMPRESSION, (k / R_OVER_COLUMN_MIN) ** 2))


TOLERANCES = {
    "L1_depth_finest": {"max": 0.05},
    "order_depth": {"min": 0.5},
    "plateau_max_rel_error_finest": {"max": 0.02},
    "shock_max_error_over_R_finest": {"max": 1.0},
}
# quick (finest 4 mm against 1 mm): L1 as the full 5 % carried to 4 mm at the least accepted order 0.5,
# 5 % x (4/1)^0.5; the others unscaled (module docstring)
QUICK_L1_MAX = TOLERANCES["L1_depth_finest"]["max"] * (QUICK_SPACINGS_M[-1] / FULL_SPACINGS_M[-1]) ** 0.5
QUICK_TOLERANCES = {**TOLERANCES, "L1_depth_finest": {"max": QUICK_L1_MAX}}


class Tailwater(Effect):
    """Effect: the particles in x > 0 (laid on the reservoir's lattice i x i) are re-laid as the still water
    h1 on columns a i apart (rows still i apart; a = stretch(k) unless given), volume h1 a i^2, radius
    k sqrt(V/h1) = k sqrt(a) i; with a = h_m/h1 the shock compresses them along x into the square
    lattice i x i with R = k i (module docstring). a = 1: the tailwater on the reservoir's lattice."""

    def __init__(self, spacing_m: float, k: float, a: float | None = None) -> None:
        super().__init__()
        self.spacing, self.k, self.stretch = spacing_m, k, stretch(k) if a is None else a

    def setup(self, sim: ParticleState) -> None:
        """Re-lay the downstream particles and set their volumes and radii before the first step."""
        down = sim.x > 0.0
        x0 = float(sim.x[down].min()) - 0.5 * self.spacing  # the left edge of the first column
        sim.x[down] = x0 + (sim.x[down] - x0) * self.stretch
        sim.volume[down] = RATIO * H0_M * self.stretch * self.spacing**2
        sim.radius[down] = self.k * np.sqrt(self.stretch) * self.spacing


def extents_m(end_time_s: float) -> tuple[float, float]:
    """Reservoir and tailwater lengths for a run to end_time_s: the reservoir's rear edge sends a
    disturbance in at c0, which must stay behind the window -1.5 c0 t; the tailwater's end one back
    at sqrt(g h1), which must stay ahead of the shock plus 3 R."""
    hm, um, s = stoker_state(H0_M, RATIO * H0_M, G)
    c0 = np.sqrt(G * H0_M)
    return float(2.5 * c0 * end_time_s + 0.1), float((s + np.sqrt(G * RATIO * H0_M)) * end_time_s + 0.08)


def case(
    spacing_m: float,
    k: float,
    end_time_s: float = TIMES_S[-1],
    alpha: float = 0.1,
    beta: float = AV_BETA,
    a: float | None = None,
) -> Case:
    """The strip from -reservoir to tailwater at depth h0; the release box holds the tailwater's columns
    on the lattice i (tailwater / (a i) of them, a = stretch(k) unless given), which the effect
    Tailwater(spacing_m, k, a) re-lays and lowers to h1."""
    reservoir, tailwater = extents_m(end_time_s)
    columns = int(np.ceil(tailwater / ((stretch(k) if a is None else a) * spacing_m)))
    rear_margin = 2 * np.sqrt(G * H0_M) * end_time_s + 0.1  # the reservoir's rear dry front runs back at 2 c0
    return strip_case(
        f"stoker_{spacing_m * 1000:g}mm",
        spacing_m,
        k,
        (-reservoir - rear_margin, reservoir + tailwater + rear_margin + 0.3),
        (-reservoir, columns * spacing_m),
        {"free_surface_m": H0_M, "front_x_m": 0.0},
        {"rheology": "frictionless", "density_kg_m3": 1000.0},
        {
            "end_time_s": end_time_s,
            "gravity_m_s2": G,
            "courant": 0.4,
            "artificial_viscosity_alpha": alpha,
            "artificial_viscosity_beta": beta,
        },
        {"interval_s": TIMES_S[0]},
    )


def measure(
    snaps: dict[str, np.ndarray], spacing_m: float, k: float, times_s: tuple[float, ...] = TIMES_S
) -> dict[str, Any]:
    """L1 error, plateau depth and shock position at each of times_s, with the profiles."""
    h1 = RATIO * H0_M
    hm, um, sp = stoker_state(H0_M, h1, G)
    c0, cm = np.sqrt(G * H0_M), np.sqrt(G * hm)
    width = strip_width_m(spacing_m, k)
    out: dict[str, list] = {
        "l1": [],
        "plateau": [],
        "shock": [],
        "shock_over_R": [],
        "overshoot": [],
        "overshoot_at": [],
        "profiles": [],
    }
    for t in times_s:
        s = int(np.argmin(np.abs(snaps["time_s"] - t)))
        radius = float(np.median(snaps["radius_m"][s]))
        gx = np.arange(-1.5 * c0 * t, sp * t + 3 * radius, spacing_m / 2)
        h = centreline_depth(snaps, s, gx, width)
        he, _ = stoker(gx, t, H0_M, h1, G)
        out["l1"].append(float(np.sum(np.abs(h - he)) / np.sum(he)))
        a, b = (um - cm) * t, sp * t
        mid = (gx > a + 0.25 * (b - a)) & (gx < b - 0.25 * (b - a))
        out["plateau"].append(float(np.mean(h[mid]) / hm - 1))
        behind = (gx > a) & (gx < b + radius)
        out["overshoot"].append(float(np.max(h[behind]) / hm - 1))
        out["overshoot_at"].append(float(gx[behind][np.argmax(h[behind])] / (um * t)))  # 1: at the contact
        beyond = np.flatnonzero((gx > a + 0.5 * (b - a)) & (h < 0.5 * (hm + h1)))
        x_shock = float(gx[beyond[0]]) if beyond.size else float("nan")
        out["shock"].append(x_shock - b)
        out["shock_over_R"].append((x_shock - b) / radius)
        out["profiles"].append((gx, h, he))
    return out


def run(quick: bool = False, out_dir: Path = Path(".")) -> RungResult:
    """Three spacings on the refined path; L1, plateau, shock; one figure."""
    spacings = QUICK_SPACINGS_M if quick else FULL_SPACINGS_M
    times = QUICK_TIMES_S if quick else TIMES_S
    ks = refined_k(spacings)
    results = [
        measure(simulate(case(d, k, times[-1]), effects=[Tailwater(d, k)]).snapshots, d, k, times)
        for d, k in zip(spacings, ks)
    ]
    l1 = [float(np.mean(r["l1"])) for r in results]
    strong = (
        None
        if quick
        else measure(
            simulate(
                case(spacings[1], ks[1], times[-1], beta=DEFAULT_BETA), effects=[Tailwater(spacings[1], ks[1])]
            ).snapshots,
            spacings[1],
            ks[1],
            times,
        )
    )
    fin = results[-1]
    hm, um, sp = stoker_state(H0_M, RATIO * H0_M, G)
    metrics: dict[str, float] = {
        "L1_depth_finest": l1[-1],
        "order_depth": observed_order(l1, list(spacings)),
        "plateau_max_rel_error_finest": float(np.max(np.abs(fin["plateau"]))),
        "shock_max_error_over_R_finest": float(np.max(np.abs(fin["shock_over_R"]))),
        "post_shock_overshoot_max_finest": float(np.max(fin["overshoot"])),
        "overshoot_position_over_contact_last": fin["overshoot_at"][-1],
        "shock_error_m_finest_last": fin["shock"][-1],
        "h_m_over_h0_exact": hm / H0_M,
        "shock_speed_exact_m_s": sp,
    }
    for d, k, r, e in zip(spacings, ks, results, l1):
        tag = f"{d * 1000:g}mm_k{k:.2f}"
        metrics[f"L1_depth_{tag}"] = e
        metrics[f"plateau_rel_error_last_{tag}"] = r["plateau"][-1]
        metrics[f"shock_error_over_R_last_{tag}"] = r["shock_over_R"][-1]
    if strong is not None:
        tag = f"beta{DEFAULT_BETA:g}_{spacings[1] * 1000:g}mm"
        metrics.update(
            {
                f"L1_depth_{tag}": float(np.mean(strong["l1"])),
                f"plateau_max_rel_error_{tag}": float(np.max(np.abs(strong["plateau"]))),
                f"shock_max_error_over_R_{tag}": float(np.max(np.abs(strong["shock_over_R"]))),
                f"post_shock_overshoot_max_{tag}": float(np.max(strong["overshoot"])),
            }
        )
    tolerances = QUICK_TOLERANCES if quick else TOLERANCES
    fig = _figure(fin, spacings[-1], times, out_dir)
    notes = (
        f"<p>h0 = {H0_M * 100:g} cm, h1 = {RATIO * H0_M * 1000:g} mm; exact h_m/h0 = {hm / H0_M:.4f}, "
        f"u_m = {um:.4f} m/s, shock speed s = {sp:.4f} m/s. Cubic spline, variable smoothing, adaptive step "
        f"(Courant 0.4), AV alpha = 0.1 (default) and beta = {AV_BETA:g} (Monaghan's standard; default 0); "
        f"tailwater columns {', '.join(f'{stretch(k):.2f}' for k in ks)} i apart (h_m/h1 = {COMPRESSION:.3f}, "
        f"or as many as keep R over 1.9 columns); spacings {', '.join(f'{d * 1000:g}' for d in spacings)} mm "
        f"with k = {', '.join(f'{k:.2f}' for k in ks)} (the Ritter rung's refined path). Finest spacing, "
        f"t = {', '.join(str(t) for t in times)} s: plateau depth error "
        f"{', '.join(f'{100 * p:+.2f} %' for p in fin['plateau'])}; shock position error "
        f"{', '.join(f'{1000 * x:+.2f} mm' for x in fin['shock'])} "
        f"({', '.join(f'{x:+.2f}' for x in fin['shock_over_R'])} R); L1 depth error by spacing "
        f"{', '.join(f'{100 * e:.2f} %' for e in l1)}, order {metrics['order_depth']:.2f}. "
        f"Largest depth behind the shock: {100 * metrics['post_shock_overshoot_max_finest']:+.1f} % of h_m "
        f"(post-shock oscillation).</p>"
        + _failure_note(metrics, fin, times, strong is not None)
        + _strong_av_note(metrics, spacings)
    )
    return RungResult(NAME, TESTS, metrics, tolerances, [fig], notes, "L1_depth_finest", "order_depth")


def _failure_note(m: dict[str, float], fin: dict[str, Any], times: tuple[float, ...], strong: bool) -> str:
    """Why the plateau or shock tolerance fails, when it does."""
    bad = [t for t, p, x in zip(times, fin["plateau"], fin["shock_over_R"]) if abs(p) > 0.02 or abs(x) > 1.0]
    if not bad:
        return ""
    at = m["overshoot_position_over_contact_last"]
    where = (
        f"at x = {at:.2f} u_m t, i.e. at the contact between the reservoir's particles and the tailwater's "
        f"(of unequal volume): the kernel sum is known to err at such a jump of particle volume"
        if abs(at - 1) < 0.15
        else f"at x = {at:.2f} u_m t"
    )
    return (
        f"<p><b>Fails</b> at t = {', '.join(str(t) for t in bad)} s. The largest depth behind the shock "
        f"({100 * m['post_shock_overshoot_max_finest']:+.1f} % of h_m) sits {where}; this spike lies inside "
        f"the plateau window and, early on, next to the shock, so it moves the plateau mean and the "
        f"mid-height crossing, although L1 converges. The tolerances are kept"
        f"{'; see the comparison with the default beta = 0 below' if strong else ''}.</p>"
    )


def _strong_av_note(m: dict[str, float], spacings: tuple[float, ...]) -> str:
    """The reported comparison with a stronger artificial viscosity (full resolution only)."""
    tag = f"beta{DEFAULT_BETA:g}_{spacings[1] * 1000:g}mm"
    if f"L1_depth_{tag}" not in m:
        return ""
    base = f"{spacings[1] * 1000:g}mm_k"
    l1_base = next(v for k, v in m.items() if k.startswith(f"L1_depth_{base}"))
    return (
        f"<p>Comparison (reported, no tolerance): at i = {spacings[1] * 1000:g} mm with the code's default "
        f"beta = {DEFAULT_BETA:g} instead of {AV_BETA:g}: L1 {100 * m[f'L1_depth_{tag}']:.2f} % (beta {AV_BETA:g}: "
        f"{100 * l1_base:.2f} %), plateau "
        f"error up to {100 * m[f'plateau_max_rel_error_{tag}']:.2f} %, shock error up to "
        f"{m[f'shock_max_error_over_R_{tag}']:.2f} R, largest depth behind the shock "
        f"{100 * m[f'post_shock_overshoot_max_{tag}']:+.1f} % of h_m.</p>"
    )


def _figure(res: dict[str, Any], spacing: float, times: tuple[float, ...], out_dir: Path) -> str:
    fig, ax = plt.subplots(figsize=(7, 4))
    plot_profiles(ax, times, res["profiles"], spacing)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("depth h (cm)")
    ax.set_title("Stoker wet-bed dam break, h1/h0 = 0.1")
    return save_figure(fig, out_dir, "stoker.png")
