"""Rung `lake_at_rest`: a still layer over a bumpy DEM.

What it tests. The balance of the terrain-gradient term g grad b against the SPH
pressure term. The bed is a doubly periodic sum of smooth bumps (amplitude 2 mm,
wavelengths L and L/2, L = 0.2 m, largest slope 0.085) on a periodic domain, written as
an .npz DEM (terrain kind dem_file, 1 mm nodes) into the output directory; the free
surface is horizontal, 5 cm above the mean bed (fully wet). Frictionless, cubic
spline, k = 2.4, variable smoothing, adaptive step, 1 s (more than three crossings of
the domain by the wave speed), three particle spacings.

The model is not exactly lake-at-rest balanced, by design: its pressure is the
Savage-Hutter normal stress rho N H^2/2, N = g cos^2(theta), so a horizontal surface over
a sloping, curved bed feels -G^-1 (g grad b + N grad H + H grad N/2), nonzero at
O(g |grad b|^3 + g H |grad b| |grad grad b|). So the discrete check is that the code's
acceleration of the still lake (one 1 microsecond step) converges to this continuum
value of the model (computed in model_balance from the DEM's own sampled slope and
curvature), and the dynamic check is that the resulting sloshing stays small.

Tolerances and why. Balance residual max|a_SPH - a_model| / (g max|grad b|) <= 1 % at
the finest spacing, observed order >= 1.5 (the kernel sum's error is second order in R
at fixed k on a lattice). Largest speed over the run <= 1 % of c0 = sqrt(g H_mean) at the
coarsest and the finest spacing: 1 % of c0 (7 mm/s here) is below the flume's velocity
resolution (1 mm pixels at 20 fps, 2 cm/s).
Quick tolerances (spacings 20, 10 mm; issue 17: the quick run is judged by its own stated limits):
the balance residual <= 8 % at 10 mm, the full 1 % at 2.5 mm carried to 10 mm at the least order the
rung accepts, 1 % x (10/2.5)^1.5; the order >= 1.5 and the speed limits (1 % of c0, a physical
threshold, not a discretisation error) unscaled. Measured at quick resolution: residual 31.8/6.4 %,
order 2.31, largest speed 0.0058/0.0017 c0 (passes; with the full 1 % it failed). Full (10, 5,
2.5 mm): residual 6.4/1.65/0.40 %, order 2.00; 0.40 % x (10/2.5)^2 = 6.4 %, the 10 mm level itself.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np

from pysph2d import prepare, simulate
from pysph2d.case import Case, case_from_dict
from pysph2d.solver import Simulation

from .common import RungResult, observed_order, save_figure

NAME = "lake_at_rest"
TESTS = "well-balancing: a lake at rest over a bumpy DEM (spurious speeds)"
G = 9.81
L_M = 0.2
AMPLITUDE_M = 0.002
SURFACE_M = 0.05
K = 2.4
END_S = 1.0
FULL_SPACINGS_M = (0.01, 0.005, 0.0025)
QUICK_SPACINGS_M = (0.02, 0.01)
TOLERANCES = {
    "balance_residual_finest": {"max": 0.01},
    "order_balance_residual": {"min": 1.5},
    "max_speed_over_c0_coarsest": {"max": 0.01},
    "max_speed_over_c0_finest": {"max": 0.01},
}
# quick: the residual's 1 % at 2.5 mm carried to 10 mm at the least accepted order 1.5 (module docstring)
QUICK_RESIDUAL_MAX = (
    TOLERANCES["balance_residual_finest"]["max"]
    * (QUICK_SPACINGS_M[-1] / FULL_SPACINGS_M[-1]) ** TOLERANCES["order_balance_residual"]["min"]
)
QUICK_TOLERANCES = {**TOLERANCES, "balance_residual_finest": {"max": QUICK_RESIDUAL_MAX}}


def bed(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Doubly periodic bumps, period L_M, mean zero."""
    kx = 2 * math.pi / L_M
    return AMPLITUDE_M * (0.6 * np.cos(kx * x) * np.cos(kx * y) + 0.4 * np.sin(2 * kx * x + 0.7) * np.cos(kx * y - 0.3))


def write_dem(out_dir: Path, node_m: float = 0.001) -> str:
    """The bumpy bed as an .npz DEM covering the periodic domain with a margin; returns the file name."""
    xs = np.arange(-0.05, L_M + 0.05 + node_m / 2, node_m)
    gx, gy = np.meshgrid(xs, xs)
    name = "lake_at_rest_dem.npz"
    np.savez(out_dir / name, x_m=xs, y_m=xs, z_m=bed(gx, gy))
    return name


def case(spacing_m: float, dem: str, out_dir: Path) -> Case:
    """The lake at one particle spacing."""
    return case_from_dict(
        {
            "name": f"lake_at_rest_{spacing_m * 1000:g}mm",
            "terrain": {"kind": "dem_file", "file": dem},
            "release": {
                "kind": "box",
                "x_min_m": 0.0,
                "x_max_m": L_M,
                "y_min_m": 0.0,
                "y_max_m": L_M,
                "free_surface_m": SURFACE_M,
            },
            "material": {"rheology": "frictionless", "density_kg_m3": 1000.0},
            "numerics": {
                "particle_spacing_m": spacing_m,
                "smoothing_ratio": K,
                "end_time_s": END_S,
                "periodic_x_m": L_M,
                "periodic_x0_m": 0.0,
                "periodic_y_m": L_M,
                "periodic_y0_m": 0.0,
                "gravity_m_s2": G,
                "stop_at_rest": False,
            },
            "output": {"interval_s": 0.05, "grid_spacing_m": spacing_m},
        },
        base_dir=out_dir,
    )


def model_balance(sim: Simulation) -> np.ndarray:
    """The model's continuum acceleration of a still lake, -G^-1 (g grad b + N grad H + H grad N / 2),
    N = g/(1 + |grad b|^2), H = eta - b, with the DEM's own sampled slope and curvature at the particles:
    what the SPH pressure sum converges to (nonzero: the normal-stress pressure of Savage-Hutter)."""
    s = sim.terrain.sample(sim.x, sim.y)
    bx, by, bxx, bxy, byy = s["bx"], s["by"], s["bxx"], s["bxy"], s["byy"]
    one = 1.0 + bx * bx + by * by
    big_h = SURFACE_M - s["b"]
    n = G / one
    nx = -2.0 * G * (bx * bxx + by * bxy) / one**2
    ny = -2.0 * G * (bx * bxy + by * byy) / one**2
    fx = G * bx + n * (-bx) + 0.5 * big_h * nx
    fy = G * by + n * (-by) + 0.5 * big_h * ny
    proj = (bx * fx + by * fy) / one
    return np.stack([-(fx - proj * bx), -(fy - proj * by)])


def initial_balance(spacing_m: float, dem: str, out_dir: Path) -> dict[str, float]:
    """The code's acceleration of the still lake (one tiny step) against the model's continuum value."""
    sim = prepare(case(spacing_m, dem, out_dir))
    dt = 1e-6
    sim.step(dt)
    sim.x -= dt * sim.u  # the drift moved the particles: compare at the start positions
    sim.y -= dt * sim.v
    a_sph = np.stack([sim.u / dt, sim.v / dt])
    a_mod = model_balance(sim)
    s = sim.terrain.sample(sim.x, sim.y)
    drive = G * float(np.max(np.hypot(s["bx"], s["by"])))
    return {
        "residual": float(np.max(np.hypot(*(a_sph - a_mod)))) / drive,
        "sph": float(np.max(np.hypot(*a_sph))) / drive,
        "model": float(np.max(np.hypot(*a_mod))) / drive,
        "max_slope": drive / G,
    }


def spurious(spacing_m: float, dem: str, out_dir: Path, smoothing: str = "variable") -> dict[str, Any]:
    """Largest speed over the run (and its history) relative to c0, and the free-surface deviation."""
    res = simulate(case(spacing_m, dem, out_dir).replace(numerics={"smoothing": smoothing}))
    c0 = math.sqrt(G * SURFACE_M)
    snaps = res.snapshots
    eta = snaps["z_m"] + snaps["h_m"] * np.sqrt(1.0 + _slope2(snaps["x_m"], snaps["y_m"]))
    return {
        "time": res.series["time_s"],
        "speed": res.series["max_speed_m_s"] / c0,
        "max": float(np.max(res.series["max_speed_m_s"]) / c0),
        "surface_dev_m": float(np.max(np.abs(eta - SURFACE_M))),
    }


def _slope2(x: np.ndarray, y: np.ndarray, d: float = 1e-6) -> np.ndarray:
    bx = (bed(x + d, y) - bed(x - d, y)) / (2 * d)
    by = (bed(x, y + d) - bed(x, y - d)) / (2 * d)
    return bx * bx + by * by


def run(quick: bool = False, out_dir: Path = Path(".")) -> RungResult:
    """Initial balance at each spacing and its order; the spurious speed over 1 s; one figure."""
    spacings = QUICK_SPACINGS_M if quick else FULL_SPACINGS_M
    dem = write_dem(out_dir)
    bal = [initial_balance(d, dem, out_dir) for d in spacings]
    runs = [spurious(d, dem, out_dir) for d in spacings]
    fixed = spurious(spacings[-1], dem, out_dir, "fixed")
    res_ = [b["residual"] for b in bal]
    metrics: dict[str, float] = {
        "max_slope": bal[0]["max_slope"],
        "balance_residual_finest": res_[-1],
        "order_balance_residual": observed_order(res_, list(spacings)),
        "model_imbalance_over_drive": bal[-1]["model"],
        "max_speed_over_c0_coarsest": runs[0]["max"],
        "max_speed_over_c0_finest": runs[-1]["max"],
        "max_speed_over_c0_finest_fixed_smoothing": fixed["max"],
    }
    for d, b, r in zip(spacings, bal, runs):
        metrics[f"balance_residual_{d * 1000:g}mm"] = b["residual"]
        metrics[f"max_speed_over_c0_{d * 1000:g}mm"] = r["max"]
        metrics[f"surface_deviation_{d * 1000:g}mm_m"] = r["surface_dev_m"]
    tolerances = QUICK_TOLERANCES if quick else TOLERANCES
    fig = _figure(runs, fixed, spacings, out_dir)
    c0 = math.sqrt(G * SURFACE_M)
    speeds = ", ".join(f"{r['max']:.3g}" for r in runs)
    resids = ", ".join(f"{x:.3g}" for x in res_)
    notes = (
        f"<p>Periodic {L_M} m square, bed amplitude {AMPLITUDE_M * 1000:g} mm (largest slope "
        f"{metrics['max_slope']:.3f}), free surface {SURFACE_M * 100:g} cm above the mean bed, c0 = {c0:.3f} m/s; "
        f"spacings {', '.join(f'{d * 1000:g}' for d in spacings)} mm, cubic spline, k = {K}, variable "
        f"smoothing, AV alpha = 0.1 (defaults), adaptive step.</p>"
        f"<p><b>The model is not exactly lake-at-rest balanced, by design:</b> its pressure is the "
        f"Savage-Hutter normal stress rho N H²/2 with N = g cos²(theta), so a horizontal free surface over a "
        f"sloping bed feels -G⁻¹(g grad b + N grad H + H grad N/2) = O(g |grad b|³ + g H |grad b| |grad grad b|), "
        f"{metrics['model_imbalance_over_drive']:.3g} of the bed drive g |grad b| here. The discrete check is "
        f"therefore that the code's acceleration of the still lake (one 1 µs step) converges to this "
        f"continuum value: residual / (g max|grad b|) = {resids}, observed order "
        f"{metrics['order_balance_residual']:.2f} (tolerance: &lt;= "
        f"{100 * tolerances['balance_residual_finest']['max']:.3g} % at the finest spacing, order &gt;= 1.5; "
        f"the kernel sum's error is second order in R at fixed k on a lattice"
        f"{'; quick: the full 1 % at 2.5 mm carried to 10 mm at order 1.5' if quick else ''}).</p>"
        f"<p>Spurious speed over {END_S:g} s (tolerance 1 % of c0 at the coarsest and the "
        f"finest spacing): {speeds}. "
        f"With a fixed smoothing length at the finest spacing: {fixed['max']:.3g}.</p>" + _instability_note(runs, fixed)
    )
    return RungResult(
        NAME, TESTS, metrics, tolerances, [fig], notes, "balance_residual_finest", "order_balance_residual"
    )


def _instability_note(runs: list[dict], fixed: dict) -> str:
    """Whether the finest still lake stayed at the level of the model imbalance, or ran away."""
    if runs[-1]["max"] <= 0.01:
        return (
            "<p>History: before commit 129ebf8 (variable radius made consistent with the current positions "
            "before each step) the finest lake ran away (0.44 c0 after 1 s, growing about fivefold every "
            "0.1 s); it now stays at the level of the model imbalance, like the fixed-R run.</p>"
        )
    return (
        f"<p><b>Finding:</b> with the default variable smoothing the still lake runs away at the finest "
        f"spacing ({runs[-1]['max']:.3g} c0) while a fixed R stays at {fixed['max']:.3g}: the same instability "
        f"the cfl rung measures on a flat lattice. Reported to the lead.</p>"
    )


def _figure(runs: list[dict], fixed: dict, spacings: tuple[float, ...], out_dir: Path) -> str:
    fig, ax = plt.subplots(figsize=(6, 3.8))
    for d, r in zip(spacings, runs):
        ax.semilogy(r["time"][1:], np.maximum(r["speed"][1:], 1e-12), label=f"i = {d * 1000:g} mm")
    ax.semilogy(
        fixed["time"][1:],
        np.maximum(fixed["speed"][1:], 1e-12),
        "k--",
        label=f"i = {spacings[-1] * 1000:g} mm, fixed R",
    )
    ax.axhline(0.01, color="k", ls=":", lw=1, label="tolerance")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("max speed / sqrt(g H)")
    ax.legend(fontsize=8)
    ax.set_title("Lake at rest over a bumpy DEM: spurious speed")
    return save_figure(fig, out_dir, "lake_at_rest.png")
