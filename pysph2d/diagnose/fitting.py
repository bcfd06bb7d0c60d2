"""The fits: the objective (chi2 of corrected model runs against a set), the base fit, each candidate's
fit, their refinement, and the free-yield-stress fit that says what it would take."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.optimize import minimize, minimize_scalar

from ..case import Case
from ..compare import ModelRun, best_t0, fits_time_origin, run_ensemble
from ..effects import REGISTRY, Param, make_effect
from ..measurements import MeasurementSet
from .numerical import NumericalError, continuum_at_point, search_params
from .settings import FitSettings, num_or_none

N_BASE = 3  # yield-stress and viscosity multipliers, t0


def base_parameters(mset: MeasurementSet) -> int:
    """The base model's parameters the set lets move, N_BASE at most: the yield-stress and viscosity factors
    where their uncertainty is not 0, the time origin where it is fitted (compare.fits_time_origin); the
    degrees of freedom of the noise levels count these (evidence.thresholds)."""
    material = sum(mset.uncertainty[k] > 0 for k in ("yield_stress", "viscosity"))
    return material + int(fits_time_origin(mset))


@dataclass
class Fit:
    """A fitted model: base multipliers, effect parameters, t0, chi2 and the run."""

    effect: str | None
    params: dict[str, float]
    tau_factor: float
    mu_factor: float
    t0_s: float
    chi2: float
    evaluations: int
    run: ModelRun | None = None
    chi2_sd: float = 0.0  # a judged fit's lattice noise in chi2 (judged_chi2_sd); 0 where not judged
    # chi2's term of each observable (compare.chi2_terms, summing to chi2), where the decision counts a drop
    # with each observable's own n_eff/n (settings.drop_factors = "own"); empty otherwise
    chi2_terms: dict[str, float] = field(default_factory=dict)

    def criterion(self, n: int) -> float:
        """BIC = chi2 + p ln n (p: base parameters plus the effect's)."""
        return self.chi2 + (N_BASE + len(self.params)) * math.log(max(n, 2))

    def to_json(self, n: int) -> dict[str, Any]:
        return {
            "effect": self.effect,
            "params": self.params,
            "yield_stress_factor": self.tau_factor,
            "viscosity_factor": self.mu_factor,
            "t0_s": self.t0_s,
            "misfit": num_or_none(self.chi2),
            "chi2_per_n": num_or_none(self.chi2 / max(n, 1)),
            "criterion": num_or_none(self.criterion(n)),
            "evaluations": self.evaluations,
            "chi2_lattice_sd": num_or_none(self.chi2_sd),
        }


class Objective:
    """chi2 of the model against a set as a function of (tau factor, mu factor, effect params)."""

    def __init__(
        self, mset: MeasurementSet, case: Case, num: NumericalError, effect: str | None, members: int = 1
    ) -> None:
        self.mset, self.case, self.num, self.effect, self.members = mset, case, num, effect, members
        self.sigma_num = num.sigma_m
        self.params = search_params(effect, mset) if effect else ()
        self.unc = (mset.uncertainty["yield_stress"], mset.uncertainty["viscosity"])
        self.evaluations = 0
        self.best: Fit | None = None
        self.best_null: Fit | None = None  # the best evaluation with the effect off (a base-model run)

    def bounds(self) -> list[tuple[float, float]]:
        return [(1 - self.unc[0], 1 + self.unc[0]), (1 - self.unc[1], 1 + self.unc[1])] + [
            (p.lower, p.upper) for p in self.params
        ]

    def run(self, x: Sequence[float]) -> tuple[ModelRun, float, float]:
        """Run the model at x; returns (run, t0, chi2)."""
        mat = self.mset.material
        case = self.case.replace(
            material={"yield_stress_pa": mat["yield_stress"] * x[0], "viscosity_pa_s": mat["viscosity"] * x[1]}
        )
        values = {p.name: float(v) for p, v in zip(self.params, x[2:])}
        effects = [make_effect(self.effect, **values)] if self.effect else []
        run = self.num.correct(run_ensemble(case, effects, self.members), self.effect, values)
        t0, c2 = best_t0(run, self.mset, self.sigma_num)
        self.evaluations += 1
        if self.best is None or c2 < self.best.chi2:
            self.best = Fit(self.effect, values, float(x[0]), float(x[1]), t0, c2, self.evaluations, run)
        if all(values[p.name] == p.off for p in self.params) and (self.best_null is None or c2 < self.best_null.chi2):
            self.best_null = Fit(None, {}, float(x[0]), float(x[1]), t0, c2, self.evaluations, run)
        return run, t0, c2

    def __call__(self, x: Sequence[float]) -> float:
        b = self.bounds()
        x = [min(max(float(v), lo), hi) for v, (lo, hi) in zip(x, b)]
        return self.run(x)[2]

    def fit(
        self, start: Sequence[float], max_evals: int, key: int = 0, bracket: tuple[float, float] | None = None
    ) -> Fit:
        """Bounded fit from start within about max_evals further runs: first a bounded 1-D search
        (scipy minimize_scalar) on the most sensitive coordinate `key` within `bracket`, then
        Nelder-Mead on all coordinates (scaled to the unit box, clipped to the bounds)."""
        b = self.bounds()
        lo, hi = np.array([v[0] for v in b]), np.array([v[1] for v in b])
        span = np.where(hi > lo, hi - lo, 1.0)
        x = np.asarray(start, float)
        first = self.evaluations
        n_line = max(min(max_evals // 3, 8), 0)
        if n_line > 1:
            a, c = bracket or b[key]
            line = lambda v: self([*x[:key], v, *x[key + 1 :]])  # noqa: E731
            minimize_scalar(
                line, bounds=(a, c), method="bounded", options={"maxiter": n_line, "xatol": 1e-3 * span[key]}
            )
        assert self.best is not None
        return self.nelder_mead(max_evals - (self.evaluations - first), 0.15)

    def nelder_mead(self, budget: int, step: float) -> Fit:
        """Nelder-Mead from the best point so far, on all coordinates scaled to the unit box (initial
        simplex edges `step`), within `budget` further runs; returns the best fit."""
        assert self.best is not None
        b = self.bounds()
        lo, hi = np.array([v[0] for v in b]), np.array([v[1] for v in b])
        span = np.where(hi > lo, hi - lo, 1.0)
        x = np.array([self.best.tau_factor, self.best.mu_factor, *self.best.params.values()])
        if budget > len(b):
            u0 = (x - lo) / span
            simplex = [u0] + [
                np.clip(u0 + np.eye(len(b))[k] * (step if u0[k] < 1.0 - step else -step), 0.0, 1.0)
                for k in range(len(b))
            ]
            minimize(
                lambda u: self(lo + np.clip(u, 0.0, 1.0) * span),
                u0,
                method="Nelder-Mead",
                bounds=[(0.0, 1.0)] * len(b),
                options={"maxfev": budget, "initial_simplex": np.array(simplex), "xatol": 0.01, "fatol": 0.5},
            )
        self.best.evaluations = self.evaluations
        return self.best


def fit_base(mset: MeasurementSet, case: Case, num: NumericalError, settings: FitSettings) -> Fit:
    """Base fit: material within its uncertainty, t0 within +-1 frame. A grid over the yield-stress
    factor first (the misfit is rough at the scale of the lattice noise, so a local search from 1
    alone stalls), then the local fit from the best grid point."""
    obj = Objective(mset, case, num, None, settings.ensemble)
    u = obj.unc[0]
    grid = [1.0 - u, 1.0 - u / 2, 1.0, 1.0 + u / 2, 1.0 + u]
    values = [obj([g, 1.0]) for g in grid]
    k = int(np.argmin(values))
    bracket = (grid[max(k - 1, 0)], grid[min(k + 1, len(grid) - 1)])
    return obj.fit([grid[k], 1.0], max(settings.base_evals - len(grid), 0), key=0, bracket=bracket)


TAU_SPREAD = 0.7  # candidate grids also try the yield factor at 1 +- TAU_SPREAD x its uncertainty


def fit_candidate(
    mset: MeasurementSet, case: Case, num: NumericalError, effect: str, settings: FitSettings
) -> tuple[Fit, Fit | None]:
    """Fit one candidate (its parameters and the base ones): a grid over its parameter (quadratically
    spaced from the off value) and three yield-stress factors (the effect and the yield stress are
    aliased, so the best effect value depends on it), then the local fit from the best grid point.
    Also returns the best evaluation with the effect off, a base-model run the base fit may not have found.
    It runs beside the base fit, not after it (the candidate does not need it), and nested_fit() later
    gives it the base fit's point if that is better: the effect switched off is one of its models."""
    obj = Objective(mset, case, num, effect, settings.ensemble)
    if len(obj.params) != 1:
        return obj.fit([1.0, 1.0] + [p.off for p in obj.params], settings.candidate_evals, key=2), obj.best_null
    p = obj.params[0]
    grid = side_grid(p, p.far, settings.probes)
    # from the nominal material, not the base fit: without the effect the base fit pushes the material
    # to its bounds to mimic it, which is a poor start once the effect is there
    u = obj.unc[0]
    taus = (1.0 - TAU_SPREAD * u, 1.0, 1.0 + TAU_SPREAD * u)
    extra = 0  # the other side's grid runs: on top of the budget, so that the local fit keeps its share
    if p.signed and p.other_bound != p.off:  # both sides of off, in value order
        grid = sorted(grid + side_grid(p, p.other_bound, settings.probes)[1:])
        on = [k for k in range(len(grid)) if grid[k] != p.off]
        extra = len(taus) * settings.probes
    else:
        on = list(range(1, len(grid)))
    values = {(tau, k): obj([tau, 1.0, grid[k]]) for tau in taus for k in on}
    tau, k = min(values, key=lambda point: values[point])
    a, c = sorted((grid[max(k - 1, 0)], grid[min(k + 1, len(grid) - 1)]))
    budget = max(settings.candidate_evals + extra - obj.evaluations, 0)
    fit = obj.fit([tau, 1.0, grid[k]], budget, key=2, bracket=(a, c))
    return fit, obj.best_null


def side_grid(p: Param, bound: float, probes: int) -> list[float]:
    """off, then `probes` points towards `bound`, quadratically spaced (dense near off, where small effects are)."""
    return [p.off] + [float(p.off + (bound - p.off) * (k / probes) ** 2) for k in range(1, probes + 1)]


def improved_base(base: Fit, nulls: list[Fit], settings: FitSettings) -> Fit:
    """The base fit, replaced by the best effect-off evaluation of any candidate fit if that is better:
    the misfit is rough, and every such evaluation is a base-model run, so the base is the minimum over
    all of them (else a candidate would be credited with the base fit's own shortfall)."""
    best = min(nulls, key=lambda f: f.chi2, default=None)
    if best is None or best.chi2 >= base.chi2:
        return base
    return Fit(
        None,
        {},
        best.tau_factor,
        best.mu_factor,
        best.t0_s,
        best.chi2,
        base.evaluations + settings.refine_evals + len(nulls),
        best.run,
    )


def nested_fit(fit: Fit, base: Fit) -> Fit:
    """The candidate fit, or the base fit's point with the effect off if that is better (a candidate's
    models include the base model, so its minimum is never above the base's)."""
    if fit.chi2 <= base.chi2 or fit.effect is None:
        return fit
    return Fit(
        fit.effect,
        {p.name: p.off for p in REGISTRY[fit.effect].params},
        base.tau_factor,
        base.mu_factor,
        base.t0_s,
        base.chi2,
        fit.evaluations,
        base.run,
        base.chi2_sd,
    )


def judged_fit(
    fit: Fit, runs: Sequence[ModelRun], num: NumericalError, mset: MeasurementSet, sigma_num: dict[str, np.ndarray]
) -> Fit | None:
    """The fit judged at its own point: its chi2, time origin refitted, against the continuum estimate
    there from its lattice runs (numerical.continuum_at_point), with that chi2's lattice noise
    (judged_chi2_sd); None when a run failed."""
    run = continuum_at_point(runs, num)
    if run is None or run.failed:
        return None
    t0, c2 = best_t0(run, mset, sigma_num)
    sd = judged_chi2_sd(runs, num, mset, sigma_num)
    return Fit(fit.effect, dict(fit.params), fit.tau_factor, fit.mu_factor, t0, c2, fit.evaluations, run, sd)


def judged_chi2_sd(
    runs: Sequence[ModelRun], num: NumericalError, mset: MeasurementSet, sigma_num: dict[str, np.ndarray]
) -> float:
    """The judged chi2's lattice noise: the jackknife standard deviation over its lattice runs (the chi2 of
    the continuum estimate with each run left out in turn, time origin refitted); 0 with fewer than two,
    or when an estimate with one left out fails (the rival allowance then falls back to the roughness).
    Two candidates whose judged chi2 differ by less than this noise are not told apart by their points."""
    m = len(runs)
    if m < 2:
        return 0.0
    c2 = []
    for k in range(m):
        est = continuum_at_point([r for j, r in enumerate(runs) if j != k], num)
        if est is None or est.failed:
            return 0.0
        c2.append(best_t0(est, mset, sigma_num)[1])
    v = np.asarray(c2)
    return float(math.sqrt((m - 1) / m * float(np.sum((v - v.mean()) ** 2))))


REFINE_STEP = 0.06  # the refinement's initial simplex edge, in the unit box


# relative yield-stress steps probing the roughness: 12, which fit in the refinement round's idle worker
NOISE_STEPS = tuple(s * k * 0.0005 for k in range(1, 7) for s in (-1, 1))


def objective_noise(mset: MeasurementSet, case: Case, num: NumericalError, base: Fit, members: int) -> float:
    """The roughness of the misfit at the base fit: a robust standard deviation (1.4826 x the median
    absolute deviation) of chi2 over yield-stress steps of 0.05-0.3 % (below the fit's resolution). SPH
    particle paths depend chaotically on the parameters, so chi2 jitters at this scale (by about 10 on
    the synthetic sets at i = 1 cm, with occasional jumps of 50 that a few of the steps may hit), and a
    fit that evaluates it often finds a lucky minimum; a candidate's drop must beat that luck too."""
    obj = Objective(mset, case, num, None, members)
    values = np.array([obj([base.tau_factor * (1.0 + d), base.mu_factor]) for d in NOISE_STEPS])
    finite = values[np.isfinite(values)]
    if finite.size < 2:
        return 0.0
    return float(1.4826 * np.median(np.abs(finite - np.median(finite))))


FREE_YIELD_BOUNDS = (0.05, 1.95)


def free_yield_fit(
    mset: MeasurementSet,
    case: Case,
    num: NumericalError,
    base: Fit,
    noise_chi2: float,
    members: int = 1,
    max_evals: int = 12,
) -> dict[str, Any]:
    """What it would take: the yield stress fitted freely (factor in FREE_YIELD_BOUNDS, viscosity
    kept at its base fit), outside the measured uncertainty; reported, never used for the verdict."""
    obj = Objective(mset, case, num, None, members)
    obj.unc = (1.0 - FREE_YIELD_BOUNDS[0], obj.unc[1])
    lo, hi = FREE_YIELD_BOUNDS
    minimize_scalar(
        lambda f: obj([f, base.mu_factor]),
        bounds=(lo, hi),
        method="bounded",
        options={"maxiter": max_evals, "xatol": 0.005},
    )
    best = obj.best
    assert best is not None
    return {
        "run": best.run,
        "yield_stress_factor": best.tau_factor,
        "yield_stress_pa": best.tau_factor * mset.material["yield_stress"],
        "misfit": num_or_none(best.chi2),
        "at_noise_level": bool(best.chi2 <= noise_chi2),
        "noise_level": noise_chi2,
        "evaluations": best.evaluations,
    }
