"""Model against a measurement set: predictions at the measured points, metrics, where it fails.

The model's tip and width come from `simulate` (the observation operator of observables.py); the
deposit is the bed-normal thickness of the final state along the centre line, through the same
thickness field. Times are shifted by the nuisance t0 (the manual gate): model time = t - t0.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy.optimize import minimize_scalar

from .case import Case
from .effects import Effect
from .measurements import MeasurementSet, Observable
from .observables import stop_time, thickness_row
from .release import make_release
from .solver import Result, simulate
from .terrain import make_terrain

PHASES = ("acceleration", "deceleration", "at rest")
DENSE_POINTS = 8  # a series this long is drawn with lines between its residuals, a sparser one with points only
MIN_SPLIT_POINTS = 2  # points a phase or zone needs before where_it_fails names its bias
ZONES = ("incline", "slope break", "horizontal plane")
BREAK_HALF_WIDTH_M = 0.05  # the "slope break" zone: +-5 cm along the bed around it
DEPOSIT_GRID_M = 0.0025


@dataclass
class ModelRun:
    """One model run reduced to what a comparison needs."""

    time_s: np.ndarray
    tip_m: np.ndarray
    width_m: np.ndarray
    max_speed_m_s: np.ndarray
    deposit_s_m: np.ndarray  # distance along the bed from the gate, m
    deposit_h_m: np.ndarray  # final bed-normal thickness on the centre line, m
    break_s_m: float  # the slope break, m along the bed from the gate
    failed: str = ""  # the SimulationError message if the run failed
    # the final lateral (y) extent of the particles themselves, m: the width less the kernel's halo beyond the
    # outermost particles (rung flume_convergence reads the two apart); NaN where there are no particles
    particle_width_m: float = math.nan

    @property
    def stop_time_s(self) -> float:
        return stop_time(self.time_s, self.tip_m)

    def moving_note(self) -> str | None:
        """A note when the modelled tip has not settled by the run's end (stop_time_s NaN): its final values
        and deposit are then those of a moving flow, not of the deposit at rest that a set records."""
        if self.failed or len(self.time_s) < 2 or not math.isnan(self.stop_time_s):
            return None
        moved = abs(float(self.tip_m[-1] - self.tip_m[-2]))
        return (
            f"note: the modelled tip is still moving at the end of the run (t = {self.time_s[-1]:g} s, "
            f"{1000 * moved:.3g} mm in its last output interval): its final tip, width and deposit are those of "
            f"a moving flow, not of a deposit at rest (a set's deposit_time_s says when its deposit was measured)"
        )

    def combined(self, other: ModelRun, ca: float, cb: float) -> ModelRun:
        """ca self + cb other, on self's time grid and a deposit grid covering both (the arithmetic of
        the approximation-error model: differences, blends and corrections of runs)."""
        s = deposit_grid(self.deposit_s_m, other.deposit_s_m)

        def lin(a: np.ndarray, b: np.ndarray) -> np.ndarray:
            return ca * a + cb * np.interp(self.time_s, other.time_s, b)

        return ModelRun(
            self.time_s,
            lin(self.tip_m, other.tip_m),
            lin(self.width_m, other.width_m),
            self.max_speed_m_s,
            s,
            ca * deposit_on(self, s) + cb * deposit_on(other, s),
            self.break_s_m,
        )

    def minus(self, other: ModelRun) -> ModelRun:
        """self - other (an error or a level difference)."""
        return self.combined(other, 1.0, -1.0)

    def scaled(self, factor: dict[str, float]) -> ModelRun:
        """A difference run with each observable scaled by its factor (keys tip, width, deposit)."""
        return ModelRun(
            self.time_s,
            factor["tip"] * self.tip_m,
            factor["width"] * self.width_m,
            self.max_speed_m_s,
            self.deposit_s_m,
            factor["deposit"] * self.deposit_h_m,
            self.break_s_m,
        )


# the smallest k at which the flume's SPH front converges onto the finite-volume solution (docs/front_check.md;
# the shipped sets' case, pysph2d/data/cola_flume.toml, uses it): below it the front converges too short
FRONT_SMOOTHING_RATIO = 4.5


def kernel_note(case: Case) -> str | None:
    """A note for a set whose own case runs at k below FRONT_SMOOTHING_RATIO (a user's
    case written from scratch gets the default k = 2): its model error is then not the continuum's."""
    k = case.numerics.smoothing_ratio
    if k >= FRONT_SMOOTHING_RATIO:
        return None
    return (
        f"note: the set's case runs k = {k:g} (numerics.smoothing_ratio); below {FRONT_SMOOTHING_RATIO:g} the SPH "
        f"front converges short of the continuum on the flume (docs/front_check.md), so set it to "
        f"{FRONT_SMOOTHING_RATIO:g} as pysph2d/data/cola_flume.toml does"
    )


OUTPUT_INTERVAL_S = 0.05  # compare's model output interval (its tip and width are linear between outputs)
LAB_TIME_NOTE_S = 60.0  # a laboratory flume test is over in seconds (the paper's: 3 s); times beyond are likely ms


def time_note(mset: MeasurementSet) -> str | None:
    """A note for a set on the laboratory flume or plane whose times reach beyond LAB_TIME_NOTE_S: milliseconds
    in a time_s column, most likely (the model would run that long)."""
    if mset.case.terrain.kind not in ("flume", "plane") or mset.max_time_s <= LAB_TIME_NOTE_S:
        return None
    return (
        f"note: the set's times reach {mset.max_time_s:g} s on the laboratory {mset.case.terrain.kind}, where a test "
        f"is over in seconds, and the model runs that long; if they are milliseconds, name the column time_ms"
    )


def model_case(mset: MeasurementSet, particle_spacing_m: float | None = None, **numerics: Any) -> Case:
    """The set's case, run long enough for its observables (and at a chosen spacing if given)."""
    end = max(mset.max_time_s + 2.0 * mset.time_origin_uncertainty_s + 0.1, 1.0)
    if mset.observable("deposit") is not None:
        end = max(end, mset.deposit_time_s)
    num = {"end_time_s": end, **numerics}
    if particle_spacing_m is not None:
        num["particle_spacing_m"] = particle_spacing_m
    return mset.case.replace(numerics=num, output={"interval_s": OUTPUT_INTERVAL_S})


def run_model(case: Case, effects: Iterable[Effect] = ()) -> ModelRun:
    """Simulate and reduce; a failed run is returned with `failed` set (so a fit can reject it), but a
    plug-in's hook that raised or left a bad state raises its PluginError: a fit that rejected those runs
    would report the plug-in as an effect that explains nothing (exit 0) instead of its bug (exit 3).
    Only the final snapshot is kept: the reduction reads no other."""
    from . import runcache
    from .errors import PluginError, SimulationError

    effects = list(effects)

    def compute() -> ModelRun:
        try:
            return reduce_result(simulate(case, effects=effects, snapshots="last"))
        except PluginError:
            raise
        except SimulationError as exc:
            nan = np.array([math.nan])
            return ModelRun(nan, nan, nan, nan, nan, nan, math.nan, failed=str(exc))

    return cached_run(runcache.run_name(case, effects), compute)


def cached_run(name: str, compute: Callable[[], ModelRun]) -> ModelRun:
    """The run of cache entry `name` (pysph2d.runcache), else compute() kept under that name when it took
    runcache.MIN_STORE_S or more; no name, or the cache switched off, always computes."""
    from . import runcache

    return runcache.cached(name, compute, _to_arrays, _from_arrays)


_RUN_ARRAYS = ("time_s", "tip_m", "width_m", "max_speed_m_s", "deposit_s_m", "deposit_h_m")


def _to_arrays(run: ModelRun) -> dict[str, Any]:
    """A run as named arrays (the cache's entry, pysph2d.runcache)."""
    return {
        **{k: getattr(run, k) for k in _RUN_ARRAYS},
        "break_s_m": run.break_s_m,
        "failed": run.failed,
        "particle_width_m": run.particle_width_m,
    }


def _from_arrays(a: dict[str, Any]) -> ModelRun:
    """The run of a cache entry."""
    t, tip, width, speed, ds, dh = (np.asarray(a[k], float) for k in _RUN_ARRAYS)
    return ModelRun(t, tip, width, speed, ds, dh, float(a["break_s_m"]), str(a["failed"]), float(a["particle_width_m"]))


STOP_BAND_SIGMAS = 3.0  # a tip within this many sigma (of a difference of two points) of its final value has stopped
LATTICE_FACTORS = (1.0, 1.05, 0.95, 1.1, 0.9)  # particle-spacing factors of the ensemble members


def run_ensemble(case: Case, effects: Iterable[Effect] = (), members: int = 1) -> ModelRun:
    """The mean of `members` runs whose initial lattices differ (spacing i x LATTICE_FACTORS).

    The lattice-dependent part of the discretisation error behaves like noise: on the synthetic
    sets at i = 1 cm, moving i by 5 % moves the tip by 2.5-3.4 cm RMS. Averaging M lattices lowers
    that part by about sqrt(M); what is left is the smooth error the approximation-error model
    of pysph2d.diagnose corrects. A failed member fails the ensemble."""
    if not 1 <= members <= len(LATTICE_FACTORS):
        raise ValueError(f"members must lie in [1, {len(LATTICE_FACTORS)}], got {members}")
    effects = list(effects)
    return mean_run([run_model(lattice_case(case, k), effects) for k in range(members)])


def lattice_case(case: Case, member: int) -> Case:
    """The case of ensemble member `member`: the particle spacing times LATTICE_FACTORS[member]."""
    f = LATTICE_FACTORS[member]
    return case if f == 1.0 else case.replace(numerics={"particle_spacing_m": case.numerics.particle_spacing_m * f})


def mean_run(runs: Sequence[ModelRun]) -> ModelRun:
    """The mean of runs on the first run's time grid and a deposit grid covering all (a failed run fails it)."""
    failed = next((r for r in runs if r.failed), None)
    if failed is not None or len(runs) == 1:
        return failed or runs[0]

    def mean(name: str) -> np.ndarray:
        return np.mean([getattr(r, name) for r in runs], axis=0)

    s = deposit_grid(*(r.deposit_s_m for r in runs))
    h = np.mean([deposit_on(r, s) for r in runs], axis=0)
    particles = float(np.mean([r.particle_width_m for r in runs]))
    return ModelRun(
        runs[0].time_s, mean("tip_m"), mean("width_m"), mean("max_speed_m_s"), s, h, runs[0].break_s_m, "", particles
    )


def deposit_grid(*grids: np.ndarray) -> np.ndarray:
    """A DEPOSIT_GRID_M grid along the bed covering all the given grids (their runs' extents differ)."""
    lo = min(float(g[0]) for g in grids)
    hi = max(float(g[-1]) for g in grids)
    return lo + DEPOSIT_GRID_M * np.arange(round((hi - lo) / DEPOSIT_GRID_M) + 1)


def deposit_on(run: ModelRun, s_m: np.ndarray) -> np.ndarray:
    """The run's centre-line deposit at distances s_m (zero beyond its thickness field)."""
    return np.interp(s_m, run.deposit_s_m, run.deposit_h_m, left=0.0, right=0.0)


def reduce_result(result: Result) -> ModelRun:
    """Series and the final centre-line deposit of a Result (the final snapshot's thickness field
    on a DEPOSIT_GRID_M grid, the row nearest the centre line: thickness_row computes that row only)."""
    case, snap = result.case, result.snapshots
    terrain = make_terrain(case.terrain, case.base_dir)
    release = make_release(case, terrain)
    gx, h = thickness_row(
        snap["x_m"][-1],
        snap["y_m"][-1],
        snap["volume_m3"][-1],
        snap["radius_m"][-1],
        case.numerics.kernel,
        terrain,
        DEPOSIT_GRID_M,
        release.centre_y_m,
    )
    s = (
        terrain.along_bed_m(gx, release.centre_y_m)
        - terrain.along_bed_m(np.array([release.front_x_m]), release.centre_y_m)[0]
    )
    xb = terrain.slope_break_x_m
    sb = (
        float(terrain.along_bed_m(np.array([xb, release.front_x_m]), release.centre_y_m) @ [1, -1])
        if math.isfinite(xb)
        else math.inf
    )
    ser = result.series
    y = snap["y_m"][-1]
    particles = float(np.nanmax(y) - np.nanmin(y)) if np.isfinite(y).any() else math.nan
    return ModelRun(ser["time_s"], ser["tip_m"], ser["width_m"], ser["max_speed_m_s"], s, h, sb, "", particles)


def predict(run: ModelRun, obs: Observable, t0_s: float = 0.0) -> np.ndarray:
    """Model values at the observation points (time series shifted by t0: model time = t - t0)."""
    if run.failed:
        return np.full(obs.n, math.nan)
    if obs.kind == "deposit":
        return np.interp(obs.axis, run.deposit_s_m, run.deposit_h_m, left=0.0, right=0.0)
    series = run.tip_m if obs.kind == "tip" else run.width_m
    return np.interp(obs.axis - t0_s, run.time_s, series)


def total_sigma(obs: Observable, sigma_num: dict[str, Any] | None) -> np.ndarray:
    """Measurement sigma and the model's numerical uncertainty (a number or one per point) in quadrature."""
    extra = (sigma_num or {}).get(obs.kind, 0.0)
    return np.sqrt(obs.sigma_m**2 + extra**2)


SYSTEMATIC = ":systematic"  # sigma_num key suffix: fully correlated error profiles of an observable, (k, n)


def chi2(run: ModelRun, mset: MeasurementSet, t0_s: float, sigma_num: dict[str, Any] | None = None) -> float:
    """r' S^-1 r summed over the observables (inf for a failed run), S = D + G'G with D = diag(measurement
    sigma^2 + numerical sigma^2) and the rows of G = sigma_num[kind + SYSTEMATIC] error profiles known only
    up to their amplitudes (the continuum limit's): a misfit shaped like a combination of them costs
    little, any other the full price (Woodbury: r'D^-1 r - b'(I + G D^-1 G')^-1 b, b = G D^-1 r)."""
    if run.failed:
        return math.inf
    total = 0.0
    for c in chi2_terms(run, mset, t0_s, sigma_num).values():
        total += c
    return total if math.isfinite(total) else math.inf


def chi2_terms(
    run: ModelRun, mset: MeasurementSet, t0_s: float, sigma_num: dict[str, Any] | None = None
) -> dict[str, float]:
    """chi2's term of each observable (its residual against its own block of S; chi2 is their sum, in order)."""
    out = {}
    for obs in mset.observables:
        r = obs.value_m - predict(run, obs, t0_s)
        d = total_sigma(obs, sigma_num) ** 2
        c = float(r @ (r / d))
        g = (sigma_num or {}).get(obs.kind + SYSTEMATIC)
        if g is not None:
            G = np.atleast_2d(np.asarray(g, float))
            gd = G / d
            b = gd @ r
            c -= float(b @ np.linalg.solve(np.eye(G.shape[0]) + gd @ G.T, b))
        out[obs.kind] = c
    return out


def fits_time_origin(mset: MeasurementSet) -> bool:
    """Whether the nuisance time origin is a fitted parameter: it has an uncertainty and the set a time series
    (tip or width) to shift; a deposit alone does not depend on it."""
    return mset.time_origin_uncertainty_s > 0 and any(o.axis_name == "time_s" for o in mset.observables)


def best_t0(run: ModelRun, mset: MeasurementSet, sigma_num: dict[str, Any] | None = None) -> tuple[float, float]:
    """The nuisance time origin within +-its uncertainty that minimises chi2: (t0_s, chi2); 0 where it is not
    fitted (fits_time_origin: chi2 is flat in it, and the grid's first point is no fitted value)."""
    dt = mset.time_origin_uncertainty_s
    if not fits_time_origin(mset) or run.failed:
        return 0.0, chi2(run, mset, 0.0, sigma_num)
    grid = np.linspace(-dt, dt, 9)
    vals = [chi2(run, mset, t, sigma_num) for t in grid]
    k = int(np.argmin(vals))
    lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, grid.size - 1)]
    if hi > lo:
        res = minimize_scalar(
            lambda t: chi2(run, mset, t, sigma_num), bounds=(lo, hi), method="bounded", options={"xatol": 1e-4}
        )
        if res.fun < vals[k]:
            return float(res.x), float(res.fun)
    return float(grid[k]), float(vals[k])


@dataclass
class ObservableMetrics:
    """Metrics of one observable: RMSE, chi2/n, final-value error, stop-time error, residual splits."""

    kind: str
    n: int
    rmse_m: float
    chi2_per_n: float
    final_error_m: float
    stop_time_error_s: float
    by_phase: dict[str, float] = field(default_factory=dict)  # mean residual (model - measured), m
    by_zone: dict[str, float] = field(default_factory=dict)
    mean_error_m: float = math.nan  # mean residual (model - measured) over all its points, m
    content_ratio: float = math.nan  # a deposit's: model / measured area under the profile over its stations

    def to_json(self) -> dict[str, Any]:
        return {k: _clean(v) for k, v in self.__dict__.items()}


def _clean(v: Any) -> Any:
    if isinstance(v, dict):
        return {k: _clean(x) for k, x in v.items()}
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def phase_of(run: ModelRun, t_model_s: np.ndarray) -> np.ndarray:
    """Phase of the modelled flow at model times: 0 acceleration (before peak speed), 1 deceleration, 2 at rest."""
    k = int(np.argmax(run.max_speed_m_s))
    t_peak = run.time_s[k]
    t_stop = run.stop_time_s
    t_stop = run.time_s[-1] + 1.0 if math.isnan(t_stop) else t_stop
    return np.where(t_model_s < t_peak, 0, np.where(t_model_s < t_stop, 1, 2))


def zone_of(s_m: np.ndarray, break_s_m: float) -> np.ndarray:
    """Zone along the bed of distances s from the gate: 0 incline, 1 slope break (+-5 cm), 2 plane."""
    return np.where(s_m < break_s_m - BREAK_HALF_WIDTH_M, 0, np.where(s_m <= break_s_m + BREAK_HALF_WIDTH_M, 1, 2))


def observable_metrics(
    run: ModelRun, mset: MeasurementSet, obs: Observable, t0_s: float, sigma_num: dict[str, Any] | None = None
) -> ObservableMetrics:
    """RMSE, chi2/n, final and stop-time errors and the residual split by phase and zone."""
    pred = predict(run, obs, t0_s)
    res = pred - obs.value_m
    sig = total_sigma(obs, sigma_num)
    rmse = float(np.sqrt(np.mean(res**2)))
    c2n = float(np.mean((res / sig) ** 2))
    stop_err = math.nan
    if obs.kind == "tip":
        # settled: within 3 sigma of the final point for two noisy points (sqrt 2); with one sigma the noise
        # alone left the band, and the measured stop was the record's end. The model is judged with the same band.
        tol = max(0.001, STOP_BAND_SIGMAS * math.sqrt(2.0) * float(np.median(obs.sigma_m)))
        stop_err = stop_time(run.time_s, run.tip_m, tol) + t0_s - stop_time(obs.axis, obs.value_m, tol)
    if obs.kind == "deposit":
        zones = zone_of(obs.axis, run.break_s_m)
        phases = np.full(obs.n, 2)
    else:
        phases = phase_of(run, obs.axis - t0_s)
        tip_obs = mset.observable("tip")
        front = (
            np.interp(obs.axis, tip_obs.axis, tip_obs.value_m)
            if tip_obs is not None
            else predict(run, Observable("tip", "", obs.axis, obs.value_m, obs.sigma_m), t0_s)
        )
        zones = zone_of(front, run.break_s_m)
    # a phase or zone with one point is no bias of that phase (the width at t = 0 alone is the release's
    # kernel-smoothed edge, not "during acceleration"): MIN_SPLIT_POINTS or more
    by_phase = {n: float(np.mean(res[phases == k])) for k, n in enumerate(PHASES) if _enough(phases == k)}
    by_zone = {n: float(np.mean(res[zones == k])) for k, n in enumerate(ZONES) if _enough(zones == k)}
    content = content_ratio(obs, pred) if obs.kind == "deposit" else math.nan
    return ObservableMetrics(
        obs.kind, obs.n, rmse, c2n, float(res[-1]), stop_err, by_phase, by_zone, float(np.mean(res)), content
    )


def content_ratio(obs: Observable, pred: np.ndarray) -> float:
    """Model / measured area under a deposit profile (trapezoids over the measured stations): how much of the
    measured deposit's material the model's holds along the line (NaN for one station or no measured area)."""
    if obs.n < MIN_SPLIT_POINTS:
        return math.nan
    measured = float(np.trapezoid(obs.value_m, obs.axis))
    return float(np.trapezoid(pred, obs.axis)) / measured if measured > 0.0 else math.nan


def content_text(ratio: float) -> str:
    """A deposit's content ratio (areas under the profiles) in words: '57 % of the measured deposit'."""
    return f"{100 * ratio:.0f} % of the measured deposit"


def _enough(mask: np.ndarray) -> bool:
    """A split (phase or zone) holds enough points to speak of its bias."""
    return int(np.count_nonzero(mask)) >= MIN_SPLIT_POINTS


def where_it_fails(metrics: list[ObservableMetrics]) -> str:
    """One sentence: the largest phase/zone bias of each observable, and the final-value error."""
    parts = []
    for m in metrics:
        noun = {"tip": "tip", "width": "width", "deposit": "deposit thickness"}[m.kind]
        splits = {
            **{f"during {k}": v for k, v in m.by_phase.items() if k != "at rest"},
            **({"at rest": m.by_phase["at rest"]} if "at rest" in m.by_phase else {}),
            **{f"on the {k}" if k != "slope break" else "at the slope break": v for k, v in m.by_zone.items()},
        }
        if not splits:  # no phase or zone holds MIN_SPLIT_POINTS: its points as a whole (a single point)
            if not math.isfinite(m.mean_error_m):
                continue
            splits = {"at its one measured point" if m.n == 1 else f"on average over its {m.n} points": m.mean_error_m}
        where, bias = max(splits.items(), key=lambda kv: abs(kv[1]))
        word = {"tip": ("ahead", "behind"), "width": ("wider", "narrower"), "deposit": ("thicker", "thinner")}[m.kind][
            0 if bias > 0 else 1
        ]
        final = f"final {noun} {'within' if abs(m.final_error_m) < 0.01 else 'off by'} {_cm(abs(m.final_error_m))}"
        if m.kind == "tip" and math.isfinite(m.stop_time_error_s):
            final += f", stops {abs(m.stop_time_error_s):.2g} s {'later' if m.stop_time_error_s > 0 else 'earlier'}"
        tail = f" ({final})"
        if m.kind == "deposit":
            holds = f"; its profile holds {content_text(m.content_ratio)}" if math.isfinite(m.content_ratio) else ""
            tail = f" (RMSE {_cm(m.rmse_m)}{holds})"
        parts.append(f"the model's {noun} is {_cm(abs(bias))} {word} {where}{tail}")
    if not parts:
        return "no observable to compare."
    text = "; ".join(parts)
    return text[0].upper() + text[1:] + "."


def _cm(v_m: float) -> str:
    return f"{100 * v_m:.2g} cm" if v_m >= 0.001 else f"{1000 * v_m:.2g} mm"


@dataclass
class Comparison:
    """A model run against a measurement set: metrics per observable and the sentence."""

    mset: MeasurementSet
    run: ModelRun
    t0_s: float
    chi2: float
    metrics: list[ObservableMetrics]
    sentence: str
    effects: list[str] = field(default_factory=list)

    def to_json(self) -> dict[str, Any]:
        return {
            "set": self.mset.name,
            "effects": self.effects,
            "t0_s": self.t0_s,
            "chi2": _clean(self.chi2),
            "n": self.mset.n_points,
            "metrics": {m.kind: m.to_json() for m in self.metrics},
            "where_it_fails": self.sentence,
            "failed": self.run.failed or None,
        }


def compare_run(
    mset: MeasurementSet,
    run: ModelRun,
    sigma_num: dict[str, Any] | None = None,
    effects: Iterable[Effect] = (),
    fit_t0: bool = True,
) -> Comparison:
    """Metrics of an existing run (t0 fitted within its uncertainty unless fit_t0 is False)."""
    t0, c2 = best_t0(run, mset, sigma_num) if fit_t0 else (0.0, chi2(run, mset, 0.0, sigma_num))
    mets = [] if run.failed else [observable_metrics(run, mset, o, t0, sigma_num) for o in mset.observables]
    sentence = f"The model run failed: {run.failed}" if run.failed else where_it_fails(mets)
    return Comparison(mset, run, t0, c2, mets, sentence, [e.describe() for e in effects])


def compare(mset: MeasurementSet, effects: Iterable[Effect] = (), case: Case | None = None) -> Comparison:
    """Run the model for the set's material (and effects) and compare."""
    effects = list(effects)
    case = case or model_case(mset)
    return compare_run(mset, run_model(case, effects), effects=effects)


def plot_comparison(
    comps: list[tuple[str, Comparison]], out_dir: Path, stem: str, sigma_num: dict[str, Any] | None = None
) -> list[Path]:
    """One PNG per observable: measured (with sigma) against each modelled curve, residuals below."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir.mkdir(parents=True, exist_ok=True)
    mset = comps[0][1].mset
    files = []
    for obs in mset.observables:
        fig, (ax, axr) = plt.subplots(2, 1, figsize=(6.4, 5.2), sharex=True, gridspec_kw={"height_ratios": [2, 1]})
        ax.errorbar(obs.axis, obs.value_m, yerr=obs.sigma_m, fmt="o", ms=3, color="k", label="measured")
        for label, comp in comps:
            if comp.run.failed:
                continue
            if obs.kind == "deposit":
                xs, ys = comp.run.deposit_s_m, comp.run.deposit_h_m
            else:
                xs = comp.run.time_s + comp.t0_s
                ys = comp.run.tip_m if obs.kind == "tip" else comp.run.width_m
            (line,) = ax.plot(
                xs, ys, label=f"{label} (all observables: chi2/n {comp.chi2 / max(mset.n_points, 1):.3g})"
            )
            res = predict(comp.run, obs, comp.t0_s) - obs.value_m
            # a line guides the eye through a dense series; between a few sparse points it would invent values
            axr.plot(obs.axis, res, "o-" if obs.n >= DENSE_POINTS else "o", ms=3, color=line.get_color())
        sig = total_sigma(obs, sigma_num)
        prof = (sigma_num or {}).get(obs.kind + SYSTEMATIC)
        if prof is not None:  # misfits shaped like these profiles cost chi2 little (chi2): shown, or the band misleads
            wide = np.sqrt(sig**2 + np.sum(np.atleast_2d(np.asarray(prof, float)) ** 2, axis=0))
            axr.fill_between(obs.axis, -wide, wide, color="0.93", label="±σ with the model's systematic error profiles")
        axr.fill_between(obs.axis, -sig, sig, color="0.85", label="±σ (measurement and model)" if sigma_num else "±σ")
        axr.axhline(0.0, color="k", lw=0.8)
        ax.set_ylabel(f"{obs.kind} (m)")
        axr.set_ylabel("model − measured (m)")
        axr.set_xlabel("distance along the bed from the gate (m)" if obs.kind == "deposit" else "time (s)")
        handles, labels = (a + b for a, b in zip(ax.get_legend_handles_labels(), axr.get_legend_handles_labels()))
        # below the panels: off the curves
        fig.set_figheight(5.2 + 0.16 * len(labels))
        fig.legend(handles, labels, loc="lower center", fontsize=7, frameon=False)
        ax.set_title(f"{mset.name}: {obs.kind}")
        fig.tight_layout(rect=(0.0, (0.1 + 0.16 * len(labels)) / fig.get_figheight(), 1.0, 1.0))
        path = out_dir / f"{stem}_{obs.kind}.png"
        fig.savefig(path, dpi=90)
        plt.close(fig)
        files.append(path)
    return files
