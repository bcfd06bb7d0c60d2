"""Rung `thacker`: Thacker's (1981) planar surface oscillating in a paraboloidal bowl.

What it tests. In the bowl b = -h0 (1 - r^2/a^2) a lens of water with a planar, tilted
free surface moves rigidly: every particle has the same velocity
eta0 omega (-sin omega t, cos omega t), the wet disc of radius a circles the centre
along eta0 (cos omega t, sin omega t), omega = sqrt(2 g h0)/a (theory.md §3 R5;
verification/analytical.py thacker). This tests the curved-bed terms of the DEM
formulation, the moving wet/dry margin and the long-time phase. The bowl is an .npz
DEM (1 cm nodes) written to the output directory; the lens is a disc release whose
particle volumes and velocities an effect sets to the exact t = 0 state. Frictionless,
cubic spline, k = 2.4, variable smoothing, adaptive step; one period.

The model is not the plain shallow-water system Thacker solved: it is the
bead-on-a-surface (Savage-Hutter-consistent) form, whose gravity drive is
g grad b/(1 + |grad b|^2) and whose pressure uses g cos^2(theta). With the rim slope
2 h0/a = 0.1 both differ from Thacker's by ~|grad b|^2 <= 1.2 %, which shifts the
frequency by about half that: after one period a phase lag of ~2 pi x 0.6 % = 0.04 rad,
a centroid error of ~4 % of eta0. So the tolerance is: centroid error after one period
<= 10 % of eta0 at the finest spacing (the model's own ~4 % plus the discretisation);
the volume-weighted mean velocity within 10 % of eta0 omega; the L1 depth error
against Thacker's exact depth <= 10 % (the margin is smeared over R on a lens only
20 R across at the finest spacing) and decreasing under refinement. (The measured
centroid error turns out far below the ~4 % estimate: the two O(|grad b|^2) changes of
the model partly cancel for this flow; the tolerance is kept as stated beforehand.)
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np

from pysph2d import simulate
from pysph2d.case import Case, case_from_dict
from pysph2d.effects import Effect, ParticleState
from pysph2d.observables import depth_on_grid

from .analytical import thacker
from .common import RungResult, observed_order, save_figure

NAME = "thacker"
TESTS = "curved bed, wet/dry margin and phase: Thacker's planar surface in a paraboloid (one period)"
G = 9.81
H0_M, A_M, ETA0_M = 0.025, 0.5, 0.05
K = 2.4
FULL_SPACINGS_M = (0.02, 0.01)
QUICK_SPACINGS_M = (0.04, 0.02)


def omega() -> float:
    """Angular frequency sqrt(2 g h0)/a."""
    return math.sqrt(2 * G * H0_M) / A_M


def bowl(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The paraboloid bed."""
    return -H0_M * (1.0 - (x * x + y * y) / A_M**2)


def write_dem(out_dir: Path, node_m: float = 0.01) -> str:
    """The bowl as an .npz DEM; returns the file name."""
    xs = np.arange(-1.6 * A_M, 1.6 * A_M + node_m / 2, node_m)
    gx, gy = np.meshgrid(xs, xs)
    name = "thacker_bowl.npz"
    np.savez(out_dir / name, x_m=xs, y_m=xs, z_m=bowl(gx, gy))
    return name


class ThackerStart(Effect):
    """Effect: particle volumes (eta - b) i^2 and the uniform velocity of Thacker's t = 0 state."""

    def __init__(self, spacing_m: float) -> None:
        super().__init__()
        self.spacing = spacing_m

    def setup(self, sim: ParticleState) -> None:
        """Set the exact initial state on the disc release's lattice."""
        h, u, v = thacker(sim.x, sim.y, 0.0, H0_M, A_M, ETA0_M, G)
        sim.volume[:] = np.maximum(h, 1e-6 * H0_M) * self.spacing**2
        sim.u[:] = u
        sim.v[:] = np.where(h > 0, v, ETA0_M * omega())  # the rim points move with the lens


def case(spacing_m: float, dem: str, out_dir: Path) -> Case:
    """The lens in the bowl at one spacing, for one period."""
    period = 2 * math.pi / omega()
    return case_from_dict(
        {
            "name": f"thacker_{spacing_m * 1000:g}mm",
            "terrain": {"kind": "dem_file", "file": dem},
            "release": {"kind": "disc", "centre_x_m": ETA0_M, "centre_y_m": 0.0, "radius_m": A_M, "thickness_m": 0.01},
            "material": {"rheology": "frictionless", "density_kg_m3": 1000.0},
            "numerics": {
                "particle_spacing_m": spacing_m,
                "smoothing_ratio": K,
                "end_time_s": period,
                "gravity_m_s2": G,
                "stop_at_rest": False,
            },
            "output": {"interval_s": period / 8},
        },
        base_dir=out_dir,
    )


def measure(spacing_m: float, dem: str, out_dir: Path) -> dict[str, Any]:
    """Centroid orbit, mean velocity and L1 depth error over the period."""
    res = simulate(case(spacing_m, dem, out_dir), effects=[ThackerStart(spacing_m)])
    s = res.snapshots
    w = omega()
    out: dict[str, Any] = {"t": s["time_s"], "cx": [], "cy": [], "cx_e": [], "cy_e": [], "vel": [], "l1": []}
    g = np.arange(-1.2 * A_M, 1.2 * A_M, spacing_m / 2)
    gx, gy = np.meshgrid(g, g)
    for k, t in enumerate(s["time_s"]):
        vol = s["volume_m3"][k]
        out["cx"].append(float(np.sum(vol * s["x_m"][k]) / vol.sum()))
        out["cy"].append(float(np.sum(vol * s["y_m"][k]) / vol.sum()))
        out["cx_e"].append(ETA0_M * math.cos(w * t))
        out["cy_e"].append(ETA0_M * math.sin(w * t))
        ue, ve = -ETA0_M * w * math.sin(w * t), ETA0_M * w * math.cos(w * t)
        um, vm = np.sum(vol * s["u_m_s"][k]) / vol.sum(), np.sum(vol * s["v_m_s"][k]) / vol.sum()
        out["vel"].append(float(math.hypot(um - ue, vm - ve) / (ETA0_M * w)))
        h = depth_on_grid(s["x_m"][k], s["y_m"][k], vol, s["radius_m"][k], "cubic_spline", g, g)
        he = thacker(gx, gy, float(t), H0_M, A_M, ETA0_M, G)[0]
        out["l1"].append(float(np.sum(np.abs(h - he)) / np.sum(he)))
    err = np.hypot(np.array(out["cx"]) - out["cx_e"], np.array(out["cy"]) - out["cy_e"]) / ETA0_M
    out.update({"centroid_err": err, "final_h": h, "final_he": he, "grid": g})
    return out


def run(quick: bool = False, out_dir: Path = Path(".")) -> RungResult:
    """Two spacings over one period; centroid, velocity and depth errors; one figure."""
    spacings = QUICK_SPACINGS_M if quick else FULL_SPACINGS_M
    dem = write_dem(out_dir)
    runs = [measure(d, dem, out_dir) for d in spacings]
    fin = runs[-1]
    l1 = [float(np.mean(r["l1"][1:])) for r in runs]
    metrics: dict[str, float] = {
        "centroid_error_over_eta0_one_period": float(fin["centroid_err"][-1]),
        "centroid_max_error_over_eta0": float(np.max(fin["centroid_err"])),
        "mean_velocity_max_rel_error": float(np.max(fin["vel"])),
        "L1_depth_finest": l1[-1],
        "order_depth": observed_order(l1, list(spacings)),
        "period_s": 2 * math.pi / omega(),
    }
    for d, r, e in zip(spacings, runs, l1):
        metrics[f"L1_depth_{d * 1000:g}mm"] = e
        metrics[f"centroid_error_one_period_{d * 1000:g}mm"] = float(r["centroid_err"][-1])
    tolerances = {
        "centroid_error_over_eta0_one_period": {"max": 0.1},
        "mean_velocity_max_rel_error": {"max": 0.1},
        "L1_depth_finest": {"max": 0.1},
        "order_depth": {"min": 0.0},
    }
    fig = _figure(fin, spacings[-1], out_dir)
    notes = (
        f"<p>h0 = {H0_M * 100:g} cm, a = {A_M:g} m, eta0 = {ETA0_M * 100:g} cm, period "
        f"{metrics['period_s']:.3f} s; spacings {', '.join(f'{d * 100:g}' for d in spacings)} cm, cubic spline, "
        f"k = {K}, variable smoothing, AV alpha = 0.1, adaptive step. After one period the centroid is "
        f"{100 * metrics['centroid_error_over_eta0_one_period']:.2f} % of eta0 from Thacker's (largest over the "
        f"period {100 * metrics['centroid_max_error_over_eta0']:.2f} %); the mean velocity is within "
        f"{100 * metrics['mean_velocity_max_rel_error']:.2f} % of eta0 omega; L1 depth error (mean over the "
        f"period) {', '.join(f'{100 * e:.2f} %' for e in l1)}.</p>"
    )
    return RungResult(
        NAME, TESTS, metrics, tolerances, [fig], notes, "centroid_error_over_eta0_one_period", "order_depth"
    )


def _figure(r: dict[str, Any], spacing: float, out_dir: Path) -> str:
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    th = np.linspace(0, 2 * np.pi, 200)
    axes[0].plot(ETA0_M * np.cos(th) * 100, ETA0_M * np.sin(th) * 100, "k-", lw=1, label="exact orbit")
    axes[0].plot(np.array(r["cx"]) * 100, np.array(r["cy"]) * 100, "o-", ms=4, label="SPH centroid")
    axes[0].set_aspect("equal")
    axes[0].set_xlabel("x (cm)")
    axes[0].set_ylabel("y (cm)")
    axes[0].legend(fontsize=8)
    axes[0].set_title("Centroid orbit over one period")
    g, j = r["grid"], r["grid"].size // 2
    axes[1].plot(g, r["final_h"][j] * 100, label="SPH")
    axes[1].plot(g, r["final_he"][j] * 100, "k--", label="exact")
    axes[1].set_xlabel("x (m) at y = 0")
    axes[1].set_ylabel("depth (cm)")
    axes[1].legend(fontsize=8)
    axes[1].set_title(f"Depth after one period, i = {spacing * 100:g} cm")
    return save_figure(fig, out_dir, "thacker.png")
