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
