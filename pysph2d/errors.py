"""Errors a user can act on: bad input (CaseError) and runs that fail (SimulationError)."""

from __future__ import annotations


class CaseError(ValueError):
    """Invalid input: names the offending field and what is allowed."""

    def __init__(self, field: str, message: str) -> None:
        self.field = field
        super().__init__(f"{field}: {message}")


class SimulationError(RuntimeError):
    """A run that cannot go on: non-finite state, particle off the terrain, ..."""

    def __init__(self, message: str, time_s: float, particle: int | None = None, quantity: str | None = None) -> None:
        self.time_s = time_s
        self.particle = particle
        self.quantity = quantity
        super().__init__(message)


def fmt_m(value: float) -> str:
    """A coordinate in m with mm precision (fixed decimals: UTM values stay readable)."""
    return f"{value:.3f}"
