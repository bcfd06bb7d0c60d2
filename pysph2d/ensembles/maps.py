"""Per-cell maps of an ensemble: the hook a sweep calls where each run executed, and the reduction of
the runs' peak maps (thickness, pressure, speed) to exceedance probabilities and quantiles per cell.

A MapReducer's `per_run` turns a Result into an array (the same grid for every run), in the worker, so
particle data never travels; its `combine` reduces the successful runs' arrays to named maps.
exceedance_maps is that reduction for one peak quantity, and PeakMaps the reducer a sweep of a DEM case
uses: each run's peak thickness, speed and pressure sampled every step (pysph2d.maps, as `pysph2d run`
maps them) as float32, reduced in the parent in run order (so the maps do not depend on the backend nor
the workers).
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


def exceedance_name(t: float, unit: str = "m", quantity: str = "") -> str:
    """The file name of P(peak > t): p_exceed_1m for thickness, p_exceed_speed_1m_s, p_exceed_pressure_1000pa
    (t printed with %g, so two thresholds that print alike would share one name)."""
    return f"p_exceed_{quantity + '_' if quantity else ''}{t:g}{unit}"


def exceedance_maps(
    peaks: Sequence[np.ndarray], thresholds: Sequence[float], unit: str = "m", quantity: str = ""
) -> dict[str, np.ndarray]:
    """Per cell over the runs' maps of one peak quantity: P(peak > t) for each threshold t (exceedance_name),
    the mean and the 5 and 95 % quantiles (mean_{unit}, ...; NaN cells, outside a run's grid, are left out of
    that cell's statistics)."""
    stack = np.stack([np.asarray(p, float) for p in peaks])
    count = np.sum(np.isfinite(stack), axis=0)
    out = {
        exceedance_name(t, unit, quantity): np.where(
            count > 0, np.sum(stack > t, axis=0) / np.maximum(count, 1), np.nan
        )
        for t in thresholds
    }
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # a cell no run reached: NaN, said once here
        out[f"mean_{unit}"] = np.nanmean(stack, axis=0)
        out[f"p05_{unit}"], out[f"p95_{unit}"] = np.nanpercentile(stack, [5.0, 95.0], axis=0)
    return out


DEFAULT_THRESHOLDS_M = (0.1, 0.5, 1.0)  # AvaFrame-like steps of peak thickness; a sweep's [maps] thresholds_m
# peak pressure rho v^2: 1 kPa, AvaFrame's run-out limit of its probability maps; 30 kPa, the Swiss guidelines'
# high-intensity limit (avalanches); a sweep's [maps] pressure_thresholds_pa
DEFAULT_PRESSURE_THRESHOLDS_PA = (1.0e3, 3.0e4)
DEFAULT_SPEED_THRESHOLDS_M_S = (1.0,)  # the Swiss debris-flow intensity's speed step; [maps] speed_thresholds_m_s
# what each run's map stack holds, in order: (the quantity's name in the files, HazardMaps field, file unit)
PEAKS = (
    ("thickness", "peak_thickness_m", "m"),
    ("speed", "peak_speed_m_s", "m_s"),
    ("pressure", "peak_pressure_pa", "pa"),
)


@dataclass(frozen=True)
class PeakMaps:
    """The MapReducer of a DEM sweep: per run, its peak thickness, speed and pressure on the DEM grid, one
    (3, ny, nx) float32 stack (the maps travel to the parent, half the bytes of float64, 1e-7 relative);
    combined, exceedance_maps of each under file-ready names: p_exceed_Tm and peak_thickness_mean_m, _p05_m,
    _p95_m; p_exceed_speed_Vm_s and peak_speed_*_m_s; p_exceed_pressure_Ppa and peak_pressure_*_pa."""

    thresholds_m: tuple[float, ...] = DEFAULT_THRESHOLDS_M
    speed_thresholds_m_s: tuple[float, ...] = DEFAULT_SPEED_THRESHOLDS_M_S
    pressure_thresholds_pa: tuple[float, ...] = DEFAULT_PRESSURE_THRESHOLDS_PA

    def per_run(self, result: Any) -> np.ndarray:
        from ..maps import hazard_maps

        maps = hazard_maps(result)
        return np.stack([getattr(maps, field) for _, field, _ in PEAKS]).astype(np.float32)

    def combine(self, maps: Sequence[np.ndarray]) -> dict[str, np.ndarray]:
        stack = np.stack(maps)
        thresholds = (self.thresholds_m, self.speed_thresholds_m_s, self.pressure_thresholds_pa)
        out: dict[str, np.ndarray] = {}
        for k, ((name, _, unit), ts) in enumerate(zip(PEAKS, thresholds)):
            layers = exceedance_maps(list(stack[:, k]), ts, unit, "" if name == "thickness" else name)
            stats = {f"peak_{name}_{s}_{unit}": layers.pop(f"{s}_{unit}") for s in ("mean", "p05", "p95")}
            out |= layers | stats
        return out
