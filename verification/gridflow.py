"""gridflow: an independent staggered-grid finite-volume solver of pysph2d's depth-averaged Bingham model.

Verification code: the same PDE as fortran/sph2d_step.f90 (README "The model"), discretised in a
completely different way, to check pysph2d code-to-code on the Cola flume and to make synthetic
measurement sets that pysph2d did not make. NumPy only; nothing here calls the SPH core except the
terrain sampler (so that both methods solve the same PDE on the same bed).

Equations (plan coordinates X = (x, y), bed b = b(x) only, H vertical depth, (u, v) plan velocity,
c = 1/(1 + bx^2), cos(theta) = sqrt(c), h = H cos(theta)):
    dH/dt + d(Hu)/dx + d(Hv)/dy = 0,
    N = max((g + bxx u^2) c, 0),  P = N H^2/2,  t = grad(P)/H,
    du/dt = -c (g bx + t_x + bx bxx u^2) - friction_x + a_x,   dv/dt = -t_y - friction_y + a_y,
friction: implicit backward Euler on the along-bed speed S = sqrt(u^2 + v^2 + (bx u)^2) with the exact
Herschel-Bulkley/Bingham stress + Coulomb rho N H tan(phi) + Voellmy rho g xi_inv S^2
(verification/gridflow_rheology.py, an own NumPy implementation tested against the Fortran one).

Scheme (Stelling & Duinmeijer 2003, IJNMF 43:1329, on a C-grid: H at centres, u on x-faces, v on y-faces):
  1. dt = courant x min(dx/(max|u| + c), dy/(max|v| + c)), c = sqrt(N H), courant = 0.5, and at most
     0.9 / (largest outflow rate of a cell), so that the upwind continuity step keeps H >= 0 exactly;
  2. continuity: flux = upwind H x face velocity, in flux form (mass is conserved to round-off, and a
     face at rest carries exactly no mass: a deposit held by its yield stress does not creep);
  3. momentum advection in the momentum-conservative form of Stelling & Duinmeijer (their eq. for
     expanding/contracting flow): du/dt = sum over the inflow faces of the face's control volume of
     |F| (u_upwind - u)/(H_face A), with the fluxes F of step 2 averaged to the control-volume faces and
     H_face the new depth averaged to the face. Written as a relaxation towards the inflow-weighted
     upwind velocity with weight min(1, dt sum|F|/(H A)), so that it obeys a maximum principle even where
     a face's control volume is nearly drained (the cap is inactive under the CFL limit elsewhere);
  4. pressure gradient (P_R - P_L)/(dx H_face) (= N dH/dx exactly for uniform N) and bed terms at faces,
     with the new depth (a forward-backward, symplectic-Euler-like coupling, as in the SPH core);
  5. closed faces (walls, domain edges) and faces between two dry cells (H < 1e-9 m) get u = 0 (the wall
     reaction before the friction, as in the SPH core), then the implicit friction per face; at a u-face
     the v of the speed is the mean of the 4 neighbouring v-faces, and vice versa.
Work is restricted to the active window: the bounding box of the cells holding mass plus a 3-cell
margin (mass moves at most one cell per step). The grid is aligned with the release box (faces at the
back wall, the gate and the side walls; dx, dy stretched by < half a cell so that cells tile the box).
The box walls stay after the gate is removed (instantly, at t = 0).

Observation operator (as pysph2d.observables): h = H cos(theta) at cell centres, wet = h > threshold;
tip = the farthest threshold crossing in +x (linear interpolation between cell centres, so the operator
error is O(dx^2) on a smooth profile) as distance along the bed from the gate; width = the y-extent of the
crossings; deposit = final h on the centre line against distance along the bed from the gate.

Grid convergence on the Cola flume (3 s, no effect; run with `python -m pysph2d.verification.gridflow`):
see CONVERGENCE_NOTES at the end of this module.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pysph2d.case import Case, load_case
from pysph2d.compare import DEPOSIT_GRID_M, ModelRun, cached_run
from pysph2d.effects import FANN_RATES_S, REGISTRY, Effect, Param, make_effect
from pysph2d.errors import CaseError
from pysph2d.release import wedge_box
from pysph2d.terrain import Terrain, make_terrain

from .gridflow_rheology import friction_update

Array = NDArray[np.floating[Any]]
BoolArray = NDArray[np.bool_]
DRY_M = 1.0e-9  # vertical depth below which a cell is dry (its faces with dry neighbours are at rest)
MARGIN_CELLS = 3  # active window = bounding box of cells with mass + this margin
COURANT = 0.5
LIMITER = "vanleer"  # face-depth reconstruction: "upwind" (first order), "minmod" or "vanleer"


# ----------------------------------------------------------------------------------------------- grid


@dataclass(frozen=True)
class Bed:
    """Bed slope bx, curvature bxx, c = 1/(1 + bx^2) and cos(theta) at a row of x positions."""

    bx: Array
    bxx: Array
    c: Array
    cos: Array


def sample_bed(terrain: Terrain, x: Array, y_line: float) -> Bed:
    """The pysph2d terrain's (bilinear, nodal-derivative) b_x, b_xx at x along y = y_line."""
    s = terrain.sample(x, np.full_like(x, y_line))
    if np.any(s["outside"]):
        raise ValueError("grid point outside the terrain")
    c = 1.0 / (1.0 + s["bx"] ** 2)
    return Bed(s["bx"], s["bxx"], c, np.sqrt(c))


@dataclass(frozen=True)
class Grid:
    """A uniform C-grid: cells [x0 + i dx, x0 + (i+1) dx] x [y0 + j dy, ...], open/closed faces, bed."""

    x0: float
    y0: float
    dx: float
    dy: float
    nx: int
    ny: int
    bed_c: Bed  # at cell centres (and v-faces, which share their x)
    bed_u: Bed  # at x-faces
    u_open: BoolArray  # (ny, nx + 1)
    v_open: BoolArray  # (ny + 1, nx)

    @property
    def xc(self) -> Array:
        return self.x0 + (np.arange(self.nx) + 0.5) * self.dx

    @property
    def yc(self) -> Array:
        return self.y0 + (np.arange(self.ny) + 0.5) * self.dy

    @property
    def xf(self) -> Array:
        return self.x0 + np.arange(self.nx + 1) * self.dx


def make_grid(terrain: Terrain, x0: float, y0: float, dx: float, dy: float, nx: int, ny: int, y_line: float) -> Grid:
    """A closed grid (edges impermeable) on a bed b = b(x) sampled along y_line (checked y-independent)."""
    grid_x = x0 + np.arange(nx + 1) * dx
    for yy in (y0 + 0.5 * dy, y0 + (ny - 0.5) * dy):
        s = terrain.sample(grid_x, np.full_like(grid_x, yy))
        ref = terrain.sample(grid_x, np.full_like(grid_x, y_line))
        if np.max(np.abs(s["by"])) > 1e-12 or np.max(np.abs(s["b"] - ref["b"])) > 1e-12:
            raise ValueError("gridflow needs a bed b = b(x) (flume or plane terrain)")
    u_open = np.ones((ny, nx + 1), bool)
    v_open = np.ones((ny + 1, nx), bool)
    u_open[:, 0] = u_open[:, -1] = False
    v_open[0, :] = v_open[-1, :] = False
    return Grid(
        x0,
        y0,
        dx,
        dy,
        nx,
        ny,
        sample_bed(terrain, x0 + (np.arange(nx) + 0.5) * dx, y_line),
        sample_bed(terrain, grid_x, y_line),
        u_open,
        v_open,
    )


# ------------------------------------------------------------------------------------------ rheology


@dataclass(frozen=True)
class Physics:
    """Material and gravity (SI); visc = 0 means no viscoplastic law (frictionless unless effects add)."""

    density_kg_m3: float
    gravity_m_s2: float = 9.81
    yield_stress_pa: float = 0.0
    visc_pa_s: float = 0.0


@dataclass(frozen=True)
class EffectContext:
    """What effects need to know about the case: the gate, the slope break, the gate's closing stress."""

    gate_x_m: float = math.inf
    break_x_m: float = math.nan
    gate_stress_pa: float = 0.0


@dataclass(frozen=True)
class Points:
    """A set of points where the rheology is evaluated: plan x (m), bed-normal thickness h (m), time t (s)."""

    x: Array
    h: Array
    t_s: float


Rheo = dict[str, Array]
EffectRule = Callable[[Rheo, Points, Mapping[str, float], EffectContext], None]


class ThicknessYield(Effect):
    """Outside the library: a yield stress that depends on the local thickness, tau_y (h / 1 cm)^m.

    m > 0 weakens thin layers (a front and a tail that keep creeping, a thinner deposit edge), m < 0
    stiffens them; no library effect depends on the thickness. Applied by gridflow only."""

    name = "thickness_yield"
    doc = "yield stress times (h / 1 cm)^m: thickness-dependent strength"
    params = (Param("exponent", "", -1.0, 1.0, 0.0, "m, exponent of the thickness dependence"),)


THICKNESS_REF_M = 0.01


def _hb_refit(r: Rheo, p: Points, v: Mapping[str, float], ctx: EffectContext) -> None:
    """HB index n with tau_y and K re-fitted through the two FANN points (held at the smallest n with tau_y >= 0)."""
    n0 = v["n"]
    if n0 == 1.0:
        return
    lo, hi = FANN_RATES_S
    t_lo, t_hi = r["tau_y"] + r["visc"] * lo, r["tau_y"] + r["visc"] * hi
    n_min = np.log1p((t_hi - t_lo) / np.maximum(t_lo, 1e-300)) / math.log(hi / lo) + 1e-9
    n = np.maximum(n0, n_min)
    k = (t_hi - t_lo) / (hi**n - lo**n)
    r["tau_y"] = np.maximum(t_lo - k * lo**n, 0.0)
    r["visc"] = k
    r["hb_n"] = n


def _gate(r: Rheo, p: Points, v: Mapping[str, float], ctx: EffectContext) -> None:
    """Gate lifted over t_g: extra yield stress stress0 (1 - t/t_g)^2 behind the gate while t < t_g."""
    tg = v["opening_time_s"]
    if tg > 0.0 and p.t_s < tg:
        r["tau_y"] = r["tau_y"] + np.where(p.x < ctx.gate_x_m, ctx.gate_stress_pa * (1.0 - p.t_s / tg) ** 2, 0.0)


def _set(key: str, fn: Callable[[Array, Points, Mapping[str, float], EffectContext], Array]) -> EffectRule:
    """A rule that replaces r[key] by fn(r[key], points, values, context)."""

    def rule(r: Rheo, p: Points, v: Mapping[str, float], ctx: EffectContext) -> None:
        r[key] = fn(r[key], p, v, ctx)

    return rule


# effect name -> how it changes the per-point rheology arrays (tau_y, visc, hb_n, tan_phi, xi_inv,
# entrain_per_m: volume gain and momentum sink, deposit_per_m: volume loss); applied in the given order
EFFECT_RULES: dict[str, EffectRule] = {
    "coulomb_friction": _set("tan_phi", lambda a, p, v, c: a + math.tan(math.radians(v["phi_deg"]))),
    "turbulent_drag": _set("xi_inv", lambda a, p, v, c: a + v["inv_xi_s2_m"]),
    "bed_slip": _set("tau_y", lambda a, p, v, c: np.where(p.x > c.break_x_m, a * v["ratio"], a)),
    "herschel_bulkley": _hb_refit,
    "gate_release": _gate,
    "deposition": _set("deposit_per_m", lambda a, p, v, c: a + v["rate_per_m"]),
    "entrainment": _set("entrain_per_m", lambda a, p, v, c: a + v["rate_per_m"]),
    "thixotropic_ageing": _set("tau_y", lambda a, p, v, c: a * (1.0 + p.t_s / v["growth_time_s"])),
    "thickness_yield": _set("tau_y", lambda a, p, v, c: a * (np.maximum(p.h, 1e-6) / THICKNESS_REF_M) ** v["exponent"]),
}


def rheology(phys: Physics, effects: Sequence[Effect], pts: Points, ctx: EffectContext) -> Rheo:
    """Per-point rheology arrays: the material's values changed by each effect in turn."""
    one = np.ones_like(pts.x)
    r: Rheo = {
        "tau_y": phys.yield_stress_pa * one,
        "visc": phys.visc_pa_s * one,
        "hb_n": one.copy(),
        "tan_phi": 0.0 * one,
        "xi_inv": 0.0 * one,
        "entrain_per_m": 0.0 * one,
        "deposit_per_m": 0.0 * one,
    }
    for e in effects:
        if e.name not in EFFECT_RULES:
            raise ValueError(f"gridflow cannot apply effect {e.name!r}; known: {', '.join(EFFECT_RULES)}")
        EFFECT_RULES[e.name](r, pts, e.values, ctx)
    return r


# -------------------------------------------------------------------------------------------- solver


@dataclass
class State:
    """Vertical depth H (ny, nx), x-face velocity u (ny, nx+1), y-face velocity v (ny+1, nx), time."""

    H: Array
    u: Array
    v: Array
    t_s: float = 0.0


@dataclass
class Window:
    """Active window of cells [j0, j1) x [i0, i1)."""

    j0: int
    j1: int
    i0: int
    i1: int


def active_window(grid: Grid, H: Array) -> Window:
    """Bounding box of the cells with mass plus MARGIN_CELLS, clipped to the grid."""
    rows = np.flatnonzero(H.any(axis=1))
    cols = np.flatnonzero(H.any(axis=0))
    if rows.size == 0:
        return Window(0, 0, 0, 0)
    m = MARGIN_CELLS
    return Window(
        max(rows[0] - m, 0), min(rows[-1] + 1 + m, grid.ny), max(cols[0] - m, 0), min(cols[-1] + 1 + m, grid.nx)
    )


def _px(a: Array) -> Array:
    """Pad with one zero column on each side (x)."""
    return np.pad(a, ((0, 0), (1, 1)))


def _py(a: Array) -> Array:
    """Pad with one zero row on each side (y)."""
    return np.pad(a, ((1, 1), (0, 0)))


def time_step(grid: Grid, phys: Physics, H: Array, u: Array, v: Array, qx: Array, qy: Array, bed_c: Bed) -> float:
    """CFL step (courant 0.5 on c + |u| per direction), capped so that no cell loses more than 0.9 of its mass."""
    uc = 0.5 * (u[:, :-1] + u[:, 1:])
    n_c = np.maximum((phys.gravity_m_s2 + bed_c.bxx * uc**2) * bed_c.c, 0.0)
    cmax = float(np.sqrt(np.max(n_c * H))) if H.size else 0.0
    umax = float(np.max(np.abs(u))) if u.size else 0.0
    vmax = float(np.max(np.abs(v))) if v.size else 0.0
    dt = COURANT * min(grid.dx / (umax + cmax + 1e-300), grid.dy / (vmax + cmax + 1e-300))
    out = (np.maximum(qx[:, 1:], 0.0) - np.minimum(qx[:, :-1], 0.0)) / grid.dx + (
        np.maximum(qy[1:], 0.0) - np.minimum(qy[:-1], 0.0)
    ) / grid.dy
    drain = out > 1e-300 * H  # (a cell emptying at a denormal rate sets no limit)
    if drain.any():
        dt = min(dt, 0.9 * float(np.min(H[drain] / out[drain])))
    return dt


def limiter(a: Array, b: Array) -> Array:
    """Slope limiter of the face-depth reconstruction (LIMITER: minmod or van Leer); 0 at extrema."""
    if LIMITER == "upwind":
        return np.zeros_like(a)
    same = a * b > 0.0
    if LIMITER == "minmod":
        return np.where(same, np.sign(a) * np.minimum(np.abs(a), np.abs(b)), 0.0)
    return np.where(same, 2.0 * a * b / np.where(same, a + b, 1.0), 0.0)


def face_depth_x(H: Array, u: Array) -> Array:
    """Upwind depth at x-faces, with a limited linear reconstruction from the upwind side (TVD, <= 2 H_up)."""
    hp = np.pad(H, ((0, 0), (2, 2)))
    hl, hr, hll, hrr = hp[:, 1:-2], hp[:, 2:-1], hp[:, :-3], hp[:, 3:]
    return np.where(u > 0.0, hl + 0.5 * limiter(hr - hl, hl - hll), hr + 0.5 * limiter(hl - hr, hr - hrr))


def _advect_u(u: Array, qx: Array, qy: Array, hbar: Array, dt: float, dx: float, dy: float) -> Array:
    """Momentum-conservative upwind advection of the x-face velocity (inflow-weighted relaxation)."""
    qc = _px(0.5 * (qx[:, :-1] + qx[:, 1:]))  # x-fluxes at cell centres, padded: (J, I+2)
    in_l, in_r = np.maximum(qc[:, :-1], 0.0), np.maximum(-qc[:, 1:], 0.0)
    up = _px(u)
    qyp = _px(qy)
    qcor = 0.5 * (qyp[:, :-1] + qyp[:, 1:])  # y-fluxes at u-face corners: (J+1, I+1)
    in_b, in_t = np.maximum(qcor[:-1], 0.0), np.maximum(-qcor[1:], 0.0)
    upy = _py(u)
    return _relax(
        u, [(in_l / dx, up[:, :-2]), (in_r / dx, up[:, 2:]), (in_b / dy, upy[:-2]), (in_t / dy, upy[2:])], hbar, dt
    )


def _advect_v(v: Array, qx: Array, qy: Array, hbar: Array, dt: float, dx: float, dy: float) -> Array:
    """Momentum-conservative upwind advection of the y-face velocity (inflow-weighted relaxation)."""
    qc = _py(0.5 * (qy[:-1] + qy[1:]))  # y-fluxes at cell centres, padded: (J+2, I)
    in_b, in_t = np.maximum(qc[:-1], 0.0), np.maximum(-qc[1:], 0.0)
    vp = _py(v)
    qxp = _py(qx)
    qcor = 0.5 * (qxp[:-1] + qxp[1:])  # x-fluxes at v-face corners: (J+1, I+1)
    in_l, in_r = np.maximum(qcor[:, :-1], 0.0), np.maximum(-qcor[:, 1:], 0.0)
    vpx = _px(v)
    return _relax(
        v, [(in_b / dy, vp[:-2]), (in_t / dy, vp[2:]), (in_l / dx, vpx[:, :-2]), (in_r / dx, vpx[:, 2:])], hbar, dt
    )


def _relax(w: Array, inflows: Sequence[tuple[Array, Array]], hbar: Array, dt: float) -> Array:
    """w + min(1, dt sum(F)/H) (sum(F w_up)/sum(F) - w) over the inflows (F, w_up) of each control volume."""
    den = np.zeros_like(w)
    num = np.zeros_like(w)
    for f, wu in inflows:  # the four sides of the control volume
        den += f
        num += f * wu
    flow = (den > 0.0) & (hbar > 0.0)
    coef = np.minimum(dt * den / np.where(flow, hbar, 1.0), 1.0)
    return np.where(flow, w + coef * (num / np.where(flow, den, 1.0) - w), w)


def _friction(
    w: Array, speed: Array, hbar: Array, cos: Array, n_face: Array, r: Rheo, phys: Physics, dt: float
) -> Array:
    """Scale a face velocity by s_new/S* from the implicit friction update at the faces that move."""
    rho = phys.density_kg_m3
    move = (speed > 0.0) & (hbar > 0.0)
    if not move.any():
        return w
    hb = hbar[move]
    hn = hb * np.broadcast_to(cos, hbar.shape)[move]
    s_star = speed[move]
    tau_c = rho * np.broadcast_to(n_face, hbar.shape)[move] * hb * r["tan_phi"][move]
    s_new, _ = friction_update(
        s_star,
        hn,
        dt / (rho * hn),
        r["tau_y"][move],
        r["visc"][move],
        r["hb_n"][move],
        tau_c,
        rho * phys.gravity_m_s2 * r["xi_inv"][move],
    )
    out = w.copy()
    out[move] = w[move] * (s_new / s_star)
    return out


@dataclass
class Stepper:
    """Advances a State on a Grid with given physics and effects (see the module banner for the scheme)."""

    grid: Grid
    phys: Physics
    effects: Sequence[Effect] = ()
    ctx: EffectContext = field(default_factory=EffectContext)

    def face_rheology(self, x: Array, h: Array, t_s: float) -> Rheo:
        """Rheology arrays at points of the given (broadcast) x and thickness h."""
        xb = np.broadcast_to(x, h.shape)
        r = rheology(self.phys, self.effects, Points(xb.ravel(), h.ravel(), t_s), self.ctx)
        return {k: a.reshape(h.shape) for k, a in r.items()}

    def step(self, st: State, win: Window, dt_max: float) -> float:
        """One step on the active window; returns the time step taken."""
        g, ph = self.grid, self.phys
        sj, si = slice(win.j0, win.j1), slice(win.i0, win.i1)
        su = slice(win.i0, win.i1 + 1)
        sv = slice(win.j0, win.j1 + 1)
        H, u, v = st.H[sj, si], st.u[sj, su], st.v[sv, si]
        bc = Bed(*(a[si] for a in (g.bed_c.bx, g.bed_c.bxx, g.bed_c.c, g.bed_c.cos)))
        bu = Bed(*(a[su] for a in (g.bed_u.bx, g.bed_u.bxx, g.bed_u.c, g.bed_u.cos)))
        # 1. continuity, (limited) upwind H x face velocity
        qx = face_depth_x(H, u) * u
        qy = face_depth_x(H.T, v.T).T * v
        dt = min(time_step(g, ph, H, u, v, qx, qy, bc), dt_max)
        grav = ph.gravity_m_s2
        Hn = H - dt * ((qx[:, 1:] - qx[:, :-1]) / g.dx + (qy[1:] - qy[:-1]) / g.dy)
        uc, vc = 0.5 * (u[:, :-1] + u[:, 1:]), 0.5 * (v[:-1] + v[1:])
        xc = g.xc[si]
        r_c = self.face_rheology(xc, Hn * bc.cos, st.t_s)
        if np.any(r_c["entrain_per_m"]) or np.any(r_c["deposit_per_m"]):
            s_c = np.sqrt(uc**2 + vc**2 + (bc.bx * uc) ** 2)
            Hn = Hn * np.exp((r_c["entrain_per_m"] - r_c["deposit_per_m"]) * s_c * dt)
        # 2. depth at faces, wet faces
        hnx, hny = _px(Hn), _py(Hn)
        hbx, hby = 0.5 * (hnx[:, :-1] + hnx[:, 1:]), 0.5 * (hny[:-1] + hny[1:])
        wet_u = ((hnx[:, :-1] >= DRY_M) | (hnx[:, 1:] >= DRY_M)) & g.u_open[sj, su]
        wet_v = ((hny[:-1] >= DRY_M) | (hny[1:] >= DRY_M)) & g.v_open[sv, si]
        # 3. advection
        ua = _advect_u(u, qx, qy, hbx, dt, g.dx, g.dy)
        va = _advect_v(v, qx, qy, hby, dt, g.dx, g.dy)
        # 4. pressure gradient and bed terms
        n_c = np.maximum((grav + bc.bxx * uc**2) * bc.c, 0.0)
        p = 0.5 * n_c * Hn**2
        px, py = _px(p), _py(p)
        tx = (px[:, 1:] - px[:, :-1]) / (g.dx * np.where(hbx > 0.0, hbx, 1.0))
        ty = (py[1:] - py[:-1]) / (g.dy * np.where(hby > 0.0, hby, 1.0))
        au = -bu.c * (grav * bu.bx + tx + bu.bx * bu.bxx * u**2)
        av = -ty
        xf = g.xf[su]
        r_u = self.face_rheology(xf, hbx * bu.cos, st.t_s)
        r_v = self.face_rheology(xc, hby * bc.cos, st.t_s)
        vbar = _avg4(_px(v))
        ubar = _avg4(_py(u))
        if np.any(r_u["entrain_per_m"]):
            au = au - r_u["entrain_per_m"] * np.sqrt(u**2 + vbar**2 + (bu.bx * u) ** 2) * u
            av = av - r_v["entrain_per_m"] * np.sqrt(ubar**2 + v**2 + (bc.bx * ubar) ** 2) * v
        us = np.where(wet_u, ua + dt * au, 0.0)
        vs = np.where(wet_v, va + dt * av, 0.0)
        # 5. implicit friction per face (speed with the other component averaged from 4 faces)
        vbs, ubs = _avg4(_px(vs)), _avg4(_py(us))
        n_u = np.maximum((grav + bu.bxx * u**2) * bu.c, 0.0)
        n_v = np.maximum((grav + bc.bxx * ubar**2) * bc.c, 0.0)
        un = _friction(us, np.sqrt(us**2 + vbs**2 + (bu.bx * us) ** 2), hbx, bu.cos, n_u, r_u, ph, dt)
        vn = _friction(vs, np.sqrt(ubs**2 + vs**2 + (bc.bx * ubs) ** 2), hby, bc.cos, n_v, r_v, ph, dt)
        st.H[sj, si], st.u[sj, su], st.v[sv, si] = Hn, un, vn
        st.t_s += dt
        return dt


def _avg4(a: Array) -> Array:
    """Mean of the 4 neighbours of each staggered point (a padded on the other axis)."""
    return 0.25 * (a[:-1, :-1] + a[:-1, 1:] + a[1:, :-1] + a[1:, 1:])


def at_rest(st: State, win: Window) -> bool:
    """True when every face velocity in the window is exactly zero."""
    return not (
        np.any(st.u[win.j0 : win.j1, win.i0 : win.i1 + 1]) or np.any(st.v[win.j0 : win.j1 + 1, win.i0 : win.i1])
    )


def advance(stepper: Stepper, st: State, t_end_s: float, win: Window | None = None) -> tuple[Window, int]:
    """Step to t_end_s exactly, moving the active window with the mass; (window, step count)."""
    win = active_window(stepper.grid, st.H) if win is None else win
    steps = 0
    while st.t_s < t_end_s - 1e-12:
        stepper.step(st, win, t_end_s - st.t_s)
        steps += 1
        win = _regrow(stepper.grid, st, win)
    st.t_s = t_end_s
    return win, steps


def integrate(
    stepper: Stepper,
    st: State,
    end_s: float,
    interval_s: float,
    record: Callable[[State, Window], None],
    quiet_after_s: float = 0.0,
) -> int:
    """Advance to end_s, calling record at t = 0 and every interval_s; stop early once at rest
    (after quiet_after_s: nothing can start it again), repeating the last record. Returns the step count."""
    n_out = round(end_s / interval_s)
    win = active_window(stepper.grid, st.H)
    record(st, win)
    steps = 0
    for k in range(1, n_out + 1):
        win, n = advance(stepper, st, k * interval_s, win)
        steps += n
        record(st, win)
        if st.t_s > quiet_after_s and at_rest(st, win):
            for _ in range(k + 1, n_out + 1):
                record(st, win)
            break
    return steps


def _regrow(grid: Grid, st: State, win: Window) -> Window:
    """The window of the cells with mass, searched inside the current window (mass moves <= 1 cell/step)."""
    sub = st.H[win.j0 : win.j1, win.i0 : win.i1]
    rows = np.flatnonzero(sub.any(axis=1))
    cols = np.flatnonzero(sub.any(axis=0))
    if rows.size == 0:
        return win
    m = MARGIN_CELLS
    return Window(
        max(win.j0 + rows[0] - m, 0),
        min(win.j0 + rows[-1] + 1 + m, grid.ny),
        max(win.i0 + cols[0] - m, 0),
        min(win.i0 + cols[-1] + 1 + m, grid.nx),
    )


# -------------------------------------------------------------------------------- release and observe


def cell_average_bed(terrain: Terrain, x_faces: Array, y_line: float) -> Array:
    """Exact mean of the bilinear bed over each cell [x_faces[i], x_faces[i+1]] along y_line."""
    nodes = terrain.x0 + terrain.dx * np.arange(terrain.nx)
    bn = terrain.sample(nodes, np.full_like(nodes, y_line))["b"]
    cum = np.concatenate([[0.0], np.cumsum(0.5 * (bn[1:] + bn[:-1]) * terrain.dx)])
    k = np.clip(np.floor((x_faces - terrain.x0) / terrain.dx).astype(int), 0, terrain.nx - 2)
    bf = terrain.sample(x_faces, np.full_like(x_faces, y_line))["b"]
    anti = cum[k] + (x_faces - nodes[k]) * 0.5 * (bn[k] + bf)
    return np.diff(anti) / np.diff(x_faces)


@dataclass(frozen=True)
class Setup:
    """A case on the grid: grid, initial state, gate and centre line, box volume, effect context."""

    grid: Grid
    state: State
    terrain: Terrain
    gate_x_m: float
    centre_y_m: float
    box_volume_m3: float
    ctx: EffectContext


def wedge_setup(case: Case, cell_m: float) -> Setup:
    """The Cola release box on a grid aligned with it (faces at back wall, gate, side walls)."""
    spec = case.release
    if spec.kind != "wedge":
        raise CaseError(
            "release.kind", f"the grid method builds the release box only: allowed wedge, got {spec.kind!r}"
        )
    terrain = make_terrain(case.terrain, case.base_dir)
    yc = spec.centre_y_m
    back, gate, surface, half = wedge_box(spec, terrain)  # the SPH release's box
    nbx = max(1, round((gate - back) / cell_m))
    nby = max(1, round(spec.box_width_m / cell_m))
    dx, dy = (gate - back) / nbx, spec.box_width_m / nby
    nx = math.floor((terrain.x1 - back) / dx * (1 - 1e-12))
    n_lo = math.floor((yc - half - terrain.y0) / dy * (1 - 1e-12))
    n_hi = math.floor((terrain.y1 - yc - half) / dy * (1 - 1e-12))
    ny = n_lo + nby + n_hi
    grid = make_grid(terrain, back, yc - half - n_lo * dy, dx, dy, nx, ny, yc)
    if spec.box_walls:
        grid.v_open[n_lo, :nbx] = False
        grid.v_open[n_lo + nby, :nbx] = False
    H = np.zeros((ny, nx))
    col = np.maximum(surface - cell_average_bed(terrain, grid.xf[: nbx + 1], yc), 0.0)
    H[n_lo : n_lo + nby, :nbx] = col[None, :]
    cos = float(terrain.cos_theta(np.array([gate - 1e-3]), np.array([yc]))[0])
    ctx = EffectContext(
        gate,
        terrain.slope_break_x_m,
        0.5
        * case.material.density_kg_m3
        * case.numerics.gravity_m_s2
        * cos
        * spec.gate_height_m**2
        / spec.along_bed_length_m,
    )
    state = State(H, np.zeros((ny, nx + 1)), np.zeros((ny + 1, nx)))
    return Setup(grid, state, terrain, gate, yc, 0.5 * spec.gate_height_m * (gate - back) * spec.box_width_m, ctx)


def physics_of(case: Case) -> Physics:
    """The case's material as Physics (frictionless: no viscoplastic law)."""
    m = case.material
    if m.rheology == "frictionless":
        return Physics(m.density_kg_m3, case.numerics.gravity_m_s2)
    return Physics(m.density_kg_m3, case.numerics.gravity_m_s2, m.yield_stress_pa, m.viscosity_pa_s)


def crossings_last(h: Array, thr: float) -> tuple[Array, BoolArray]:
    """Per row (axis 1): index of the last value > thr and the fraction (in cells) to the crossing after it."""
    wet = h > thr
    has: BoolArray = np.asarray(wet.any(axis=1), dtype=bool)
    last = h.shape[1] - 1 - np.argmax(wet[:, ::-1], axis=1)
    hp = np.pad(h, ((0, 0), (0, 1)))
    rows = np.arange(h.shape[0])
    h0, h1 = hp[rows, last], hp[rows, last + 1]
    frac = (h0 - thr) / np.where(h0 > h1, h0 - h1, 1.0)
    pos: Array = np.where(has, last + frac, np.nan)
    return pos, has


@dataclass
class Observer:
    """Records tip, width and max speed at output times (the observation operator of the module banner)."""

    setup: Setup
    threshold_m: float
    time_s: list[float] = field(default_factory=list)
    tip_m: list[float] = field(default_factory=list)
    width_m: list[float] = field(default_factory=list)
    speed_m_s: list[float] = field(default_factory=list)

    def __call__(self, st: State, win: Window) -> None:
        g = self.setup.grid
        sj, si = slice(win.j0, win.j1), slice(win.i0, win.i1)
        h = st.H[sj, si] * g.bed_c.cos[si]
        self.time_s.append(st.t_s)
        tip, width = self.tip_width(h, win)
        self.tip_m.append(tip)
        self.width_m.append(width)
        u, v = st.u[sj, win.i0 : win.i1 + 1], st.v[win.j0 : win.j1 + 1, si]
        uc, vc = 0.5 * (u[:, :-1] + u[:, 1:]), 0.5 * (v[:-1] + v[1:])
        s = np.sqrt(uc**2 + vc**2 + (g.bed_c.bx[si] * uc) ** 2)
        self.speed_m_s.append(float(s.max()) if s.size else 0.0)

    def tip_width(self, h: Array, win: Window) -> tuple[float, float]:
        """Tip (along the bed from the gate) and width of the region thicker than the threshold."""
        g, thr = self.setup.grid, self.threshold_m
        if not (h > thr).any():
            return math.nan, 0.0
        xpos, _ = crossings_last(h, thr)
        x_far = g.x0 + (win.i0 + np.nanmax(xpos) + 0.5) * g.dx
        top, _ = crossings_last(h.T, thr)
        bot, _ = crossings_last(h.T[:, ::-1], thr)
        y_top = g.y0 + (win.j0 + np.nanmax(top) + 0.5) * g.dy
        y_bot = g.y0 + (win.j1 - 1 - np.nanmax(bot) + 0.5) * g.dy
        s = self.setup.terrain.along_bed_m(np.array([x_far, self.setup.gate_x_m]), self.setup.centre_y_m)
        return float(s[0] - s[1]), float(y_top - y_bot)


def deposit(setup: Setup, st: State) -> tuple[Array, Array]:
    """Final bed-normal thickness on the centre line on a DEPOSIT_GRID_M grid along the bed from the gate."""
    g = setup.grid
    h = st.H * g.bed_c.cos
    f = (setup.centre_y_m - g.y0) / g.dy - 0.5
    j0 = int(np.clip(math.floor(f), 0, g.ny - 2))
    w = f - j0
    line = (1.0 - w) * h[j0] + w * h[j0 + 1]
    s_c = setup.terrain.along_bed_m(np.concatenate([g.xc, [setup.gate_x_m]]), setup.centre_y_m)
    s_c = s_c[:-1] - s_c[-1]
    s = s_c[0] + DEPOSIT_GRID_M * np.arange(int((s_c[-1] - s_c[0]) / DEPOSIT_GRID_M) + 1)
    return s, np.interp(s, s_c, line)


# ------------------------------------------------------------------------------------------ run_grid


@dataclass
class GridRun:
    """A grid run: the ModelRun, the final state, volume, steps and wall time."""

    run: ModelRun
    setup: Setup
    final: State
    steps: int
    seconds: float


def quiet_time_s(effects: Iterable[Effect]) -> float:
    """The time after which a flow at rest stays at rest (a gate still opening can restart it)."""
    return max([e.values["opening_time_s"] for e in effects if e.name == "gate_release"] + [0.0])


def run_grid_full(case: Case, effects: Sequence[Effect] = (), cell_m: float = 0.005) -> GridRun:
    """Run a wedge-release case on the grid; the ModelRun plus the final state and cost."""
    setup = wedge_setup(case, cell_m)
    effects = list(effects)
    stepper = Stepper(setup.grid, physics_of(case), effects, setup.ctx)
    obs = Observer(setup, case.output.thickness_threshold_m)
    st = State(setup.state.H.copy(), setup.state.u.copy(), setup.state.v.copy())
    t0 = time.perf_counter()
    steps = integrate(stepper, st, case.numerics.end_time_s, case.output.interval_s, obs, quiet_time_s(effects))
    seconds = time.perf_counter() - t0
    s, h = deposit(setup, st)
    xb = setup.terrain.slope_break_x_m
    sb = (
        float(setup.terrain.along_bed_m(np.array([xb, setup.gate_x_m]), setup.centre_y_m) @ [1.0, -1.0])
        if math.isfinite(xb)
        else math.inf
    )
    run = ModelRun(np.array(obs.time_s), np.array(obs.tip_m), np.array(obs.width_m), np.array(obs.speed_m_s), s, h, sb)
    return GridRun(run, setup, st, steps, seconds)


def run_grid(case: Case, effects: Sequence[Effect] = (), cell_m: float = 0.005) -> ModelRun:
    """The grid solution of a wedge-release case as a pysph2d.compare.ModelRun."""
    return run_grid_full(case, effects, cell_m).run


# the grid method's own sources: a change in either makes every cached grid run stale
GRID_SOURCES = (Path(__file__).with_name("gridflow.py"), Path(__file__).with_name("gridflow_rheology.py"))


def cached_run_grid(case: Case, effects: Sequence[Effect] = (), cell_m: float = 0.005) -> ModelRun:
    """run_grid through the disk cache of runs (compare.cached_run; PYSPH2D_CACHE=0 switches it off): a
    truth at 1.25 mm takes minutes, and the repeat trials, the detectability table and code_to_code run the
    same grid cases again. The key: the case as runcache keys it, the effects' names, exact values and
    defining files, the cell and the bytes of the grid method's sources (GRID_SOURCES)."""
    from pysph2d import runcache

    name = runcache.digest(
        [
            "gridflow",
            runcache.key(case, []),
            runcache.effects_record(effects),
            cell_m,
            [runcache.source_digest(str(f)) for f in GRID_SOURCES],
        ]
    )
    return cached_run(name, lambda: run_grid(case, effects, cell_m))


# ---------------------------------------------------------------------------------- synthetic sets


def synthetic_set(
    out: Path,
    name: str,
    effects: Sequence[Effect],
    description: str,
    cell_m: float = 0.0025,
    seed: int = 0,
    case: Case | None = None,
    case_file: Path | None = None,
) -> ModelRun:
    """A measurement set made by gridflow (not by pysph2d): the truth case of pysph2d.synthetic (material
    off the stated one, shifted clock, noise, 1 mm reading) run on the grid, written by synthetic.write_set
    with the grid-made sets' truth record (grid_sets.grid_truth). With `case`, its flume and release and
    its material as the stated one (default: the paper's flume and pysph2d.synthetic.STATED); `case_file`
    is then named as the set's case, so that compare and diagnose run on the same flume."""
    from pysph2d.synthetic import SEED, STATED, observe, truth_case, write_set

    from .grid_sets import grid_truth  # grid_sets imports this module

    stated = dict(STATED)
    truth = truth_case()
    if case is not None:
        m = case.material
        stated = {"density": m.density_kg_m3, "yield_stress": m.yield_stress_pa, "viscosity": m.viscosity_pa_s}
        t = truth_case(stated)
        truth = case.replace(
            material={
                "rheology": "bingham",
                "density_kg_m3": t.material.density_kg_m3,
                "yield_stress_pa": t.material.yield_stress_pa,
                "viscosity_pa_s": t.material.viscosity_pa_s,
            },
            numerics={"end_time_s": t.numerics.end_time_s},
            output={"interval_s": t.output.interval_s, "grid_spacing_m": t.output.grid_spacing_m},
        )
    run = cached_run_grid(truth, effects, cell_m)
    seed = seed or SEED + 500
    data = observe(run, np.random.default_rng(seed))
    truth_record = grid_truth(run, effects, stated, seed, cell_m)
    write_set(out / name, name, description, data, truth_record, stated, "pysph2d.verification.gridflow")
    if case_file is not None:  # named relative to the set, so that the two can move together
        toml = out / name / "measurements.toml"
        where = os.path.relpath(Path(case_file).resolve(), toml.parent.resolve())
        toml.write_text(f"case = {json.dumps(where)}\n" + toml.read_text())
    return run


# ------------------------------------------------------------------------------------------------ CLI


def outside_effects() -> dict[str, type[Effect]]:
    """Effects outside the library that gridflow applies (synthetic.py's two and thickness_yield)."""
    from pysph2d.synthetic import Entrainment, ThixotropicAgeing

    return {"entrainment": Entrainment, "thixotropic_ageing": ThixotropicAgeing, "thickness_yield": ThicknessYield}


def parse_effects(items: Sequence[str] | None) -> list[Effect]:
    """Effects from NAME=VALUE (first parameter) or NAME.PARAM=VALUE, library or outside-library."""
    extra = outside_effects()
    values: dict[str, dict[str, float]] = {}
    for item in items or []:
        key, _, text = item.partition("=")
        name, _, param = key.strip().partition(".")
        cls = REGISTRY.get(name) or extra.get(name)
        if cls is None:
            raise CaseError("--effect", f"unknown effect {name!r}; known: {', '.join(sorted([*REGISTRY, *extra]))}")
        try:
            values.setdefault(name, {})[param or cls.params[0].name] = float(text)
        except ValueError:
            raise CaseError("--effect", f"{item!r}: give NAME=VALUE or NAME.PARAM=VALUE with a number") from None
    return [make_effect(n, **v) if n in REGISTRY else extra[n](**v) for n, v in values.items()]


def summary(gr: GridRun) -> str:
    """Tip, width, stop time, deposit and cost of a run, in a few lines."""
    r = gr.run
    g = gr.setup.grid
    vol = float(gr.final.H.sum() * g.dx * g.dy)
    k = int(np.argmax(r.deposit_h_m))
    return "\n".join(
        [
            f"grid {g.nx} x {g.ny} cells of {g.dx * 1e3:.3f} x {g.dy * 1e3:.3f} mm; "
            f"{gr.steps} steps in {gr.seconds:.1f} s",
            f"volume {vol * 1e6:.4f} cm3 (box {gr.setup.box_volume_m3 * 1e6:.4f} cm3)",
            (
                f"final tip {r.tip_m[-1]:.4f} m, final width {r.width_m[-1]:.4f} m, stop time {r.stop_time_s:.2f} s, "
                f"peak speed {np.max(r.max_speed_m_s):.3f} m/s"
            ),
            f"deposit: max {r.deposit_h_m[k] * 1e3:.2f} mm at s = {r.deposit_s_m[k]:.3f} m; "
            f"h at s = 0.2/0.4/0.6/0.8 m: "
            + " / ".join(f"{np.interp(s, r.deposit_s_m, r.deposit_h_m) * 1e3:.2f}" for s in (0.2, 0.4, 0.6, 0.8))
            + " mm",
        ]
    )


def main(argv: Sequence[str] | None = None) -> int:
    """python -m pysph2d.verification.gridflow CASE.toml --cell-mm 5 [--effect name=value]."""
    ap = argparse.ArgumentParser(prog="python -m pysph2d.verification.gridflow", description=__doc__.split("\n")[0])
    ap.add_argument("case", type=Path, help="a case TOML file with a wedge release on a flume")
    ap.add_argument("--cell-mm", type=float, default=5.0, help="the grid cell, mm (not m; default 5)")
    ap.add_argument("--effect", action="append", help="NAME=VALUE or NAME.PARAM=VALUE (repeatable)")
    ap.add_argument("--yield-stress-pa", type=float, help="yield stress, Pa (default: CASE's)")
    ap.add_argument("--viscosity-pa-s", type=float, help="plastic viscosity, Pa s (default: CASE's)")
    ap.add_argument("--density-kg-m3", type=float, help="density, kg/m3 (default: CASE's)")
    ap.add_argument("--end-time-s", type=float, help="end time, s (default: CASE's numerics.end_time_s)")
    ap.add_argument(
        "--synthetic-out",
        type=Path,
        help="write a synthetic set here: CASE's flume and release, its material (or the options') as the "
        "stated one, observed as pysph2d.synthetic does",
    )
    ap.add_argument("--set-name", default="grid_set", help="the set's name and folder in --synthetic-out (grid_set)")
    a = ap.parse_args(argv)
    try:
        return _main(a)
    except CaseError as exc:  # bad input: one line, status 2, as pysph2d's own commands
        print(f"gridflow: error: {exc}", file=sys.stderr)
        return 2


def _main(a: argparse.Namespace) -> int:
    """main's work on the parsed options: the set, or the run's summary."""
    for option in ("cell_mm", "end_time_s"):
        value = getattr(a, option)
        if value is not None and not value > 0:
            raise CaseError(f"--{option.replace('_', '-')}", f"must be > 0, got {value}")
    if a.synthetic_out and a.end_time_s is not None:  # it was dropped without a word
        raise CaseError(
            "--end-time-s", "not with --synthetic-out: a set keeps the shipped sets' frames and deposit time"
        )
    case = load_case(a.case)
    mat = {
        k: v
        for k, v in (
            ("yield_stress_pa", a.yield_stress_pa),
            ("viscosity_pa_s", a.viscosity_pa_s),
            ("density_kg_m3", a.density_kg_m3),
        )
        if v is not None
    }
    num = {"end_time_s": a.end_time_s} if a.end_time_s is not None else {}
    case = case.replace(material=mat, numerics=num)
    effects = parse_effects(a.effect)
    if a.synthetic_out:
        description = ", ".join(e.describe() for e in effects) or "none"
        run = synthetic_set(
            a.synthetic_out, a.set_name, effects, description, a.cell_mm * 1e-3, case=case, case_file=a.case
        )
        print(f"{a.synthetic_out / a.set_name}: final tip {run.tip_m[-1]:.3f} m, width {run.width_m[-1]:.3f} m")
        return 0
    print(
        f"{case.name}: rho {case.material.density_kg_m3} kg/m3, tau_y {case.material.yield_stress_pa} Pa, "
        f"mu {case.material.viscosity_pa_s} Pa s; effects: {', '.join(e.describe() for e in effects) or 'none'}"
    )
    print(summary(run_grid_full(case, effects, a.cell_mm * 1e-3)))
    return 0


CONVERGENCE_NOTES = """
Cola flume, 3 s, no effect, courant 0.5, van Leer face depth, threshold 1 mm (measured on branch fv;
wall times on one shared core). Volume error after 3 s: 1.8e-15 relative on every grid.

material rho 1620, tau_y 30 Pa, mu 0.05 Pa s
  cell     final tip   final width   stop    steps   wall
  10 mm    0.8297 m    0.2733 m      1.25 s   307     1.4 s
  5 mm     0.8153 m    0.2622 m      1.40 s   587     4.7 s
  2.5 mm   0.8316 m    0.2595 m      1.30 s  1165    24.8 s
  1.25 mm  0.8456 m    0.2569 m      1.25 s  2344   312.9 s
  width: differences 1.11, 0.27, 0.26 cm: order 2.0 on 10/5/2.5 (Richardson limit 0.2586 m) but 0.09
       on 5/2.5/1.25: not in the asymptotic range; the width is 0.26 +- 0.005 m.
  tip: differences +1.44, -1.64, -1.40 cm: not monotone on 10/5/2.5; on 5/2.5/1.25 order 0.23 (a
       Richardson limit 0.93 m is meaningless at that order). The tip still grows by ~1.5 cm per
       halving at 2.5 -> 1.25 mm: the thin front on the plane (h near the arrest thickness) is
       resolution-sensitive. Honest statement: tip 0.815-0.846 m, not converged to better than ~3 cm.
  deposit (centre line): L1 difference between successive grids 0.241, 0.138, 0.117 mm m (orders
       0.81, 0.24; the front region dominates); on the smooth incline part s in (0.05, 0.6) m the mean
       |difference| is 0.087, 0.055, 0.036 mm (orders 0.66, 0.62). h at s = 0.1/0.3/0.5 m:
       3.00/3.13/3.33, 2.94/3.18/3.42, 3.00/3.17/3.45, 3.03/3.17/3.42 mm (h_c = 3.8 mm).
material rho 1605, tau_y 136.1 Pa, mu 0.0515 Pa s
  10 mm    0.2031 m    0.1994 m      0.45 s   282     0.5 s
  5 mm     0.2053 m    0.2017 m      0.50 s   561     1.5 s
  2.5 mm   0.2044 m    0.1967 m      0.50 s  1070     5.8 s
  1.25 mm  0.2039 m    0.1974 m      0.50 s  2147    51.6 s
  tip: differences -0.22, +0.09, +0.05 cm; order 0.92 on 5/2.5/1.25, Richardson limit 0.2033 m.
  width: differences -0.24, +0.50, -0.07 cm, not monotone: 0.197-0.202 m (converged to ~3 mm).
  deposit: L1 difference 0.069, 0.030, 0.014 mm m (orders 1.19, 1.14); peak 15.40/15.77/15.79/15.80 mm.
For reference (not tuned to): pysph2d with the 30 Pa material, width 37.5/33.5/31.5 cm and tip
0.824/0.781/0.804 m at i = 10/5/2.5 mm; another team's finite-volume code 29/27 cm and 0.83/0.835 m at
10/5 mm. gridflow agrees with that code on the tip and is 1.5-2 cm narrower; pysph2d's width is 6 cm
wider at 2.5 mm and still falling by 2-4 cm per halving.
"""

if __name__ == "__main__":
    raise SystemExit(main())
