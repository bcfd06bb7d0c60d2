"""Per-cell maps of an ensemble: the hook a sweep calls where each run executed, and the reduction of
the runs' peak maps (thickness, pressure, speed) to exceedance probabilities and quantiles per cell.

A MapReducer's `per_run` turns a Result into a RunMap (the same DEM grid for every run), in the worker, so
particle data never travels; its `combine` reduces the successful runs' maps to named maps.
exceedance_maps is that reduction for one peak quantity, and PeakMaps the reducer a sweep of a DEM case
uses: each run's peak thickness, speed and pressure sampled every step (pysph2d.maps, as `pysph2d run`
maps them) as float32, kept as the box of cells the run reached (a hazard sweep's runs cover a part of the
DEM each, and the parent holds every run's), reduced in the parent in run order and in blocks of rows (so
the maps depend neither on the backend nor on the workers, and the reduction's memory is bounded).
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np


@dataclass(frozen=True, eq=False)
class RunMap:
    """One run's layers (k, ny, nx) kept as the box of cells where any layer is non-zero: `values` (k, rows,
    cols) float32 from row0, col0 of the grid `shape`; every cell outside the box is 0 (never reached).
    NaN (the DEM's no-data nodes) is kept only inside the box: the reduction marks no-data by the DEM's own
    mask (PeakMaps.combine's nodata)."""

    shape: tuple[int, int]
    row0: int
    col0: int
    values: np.ndarray

    @classmethod
    def of(cls, layers: np.ndarray) -> RunMap:
        """The box of a full (k, ny, nx) stack's non-zero cells, as float32 (an empty box when none is)."""
        layers = np.asarray(layers, np.float32)
        reached = np.any((layers != 0) & np.isfinite(layers), axis=0)
        rows, cols = np.flatnonzero(reached.any(axis=1)), np.flatnonzero(reached.any(axis=0))
        if rows.size == 0:
            return cls(reached.shape, 0, 0, layers[:, :0, :0].copy())
        r0, r1, c0, c1 = int(rows[0]), int(rows[-1]) + 1, int(cols[0]), int(cols[-1]) + 1
        return cls(reached.shape, r0, c0, np.ascontiguousarray(layers[:, r0:r1, c0:c1]))

    def rows(self, first: int, last: int) -> np.ndarray:
        """The layers on grid rows first..last-1, full width, zeros outside the box (k, last - first, nx)."""
        out = np.zeros((self.values.shape[0], last - first, self.shape[1]), np.float32)
        lo, hi = max(first, self.row0), min(last, self.row0 + self.values.shape[1])
        if lo < hi:
            out[:, lo - first : hi - first, self.col0 : self.col0 + self.values.shape[2]] = self.values[
                :, lo - self.row0 : hi - self.row0
            ]
        return out

    def full(self) -> np.ndarray:
        """The whole (k, ny, nx) stack."""
        return self.rows(0, self.shape[0])

    def to_arrays(self, key: str) -> dict[str, np.ndarray]:
        """Its arrays for an .npz under `key` (sweep --resume keeps them), from_arrays' inverse."""
        return {key: self.values, f"{key}_box": np.array([*self.shape, self.row0, self.col0], np.int64)}

    @classmethod
    def from_arrays(cls, arrays: Any, key: str) -> RunMap:
        ny, nx, r0, c0 = (int(v) for v in arrays[f"{key}_box"])
        return cls((ny, nx), r0, c0, np.asarray(arrays[key], np.float32))


class MapReducer(Protocol):
    """A per-cell map of an ensemble: per_run runs where the run ran (a Result -> its RunMap, on the same grid
    for every run), combine reduces the successful runs' maps to named maps (nodata: cells that are no data)."""

    def per_run(self, result: Any) -> RunMap: ...

    def combine(self, maps: Sequence[RunMap], nodata: np.ndarray | None = None) -> dict[str, np.ndarray]: ...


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
    return exceedance_of(np.stack([np.asarray(p, float) for p in peaks]), thresholds, unit, quantity)


def exceedance_of(
    stack: np.ndarray, thresholds: Sequence[float], unit: str = "m", quantity: str = ""
) -> dict[str, np.ndarray]:
    """exceedance_maps of a (runs, ...) stack: cell by cell, so a block of rows is reduced as the whole is."""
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


BLOCK_BYTES = 64 << 20  # the float32 stack of one block of rows over every run that PeakMaps.combine reduces at once


@dataclass(frozen=True)
class PeakMaps:
    """The MapReducer of a DEM sweep: per run, its peak thickness, speed and pressure on the DEM grid, one
    (3, ny, nx) float32 stack kept as a RunMap (the maps travel to the parent, half the bytes of float64,
    1e-7 relative, and only the box the run reached); combined, exceedance_maps of each under file-ready
    names: p_exceed_Tm and peak_thickness_mean_m, _p05_m, _p95_m; p_exceed_speed_Vm_s and peak_speed_*_m_s;
    p_exceed_pressure_Ppa and peak_pressure_*_pa."""

    thresholds_m: tuple[float, ...] = DEFAULT_THRESHOLDS_M
    speed_thresholds_m_s: tuple[float, ...] = DEFAULT_SPEED_THRESHOLDS_M_S
    pressure_thresholds_pa: tuple[float, ...] = DEFAULT_PRESSURE_THRESHOLDS_PA
    block_bytes: int = BLOCK_BYTES

    def per_run(self, result: Any) -> RunMap:
        from ..maps import hazard_maps

        maps = hazard_maps(result)
        return RunMap.of(np.stack([getattr(maps, field) for _, field, _ in PEAKS]))

    def combine(self, maps: Sequence[RunMap], nodata: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """The named maps over the runs, reduced in blocks of rows of at most block_bytes (the same numbers as
        over the whole grid at once: every statistic is a cell's own); nodata cells are NaN in every map."""
        ny, nx = maps[0].shape
        step = max(1, self.block_bytes // max(len(maps) * len(PEAKS) * nx * 4, 1))
        out: dict[str, np.ndarray] = {}
        for first in range(0, ny, step):
            last = min(ny, first + step)
            stack = np.stack([m.rows(first, last) for m in maps])  # (runs, 3, rows, nx)
            for name, layer in self._reduce(stack).items():
                out.setdefault(name, np.empty((ny, nx)))[first:last] = layer
        if nodata is not None:
            for layer in out.values():
                layer[nodata] = np.nan
        return out

    def _reduce(self, stack: np.ndarray) -> dict[str, np.ndarray]:
        thresholds = (self.thresholds_m, self.speed_thresholds_m_s, self.pressure_thresholds_pa)
        out: dict[str, np.ndarray] = {}
        for k, ((name, _, unit), ts) in enumerate(zip(PEAKS, thresholds)):
            layers = exceedance_of(stack[:, k].astype(float), ts, unit, "" if name == "thickness" else name)
            stats = {f"peak_{name}_{s}_{unit}": layers.pop(f"{s}_{unit}") for s in ("mean", "p05", "p95")}
            out |= layers | stats
        return out
