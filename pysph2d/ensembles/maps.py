"""Per-cell maps of an ensemble: the hook a sweep calls where each run executed, and the reduction of
the runs' peak-thickness maps to exceedance probabilities and quantiles per cell.

A MapReducer's `per_run` turns a Result into an array (the same grid for every run), in the worker, so
particle data never travels; its `combine` reduces the successful runs' arrays to named maps.
exceedance_maps is that reduction for peak thickness, and PeakThicknessMaps the reducer a sweep of a
DEM case uses: each run's peak thickness sampled every step (pysph2d.maps, as `pysph2d run` maps it) as
float32, reduced in the parent in run order (so the maps do not depend on the backend nor the workers).
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np


class MapReducer(Protocol):
    """A per-cell map of an ensemble: per_run runs where the run ran (a Result -> an array of the same
    shape for every run), combine reduces the successful runs' arrays to named maps."""

    def per_run(self, result: Any) -> np.ndarray: ...

    def combine(self, maps: Sequence[np.ndarray]) -> dict[str, np.ndarray]: ...


def exceedance_maps(peaks: Sequence[np.ndarray], thresholds_m: Sequence[float]) -> dict[str, np.ndarray]:
    """Per cell over the runs' peak-thickness maps: P(peak > t) for each threshold t, the mean, and the
    5 and 95 % quantiles (NaN cells, outside a run's grid, are left out of that cell's statistics)."""
    stack = np.stack([np.asarray(p, float) for p in peaks])
    count = np.sum(np.isfinite(stack), axis=0)
    out = {
        f"p_exceed_{t:g}m": np.where(count > 0, np.sum(stack > t, axis=0) / np.maximum(count, 1), np.nan)
        for t in thresholds_m
    }
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # a cell no run reached: NaN, said once here
        out["mean_m"] = np.nanmean(stack, axis=0)
        out["p05_m"], out["p95_m"] = np.nanpercentile(stack, [5.0, 95.0], axis=0)
    return out


DEFAULT_THRESHOLDS_M = (0.1, 0.5, 1.0)  # AvaFrame-like steps of peak thickness; a sweep's [maps] thresholds_m


@dataclass(frozen=True)
class PeakThicknessMaps:
    """The MapReducer of a DEM sweep: per run, its peak thickness on the DEM grid (float32: the maps travel
    to the parent, half the bytes, 1e-7 relative); combined, exceedance_maps under file-ready names."""

    thresholds_m: tuple[float, ...] = DEFAULT_THRESHOLDS_M

    def per_run(self, result: Any) -> np.ndarray:
        from ..maps import hazard_maps

        return hazard_maps(result).peak_thickness_m.astype(np.float32)

    def combine(self, maps: Sequence[np.ndarray]) -> dict[str, np.ndarray]:
        out = exceedance_maps(maps, self.thresholds_m)
        stats = {f"peak_thickness_{k}": out.pop(k) for k in ("mean_m", "p05_m", "p95_m")}
        return {**out, **stats}
