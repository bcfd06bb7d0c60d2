"""Per-cell maps of an ensemble: the hook a sweep calls where each run executed, and the reduction of
the runs' peak-thickness maps to exceedance probabilities and quantiles per cell.

A MapReducer's `per_run` turns a Result into an array (the same grid for every run), in the worker, so
particle data never travels; its `combine` reduces the successful runs' arrays to named maps.
exceedance_maps is that reduction for peak thickness. The DEM raster of a run's peak thickness and
writing the maps as rasters wait for the terrain maps (issue 14).
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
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
