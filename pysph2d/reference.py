"""A plain NumPy twin of one time step, used only as a reference for the Fortran core.

Same kernels, same formulas, neighbours from scipy.spatial.cKDTree instead of
the cell-linked list; slow and obvious on purpose. See fortran/sph2d_step.f90
for the equations, fortran/sph2d_ghosts.f90 for the mirror particles at walls
and fortran/sph2d_walls.f90 for the wall reaction.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from .core import KERNEL_IDS, OMEGA_MIN, RADIUS_BOUNDS
from .solver import Simulation


def kernel(kernel_id: int, r: np.ndarray, radius: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """W and dW/dr of the cubic spline (1) or Wendland C2 (2) with support radius R."""
    q = r / radius
    w = np.zeros_like(q)
    dw = np.zeros_like(q)
    if kernel_id == KERNEL_IDS["wendland_c2"]:
        sig = 7.0 / (np.pi * radius**2)
        m = q < 1
        w[m] = (sig * (1 - q) ** 4 * (1 + 4 * q))[m]
        dw[m] = (-sig * 20 * q * (1 - q) ** 3 / radius)[m]
        return w, dw
    sig = 40.0 / (7.0 * np.pi * radius**2)
    a, b = q < 0.5, (q >= 0.5) & (q < 1)
    w[a] = (sig * (1 - 6 * q**2 + 6 * q**3))[a]
    w[b] = (sig * 2 * (1 - q) ** 3)[b]
    dw[a] = (sig * (-12 * q + 18 * q**2) / radius)[a]
    dw[b] = (-sig * 6 * (1 - q) ** 2 / radius)[b]
    return w, dw


def pairs(x: np.ndarray, y: np.ndarray, rmax: float, lx: float, ly: float, x0: float, y0: float):
    """All ordered pairs (i, j), i != j, closer than rmax, with minimum-image separations."""
    # cKDTree wants coordinates in [0, box); a non-periodic axis gets a box too large to wrap
    big = 4.0 * (np.ptp(x) + np.ptp(y) + rmax) + 1.0
    box = [lx if lx > 0 else big, ly if ly > 0 else big]
    px = np.mod(x - x0 if lx > 0 else x - x.min(), box[0])
    py = np.mod(y - y0 if ly > 0 else y - y.min(), box[1])
    pts = np.column_stack([px, py])
    tree = cKDTree(pts, boxsize=box)
    ij = tree.query_pairs(rmax, output_type="ndarray")
    i = np.concatenate([ij[:, 0], ij[:, 1]])
    j = np.concatenate([ij[:, 1], ij[:, 0]])
    dx, dy = x[i] - x[j], y[i] - y[j]
    if lx > 0:
        dx -= lx * np.round(dx / lx)
    if ly > 0:
        dy -= ly * np.round(dy / ly)
    return i, j, dx, dy


def wall_frames(walls: np.ndarray) -> list[tuple[float, float, float, float, float, float, float]]:
    """(ax, ay, bx, by, nx, ny, length) of every wall segment (sph2d_walls.wall_frame)."""
    out = []
    for ax, ay, bx, by in np.asarray(walls, float).reshape(-1, 4):
        ln = float(np.hypot(bx - ax, by - ay))
        out.append((ax, ay, bx, by, -(by - ay) / ln if ln > 0 else 0.0, (bx - ax) / ln if ln > 0 else 0.0, ln))
    return out


def ghosts(
    walls: np.ndarray, x: np.ndarray, y: np.ndarray, u: np.ndarray, v: np.ndarray, rcut: float
) -> dict[str, np.ndarray]:
    """Mirror particles across the walls for a kernel reach rcut (as sph2d_ghosts.wall_ghosts):
    position, velocity, parent and the half-plane sx x + sy y >= sc they are seen from."""
    parts: dict[str, list[np.ndarray]] = {k: [] for k in ("x", "y", "u", "v", "parent", "sx", "sy", "sc")}

    def add(keep: np.ndarray, *values: np.ndarray | float) -> None:
        """Append the ghosts of the particles `keep` (values: x, y, u, v, sx, sy, sc)."""
        gx, gy, gu, gv, sx, sy, sc = values
        for key, val in zip(parts, (gx, gy, gu, gv, np.arange(x.size), sx, sy, sc)):
            parts[key].append(np.broadcast_to(val, x.shape)[keep])

    frames = wall_frames(walls)
    feet = []
    for ax, ay, bx, by, nx, ny, ln in frames:
        t = ((x - ax) * (bx - ax) + (y - ay) * (by - ay)) / (ln * ln) if ln > 0 else np.full(x.shape, -1.0)
        feet.append((t >= 0) & (t <= 1))
        if ln <= 0:
            continue
        d = (x - ax) * nx + (y - ay) * ny
        s = np.where(d < 0, -1.0, 1.0)
        un = u * nx + v * ny
        add(
            (np.abs(d) < rcut) & feet[-1],
            x - 2 * d * nx,
            y - 2 * d * ny,
            u - 2 * un * nx,
            v - 2 * un * ny,
            s * nx,
            s * ny,
            s * (ax * nx + ay * ny),
        )
    for a, fa in enumerate(frames):
        for b in range(a + 1, len(frames)):
            fb = frames[b]
            if fa[6] <= 0 or fb[6] <= 0 or abs(fa[4] * fb[4] + fa[5] * fb[5]) >= 1e-9:
                continue
            tol = 1e-9 * max(fa[6], fb[6])
            ends_a, ends_b = [(fa[0], fa[1]), (fa[2], fa[3])], [(fb[0], fb[1]), (fb[2], fb[3])]
            c = next((p for p in ends_a if any(np.hypot(p[0] - q[0], p[1] - q[1]) <= tol for q in ends_b)), None)
            if c is None:
                continue
            sa = np.where((x - fa[0]) * fa[4] + (y - fa[1]) * fa[5] < 0, -1.0, 1.0)
            sb = np.where((x - fb[0]) * fb[4] + (y - fb[1]) * fb[5] < 0, -1.0, 1.0)
            mx, my = sa * fa[4] + sb * fb[4], sa * fa[5] + sb * fb[5]
            ml = np.hypot(mx, my)
            keep = ((x - c[0]) ** 2 + (y - c[1]) ** 2 < rcut * rcut) & feet[a] & feet[b]
            add(keep, 2 * c[0] - x, 2 * c[1] - y, -u, -v, mx / ml, my / ml, (mx * c[0] + my * c[1]) / ml)
    out = {k: np.concatenate(v) if v else np.zeros(0) for k, v in parts.items()}
    out["parent"] = out["parent"].astype(int)
    return out


class _Extended:
    """The particles then their ghosts: what the kernel sums run over."""

    def __init__(self, sim: Simulation, rcut: float) -> None:
        nm = sim.case.numerics
        n = sim.n
        g = ghosts(sim.walls, sim.x, sim.y, sim.u, sim.v, rcut)
        for axis, x0, lx in (("x", nm.periodic_x0_m, nm.periodic_x_m), ("y", nm.periodic_y0_m, nm.periodic_y_m)):
            if lx > 0:  # a ghost in the periodic interval, with its half-plane
                shift = x0 + np.mod(g[axis] - x0, lx) - g[axis]
                g[axis] = g[axis] + shift
                g["sc"] = g["sc"] + g["s" + axis] * shift
        self.n = n
        self.parent = np.concatenate([np.arange(n), g["parent"]])
        self.x = np.concatenate([sim.x, g["x"]])
        self.y = np.concatenate([sim.y, g["y"]])
        self.u = np.concatenate([sim.u, g["u"]])
        self.v = np.concatenate([sim.v, g["v"]])
        self.sx = np.concatenate([np.zeros(n), g["sx"]])
        self.sy = np.concatenate([np.zeros(n), g["sy"]])
        self.sc = np.concatenate([-np.ones(n), g["sc"]])

    def pairs(self, sim: Simulation, rmax: float) -> tuple[np.ndarray, ...]:
        """The pairs (i real, j real or ghost seen from i) closer than rmax."""
        nm = sim.case.numerics
        i, j, dx, dy = pairs(self.x, self.y, rmax, nm.periodic_x_m, nm.periodic_y_m, nm.periodic_x0_m, nm.periodic_y0_m)
        seen = (i < self.n) & (self.sx[j] * (self.x[j] + dx) + self.sy[j] * (self.y[j] + dy) >= self.sc[j])
        return i[seen], j[seen], dx[seen], dy[seen]


def ghost_reach(sim: Simulation) -> float:
    """A kernel reach no radius of the step exceeds (the largest R a variable R may take)."""
    return float(RADIUS_BOUNDS[1] * sim.radius0.max()) if sim.smoothing_k > 0 else float(sim.radius.max())


def crosses(
    frame: tuple[float, ...], x0: np.ndarray, y0: np.ndarray, x1: np.ndarray, y1: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Whether the paths (x0, y0) -> (x1, y1) cross the wall, and the signed end distance d1."""
    ax, ay, bx, by, nx, ny, ln = frame
    d0 = (x0 - ax) * nx + (y0 - ay) * ny
    d1 = (x1 - ax) * nx + (y1 - ay) * ny
    ok = ~((d0 * d1 > 0) | (d0 == d1)) & (ln > 0)
    t = np.where(ok, d0 / np.where(ok, d0 - d1, 1.0), 0.0)
    ix, iy = x0 + t * (x1 - x0), y0 + t * (y1 - y0)
    tw = ((ix - ax) * (bx - ax) + (iy - ay) * (by - ay)) / (ln * ln if ln > 0 else 1.0)
    return ok & (tw >= 0) & (tw <= 1), d1


def wall_contact(
    walls: np.ndarray, x: np.ndarray, y: np.ndarray, dt: float, u: np.ndarray, v: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The velocity without its component into every wall the drift over dt would cross."""
    for f in wall_frames(walls):
        hit, _ = crosses(f, x, y, x + dt * u, y + dt * v)
        un = np.where(hit, u * f[4] + v * f[5], 0.0)
        u, v = u - un * f[4], v - un * f[5]
    return u, v


def wall_reflect(
    walls: np.ndarray, x0: np.ndarray, y0: np.ndarray, x: np.ndarray, y: np.ndarray, u: np.ndarray, v: np.ndarray
) -> tuple[np.ndarray, ...]:
    """A particle that crossed a wall in the drift mirrored back, without its normal velocity."""
    for f in wall_frames(walls):
        hit, d1 = crosses(f, x0, y0, x, y)
        on = hit & ((x0 - f[0]) * f[4] + (y0 - f[1]) * f[5] == 0)
        x = np.where(on, x0, np.where(hit, x - 2 * d1 * f[4], x))
        y = np.where(on, y0, np.where(hit, y - 2 * d1 * f[5], y))
        un = np.where(hit, u * f[4] + v * f[5], 0.0)
        u, v = u - un * f[4], v - un * f[5]
    return x, y, u, v


def bed(sim: Simulation, x: np.ndarray, y: np.ndarray) -> dict[str, np.ndarray]:
    """Bilinear samples of the DEM nodal fields (same rule as sph2d_terrain)."""
    t = sim.terrain
    fx = np.clip((x - t.x0) / t.dx, 0, t.nx - 1)
    fy = np.clip((y - t.y0) / t.dy, 0, t.ny - 1)
    i = np.minimum(fx.astype(int), t.nx - 2)
    j = np.minimum(fy.astype(int), t.ny - 2)
    fx, fy = fx - i, fy - j
    out = {}
    for name, arr in zip(("b", "bx", "by", "bxx", "bxy", "byy"), t.flat()):
        a = arr.reshape(t.ny, t.nx)
        out[name] = (
            (1 - fx) * (1 - fy) * a[j, i]
            + fx * (1 - fy) * a[j, i + 1]
            + (1 - fx) * fy * a[j + 1, i]
            + fx * fy * a[j + 1, i + 1]
        )
    return out


def turn_onto_bed(
    b1: dict[str, np.ndarray], bx0: np.ndarray, by0: np.ndarray, u: np.ndarray, v: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The velocity tangent to the bed of slope (bx0, by0) projected onto the tangent plane at the new
    position (samples b1) and scaled back to its along-bed speed (as sph2d_step's turn_onto_bed)."""
    bx1, by1 = b1["bx"], b1["by"]
    d = (bx0 - bx1) * u + (by0 - by1) * v
    g1 = 1 + bx1**2 + by1**2
    ut, vt, wt = u + d * bx1 / g1, v + d * by1 / g1, bx0 * u + by0 * v - d / g1
    s0 = np.sqrt(u**2 + v**2 + (bx0 * u + by0 * v) ** 2)
    st = np.sqrt(ut**2 + vt**2 + wt**2)
    scale = np.where((d != 0) & (st > 0), s0 / np.where(st > 0, st, 1.0), 1.0)
    keep = d == 0
    return np.where(keep, u, ut * scale), np.where(keep, v, vt * scale)


def yield_speed(tau, h, tau_y, kc, n):
    """Depth-averaged speed and ds/dtau of a Herschel-Bulkley layer (sph2d_rheology)."""
    tau = np.maximum(tau, 1e-300)
    z = np.minimum(tau_y / tau, 1.0)
    one_minus_z = 1 - z
    a = n / (n + 1) * (tau / kc) ** (1 / n) * h
    p = 1 - n * one_minus_z / (2 * n + 1)
    s = a * one_minus_z ** (1 + 1 / n) * p
    dz = -z / tau
    ds = (
        a / (n * tau) * one_minus_z ** (1 + 1 / n) * p
        + a * (1 + 1 / n) * one_minus_z ** (1 / n) * (-dz) * p
        + a * one_minus_z ** (1 + 1 / n) * (n / (2 * n + 1)) * dz
    )
    still = tau <= tau_y
    return np.where(still, 0.0, s), np.where(still, 0.0, ds)


def friction(sstar, h, gain, tau_y, kc, n, tau_c, c_t):
    """Backward-Euler friction update by vectorised bisection to round-off."""
    stop = gain * (np.maximum(tau_y, 0) + tau_c) >= sstar
    s_new = np.zeros_like(sstar)
    tau_b = np.where(stop, sstar / np.where(gain > 0, gain, 1.0), 0.0)
    plain = ~stop & (kc <= 0)  # no viscosity: a plug moving on its yield stress (tau_y = 0: Coulomb/Voellmy)
    ty = np.maximum(tau_y, 0)
    q = sstar - gain * (ty + tau_c)
    a = gain * c_t
    s_plain = 2 * q / (1 + np.sqrt(1 + 4 * a * q))
    s_new[plain] = s_plain[plain]
    tau_b[plain] = (ty + tau_c + c_t * s_plain**2)[plain]
    viscous = ~stop & (kc > 0)
    if viscous.any():
        sl = {
            key: arr[viscous]
            for key, arr in dict(
                sstar=sstar, h=h, gain=gain, tau_y=np.maximum(tau_y, 0), kc=kc, n=n, tau_c=tau_c, c_t=c_t
            ).items()
        }
        lo = sl["tau_y"].copy()
        hi = np.where(sl["gain"] > 0, sl["sstar"] / np.where(sl["gain"] > 0, sl["gain"], 1), np.inf)
        hi = np.minimum(hi, 1.5 * lo + 3 * sl["kc"] * sl["sstar"] / sl["h"] + 1e-300)

        def resid(t):
            s, _ = yield_speed(t, sl["h"], sl["tau_y"], sl["kc"], sl["n"])
            return s + sl["gain"] * (t + sl["tau_c"] + sl["c_t"] * s * s) - sl["sstar"]

        while np.any(resid(hi) < 0):
            neg = resid(hi) < 0
            lo = np.where(neg, hi, lo)
            hi = np.where(neg, 2 * hi, hi)
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            pos = resid(mid) > 0
            hi = np.where(pos, mid, hi)
            lo = np.where(pos, lo, mid)
            if np.all(hi - lo <= 1e-15 * hi):
                break
        tv = 0.5 * (lo + hi)
        s, _ = yield_speed(tv, sl["h"], sl["tau_y"], sl["kc"], sl["n"])
        s = np.clip(s, 0, sl["sstar"])
        s_new[viscous] = s
        tau_b[viscous] = tv + sl["tau_c"] + sl["c_t"] * s * s
    return s_new, tau_b


def _consistent_radius(sim: Simulation, kid: int) -> np.ndarray:
    """R_i = k sqrt(V_i/H_i) with H from the current positions and radii (clipped): the
    depth with the incoming radii that sph2d_step.advance_step sums before depth and Omega."""
    rad = sim.radius
    ext = _Extended(sim, ghost_reach(sim))
    i, j, dx, dy = ext.pairs(sim, float(rad.max()))
    j = ext.parent[j]
    w_self, _ = kernel(kid, np.zeros_like(rad), rad)
    wi, _ = kernel(kid, np.hypot(dx, dy), rad[i])
    depth = sim.volume * w_self + np.bincount(i, weights=sim.volume[j] * wi, minlength=sim.x.size)
    lo, hi = RADIUS_BOUNDS
    return np.clip(sim.smoothing_k * np.sqrt(sim.volume / depth), lo * sim.radius0, hi * sim.radius0)


def step(sim: Simulation, dt: float) -> None:
    """Advance sim in place by one step, exactly as the core's sph_step does."""
    nm, rho = sim.case.numerics, sim.case.material.density_kg_m3
    g, kid = nm.gravity_m_s2, KERNEL_IDS[nm.kernel]
    if sim.smoothing_k > 0:  # as the core: R consistent with the current positions
        sim.radius = _consistent_radius(sim, kid)
    # copies: sim's arrays are columns of its packed state, which the assignments below update
    x, y, u, v, vol, rad = (a.copy() for a in (sim.x, sim.y, sim.u, sim.v, sim.volume, sim.radius))
    ext = _Extended(sim, ghost_reach(sim))
    i, ja, dx, dy = ext.pairs(sim, float(rad.max()))
    j = ext.parent[ja]  # a ghost's volume, radius, depth, Omega: its parent's
    uj, vj = ext.u[ja], ext.v[ja]  # ... and the mirrored velocity
    r = np.hypot(dx, dy)
    b = bed(sim, x, y)
    g2 = b["bx"] ** 2 + b["by"] ** 2
    curv = u * (b["bxx"] * u + b["bxy"] * v) + v * (b["bxy"] * u + b["byy"] * v)
    gn = np.maximum(g + curv, 0) / (1 + g2)
    w_self, _ = kernel(kid, np.zeros_like(rad), rad)
    wi, dwi = kernel(kid, r, rad[i])
    _, dwj = kernel(kid, r, rad[j])
    depth = vol * w_self + np.bincount(i, weights=vol[j] * wi, minlength=x.size)
    omega = np.ones_like(depth)
    if sim.smoothing_k > 0:  # grad-h correction (sph2d_depth.omega_sorted)
        lo, hi = RADIUS_BOUNDS
        clipped = (rad <= lo * sim.radius0 * (1 + 1e-12)) | (rad >= hi * sim.radius0 * (1 - 1e-12))
        omega = np.maximum(-0.5 * np.bincount(i, weights=vol[j] * r * dwi, minlength=x.size) / depth, OMEGA_MIN)
        omega[clipped] = 1.0
    f = 0.5 * vol[j] * (gn[i] * dwi / omega[i] + gn[j] * dwj / omega[j])
    vdx = (u[i] - uj) * dx + (v[i] - vj) * dy
    lij = 0.25 * (rad[i] + rad[j])
    mu = lij * vdx / (r**2 + 0.01 * lij**2)
    cij = 0.5 * (np.sqrt(gn[i] * depth[i]) + np.sqrt(gn[j] * depth[j]))
    pij = (-nm.artificial_viscosity_alpha * cij * mu + nm.artificial_viscosity_beta * mu**2) / (
        0.5 * (depth[i] + depth[j])
    )
    f = f + np.where(vdx < 0, vol[j] * pij * 0.5 * (dwi + dwj), 0.0)
    f = np.where(r > 0, f / np.where(r > 0, r, 1.0), 0.0)  # a particle on a wall and its own ghost
    tx = np.bincount(i, weights=f * dx, minlength=x.size)
    ty = np.bincount(i, weights=f * dy, minlength=x.size)
    ax, ay = g * b["bx"] + tx, g * b["by"] + ty
    turn = nm.bed_curvature == "turn"  # the bend then turns the velocity after the drift (turn_onto_bed)
    gt = (b["bx"] * ax + b["by"] * ay - (0.0 if turn else curv)) / (1 + g2)
    us = u + dt * (-(ax - gt * b["bx"]) + sim.ax_extra)
    vs = v + dt * (-(ay - gt * b["by"]) + sim.ay_extra)
    if sim.walls.size:  # the wall reaction before the friction
        us, vs = wall_contact(sim.walls, x, y, dt, us, vs)
    sstar = np.sqrt(us**2 + vs**2 + (b["bx"] * us + b["by"] * vs) ** 2)
    hn = depth / np.sqrt(1 + g2)
    gain = dt / (rho * hn)
    tc = rho * gn * depth * sim.rheo["tan_phi"]
    snew, tau_b = friction(
        sstar, hn, gain, sim.rheo["tau_y"], sim.rheo["consistency"], sim.rheo["hb_n"], tc, rho * g * sim.rheo["xi_inv"]
    )
    scale = np.where(sstar > 0, snew / np.where(sstar > 0, sstar, 1), 1.0)
    sim.u, sim.v = us * scale, vs * scale
    sim.x, sim.y = x + dt * sim.u, y + dt * sim.v
    if sim.walls.size:
        sim.x, sim.y, sim.u, sim.v = wall_reflect(sim.walls, x, y, sim.x, sim.y, sim.u, sim.v)
    if nm.periodic_x_m > 0:
        sim.x = nm.periodic_x0_m + np.mod(sim.x - nm.periodic_x0_m, nm.periodic_x_m)
    if nm.periodic_y_m > 0:
        sim.y = nm.periodic_y0_m + np.mod(sim.y - nm.periodic_y0_m, nm.periodic_y_m)
    if turn:
        sim.u, sim.v = turn_onto_bed(bed(sim, sim.x, sim.y), b["bx"], b["by"], sim.u, sim.v)
    if sim.smoothing_k > 0:  # from the step's depth: where the next step starts
        lo, hi = RADIUS_BOUNDS
        sim.radius = np.clip(sim.smoothing_k * np.sqrt(vol / depth), lo * sim.radius0, hi * sim.radius0)
    sim.depth, sim.tau_b = depth, tau_b
    sim.t_s += dt
    sim.steps += 1
