"""Rung `ritter`: Ritter's dry-bed dam break on a horizontal, frictionless bed.

A reservoir of depth h0 = 6 cm (the flume's scale) in x < 0 is released at t = 0 on a
strip that is periodic across (y), so the flow is one-dimensional. The SPH depth,
sampled on the centre line through the same kernel sum the observables use, is
compared with the exact fan at t = 0.1, 0.2, 0.3 s, inside the window
-2 c0 t <= x <= 3 c0 t (the fan, -c0 t..2 c0 t, with margins; the undisturbed
reservoir further upstream would only dilute the error). Particle velocities are
compared with u(x_i, t) in the same window. Three resolutions at fixed k give the
observed order.

Two refinement paths. (1) "refined": k = R/i grows as i^(-1/3) (2.4, 3.0, 3.8 at
i = 4, 2, 1 mm), so R -> 0 and the neighbour count R^2/i^2 -> infinity together:
SPH converges only then (Quinlan et al. 2006; Zhu, Hernquist & Li 2015, ApJ 800:6),
because at fixed k the particle-disorder error does not shrink. This series carries
the tolerances. (2) "fixed_k": k = 2.4 at every i, reported to show that floor.
Tolerances: the foundation issue's L1 relative depth error <= 5 % at the finest
resolution and observed order >= 0.6 (SPH-SWE on a rarefaction with a dry front is
about first order at best: the front is smeared over a kernel radius, theory.md §3).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from pysph2d import simulate

from .analytical import ritter
from .common import RungResult, observed_order, plot_profiles, save_figure
from .strip import centreline_depth, strip_case, strip_width_m

NAME = "ritter"
TESTS = "pressure term and dry front: dam break on a dry horizontal bed (1D strip)"
H0_M = 0.06
G = 9.81
TIMES_S = (0.1, 0.2, 0.3)
K = 2.4  # k at the coarsest spacing (theory.md §1.8: cubic spline, ~21 neighbours)
RESERVOIR_M = 1.0  # long enough that the back-end rarefaction stays out of the window
FULL_SPACINGS_M = (0.004, 0.002, 0.001)
QUICK_SPACINGS_M = (0.01, 0.005, 0.0025)


def case(spacing_m: float, k: float = K, end_time_s: float = TIMES_S[-1]):
    """The dam-break case at one particle spacing and smoothing ratio."""
    return strip_case(
        f"ritter_{spacing_m * 1000:g}mm",
        spacing_m,
        k,
        (-RESERVOIR_M - 0.6, RESERVOIR_M + 1.6),
        (-RESERVOIR_M, 0.0),
        {"free_surface_m": H0_M},
        {"rheology": "frictionless", "density_kg_m3": 1000.0},
        {"end_time_s": end_time_s, "gravity_m_s2": G, "courant": 0.4},
        {"interval_s": TIMES_S[0]},
    )


def errors_at(result, spacing_m: float, k: float = K) -> dict[str, np.ndarray]:
    """L1 relative depth and velocity errors at TIMES_S, with the profiles for plotting."""
    snaps = result.snapshots
    c0 = np.sqrt(G * H0_M)
    out: dict = {"eh": [], "eu": [], "profiles": []}
    for t in TIMES_S:
        s = int(np.argmin(np.abs(snaps["time_s"] - t)))
        x = snaps["x_m"][s]
        gx = np.arange(-2 * c0 * t, 3 * c0 * t, spacing_m / 2)
        h = centreline_depth(snaps, s, gx, strip_width_m(spacing_m, k))
        he, _ = ritter(gx, t, H0_M, G)
        out["eh"].append(np.sum(np.abs(h - he)) / np.sum(he))
        win = (x >= -c0 * t) & (x <= 2 * c0 * t)
        _, ue = ritter(x[win], t, H0_M, G)
        u = snaps["u_m_s"][s][win]
        out["eu"].append(np.sum(np.abs(u - ue)) / np.sum(np.abs(ue)))
        out["profiles"].append((gx, h, he, x[win], u, ue))
    return {k: (np.array(v) if k != "profiles" else v) for k, v in out.items()}


def refined_k(spacings: tuple[float, ...]) -> list[float]:
    """k growing as i^(-1/3) from K at the coarsest spacing."""
    return [K * (spacings[0] / d) ** (1.0 / 3.0) for d in spacings]


def series(
    spacings: tuple[float, ...], ks: list[float], known: dict | None = None
) -> tuple[list[float], list[float], dict]:
    """Mean L1 depth and velocity errors over TIMES_S for each (spacing, k); `known` caches
    errors by (spacing, k) so a run shared by two refinement paths is made once."""
    known = {} if known is None else known
    eh, eu, last = [], [], {}
    for d, k in zip(spacings, ks):
        if (d, k) not in known:
            known[(d, k)] = errors_at(simulate(case(d, k)), d, k)
        last = known[(d, k)]
        eh.append(float(last["eh"].mean()))
        eu.append(float(last["eu"].mean()))
    return eh, eu, last


def run(quick: bool = False, out_dir: Path = Path(".")) -> RungResult:
    """Three resolutions on two refinement paths, L1 errors, observed orders, one figure."""
    spacings = QUICK_SPACINGS_M if quick else FULL_SPACINGS_M
    ks = refined_k(spacings)
    known: dict = {}
    eh, eu, finest = series(spacings, ks, known)
    metrics = {
        "L1_depth_finest": eh[-1],
        "L1_velocity_finest": eu[-1],
        "order_depth": observed_order(eh, list(spacings)),
        "order_velocity": observed_order(eu, list(spacings)),
    }
    for d, k, a, b in zip(spacings, ks, eh, eu):
        metrics[f"L1_depth_{d * 1000:g}mm_k{k:.2f}"] = a
        metrics[f"L1_velocity_{d * 1000:g}mm_k{k:.2f}"] = b
    fixed_text = "(the fixed-k path runs in the full report only)"
    if not quick:  # the fixed-k floor: shown in the report, not needed in tests
        fh, fu, _ = series(spacings, [K] * len(spacings), known)
        metrics.update(
            {
                "fixed_k_L1_depth_finest": fh[-1],
                "fixed_k_order_depth": observed_order(fh, list(spacings)),
                "fixed_k_order_velocity": observed_order(fu, list(spacings)),
            }
        )
        for d, c in zip(spacings, fh):
            metrics[f"fixed_k_L1_depth_{d * 1000:g}mm"] = c
        fixed_text = (
            f"gives L1 = {', '.join(f'{100 * e:.2f} %' for e in fh)} and order {metrics['fixed_k_order_depth']:.2f}"
        )
    tolerances = {"L1_depth_finest": {"max": 0.05}, "order_depth": {"min": 0.6}}
    fig = _figure(finest, spacings[-1], out_dir)
    notes = (
        f"<p>h0 = {H0_M} m, cubic spline, variable smoothing length, adaptive time step "
        f"(Courant 0.4), artificial viscosity alpha = 0.1 (the code's default). Spacings "
        f"{', '.join(f'{d * 1000:g}' for d in spacings)} mm with k = "
        f"{', '.join(f'{k:.2f}' for k in ks)} (refined path, carries the tolerances); the fixed "
        f"k = {K} path {fixed_text}: at fixed k the particle-disorder error near the "
        f"dam and the dry-front lag do not shrink, the known SPH floor. Errors are the mean over "
        f"t = {', '.join(str(t) for t in TIMES_S)} s. The SPH front lags the exact dry front "
        f"(2 c0 t): with equal-volume particles the leading particle carries a finite volume "
        f"(docs/theory.md §3, R2). The problem is self-similar in c0 t / i, so a finer spacing "
        f"is equivalent to a later time.</p>"
    )
    return RungResult(NAME, TESTS, metrics, tolerances, [fig], notes, "L1_depth_finest", "order_depth")


def _figure(err: dict, spacing: float, out_dir: Path) -> str:
    fig, axes = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    colours = plot_profiles(axes[0], TIMES_S, err["profiles"], spacing)
    for colour, (_, _, _, xp, u, ue) in zip(colours, err["profiles"]):
        order = np.argsort(xp)
        axes[1].plot(xp[order], u[order], ".", ms=2, color=colour)
        axes[1].plot(xp[order], ue[order], "--", color=colour, lw=1)
    axes[0].set_ylabel("depth h (cm)")
    axes[1].set_ylabel("velocity u (m/s)")
    axes[1].set_xlabel("x (m)")
    fig.suptitle("Ritter dry-bed dam break")
    return save_figure(fig, out_dir, "ritter.png")
