"""Exact solutions of the ladder, as pure functions (theory.md §3; each has unit tests)."""

from __future__ import annotations

import numpy as np


def ritter(x: np.ndarray, t: float, h0: float, g: float = 9.81) -> tuple[np.ndarray, np.ndarray]:
    """Ritter's dry-bed dam break (dam at x = 0, reservoir h0 in x < 0, horizontal frictionless bed):
    h = (2 c0 - x/t)^2 / (9 g), u = 2/3 (c0 + x/t) on -c0 t <= x <= 2 c0 t; h0, 0 upstream; dry downstream."""
    x = np.asarray(x, float)
    c0 = np.sqrt(g * h0)
    if t <= 0:
        return np.where(x < 0, h0, 0.0), np.zeros_like(x)
    xi = x / t
    fan = (xi >= -c0) & (xi <= 2 * c0)
    h = np.where(xi < -c0, h0, np.where(fan, (2 * c0 - xi) ** 2 / (9 * g), 0.0))
    u = np.where(fan, 2.0 / 3.0 * (c0 + xi), 0.0)
    return h, u


def stoker_state(h0: float, h1: float, g: float = 9.81) -> tuple[float, float, float]:
    """Stoker's wet-bed dam break (h1 < h0 downstream): the intermediate depth h_m, velocity u_m and
    shock speed s, from the rarefaction invariant u_m = 2(c0 - c_m) and Rankine-Hugoniot (theory.md §3 R3)."""
    from scipy.optimize import brentq

    c0, g_h1 = np.sqrt(g * h0), g * h1

    def residual(cm: float) -> float:  # SWASHES form in c_m
        return -8.0 * g_h1 * cm**2 * (c0 - cm) ** 2 + (cm**2 - g_h1) ** 2 * (cm**2 + g_h1)

    cm = brentq(residual, np.sqrt(g_h1) * (1 + 1e-12), c0 * (1 - 1e-12), xtol=1e-15, rtol=1e-15)
    s = 2.0 * cm**2 * (c0 - cm) / (cm**2 - g_h1)
    return float(cm**2 / g), float(2.0 * (c0 - cm)), float(s)


def stoker(x: np.ndarray, t: float, h0: float, h1: float, g: float = 9.81) -> tuple[np.ndarray, np.ndarray]:
    """Stoker's profile: reservoir h0, Ritter fan for -c0 t < x < (u_m - c_m) t, plateau h_m up to the
    shock at s t, still water h1 beyond (dam at x = 0, horizontal frictionless bed)."""
    x = np.asarray(x, float)
    hm, um, s = stoker_state(h0, h1, g)
    if t <= 0:
        return np.where(x < 0, h0, h1), np.zeros_like(x)
    c0, cm, xi = np.sqrt(g * h0), np.sqrt(g * hm), x / t
    fan = (xi >= -c0) & (xi < um - cm)
    plateau = (xi >= um - cm) & (xi < s)
    h = np.where(xi < -c0, h0, np.where(fan, (2 * c0 - xi) ** 2 / (9 * g), np.where(plateau, hm, h1)))
    u = np.where(fan, 2.0 / 3.0 * (c0 + xi), np.where(plateau, um, 0.0))
    return h, u


def bingham_terminal_velocity(
    h_m: float, tau_y_pa: float, mu_pa_s: float, rho_kg_m3: float, theta_rad: float, g: float = 9.81
) -> float:
    """Depth-averaged speed of steady uniform Bingham flow of bed-normal thickness h on a plane:
    U = h tau_b (1 - zeta)^2 (2 + zeta) / (6 mu), tau_b = rho g h sin(theta), zeta = tau_y/tau_b; 0 if h <= h_c."""
    tau_b = rho_kg_m3 * g * h_m * np.sin(theta_rad)
    if tau_b <= tau_y_pa:
        return 0.0
    z = tau_y_pa / tau_b
    return float(h_m * tau_b * (1 - z) ** 2 * (2 + z) / (6 * mu_pa_s))


def bingham_arrest_thickness(tau_y_pa: float, rho_kg_m3: float, theta_rad: float, g: float = 9.81) -> float:
    """Arrest (critical) thickness h_c = tau_y / (rho g sin theta) of a uniform layer on a plane."""
    return float(tau_y_pa / (rho_kg_m3 * g * np.sin(theta_rad)))


def bingham_profile(z_m: np.ndarray, h_m: float, tau_b_pa: float, tau_y_pa: float, mu_pa_s: float) -> np.ndarray:
    """Velocity profile u(z) (z normal to the bed) of a Bingham layer whose shear stress falls linearly
    from tau_b at the bed to 0 at the surface: sheared below h_s = h (1 - tau_y/tau_b), rigid plug above."""
    z = np.clip(np.asarray(z_m, float), 0.0, h_m)
    if tau_b_pa <= tau_y_pa:
        return np.zeros_like(z)
    h_s = h_m * (1.0 - tau_y_pa / tau_b_pa)
    zz = np.minimum(z, h_s)
    return ((tau_b_pa - tau_y_pa) * zz - tau_b_pa * zz**2 / (2.0 * h_m)) / mu_pa_s


def bingham_plug_thickness(h_m: float, tau_b_pa: float, tau_y_pa: float) -> float:
    """Thickness of the unsheared plug, h_p = h tau_y / tau_b (the whole layer if tau_b <= tau_y)."""
    return float(h_m * min(1.0, tau_y_pa / tau_b_pa)) if tau_b_pa > 0 else float(h_m)


def mangeney(
    x: np.ndarray, t: float, h0: float, theta_rad: float, delta_rad: float, g: float = 9.81
) -> tuple[np.ndarray, np.ndarray]:
    """Mangeney, Heinrich & Roche (2000): dam break of an infinite reservoir (bed-normal h0, x < 0, x along
    the bed) on an incline with Coulomb friction angle delta; Ritter's fan in a frame accelerating at
    m = g (sin theta - cos theta tan delta). Returns bed-normal h and along-bed u."""
    x = np.asarray(x, float)
    m = g * (np.sin(theta_rad) - np.cos(theta_rad) * np.tan(delta_rad))
    c0 = np.sqrt(g * h0 * np.cos(theta_rad))
    if t <= 0:
        return np.where(x < 0, h0, 0.0), np.zeros_like(x)
    xi = (x - 0.5 * m * t * t) / t
    fan = (xi >= -c0) & (xi <= 2 * c0)
    h = np.where(xi < -c0, h0, np.where(fan, (2 * c0 - xi) ** 2 / (9 * g * np.cos(theta_rad)), 0.0))
    u = np.where(xi < -c0, m * t, np.where(fan, 2.0 / 3.0 * (c0 + xi) + m * t, 0.0))
    return h, u


def coussot_half_length(area_m2: float, tau_y_pa: float, rho_kg_m3: float, g: float = 9.81) -> float:
    """Half-length L of the symmetric 1D Bingham deposit of cross-section area A on a horizontal plane,
    from A = 4/3 sqrt(2 tau_y/(rho g)) L^(3/2)."""
    return float((0.75 * area_m2 / np.sqrt(2.0 * tau_y_pa / (rho_kg_m3 * g))) ** (2.0 / 3.0))


def coussot_flat(x: np.ndarray, half_length_m: float, tau_y_pa: float, rho_kg_m3: float, g: float = 9.81) -> np.ndarray:
    """Arrested 1D Bingham deposit on a horizontal plane centred at x = 0:
    h = sqrt(2 tau_y (L - |x|) / (rho g)) for |x| < L (rho g h |h_x| = tau_y everywhere)."""
    x = np.asarray(x, float)
    return np.sqrt(np.maximum(2.0 * tau_y_pa * (half_length_m - np.abs(x)) / (rho_kg_m3 * g), 0.0))


def thacker(
    x: np.ndarray, y: np.ndarray, t: float, h0: float, a: float, eta0: float, g: float = 9.81
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Thacker's (1981) planar surface in the paraboloid b = -h0 (1 - r^2/a^2): depth h = max(0, eta - b),
    uniform velocity (u, v) = eta0 omega (-sin, cos)(omega t), omega = sqrt(2 g h0)/a."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    w = np.sqrt(2.0 * g * h0) / a
    eta = eta0 * h0 / a**2 * (2 * x * np.cos(w * t) + 2 * y * np.sin(w * t) - eta0)
    b = -h0 * (1.0 - (x**2 + y**2) / a**2)
    h = np.maximum(0.0, eta - b)
    wet = h > 0
    return h, np.where(wet, -eta0 * w * np.sin(w * t), 0.0), np.where(wet, eta0 * w * np.cos(w * t), 0.0)


def huppert_eta_n() -> float:
    """Huppert's (1982) planar constant eta_N = [(3/10)^(1/3) int_0^1 (1 - s^2)^(1/3) ds]^(-3/5) = 1.411."""
    from scipy.special import beta

    integral = 0.5 * beta(0.5, 4.0 / 3.0)
    return float(((0.3) ** (1.0 / 3.0) * integral) ** (-0.6))


def huppert_front(t_s: np.ndarray, area_m2: float, mu_pa_s: float, rho_kg_m3: float, g: float = 9.81) -> np.ndarray:
    """Front of a planar viscous gravity current of area q (per unit width, in x > 0) on a horizontal bed,
    in the lubrication limit: x_N = eta_N (kappa q^3 t)^(1/5), kappa = rho g / (3 mu)."""
    kappa = rho_kg_m3 * g / (3.0 * mu_pa_s)
    return huppert_eta_n() * (kappa * area_m2**3 * np.asarray(t_s, float)) ** 0.2
