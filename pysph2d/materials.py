"""Mud properties from the paper (Cola et al., eqs 1-3) and the saturated-mixture density.

tau_c = 0.268 exp(17.5 c_v) Pa (eq. 1), mu_b = 5.6e-4 exp(12.7 c_v) Pa s (eq. 2),
c_v = 1/(1 + G_s W) as a volume fraction (eq. 3 writes "x 100" but uses the
fraction in eqs 1-2: with c_v in percent the exponentials overflow),
rho = rho_w [1 + c_v (G_s - 1)]. G_s is not given in the paper; 2.70 is assumed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

WATER_DENSITY_KG_M3 = 1000.0
GS_ASSUMED = 2.70


@dataclass(frozen=True)
class Mud:
    """Bingham parameters of a mud at water content W (fraction)."""

    water_content: float
    specific_gravity: float
    solid_fraction: float
    density_kg_m3: float
    yield_stress_pa: float
    viscosity_pa_s: float


def solid_fraction(water_content: float, specific_gravity: float = GS_ASSUMED) -> float:
    """c_v = 1 / (1 + G_s W) (eq. 3, as a fraction)."""
    if not (water_content > 0 and specific_gravity > 0):
        raise ValueError("water content and specific gravity must be > 0")
    return 1.0 / (1.0 + specific_gravity * water_content)


def yield_stress_pa(cv: float) -> float:
    """Bingham yield stress tau_c (Pa), eq. 1."""
    return 0.268 * math.exp(17.5 * cv)


def viscosity_pa_s(cv: float) -> float:
    """Bingham plastic viscosity mu_b (Pa s), eq. 2."""
    return 5.6e-4 * math.exp(12.7 * cv)


def mud(water_content: float, specific_gravity: float = GS_ASSUMED) -> Mud:
    """All material parameters of a sample-A mud at water content W (fraction, e.g. 0.67)."""
    cv = solid_fraction(water_content, specific_gravity)
    rho = WATER_DENSITY_KG_M3 * (1.0 + cv * (specific_gravity - 1.0))
    return Mud(water_content, specific_gravity, cv, rho, yield_stress_pa(cv), viscosity_pa_s(cv))
