"""Front check: a Bingham slump spreading radially on a horizontal plane, three independent ways.

Why. On the Cola flume pysph2d and gridflow disagree on the front (docs/front_check.md). This
module holds the one 2-D case with a divergent, frictional (Bingham) front for which a converged
reference is cheap: a cylinder (radius 5 cm, thickness 5 cm) of the 18 Pa control mud slumping on a
horizontal plane is axisymmetric, so a 1-D finite-volume solver in r runs at 0.25-1 mm cells.

The reference (`radial_reference`, NumPy, written for this check, independent of both codes except
for the shared closure pysph2d.verification.gridflow_rheology.friction_update):
    dH/dt + (1/r) d(r H u)/dr = 0,   du/dt + u du/dr = -g dH/dr - tau_b/(rho H),
on a staggered grid (H at cell centres, u at faces), continuity with the upwind depth, implicit
Bingham friction on the face depth (mean of the two cells, or the upwind cell), and the momentum
advection either momentum-conservative (Stelling & Duinmeijer 2003: each face's ring control volume
relaxes towards the inflowing velocity, weighted by the inflowing volume flux) or in the
non-conservative upwind form u du/dr. The frictional front is a bore (the thin tip is braked
harder than the layer behind it, which catches up): the non-conservative form gets its jump
condition wrong and stops the slump 5-12 % short (measured; tests/verification/test_front_check.py
uses this as the sensitivity check).

Measured here (volume quantiles r50/r90/r99 of the final deposit, m; independent of any
observation operator): see docs/front_check.md, section "radial slump".
Run: python -m pysph2d.verification.front_check [--quick].
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .gridflow_rheology import friction_update

Array = NDArray[np.floating[Any]]
G = 9.81
RHO, TAU_Y, MU = 1605.0, 18.0 * 1.06, 0.04 * 0.95  # the 18 Pa control mud x truth factors
R0_M, H0_M = 0.05, 0.05
END_S = 0.8  # at rest by 0.4 s at every resolution
QUANTILES = (0.5, 0.9, 0.99)


def volume_quantiles(r: Array, w: Array) -> tuple[float, ...]:
    """Radii inside which QUANTILES of the volume lie."""
    o = np.argsort(r)
    c = np.cumsum(w[o]) / np.sum(w)
    return tuple(float(np.interp(p, c, r[o])) for p in QUANTILES)


def radial_reference(
    dr: float,
    conservative: bool = True,
    friction_depth: str = "mean",
    end_s: float = END_S,
    r_max: float = 0.3,
    courant: float = 0.4,
) -> tuple[Array, Array]:
    """Final (r at cell centres, H) of the axisymmetric slump on a staggered grid of cell dr."""
    n = int(round(r_max / dr))
    rf = np.arange(n + 1) * dr
    rc = rf[:-1] + 0.5 * dr
    area = math.pi * (rf[1:] ** 2 - rf[:-1] ** 2)
    ring = math.pi * (rc[1:] ** 2 - rc[:-1] ** 2)  # control volume of the interior faces
    h = np.where(rc < R0_M, H0_M, 0.0)
    u = np.zeros(n + 1)
    t = 0.0
    while t < end_s - 1e-12:
        dt = min(courant * dr / (np.abs(u).max() + math.sqrt(G * h.max())), end_s - t)
        hl, hr = np.concatenate([[0.0], h]), np.concatenate([h, [0.0]])
        flux = 2.0 * math.pi * rf * np.where(u > 0.0, hl, hr) * u
        h = h - dt * (flux[1:] - flux[:-1]) / area
        hl, hr = np.concatenate([[0.0], h]), np.concatenate([h, [0.0]])
        hbar = 0.5 * (hl + hr)
        ua = u.copy()
        if conservative:
            qc = 0.5 * (flux[:-1] + flux[1:])
            hb = hbar[1:-1]
            ok = hb > 0.0
            den = np.where(ok, hb, 1.0) * ring
            cl = np.where(ok, dt * np.maximum(qc[:-1], 0.0) / den, 0.0)
            cr = np.where(ok, dt * np.maximum(-qc[1:], 0.0) / den, 0.0)
            scale = 1.0 / np.maximum(cl + cr, 1.0)
            ua[1:-1] = u[1:-1] + scale * (cl * (u[:-2] - u[1:-1]) + cr * (u[2:] - u[1:-1]))
        else:
            dudr = np.where(u[1:-1] > 0.0, u[1:-1] - u[:-2], u[2:] - u[1:-1]) / dr
            ua[1:-1] = u[1:-1] - dt * u[1:-1] * dudr
        us = ua.copy()
        us[1:-1] -= dt * G * (h[1:] - h[:-1]) / dr
        us[0] = us[-1] = 0.0
        us[(hl <= 1e-9) & (hr <= 1e-9)] = 0.0
        hf = hbar if friction_depth == "mean" else np.where(us > 0.0, hl, hr)
        mv = (us != 0.0) & (hf > 0.0)
        if mv.any():
            s, hh = np.abs(us[mv]), hf[mv]
            one = np.ones_like(s)
            s_new, _ = friction_update(s, hh, dt / (RHO * hh), TAU_Y * one, MU * one, one, 0.0 * one, 0.0 * one)
            us[mv] = np.sign(us[mv]) * s_new
        u = us
        t += dt
    return rc, h


def reference_quantiles(dr: float, conservative: bool = True, friction_depth: str = "mean") -> tuple[float, ...]:
    """Final volume quantiles of the radial reference."""
    rc, h = radial_reference(dr, conservative, friction_depth)
    rf = np.concatenate([rc - 0.5 * dr, [rc[-1] + 0.5 * dr]])
    return volume_quantiles(rc, h * math.pi * (rf[1:] ** 2 - rf[:-1] ** 2))


def sph_quantiles(spacing_m: float, k: float = 3.0) -> tuple[float, ...]:
    """Final volume quantiles of pysph2d (disc release, cubic spline, variable smoothing)."""
    from pysph2d import simulate
    from pysph2d.case import case_from_dict

    case = case_from_dict(
        {
            "name": "front_check_disc",
            "terrain": {
                "kind": "plane",
                "incline_deg": 0.0,
                "x0_m": -0.35,
                "length_m": 0.7,
                "y0_m": -0.35,
                "width_m": 0.7,
                "grid_spacing_m": 0.01,
            },
            "release": {"kind": "disc", "centre_x_m": 0.0, "centre_y_m": 0.0, "radius_m": R0_M, "thickness_m": H0_M},
            "material": {"rheology": "bingham", "density_kg_m3": RHO, "yield_stress_pa": TAU_Y, "viscosity_pa_s": MU},
            "numerics": {"particle_spacing_m": spacing_m, "smoothing_ratio": k, "end_time_s": END_S},
            "output": {"interval_s": END_S / 4},
        }
    )
    sn = simulate(case, snapshots="last").snapshots
    return volume_quantiles(np.hypot(sn["x_m"][-1], sn["y_m"][-1]), sn["volume_m3"][-1])


def grid_quantiles(cell_m: float) -> tuple[float, ...]:
    """Final volume quantiles of gridflow (2-D C-grid, the disc's cells filled by their covered fraction)."""
    from pysph2d.case import TerrainSpec
    from pysph2d.terrain import make_terrain

    from . import gridflow as gf

    half = 0.3
    terrain = make_terrain(
        TerrainSpec(
            kind="plane",
            incline_deg=0.0,
            x0_m=-half - 0.01,
            length_m=2 * half + 0.02,
            y0_m=-half - 0.01,
            width_m=2 * half + 0.02,
            grid_spacing_m=0.01,
        )
    )
    n = int(round(2 * half / cell_m))
    d = 2 * half / n
    grid = gf.make_grid(terrain, -half, -half, d, d, n, n, 0.0)
    x, y = np.meshgrid(grid.xc, grid.yc)
    sub = (np.arange(8) + 0.5) / 8 - 0.5
    frac = sum((np.hypot(x + a * d, y + b * d) < R0_M).astype(float) for a in sub for b in sub) / 64.0
    st = gf.State(H0_M * frac, np.zeros((n, n + 1)), np.zeros((n + 1, n)))
    gf.advance(gf.Stepper(grid, gf.Physics(RHO, G, TAU_Y, MU)), st, END_S)
    m = st.H > 0.0
    return volume_quantiles(np.hypot(x, y)[m], (st.H * d * d)[m])


FLUME_TIMES_S = (0.3, 0.5, 1.2)


def _along_quantiles(terrain: Any, gate_s: float, x: Array, y: Array, w: Array) -> tuple[float, ...]:
    """Along-bed (from the gate) volume quantiles s50/s90/s99 and the lateral y99 (|y| holding 99 %)."""
    s = terrain.along_bed_m(x, 0.0) - gate_s
    return (*volume_quantiles(s, w), volume_quantiles(np.abs(y), w)[2])


def flume_quantiles(solver: str, d: float, k: float = 3.0) -> dict[float, tuple[float, ...]]:
    """The 18 Pa control flume (synthetic.truth_case(STATED)): s50/s90/s99 along the bed and y99 (m) of the
    volume at FLUME_TIMES_S, by pysph2d (spacing d, cubic spline, smoothing ratio k) or gridflow (cell d).
    Volume quantiles need no observation operator: they compare where the mass is, not a 1 mm contour."""
    from pysph2d.synthetic import STATED, truth_case
    from pysph2d.terrain import make_terrain

    case = truth_case(STATED)
    terrain = make_terrain(case.terrain)
    gate = terrain.x_at_along_bed(0.0, case.release.along_bed_length_m, 0.0)
    gate_s = float(terrain.along_bed_m(np.array([gate]), 0.0)[0])
    out: dict[float, tuple[float, ...]] = {}
    if solver == "sph":
        from pysph2d import simulate

        num = {"kernel": "cubic_spline", "particle_spacing_m": d, "smoothing_ratio": k, "end_time_s": FLUME_TIMES_S[-1]}
        sn = simulate(case.replace(numerics=num, output={"interval_s": 0.1})).snapshots
        for t in FLUME_TIMES_S:
            j = int(np.argmin(np.abs(sn["time_s"] - t)))
            out[t] = _along_quantiles(terrain, gate_s, sn["x_m"][j], sn["y_m"][j], sn["volume_m3"][j])
        return out
    from . import gridflow as gf

    setup = gf.wedge_setup(case, d)
    stepper = gf.Stepper(setup.grid, gf.physics_of(case), [], setup.ctx)
    st = gf.State(setup.state.H.copy(), setup.state.u.copy(), setup.state.v.copy())
    g = setup.grid
    x, y = np.meshgrid(g.xc, g.yc)
    win = None
    for t in FLUME_TIMES_S:
        win, _ = gf.advance(stepper, st, t, win)
        m = st.H > 0.0
        out[t] = _along_quantiles(terrain, gate_s, x[m], y[m], (st.H * g.dx * g.dy)[m])
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """Print the final volume quantiles of the three methods at a few resolutions."""
    ap = argparse.ArgumentParser(prog="python -m pysph2d.verification.front_check", description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="coarse resolutions only (about half a minute)")
    ap.add_argument("--flume", action="store_true", help="the flume's volume quantiles instead (a few minutes)")
    a = ap.parse_args(argv)
    if a.flume:
        runs = [
            ("gridflow, cell 5 mm", "grid", 0.005, 3.0),
            ("gridflow, cell 2.5 mm", "grid", 0.0025, 3.0),
            ("pysph2d, i 2.5 mm, k 3", "sph", 0.0025, 3.0),
            ("pysph2d, i 2.5 mm, k 4.5", "sph", 0.0025, 4.5),
        ]
        print("flume, 18 Pa control: volume quantiles s50 / s90 / s99 along the bed from the gate, y99 (cm)")
        for label, solver, d, k in runs:
            for t, q in flume_quantiles(solver, d, k).items():
                print(f"  {label:26s} t = {t:3.1f} s: " + " / ".join(f"{v * 100:6.2f}" for v in q))
        return 0
    rows: list[tuple[str, tuple[float, ...]]] = []
    for dr in (0.002, 0.001) if a.quick else (0.002, 0.001, 0.0005, 0.00025):
        rows.append((f"radial FV, conservative, dr {dr * 1e3:g} mm", reference_quantiles(dr)))
    rows.append(("radial FV, non-conservative u du/dr, dr 1 mm", reference_quantiles(0.001, conservative=False)))
    for i in (0.005, 0.0025) if a.quick else (0.005, 0.0025, 0.00125):
        rows.append((f"pysph2d, i {i * 1e3:g} mm, k 3", sph_quantiles(i)))
    for c in (0.005,) if a.quick else (0.005, 0.0025):
        rows.append((f"gridflow, cell {c * 1e3:g} mm", grid_quantiles(c)))
    print("final deposit, volume quantiles r50 / r90 / r99 (cm)")
    for label, q in rows:
        print(f"  {label:46s} " + " / ".join(f"{v * 100:6.2f}" for v in q))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
