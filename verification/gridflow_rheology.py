"""Vectorised NumPy basal friction for the grid solver, written independently of the Fortran core.

The same closure as README "Bingham basal stress": a Herschel-Bulkley layer (Bingham when n = 1) of
bed-normal thickness h under basal stress tau >= tau_y moves at the depth-averaged speed

    s(tau) = n/(n+1) (tau/K)^(1/n) h (1-z)^(1+1/n) [1 - n(1-z)/(2n+1)],   z = tau_y/tau,

(n = 1: s = h/(6 mu) (2 tau - 3 tau_y + tau_y^3/tau^2)), plus Coulomb tau_c and Voellmy c_t s^2. The
implicit (backward Euler) friction update solves, for the new speed,

    s_new + gain [tau_v(s_new) + tau_c + c_t s_new^2] = s_star,    gain = dt/(rho h).

It is parametrised by tau (s(tau) explicit), F(tau) = s(tau) + gain (tau + tau_c + c_t s(tau)^2) - s_star
is increasing, and its root is found on arrays by Newton steps kept inside a shrinking bracket
(bisection when a step leaves it). A column whose drive cannot overcome the yield stress stops
(s_new = 0) and no column ever reverses. Independence is the point: nothing here calls pysph2d._core.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.floating[Any]]
REL_TOL = 1.0e-14
MAX_ITER = 200


def yield_speed(tau: Array, h: Array, tau_y: Array, k: Array, n: Array) -> tuple[Array, Array]:
    """Depth-averaged speed s(tau) and ds/dtau of a viscoplastic layer (0 below yield)."""
    moving = (tau > tau_y) & (tau > 0.0)
    t = np.where(moving, tau, 1.0)
    ty = np.where(moving, tau_y, 0.0)
    bing = np.abs(n - 1.0) < 1.0e-12
    s = h / (6.0 * k) * (2.0 * t - 3.0 * ty + ty**3 / (t * t))
    ds = h / (6.0 * k) * (2.0 - 2.0 * ty**3 / t**3)
    if not bing.all():
        nn = np.where(bing, 0.5, n)
        z = ty / t
        om = 1.0 - z
        a = nn / (nn + 1.0) * (t / k) ** (1.0 / nn) * h
        p = 1.0 - nn * om / (2.0 * nn + 1.0)
        e = om ** (1.0 / nn)
        s_hb = a * e * om * p
        dz = -z / t
        ds_hb = (
            a / (nn * t) * e * om * p - a * (1.0 + 1.0 / nn) * e * dz * p + a * e * om * (nn / (2.0 * nn + 1.0)) * dz
        )
        s = np.where(bing, s, s_hb)
        ds = np.where(bing, ds, ds_hb)
    return np.where(moving, s, 0.0), np.where(moving, ds, 0.0)


def _residual(
    tau: Array, s_star: Array, h: Array, gain: Array, tau_y: Array, k: Array, n: Array, tau_c: Array, c_t: Array
) -> tuple[Array, Array, Array]:
    """F(tau), F'(tau) and s(tau) of the backward-Euler friction equation."""
    s, ds = yield_speed(tau, h, tau_y, k, n)
    f = s + gain * (tau + tau_c + c_t * s * s) - s_star
    return f, ds * (1.0 + 2.0 * gain * c_t * s) + gain, s


def _bracket(
    s_star: Array, h: Array, gain: Array, ty: Array, k: Array, n: Array, tau_c: Array, c_t: Array
) -> tuple[Array, Array]:
    """A bracket [lo, hi] of the root: F(lo) < 0 <= F(hi), tightened by the Bingham linear bound."""
    lo = ty.copy()
    hi = 1.5 * ty + 3.0 * k * s_star / h + np.finfo(float).tiny
    for _ in range(MAX_ITER):
        f = _residual(hi, s_star, h, gain, ty, k, n, tau_c, c_t)[0]
        low = f < 0.0
        if not low.any():
            break
        lo = np.where(low, hi, lo)
        hi = np.where(low, 2.0 * hi, hi)
    hi = np.where(gain > 0.0, np.minimum(hi, np.maximum(s_star / np.where(gain > 0, gain, 1.0), lo)), hi)
    slope = h / (3.0 * k)
    t0 = (s_star + 1.5 * slope * ty - gain * tau_c) / (slope + gain)
    tight = (np.abs(n - 1.0) < 1.0e-12) & (t0 > lo) & (t0 < hi)
    return lo, np.where(tight, t0, hi)


def solve_stress(
    s_star: Array, h: Array, gain: Array, tau_y: Array, k: Array, n: Array, tau_c: Array, c_t: Array
) -> Array:
    """Root tau >= tau_y of F(tau) = 0 on arrays (safeguarded Newton, compacting converged entries)."""
    ty = np.maximum(tau_y, 0.0)
    lo, hi = _bracket(s_star, h, gain, ty, k, n, tau_c, c_t)
    tau = hi.copy()
    idx = np.arange(tau.size)
    for _ in range(MAX_ITER):
        if idx.size == 0:
            break
        t, lower, u = tau[idx], lo[idx], hi[idx]
        f, df, _s = _residual(t, s_star[idx], h[idx], gain[idx], ty[idx], k[idx], n[idx], tau_c[idx], c_t[idx])
        u = np.where(f > 0.0, t, u)
        lower = np.where(f > 0.0, lower, t)
        good = df > 0.0
        newton = np.where(good, f / np.where(good, df, 1.0), u - lower)
        conv = good & (np.abs(newton) <= REL_TOL * t)
        t_new = np.where(good, t - newton, lower - 1.0)
        out = (t_new <= lower) | (t_new >= u)
        t_new = np.where(out, 0.5 * (lower + u), t_new)
        step = np.where(out, u - lower, newton)
        t_new = np.where(conv, np.clip(t - newton, lower, u), t_new)
        done = conv | (np.abs(step) <= REL_TOL * t_new) | (u - lower <= REL_TOL * u)
        tau[idx], lo[idx], hi[idx] = t_new, lower, u
        idx = idx[~done]
    return tau


def friction_update(
    s_star: Array, h: Array, gain: Array, tau_y: Array, k: Array, n: Array, tau_c: Array, c_t: Array
) -> tuple[Array, Array]:
    """Backward-Euler update of the along-bed speed: (s_new in [0, s_star], basal stress tau_b)."""
    s_star, h, gain, tau_y, k, n, tau_c, c_t = np.broadcast_arrays(
        *(np.asarray(a, dtype=float) for a in (s_star, h, gain, tau_y, k, n, tau_c, c_t))
    )
    s_new = np.zeros(s_star.shape)
    tau_b = np.zeros(s_star.shape)
    stop = gain * (np.maximum(tau_y, 0.0) + tau_c) >= s_star
    tau_b[stop] = s_star[stop] / gain[stop]
    plain = ~stop & (k <= 0.0)  # no viscosity: a plug moving on its yield stress (tau_y = 0: Coulomb/Voellmy)
    if plain.any():
        held = np.maximum(tau_y[plain], 0.0) + tau_c[plain]
        q = s_star[plain] - gain[plain] * held
        a = gain[plain] * c_t[plain]
        s_new[plain] = 2.0 * q / (1.0 + np.sqrt(1.0 + 4.0 * a * q))
        tau_b[plain] = held + c_t[plain] * s_new[plain] ** 2
    visco = ~stop & (k > 0.0)
    if visco.any():
        sel = [a[visco] for a in (s_star, h, gain, tau_y, k, n, tau_c, c_t)]
        tv = solve_stress(*sel)
        s, _ = yield_speed(tv, sel[1], np.maximum(sel[3], 0.0), sel[4], sel[5])
        s = np.clip(s, 0.0, sel[0])
        s_new[visco] = s
        tau_b[visco] = tv + sel[6] + sel[7] * s * s
    return s_new, tau_b
