"""Errors a user can act on: bad input (CaseError) and runs that fail (SimulationError)."""

from __future__ import annotations

import math
import numbers
from collections.abc import Hashable, Sequence
from typing import Any


class CaseError(ValueError):
    """Invalid input: names the offending field and what is allowed."""

    def __init__(self, field: str, message: str) -> None:
        self.field = field
        self.message = message
        super().__init__(f"{field}: {message}")

    def __reduce__(self) -> tuple:
        # picklable (a worker process of a diagnosis or sweep hands it back to the caller): the default
        # reduce passes only the formatted text, which __init__ cannot take; attributes set later travel too
        return (type(self), (self.field, self.message), self.__dict__)


class SimulationError(RuntimeError):
    """A run that cannot go on: non-finite state, particle off the terrain, ..."""

    def __init__(self, message: str, time_s: float, particle: int | None = None, quantity: str | None = None) -> None:
        self.time_s = time_s
        self.particle = particle
        self.quantity = quantity
        super().__init__(message)

    def __reduce__(self) -> tuple:
        # with the attributes set after it was raised (simulate's `partial`: what was computed up to the failure)
        return (type(self), (str(self), self.time_s, self.particle, self.quantity), self.__dict__)


class PluginError(SimulationError):
    """A run stopped by a plug-in effect's hook (it raised, or left a bad state): a bug in the user's code,
    not a model that failed at these parameters, so a fit or a comparison must not take it for a misfit."""


def fmt_m(value: float) -> str:
    """A coordinate in m with mm precision (fixed decimals: UTM values stay readable)."""
    return f"{value:.3f}"


def first_repeat(names: Sequence[Hashable]) -> tuple[int, int] | None:
    """(i, j): the first entry i that repeats an earlier entry j, or None when all differ (for the
    one-line error that names both: two [[effects]] of one name, a key swept twice)."""
    seen: dict[Hashable, int] = {}
    for i, name in enumerate(names):
        if name in seen:
            return i, seen[name]
        seen[name] = i
    return None


def is_number(value: Any) -> bool:
    """A real number, NumPy's scalars included (np.float32, np.int64: what a design or np.arange gives),
    but not a bool (true/false is no number in a case; NumPy's bool is no numbers.Real)."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def finite_number(value: Any, where: str) -> float:
    """A file's value that must be a finite number (a TOML integer or float, not true/false), as a float; else
    a CaseError on `where` (a measurement set's, a sweep file's)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise CaseError(where, f"must be a finite number, got {value!r}")
    return float(value)


OFF_WORDS = ("0", "off", "no", "false")  # what switches an environment flag off (PYSPH2D_CACHE, PYSPH2D_DEBUG)


def switched_off(value: str) -> bool:
    """Whether an environment flag's value switches it off (case and surrounding blanks ignored)."""
    return value.strip().lower() in OFF_WORDS
