"""Convergence to the continuum: runs at several particle spacings and their Richardson limit.

The model's discretisation error at the spacing a diagnosis can afford (i = 1 cm on the flume) is
larger than most effects worth diagnosing, and it shrinks only at about first order (theory.md
section 3: kernel-smoothed fronts and rims). Measurements come from the continuum, not from a finer
run of the same code, so the approximation-error model corrects towards the Richardson limit
f_inf = f_1 + (f_1 - f_2)/(r^p - 1) of runs at spacings i_1 < i_2 = r i_1 < ... with the observed
order p (clipped to [0.5, 1]), and carries Roache's grid-convergence index GCI = 1.25 |f_1 - f_2|/(r^p - 1)
as its uncertainty (Roache 1998, three or more grids), with |f_1 - f_2| replaced by |f_2 - f_3|/r^p when
that is larger (levels that happen to agree at the finest pair do not make the limit better known).

Every run of a level is the mean of `members` initial lattices (compare.run_ensemble): SPH particle
paths are chaotic, and the lattice noise would otherwise make the level-to-level differences, and
with them p, a matter of luck.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from . import progress
from .case import Case
from .compare import ZONES, ModelRun, deposit_grid, deposit_on, run_ensemble, zone_of
from .effects import Effect

# observed orders are clipped here: below 0.5 the limit is not trusted; above the formal order 1 of fronts
# and kinks (theory.md 3) an apparent faster convergence is luck of the levels, and Roache's rule is not to
# extrapolate with an order above the formal one
ORDER_BOUNDS = (0.5, 1.0)
SAFETY_FACTOR = 1.25  # Roache's factor of safety for three or more grids
SERIES = ("tip_m", "width_m")


@dataclass
class Limit:
    """The Richardson limit of a sequence of runs: the extrapolated run, its uncertainty per sample
    (GCI, on the run's own time and deposit grids), the observed order per observable and the levels."""

    run: ModelRun
    sigma_m: dict[str, np.ndarray]  # "tip", "width" (per time sample), "deposit" (per deposit sample)
    order: dict[str, float]  # the order used per observable (observed, clipped to ORDER_BOUNDS)
    observed_order: dict[str, float]  # the observed order per observable, raw (NaN with two levels)
    profiles_m: dict[str, np.ndarray]  # per observable (k, samples): signed error profiles (Extrapolation)
    spacings_m: tuple[float, ...]  # finest first
    runs: tuple[ModelRun, ...]  # the levels, finest first

    def sigma_on(self, kind: str, axis: np.ndarray) -> np.ndarray:
        """The limit's uncertainty at observation points (times for tip/width, distances for deposit)."""
        grid = self.run.deposit_s_m if kind == "deposit" else self.run.time_s
        return np.interp(axis, grid, self.sigma_m[kind])

    def profiles_on(self, kind: str, axis: np.ndarray) -> np.ndarray:
        """The signed error profiles at observation points, shape (k, len(axis))."""
        grid = self.run.deposit_s_m if kind == "deposit" else self.run.time_s
        return np.array([np.interp(axis, grid, g) for g in self.profiles_m[kind]])


def observed_order(coarse_diff: np.ndarray, fine_diff: np.ndarray, ratio: float) -> float:
    """p = log(||f_3 - f_2|| / ||f_2 - f_1||) / log r from the RMS of the level differences (not clipped:
    NaN when a difference vanishes; negative when the finer difference is the larger one)."""
    a, b = float(np.sqrt(np.mean(coarse_diff**2))), float(np.sqrt(np.mean(fine_diff**2)))
    if a <= 0.0 or b <= 0.0:
        return math.nan
    return math.log(a / b) / math.log(ratio)


def usable_order(p: float) -> float:
    """The observed order as extrapolation uses it: clipped to ORDER_BOUNDS (oscillating or noise-dominated
    levels give the lower bound, the cautious choice: a larger correction and a larger GCI)."""
    return float(np.clip(p, *ORDER_BOUNDS)) if math.isfinite(p) else ORDER_BOUNDS[0]


@dataclass(frozen=True)
class Extrapolation:
    """Richardson extrapolation of one observable: limit and GCI per sample, the observed order (raw)
    and the order used, whether the level differences shrink, and the signed error profiles (k, samples)
    the limit's error is a combination of: the safety factor times the Richardson correction from the
    finest pair and, with three levels, the same from the next pair scaled to the finest."""

    limit: np.ndarray
    gci: np.ndarray
    observed_order: float
    order: float
    converging: bool
    profiles: np.ndarray


def richardson(levels: Sequence[np.ndarray], ratio: float, order: float | None = None) -> Extrapolation:
    """Richardson extrapolation of values at levels finest first (spacing ratio `ratio`). With two
    levels the order must be given; with three or more it is observed from the three finest (as an
    RMS over the samples) unless given."""
    f = [np.asarray(v, float) for v in levels]
    if len(f) < 2:
        raise ValueError("Richardson extrapolation needs at least two levels")
    d1 = f[0] - f[1]
    observed, converging = math.nan, True
    if len(f) >= 3:
        d2 = f[1] - f[2]
        observed = observed_order(d2, d1, ratio)
        converging = bool(observed > 0.0)
    if order is None and len(f) < 3:
        raise ValueError("two levels: the order must be given")
    used = usable_order(observed) if order is None else float(order)
    denom = ratio**used - 1.0
    # the finest difference, or what the coarser one implies at the order used if that is larger: a finest
    # difference far below it (levels that happen to agree) does not make the limit better known
    spread = np.abs(d1) if len(f) < 3 else np.maximum(np.abs(d1), np.abs(f[1] - f[2]) / ratio**used)
    profiles = [d1] if len(f) < 3 else [d1, (f[1] - f[2]) / ratio**used]
    return Extrapolation(
        f[0] + d1 / denom,
        SAFETY_FACTOR * spread / denom,
        observed,
        used,
        converging,
        SAFETY_FACTOR * np.array(profiles) / denom,
    )


def level_runs(
    case: Case, spacings_m: Iterable[float], effects: Iterable[Effect] = (), members: int = 3, label: str = ""
) -> list[ModelRun]:
    """One (ensemble-mean) run per spacing, in the order given; each level done is a progress line of the
    open stage (progress.step: "LABEL at 0.3125 mm, 3 lattice(s): 15 min 02 s"; a fine level takes long)."""
    effects = list(effects)
    runs = []
    for i in spacings_m:
        t0 = time.perf_counter()
        runs.append(run_ensemble(case.replace(numerics={"particle_spacing_m": float(i)}), effects, members))
        progress.step(
            f"{label} at {i * 1000:g} mm, {members} lattice(s): {progress.elapsed_text(time.perf_counter() - t0)}"
        )
    return runs


def extrapolate(runs: Sequence[ModelRun], spacings_m: Sequence[float], order: float | None = None) -> Limit:
    """The Richardson limit of runs at spacings (any order; sorted finest first, constant ratio)."""
    pairs = sorted(zip(spacings_m, runs), key=lambda p: p[0])
    spacings = tuple(float(s) for s, _ in pairs)
    levels = tuple(r for _, r in pairs)
    failed = next((r.failed for r in levels if r.failed), "")
    if failed:
        raise ValueError(f"a level failed: {failed}")
    ratios = np.array(spacings[1:]) / np.array(spacings[:-1])
    if not np.allclose(ratios, ratios[0], rtol=1e-6):
        raise ValueError(f"spacings must have a constant ratio, got {spacings}")
    ratio = float(ratios[0])
    t = levels[0].time_s
    s = deposit_grid(*(r.deposit_s_m for r in levels))
    values = {
        "tip": [np.interp(t, r.time_s, r.tip_m) for r in levels],
        "width": [np.interp(t, r.time_s, r.width_m) for r in levels],
        "deposit": [deposit_on(r, s) for r in levels],
    }
    ex = {kind: richardson(vals, ratio, order) for kind, vals in values.items()}
    run = ModelRun(
        t,
        ex["tip"].limit,
        ex["width"].limit,
        levels[0].max_speed_m_s,
        s,
        np.maximum(ex["deposit"].limit, 0.0),
        levels[0].break_s_m,
    )
    return Limit(
        run,
        {k: e.gci for k, e in ex.items()},
        {k: e.order for k, e in ex.items()},
        {k: e.observed_order for k, e in ex.items()},
        {k: e.profiles for k, e in ex.items()},
        spacings,
        levels,
    )


def zone_orders(lim: Limit) -> dict[str, float]:
    """The deposit's observed order per zone along the bed (compare.ZONES: incline, slope break, plane)
    from the three finest levels, on the levels' common deposit grid: where along the bed the deposit
    converges slowly (NaN for a zone with fewer than three levels' differences or none at all)."""
    if len(lim.runs) < 3:
        return dict.fromkeys(ZONES, math.nan)
    s = deposit_grid(*(r.deposit_s_m for r in lim.runs[:3]))
    f1, f2, f3 = (deposit_on(r, s) for r in lim.runs[:3])
    zones = zone_of(s, lim.runs[0].break_s_m)
    ratio = lim.spacings_m[1] / lim.spacings_m[0]
    return {
        name: observed_order((f2 - f3)[zones == k], (f1 - f2)[zones == k], ratio) if np.any(zones == k) else math.nan
        for k, name in enumerate(ZONES)
    }
