"""Rung `huppert`: a planar viscous gravity current on a horizontal bed (Huppert 1982).

What it tests. With tau_y = 0 the Bingham closure is exactly Newtonian,
tau_b = 3 mu U/h. At late times, when inertia is negligible, the depth-averaged model
reduces to the lubrication equation h_t = kappa (h^3 h_x)_x, kappa = rho g/(3 mu), whose
similarity solution for a fixed area q (per unit width, in x > 0) has its front at
x_N = eta_N (kappa q^3 t)^(1/5), eta_N = 1.411 (theory.md §3 R7; verification/analytical.py
huppert_front). A symmetric rectangle (2 x 5 cm by 3 cm; q = 1.5e-3 m^2 on each side) in a
strip periodic across spreads for 30 s; mu = 10 Pa s keeps the Reynolds number
rho U h/mu below 0.05 after the first second. The viscous part of the closure is tested
in isolation, with the pressure term, over a long time.

Measured: the half-extent of the 1 mm contour of the SPH thickness (the observables'
threshold; for the exact profile h ~ (x_N - x)^(1/3) it sits within 0.1 % of x_N here)
at t = 10 ... 30 s; the exponent of a log-log fit over that window and the prefactor
x_N / (kappa q^3 t)^(1/5) at 30 s.

Tolerances and why. Exponent 0.2 +- 0.02 and prefactor within 5 % of 1.411 at the
finest spacing: theory.md §3 R7 asks 0.2 +- 0.01 and 2-3 % at the finest resolution of a
convergence study; here the front is smeared over one kernel radius (R ~ 5 mm, 3 % of
x_N) and the current has not forgotten its initial length by t = 10 s (the virtual
origin shifts the fitted exponent by ~0.01), so twice that.

Quick tolerances (issue 17: the quick run is judged by limits of its own, stated here). The quick run
(i = 5 mm, to 16 s) was first judged by the full run's limits and failed them (exponent error 0.0213).
The error is the resolution's, not the window's. Measured on 2026-12-16, fitting over 10..30 s, the
exponent is 0.1804 / 0.1914 / 0.1931 at 5 / 2.5 / 2 mm. Over 10..16 s at 5 mm it is 0.1787, and over
16..30 s 0.1798. Between 5 and 2.5 mm the exponent error falls at order 1.19, and between 2.5 and 2 mm
at 0.99: first order in i, the formal order of a smeared front (theory.md section 3). So the quick
limits are the full ones carried from 2 mm to 5 mm at first order, 2.5 times as wide: 0.05 on the
exponent and 12.5 % on the prefactor. The full-resolution limits are unchanged.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from pysph2d import simulate
from pysph2d.case import Case

from .analytical import huppert_eta_n, huppert_front
from .common import RungResult, save_figure
from .strip import centreline_depth, strip_case, strip_width_m

NAME = "huppert"
TESTS = "viscous closure: planar Newtonian gravity current, front ~ t^(1/5) (1D strip)"
G = 9.81
RHO, MU = 1000.0, 10.0
HALF_M, H0_M = 0.05, 0.03
K = 2.4
T_FIT_S = (10.0, 30.0)
FULL_SPACING_M, QUICK_SPACING_M = 0.002, 0.005
QUICK_FACTOR = QUICK_SPACING_M / FULL_SPACING_M  # the full limits carried at first order (docstring)
THRESHOLD_M = 0.001


def case(spacing_m: float, end_time_s: float) -> Case:
    """The symmetric rectangle on the horizontal strip, Bingham with zero yield stress."""
    return strip_case(
        f"huppert_{spacing_m * 1000:g}mm",
        spacing_m,
        K,
        (-0.4, 0.8),
        (-HALF_M, HALF_M),
        {"thickness_m": H0_M, "front_x_m": 0.0},
        {"rheology": "bingham", "density_kg_m3": RHO, "yield_stress_pa": 0.0, "viscosity_pa_s": MU},
        {"end_time_s": end_time_s, "gravity_m_s2": G, "stop_at_rest": False},
        {"interval_s": 2.0, "thickness_threshold_m": THRESHOLD_M},
    )


def fronts(spacing_m: float, end_time_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Output times and the half-extent of the 1 mm contour on the centre line."""
    res = simulate(case(spacing_m, end_time_s))
    s = res.snapshots
    width = strip_width_m(spacing_m, K)
    gx = np.arange(-0.4, 0.4, spacing_m / 4)
    half = []
    for k in range(s["time_s"].size):
        wet = gx[centreline_depth(s, k, gx, width) > THRESHOLD_M]
        half.append(0.5 * float(wet.max() - wet.min()))
    return s["time_s"], np.array(half)


def run(quick: bool = False, out_dir: Path = Path(".")) -> RungResult:
    """One spacing, front exponent and prefactor over the late window; one figure."""
    spacing = QUICK_SPACING_M if quick else FULL_SPACING_M
    end = 16.0 if quick else T_FIT_S[1]
    t, xf = fronts(spacing, end)
    window = (t >= T_FIT_S[0] - 1e-9) & (t <= end + 1e-9)
    slope = float(np.polyfit(np.log(t[window]), np.log(xf[window]), 1)[0])
    q = HALF_M * H0_M
    prefactor = float(xf[-1] / (huppert_front(np.array([t[-1]]), q, MU, RHO, G)[0] / huppert_eta_n()))
    metrics = {
        "front_exponent": slope,
        "front_exponent_error": abs(slope - 0.2),
        "prefactor": prefactor,
        "prefactor_rel_error": abs(prefactor / huppert_eta_n() - 1),
        "front_final_m": float(xf[-1]),
        "front_exact_final_m": float(huppert_front(np.array([t[-1]]), q, MU, RHO, G)[0]),
    }
    scale = QUICK_FACTOR if quick else 1.0
    tolerances = {"front_exponent_error": {"max": 0.02 * scale}, "prefactor_rel_error": {"max": 0.05 * scale}}
    fig = _figure(t, xf, q, out_dir)
    notes = (
        f"<p>rho = {RHO:g} kg/m³, mu = {MU:g} Pa s, tau_y = 0; rectangle 2 × {HALF_M * 100:g} cm × "
        f"{H0_M * 100:g} cm "
        f"(q = {q:.2g} m² per side); i = {spacing * 1000:g} mm, cubic spline, k = {K}, variable smoothing, "
        f"adaptive step, {end:g} s. Fitted exponent over t = {T_FIT_S[0]:g}..{end:g} s: {slope:.4f} (exact 0.2); "
        f"prefactor at {t[-1]:g} s: {prefactor:.4f} (exact {huppert_eta_n():.4f}); front "
        f"{100 * xf[-1]:.2f} cm against {100 * metrics['front_exact_final_m']:.2f} cm.</p>"
    )
    return RungResult(NAME, TESTS, metrics, tolerances, [fig], notes, "prefactor_rel_error", "")


def _figure(t: np.ndarray, xf: np.ndarray, q: float, out_dir: Path) -> str:
    fig, ax = plt.subplots(figsize=(6, 4))
    tt = np.linspace(max(t[1], 0.5), t[-1], 100)
    ax.loglog(t[1:], xf[1:] * 100, "o", label="SPH, 1 mm contour")
    ax.loglog(tt, huppert_front(tt, q, MU, RHO, G) * 100, "k-", label="Huppert (1982), lubrication")
    ax.axvspan(T_FIT_S[0], t[-1], color="0.9", label="fit window")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("front x_N (cm)")
    ax.legend(fontsize=8)
    ax.set_title("Planar viscous gravity current")
    return save_figure(fig, out_dir, "huppert.png")
