"""Rung `bingham_uniform`: steady uniform Bingham flow on a 30 degree incline.

What it tests. A layer of uniform bed-normal thickness h on a plane, periodic in
both plan directions (no gradients, so no pressure force), obeys
dU/dt = g sin(theta) - tau_b(U, h)/(rho h) and settles at the exact terminal speed
U = h tau_b (1 - zeta)^2 (2 + zeta)/(6 mu), tau_b = rho g h sin(theta), zeta = tau_y/tau_b
(theory.md §2.1). This checks, together and separately from the SPH sums: the
steep-slope drive g sin(theta) along the bed (a plain shallow-water source -g grad b
would give tau_b = rho g h sin(theta)/cos^2(theta), 33 % too much at 30 degrees), the
bed-normal thickness h = H cos(theta) used in the basal stress, and the exact root of
the Bingham cubic. Layers of h = 0.8, 1.5, 3 and 10 h_c, h_c = tau_y/(rho g sin theta);
the first must stay exactly at rest for all time (the implicit yield step). From the
model's basal stress tau_b (snapshot tau_b_pa) the plug thickness h_p = h tau_y/tau_b and
the velocity profile u(z) are reconstructed and plotted over the exact profile. The
discrete arrest thickness is bracketed by bisection, with this rung's material and
with the flume mud (W = 0.67, theory.md §0 table), for the paper reproduction.

Tolerances and why.
* tau_b balance (steady tau_b against rho g h_model sin(theta), h_model the code's own
  bed-normal thickness): <= 1e-6. At the fixed point of the step the drive and the
  implicit friction balance exactly, so only the remaining transient (t_end >= 15
  relaxation times rho h^2/(3 mu)) is left; a wrong slope factor would give 0.33.
* closure (U against the exact U at h_model): <= 1e-5; the root solver is exact to ~1e-12,
  the rest is the transient.
* U against the exact U at the nominal h: <= 1 %. The SPH depth of a regular lattice
  differs from the nominal depth by the lattice sum error of the kernel (2.4e-4 here,
  measured and reported; theory.md §1.8 table: 1e-3 at k = 2..3), which dlnU/dlnh <= 6 at
  h >= 1.5 h_c amplifies to <= 0.6 %.
* plug thickness from the model's tau_b against h_c: <= 1e-3 relative (same depth bias).
* 0.8 h_c: the maximum speed after the run must be exactly 0.
* arrest thickness: |h_arrest/h_c - 1| <= 1e-3 (the depth bias, 2.4e-4, moves it).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np

from pysph2d import prepare, simulate
from pysph2d.case import Case, case_from_dict

from .analytical import bingham_arrest_thickness, bingham_plug_thickness, bingham_profile, bingham_terminal_velocity
from .common import RungResult, save_figure

NAME = "bingham_uniform"
TESTS = "steep-slope drive, bed-normal thickness and exact Bingham law: uniform flow on a 30° incline"
G = 9.81
THETA_DEG = 30.0
RHO, TAU_Y, MU = 1600.0, 100.0, 40.0  # mu chosen so the thickest layer relaxes in 0.2 s (see notes)
FACTORS = (0.8, 1.5, 3.0, 10.0)
K = 2.4
FLUME_MUD = {"density_kg_m3": 1605.0, "yield_stress_pa": 136.0, "viscosity_pa_s": 0.052}  # W = 0.67
RELAX_TIMES = 15.0


def theta() -> float:
    """Slope angle, rad."""
    return math.radians(THETA_DEG)


def layer_case(
    thickness_m: float, spacing_m: float, end_time_s: float, material: dict[str, float] | None = None
) -> Case:
    """A uniform layer on the 30 degree plane, periodic over 20 x 10 spacings."""
    lx, ly = 20 * spacing_m, 10 * spacing_m
    mat = {
        "rheology": "bingham",
        "density_kg_m3": RHO,
        "yield_stress_pa": TAU_Y,
        "viscosity_pa_s": MU,
        **(material or {}),
    }
    return case_from_dict(
        {
            "name": f"bingham_uniform_{thickness_m * 1000:.3g}mm",
            "terrain": {
                "kind": "plane",
                "incline_deg": THETA_DEG,
                "length_m": 2 * lx,
                "width_m": 2 * ly,
                "x0_m": 0.0,
                "y0_m": 0.0,
                "grid_spacing_m": spacing_m,
            },
            "release": {
                "kind": "box",
                "x_min_m": 0.5 * lx,
                "x_max_m": 1.5 * lx,
                "y_min_m": 0.5 * ly,
                "y_max_m": 1.5 * ly,
                "thickness_m": thickness_m,
            },
            "material": mat,
            "numerics": {
                "particle_spacing_m": spacing_m,
                "smoothing_ratio": K,
                "end_time_s": end_time_s,
                "periodic_x_m": lx,
                "periodic_x0_m": 0.5 * lx,
                "periodic_y_m": ly,
                "periodic_y0_m": 0.5 * ly,
                "gravity_m_s2": G,
            },
            "output": {"interval_s": end_time_s / 40},
        }
    )


def relaxation_time_s(thickness_m: float) -> float:
    """Newtonian relaxation time rho h^2/(3 mu): an upper bound of the Bingham one."""
    return RHO * thickness_m**2 / (3 * MU)


def steady_run(factor: float, spacing_m: float) -> dict[str, Any]:
    """Run one layer of factor * h_c to steady state; the model's U, tau_b, h and their exact values."""
    hc = bingham_arrest_thickness(TAU_Y, RHO, theta(), G)
    h = factor * hc
    end = max(0.5, RELAX_TIMES * relaxation_time_s(h))
    res = simulate(layer_case(h, spacing_m, end))
    snaps = res.snapshots
    speed = res.series["max_speed_m_s"]
    h_model = float(np.mean(snaps["h_m"][-1]))
    tau_b = float(np.mean(snaps["tau_b_pa"][-1]))
    return {
        "factor": factor,
        "h": h,
        "h_model": h_model,
        "U": float(speed[-1]),
        "U_spread": float(np.ptp(speed[-1:])),
        "tau_b": tau_b,
        "tau_b_spread": float(np.ptp(snaps["tau_b_pa"][-1])),
        "U_exact": bingham_terminal_velocity(h, TAU_Y, MU, RHO, theta(), G),
        "U_exact_model_h": bingham_terminal_velocity(h_model, TAU_Y, MU, RHO, theta(), G),
        "time": res.series["time_s"],
        "speed": speed,
        "end_time_s": end,
    }


def stays_at_rest(factor: float, spacing_m: float, steps: int) -> tuple[float, int]:
    """Step a layer of factor * h_c many times at the stability limit; its largest speed and the steps run."""
    hc = bingham_arrest_thickness(TAU_Y, RHO, theta(), G)
    sim = prepare(layer_case(factor * hc, spacing_m, 1.0))
    dt = 0.9 * sim.dt_limit_s
    top = 0.0
    for _ in range(steps):
        sim.step(dt)
        top = max(top, float(np.max(np.hypot(sim.u, sim.v))))
    return top, steps


def moves(factor: float, spacing_m: float, material: dict[str, float], hc: float) -> bool:
    """Whether a layer of factor * h_c starts to move within three steps."""
    sim = prepare(layer_case(factor * hc, spacing_m, 1.0, material))
    for _ in range(3):
        sim.step(0.5 * sim.dt_limit_s)
    return bool(np.any(sim.u != 0.0))


def arrest_ratio(spacing_m: float, material: dict[str, float], iterations: int = 14) -> float:
    """Discrete arrest thickness over the exact h_c, by bisection on the layer thickness."""
    hc = bingham_arrest_thickness(material["yield_stress_pa"], material["density_kg_m3"], theta(), G)
    lo, hi = 0.95, 1.05
    if moves(lo, spacing_m, material, hc) or not moves(hi, spacing_m, material, hc):
        return math.nan
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if moves(mid, spacing_m, material, hc) else (mid, hi)
    return 0.5 * (lo + hi)


def run(quick: bool = False, out_dir: Path = Path(".")) -> RungResult:
    """Four layers, the rest test, the arrest bisection, the profile reconstruction, two figures."""
    spacing = 0.02 if quick else 0.01
    flowing = [steady_run(f, spacing) for f in FACTORS[1:]]
    top_rest, n_rest = stays_at_rest(FACTORS[0], spacing, 300 if quick else 2000)
    ratio = arrest_ratio(spacing, {"density_kg_m3": RHO, "yield_stress_pa": TAU_Y, "viscosity_pa_s": MU})
    ratio_mud = arrest_ratio(spacing, FLUME_MUD)
    hc = bingham_arrest_thickness(TAU_Y, RHO, theta(), G)
    metrics: dict[str, float] = {
        "rest_max_speed_m_s": top_rest,
        "rest_steps": float(n_rest),
        "arrest_thickness_ratio": ratio,
        "arrest_thickness_ratio_flume_mud": ratio_mud,
        "flume_mud_h_c_m": bingham_arrest_thickness(
            FLUME_MUD["yield_stress_pa"], FLUME_MUD["density_kg_m3"], theta(), G
        ),
        "depth_sum_ratio": flowing[0]["h_model"] / flowing[0]["h"],
    }
    worst = {"balance": 0.0, "closure": 0.0, "nominal": 0.0, "plug": 0.0, "profile": 0.0}
    for r in flowing:
        tag = f"{r['factor']:g}hc"
        balance = abs(r["tau_b"] / (RHO * G * r["h_model"] * math.sin(theta())) - 1)
        closure = abs(r["U"] / r["U_exact_model_h"] - 1)
        nominal = abs(r["U"] / r["U_exact"] - 1)
        plug = abs(bingham_plug_thickness(r["h_model"], r["tau_b"], TAU_Y) / hc - 1)
        z = np.linspace(0, r["h"], 201)
        exact = bingham_profile(z, r["h"], RHO * G * r["h"] * math.sin(theta()), TAU_Y, MU)
        model = bingham_profile(z * r["h_model"] / r["h"], r["h_model"], r["tau_b"], TAU_Y, MU)
        profile = float(np.max(np.abs(model - exact)) / np.max(exact))
        metrics.update(
            {
                f"U_{tag}_m_s": r["U"],
                f"U_exact_{tag}_m_s": r["U_exact"],
                f"U_rel_error_{tag}": nominal,
                f"closure_rel_error_{tag}": closure,
                f"tau_b_balance_error_{tag}": balance,
                f"plug_rel_error_{tag}": plug,
                f"profile_max_rel_error_{tag}": profile,
            }
        )
        for key, val in zip(worst, (balance, closure, nominal, plug, profile)):
            worst[key] = max(worst[key], val)
    metrics.update(
        {
            "max_tau_b_balance_error": worst["balance"],
            "max_closure_rel_error": worst["closure"],
            "max_U_rel_error": worst["nominal"],
            "max_plug_rel_error": worst["plug"],
            "max_profile_rel_error": worst["profile"],
        }
    )
    tolerances = {
        "rest_max_speed_m_s": {"max": 0.0},
        "max_tau_b_balance_error": {"max": 1e-6},
        "max_closure_rel_error": {"max": 1e-5},
        "max_U_rel_error": {"max": 0.01},
        "max_plug_rel_error": {"max": 1e-3},
        "max_profile_rel_error": {"max": 0.01},
        "arrest_thickness_ratio": {"min": 0.999, "max": 1.001},
        "arrest_thickness_ratio_flume_mud": {"min": 0.999, "max": 1.001},
    }
    figs = [_profile_figure(flowing, out_dir), _approach_figure(flowing, out_dir)]
    notes = _notes(metrics, spacing, flowing)
    return RungResult(NAME, TESTS, metrics, tolerances, figs, notes, "max_U_rel_error", "")


def _notes(m: dict[str, float], spacing: float, flowing: list[dict[str, Any]]) -> str:
    hc = bingham_arrest_thickness(TAU_Y, RHO, theta(), G)
    rows = "".join(
        f"<tr><td>{r['factor']:g}</td><td>{r['h'] * 100:.3f}</td><td>{r['U_exact']:.5g}</td>"
        f"<td>{r['U']:.5g}</td><td>{r['tau_b']:.5g}</td><td>{r['end_time_s']:.2f}</td></tr>"
        for r in flowing
    )
    return (
        f"<p>Periodic 20 × 10 lattice, i = {spacing * 100:g} cm, cubic spline, k = {K}, variable smoothing, "
        f"adaptive step (Courant 0.4). Material rho = {RHO:g} kg/m³, tau_y = {TAU_Y:g} Pa, mu = {MU:g} Pa s, "
        f"h_c = {hc * 100:.4f} cm. The viscosity is large so that the thickest layer (10 h_c) relaxes to its "
        f"terminal speed in rho h²/(3 mu) = {relaxation_time_s(10 * hc):.2f} s; the steady law holds for any "
        f"mu, so this loses nothing. Each run lasts {RELAX_TIMES:g} relaxation times (at least 0.5 s).</p>"
        f"<table><tr><th>h/h_c</th><th>h (cm)</th><th>U exact (m/s)</th><th>U SPH (m/s)</th>"
        f"<th>tau_b SPH (Pa)</th><th>t_end (s)</th></tr>{rows}</table>"
        f"<p>0.8 h_c: after {m['rest_steps']:.0f} steps at 0.9 × the stability limit the largest speed is "
        f"{m['rest_max_speed_m_s']:.3g} m/s (exactly at rest). The SPH depth of the uniform lattice is "
        f"{m['depth_sum_ratio']:.6f} × the nominal depth (the lattice sum of the kernel); the steady tau_b "
        f"equals rho g h sin(theta) at the model's own depth to {m['max_tau_b_balance_error']:.2g}, so the "
        f"drive along the bed is g sin(theta) (a plain -g grad b source would give 1/cos²(theta) = 1.333). "
        f"The terminal speed matches the exact law at the model's depth to {m['max_closure_rel_error']:.2g} "
        f"and at the nominal depth to {m['max_U_rel_error']:.2g} (the depth bias, amplified near arrest). "
        f"Discrete arrest thickness by bisection (a layer moves within three steps or not): "
        f"{m['arrest_thickness_ratio']:.5f} h_c for this material and {m['arrest_thickness_ratio_flume_mud']:.5f} "
        f"h_c for the flume mud W = 0.67 (rho = 1605 kg/m³, tau_y = 136 Pa, theory.md §0), whose h_c = "
        f"{m['flume_mud_h_c_m'] * 100:.3f} cm: the model arrests at the exact h_c, up to the depth bias "
        f"(1/{m['depth_sum_ratio']:.6f} = {1 / m['depth_sum_ratio']:.5f}).</p>"
        f"<p>Profiles: the model's basal stress tau_b gives the shear stress tau(z) = tau_b (1 - z/h) of the "
        f"depth-averaged closure, hence the plug thickness h_p = h tau_y/tau_b and u(z) "
        f"(verification/analytical.py bingham_profile); the largest difference from the exact profile is "
        f"{m['max_profile_rel_error']:.2g} of the plug speed, and h_p matches h_c to "
        f"{m['max_plug_rel_error']:.2g}.</p>"
    )


def _profile_figure(flowing: list[dict[str, Any]], out_dir: Path) -> str:
    fig, axes = plt.subplots(1, len(flowing), figsize=(10, 3.8))
    for ax, r in zip(axes, flowing):
        z = np.linspace(0, r["h"], 201)
        exact = bingham_profile(z, r["h"], RHO * G * r["h"] * math.sin(theta()), TAU_Y, MU)
        zm = np.linspace(0, r["h_model"], 21)
        model = bingham_profile(zm, r["h_model"], r["tau_b"], TAU_Y, MU)
        hp = bingham_plug_thickness(r["h_model"], r["tau_b"], TAU_Y)
        ax.plot(exact, z * 100, "k-", lw=1.5, label="exact")
        ax.plot(model, zm * 100, "o", ms=4, mfc="none", label="from SPH tau_b")
        ax.axhline((r["h_model"] - hp) * 100, color="C1", ls=":", lw=1, label="plug base (SPH)")
        ax.axvline(r["U"], color="C2", ls="--", lw=1, label="SPH mean U")
        ax.set_title(f"h = {r['factor']:g} h_c")
        ax.set_xlabel("u (m/s)")
    axes[0].set_ylabel("z normal to the bed (cm)")
    axes[0].legend(fontsize=7)
    fig.suptitle("Uniform Bingham flow on 30°: velocity profile reconstructed from the model's basal stress")
    return save_figure(fig, out_dir, "bingham_uniform_profiles.png")


def _approach_figure(flowing: list[dict[str, Any]], out_dir: Path) -> str:
    fig, ax = plt.subplots(figsize=(6, 3.8))
    for r in flowing:
        ax.plot(r["time"] / relaxation_time_s(r["h"]), r["speed"] / r["U_exact"], label=f"{r['factor']:g} h_c")
    ax.axhline(1.0, color="k", lw=0.8)
    ax.set_xlabel("t / (rho h² / 3 mu)")
    ax.set_ylabel("U_SPH / U_exact")
    ax.legend()
    ax.set_title("Approach to the terminal speed")
    return save_figure(fig, out_dir, "bingham_uniform_approach.png")
