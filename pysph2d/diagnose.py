"""Diagnose the missing effect: base fit, then each candidate fitted, ranked with a BIC penalty.

1. The model's own error, as an approximation-error model (theory.md 5.1) towards the continuum, not
   towards a finer run of the same code: each evaluation is the mean of `ensemble` runs on different
   initial lattices (their lattice noise averages out); at the nominal material the error is the model
   minus the Richardson limit of runs at i/2, i/4, i/8 (pysph2d.convergence, observed order, checked
   against an independent finite-volume method by the rungs flume_convergence and code_to_code); at two
   probe values of each candidate its change with the flow is the two-level estimate 2 (f_i - f_i/2).
   The error is (a) subtracted from every run, interpolated along the candidate's parameter
   (NumericalError), and (b) what the correction cannot remove, the limit's GCI and the spread of the
   error over the points, per observation point, is added to the measurement sigma in quadrature.
2. Base fit: yield stress and viscosity multipliers, each within the set's uncertainty
   (default +-10 %), and the time origin t0 within +-1 frame (profiled, no rerun needed); a grid
   over the yield factor, then a local search.
3. Each candidate: its parameter(s) fitted together with the base ones, over the parameter's
   effective range for this material (search_params), from a grid over it and three yield factors
   at the nominal material, then a bounded 1-D search and Nelder-Mead (scipy); the candidates run
   beside the base fit, one process each. The base and the two best candidates are then refined
   (theory.md 5.3 step 4), and the base becomes the best effect-off run of any fit.
4. Ranking by BIC = chi2 + p ln n. A candidate is *significant* if its chi2 drop, counted with
   n_eff = n (1 - rho)/(1 + rho) from the lag-1 correlation of the base residuals, exceeds the 99 %
   quantile of chi2_q for the best of the m candidates tried (theory.md 5.4 (i): 6.6 for q = 1 and one
   candidate; 9.5 for five: Sidak), lowers the BIC, and beats the luck a fit
   has on the misfit's measured roughness (roughness_allowance); it *explains* the data if its chi2
   after the fit is at the noise level (noise_level: the 99 % quantile, widened for the same
   correlation). Verdict: the best candidate if it is significant and explains the data; else none,
   saying whether the base model fits at the noise level or fails with no candidate explaining it,
   and, when it fails, whether the model's own numerical uncertainty is comparable with the misfit
   (numerical_dominance: then the spacing that would settle it is named).
"""
from __future__ import annotations

import json
import math
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field, replace
from multiprocessing import get_context
from pathlib import Path
from typing import Any, Sequence

import numpy as np
from scipy.optimize import minimize, minimize_scalar
from scipy.stats import chi2 as chi2_dist

from .case import Case
from .compare import (SYSTEMATIC, ModelRun, best_t0, chi2, compare_run, deposit_grid, deposit_on, lattice_case, mean_run, model_case, predict,
                      run_ensemble, run_model)
from .convergence import Limit, extrapolate
from .core import single_thread
from .effects import DEFAULT_CANDIDATES, REGISTRY, Param, load_plugin, make_effect
from .errors import CaseError
from .measurements import MeasurementSet, load_measurements

ALPHA = 0.01
SigmaMap = dict[str, np.ndarray]            # observable kind -> numerical sigma per observation point, m
N_BASE = 3                       # yield-stress and viscosity multipliers, t0


@dataclass(frozen=True)
class FitSettings:
    """How hard to fit: model resolution and evaluation budgets."""
    particle_spacing_m: float = 0.01
    base_evals: int = 24
    candidate_evals: int = 24
    probes: int = 4
    workers: int = 2
    numerical_points: str = "all"     # "all": nominal + each candidate's probe; "nominal": nominal only
    continuum_levels: int = 3         # levels i/2, i/4, ... of the Richardson limit at the nominal material
    ensemble: int = 3                 # lattices averaged per model evaluation (run_ensemble)
    refine_top: int = 2               # the best candidates get a second, finer local fit (theory.md 5.3 step 4)
    refine_evals: int = 16


QUICK_SETTINGS = FitSettings(base_evals=10, candidate_evals=12, probes=3, refine_top=1, refine_evals=8, continuum_levels=2)   # `--quick`, the tests, the quick report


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

    def criterion(self, n: int) -> float:
        """BIC = chi2 + p ln n (p: base parameters plus the effect's)."""
        return self.chi2 + (N_BASE + len(self.params)) * math.log(max(n, 2))

    def to_json(self, n: int) -> dict[str, Any]:
        return {"effect": self.effect, "params": self.params, "yield_stress_factor": self.tau_factor,
                "viscosity_factor": self.mu_factor, "t0_s": self.t0_s, "misfit": _num(self.chi2),
                "chi2_per_n": _num(self.chi2 / max(n, 1)), "criterion": _num(self.criterion(n)),
                "evaluations": self.evaluations}


def _num(v: float) -> float | None:
    return v if math.isfinite(v) else None


class Objective:
    """chi2 of the model against a set as a function of (tau factor, mu factor, effect params)."""

    def __init__(self, mset: MeasurementSet, case: Case, num: NumericalError, effect: str | None,
                 members: int = 1) -> None:
        self.mset, self.case, self.num, self.effect, self.members = mset, case, num, effect, members
        self.sigma_num = num.sigma_m
        self.params = search_params(effect, mset) if effect else ()
        self.unc = (mset.uncertainty["yield_stress"], mset.uncertainty["viscosity"])
        self.evaluations = 0
        self.best: Fit | None = None
        self.best_null: Fit | None = None       # the best evaluation with the effect off (a base-model run)

    def bounds(self) -> list[tuple[float, float]]:
        return [(1 - self.unc[0], 1 + self.unc[0]), (1 - self.unc[1], 1 + self.unc[1])] + \
               [(p.lower, p.upper) for p in self.params]

    def run(self, x: Sequence[float]) -> tuple[ModelRun, float, float]:
        """Run the model at x; returns (run, t0, chi2)."""
        mat = self.mset.material
        case = self.case.replace(material={"yield_stress_pa": mat["yield_stress"] * x[0],
                                           "viscosity_pa_s": mat["viscosity"] * x[1]})
        values = {p.name: float(v) for p, v in zip(self.params, x[2:])}
        effects = [make_effect(self.effect, **values)] if self.effect else []
        run = self.num.correct(run_ensemble(case, effects, self.members), self.effect, values)
        t0, c2 = best_t0(run, self.mset, self.sigma_num)
        self.evaluations += 1
        if self.best is None or c2 < self.best.chi2:
            self.best = Fit(self.effect, values, float(x[0]), float(x[1]), t0, c2, self.evaluations, run)
        if all(values[p.name] == p.off for p in self.params) and \
                (self.best_null is None or c2 < self.best_null.chi2):
            self.best_null = Fit(None, {}, float(x[0]), float(x[1]), t0, c2, self.evaluations, run)
        return run, t0, c2

    def __call__(self, x: Sequence[float]) -> float:
        b = self.bounds()
        x = [min(max(float(v), lo), hi) for v, (lo, hi) in zip(x, b)]
        return self.run(x)[2]

    def fit(self, start: Sequence[float], max_evals: int, key: int = 0, bracket: tuple[float, float] | None = None) -> Fit:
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
            line = lambda v: self([*x[:key], v, *x[key + 1:]])          # noqa: E731
            minimize_scalar(line, bounds=(a, c), method="bounded", options={"maxiter": n_line, "xatol": 1e-3 * span[key]})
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
            simplex = [u0] + [np.clip(u0 + np.eye(len(b))[k] * (step if u0[k] < 1.0 - step else -step), 0.0, 1.0)
                              for k in range(len(b))]
            minimize(lambda u: self(lo + np.clip(u, 0.0, 1.0) * span), u0, method="Nelder-Mead",
                     bounds=[(0.0, 1.0)] * len(b),
                     options={"maxfev": budget, "initial_simplex": np.array(simplex), "xatol": 0.01, "fatol": 0.5})
        self.best.evaluations = self.evaluations
        return self.best


def _worker_set(path: str, plugins: Sequence[str], spacing_m: float) -> tuple[MeasurementSet, Case]:
    """A worker process's set-up: one thread, the user's plug-ins, the set and the model case."""
    single_thread()
    for p in plugins:
        load_plugin(p)
    mset = load_measurements(path)
    return mset, model_case(mset, spacing_m)


def _run_tasks(pool: Any, calls: Sequence[tuple[Any, tuple]]) -> list[Any]:
    """Run (function, args) calls on the pool, longest first as given, or in this process."""
    if pool is None:
        return [fn(args) for fn, args in calls]
    return [f.result() for f in [pool.submit(fn, args) for fn, args in calls]]


def _difference_task(args: tuple) -> dict[str, Any]:
    """Worker: at one probe point, the model (ensemble at i) minus the same ensemble at i/2, on the
    model's grids: the two-level estimate of how the error changes with the flow."""
    path, plugins, effect_values, spacing, members = args
    mset, case = _worker_set(path, plugins, spacing)
    effects = [make_effect(name, **vals) for name, vals in effect_values]
    coarse = run_ensemble(case, effects, members)
    fine = run_ensemble(case.replace(numerics={"particle_spacing_m": spacing / LEVEL_RATIO}), effects, members)
    if coarse.failed or fine.failed:
        return {}
    return {"diff": _difference(coarse, fine), "model": coarse}


def _member_task(args: tuple) -> ModelRun:
    """Worker: one lattice member of one level of the continuum limit at the nominal material."""
    path, plugins, spacing, member = args
    mset, case = _worker_set(path, plugins, spacing)
    return run_model(lattice_case(case, member))


def level_calls(path: str, plugins: tuple[str, ...], settings: FitSettings) -> tuple[list[tuple[Any, tuple]], list[float]]:
    """The member runs at the nominal material of the levels i/2^L, ..., i/2, i (finest first, so the
    longest start first) as separate pool tasks, and the levels' spacings."""
    spacings = [settings.particle_spacing_m / LEVEL_RATIO ** k for k in range(settings.continuum_levels, -1, -1)]
    calls = [(_member_task, (path, plugins, d, m)) for d in spacings for m in range(settings.ensemble)]
    return calls, spacings


def level_members(runs: Sequence[ModelRun], n_levels: int, members: int) -> list[list[ModelRun]]:
    """The member runs of level_calls grouped by level (finest first)."""
    return [list(runs[k * members:(k + 1) * members]) for k in range(n_levels)]


def lattice_sigma(members: Sequence[ModelRun], obs: Any) -> np.ndarray:
    """The lattice noise of one member at the observation points: the standard deviation over the
    members (smoothed by local_sigma; zero with one member)."""
    if len(members) < 2:
        return np.zeros(obs.n)
    vals = np.array([predict(r, obs) for r in members])
    return local_sigma(np.var(vals, axis=0, ddof=1))


LEVEL_RATIO = 2.0                 # spacing ratio between the levels of the approximation-error model
TWO_LEVEL_ORDER = 1.0             # the order assumed when only two levels are run (quick): fronts, theory.md 3


def _combine(a: ModelRun, b: ModelRun, ca: float, cb: float) -> ModelRun:
    """ca a + cb b as a ModelRun on a's time grid and a deposit grid covering both."""
    s = deposit_grid(a.deposit_s_m, b.deposit_s_m)
    lin = lambda x, y: ca * x + cb * np.interp(a.time_s, b.time_s, y)      # noqa: E731
    return ModelRun(a.time_s, lin(a.tip_m, b.tip_m), lin(a.width_m, b.width_m), a.max_speed_m_s, s,
                    ca * deposit_on(a, s) + cb * deposit_on(b, s), a.break_s_m)


def _difference(a: ModelRun, b: ModelRun) -> ModelRun:
    """a - b (for the approximation-error model and predict)."""
    return _combine(a, b, 1.0, -1.0)


SIGMA_WINDOW = 5                  # samples in the moving average of the local numerical variance
SIGMA_FLOOR = 0.5                 # local sigma >= this fraction of its RMS over the observable


def local_sigma(var_m2: np.ndarray) -> np.ndarray:
    """A per-sample numerical sigma from per-sample variance estimates (few points each, so noisy):
    a moving average over SIGMA_WINDOW samples, floored at SIGMA_FLOOR x the pooled RMS. The
    discretisation error is not uniform (on the flume it is largest while the front moves), and a
    pooled sigma would over-weight exactly the samples where the model is least certain."""
    if var_m2.size == 0:
        return var_m2
    k = min(SIGMA_WINDOW, var_m2.size)
    smooth = np.convolve(np.pad(var_m2, (k // 2, k - 1 - k // 2), mode="edge"), np.ones(k) / k, mode="valid")
    pooled = float(np.mean(var_m2))
    return np.sqrt(np.maximum(smooth, SIGMA_FLOOR ** 2 * pooled))


@dataclass
class NumericalError:
    """The approximation-error model (Kaipio & Somersalo 2007; theory.md 5.1), conditional on the flow.

    `nominal` is model minus reference at the nominal material, `probes[effect]` the same with that
    effect at its probe value. A run is corrected by the error at its own point: the nominal error
    for the base model, and for a candidate the nominal error blended linearly towards the probe's
    as its parameter goes from off to the probe value (held beyond it): the error depends on the
    flow (a shear-thinning run's kernel bias on the 1 mm width contour is 2 cm larger than the
    nominal's). sigma_m per observable is what the correction cannot remove, added to the measurement
    sigma in quadrature: the spread of the error over the points and the reference's own lattice
    noise, per observation point (local_sigma)."""
    sigma_m: dict[str, np.ndarray]          # per observation point
    nominal: ModelRun | None = None
    # effect -> (errors at its probe points, their positions t along the axis, {param: (off, probe)});
    # t = (value - off) / (probe - off): 1 at the probe, PROBE_STEPS further out
    probes: dict[str, tuple[list[ModelRun], list[float], dict[str, tuple[float, float]]]] = field(default_factory=dict)

    def error_at(self, effect: str | None, values: dict[str, float]) -> ModelRun | None:
        """The modelled discretisation error at a parameter point: piecewise linear in t between the
        nominal (t = 0) and the probe points, held beyond the last."""
        e0 = self.nominal
        if e0 is None or effect not in self.probes:
            return e0
        errors, ts, axes = self.probes[effect]
        t = max(((values.get(p, off) - off) / (at - off) for p, (off, at) in axes.items() if at != off), default=0.0)
        nodes, errs = [0.0, *ts], [e0, *errors]
        if t <= 0.0:
            return e0
        if t >= nodes[-1]:
            return errs[-1]
        k = int(np.searchsorted(nodes, t, side="right")) - 1
        w = (t - nodes[k]) / (nodes[k + 1] - nodes[k])
        return _combine(errs[k], errs[k + 1], 1.0 - w, w)

    def correct(self, run: ModelRun, effect: str | None = None, values: dict[str, float] | None = None) -> ModelRun:
        """The run with its modelled discretisation error removed (deposit kept >= 0)."""
        e = self.error_at(effect, values or {})
        if e is None or run.failed:
            return run
        out = _combine(run, e, 1.0, -1.0)
        out.deposit_h_m = np.maximum(out.deposit_h_m, 0.0)
        return out


PROBE_STEPS = (1.0, 2.0)          # probe points per candidate: t x (probe - off) from its off value


def probe_value(p: Param) -> float:
    """A parameter's typical "on" value: its probe, else the middle of its range."""
    return p.probe if math.isfinite(p.probe) else 0.5 * (p.lower + p.upper)


def search_params(name: str, mset: MeasurementSet) -> tuple[Param, ...]:
    """A candidate's parameters as the diagnosis searches them: bounds narrowed to the effect's
    effective range for the set's material within its uncertainty (Effect.effective_bounds), and
    the probe moved into that range by the same fraction of the way from off to the far bound.
    Herschel-Bulkley is held at tau_y = 0 below n ~ 0.6 for an 18 Pa mud, so a probe at 0.6
    would measure the error of a yield-free flow and interpolate it onto n = 0.7-0.9."""
    cls = REGISTRY[name]
    mat, unc = mset.material, mset.uncertainty
    ranges = {"yield_stress_pa": (mat["yield_stress"] * (1 - unc["yield_stress"]), mat["yield_stress"] * (1 + unc["yield_stress"])),
              "viscosity_pa_s": (mat["viscosity"] * (1 - unc["viscosity"]), mat["viscosity"] * (1 + unc["viscosity"]))}
    bounds = cls.effective_bounds(ranges)
    out = []
    for p in cls.params:
        lo, hi = bounds.get(p.name, (p.lower, p.upper))
        lo, hi = max(lo, p.lower), min(hi, p.upper)
        if not lo <= p.off <= hi:
            raise CaseError(f"effect {name}.{p.name}", f"effective range [{lo:g}, {hi:g}] excludes the off value {p.off:g}")
        far, new_far = (p.upper, hi) if p.off == p.lower else (p.lower, lo)
        probe = probe_value(p)
        if far != p.off and new_far != far:
            probe = p.off + (probe - p.off) * (new_far - p.off) / (far - p.off)
        out.append(replace(p, lower=lo, upper=hi, probe=probe))
    return tuple(out)


def probe_points(params: Sequence[Param]) -> list[tuple[float, dict[str, float]]]:
    """(t, parameter values) of a candidate's probe points, clipped to its bounds (distinct t only)."""
    out: list[tuple[float, dict[str, float]]] = []
    for step in PROBE_STEPS:
        vals, ts = {}, []
        for p in params:
            at = probe_value(p)
            v = min(max(p.off + step * (at - p.off), p.lower), p.upper)
            vals[p.name] = v
            if at != p.off:
                ts.append((v - p.off) / (at - p.off))
        t = max(ts, default=0.0)
        if t > (out[-1][0] if out else 0.0) + 1e-9:
            out.append((t, vals))
    return out


def numerical_error(path: str | Path, mset: MeasurementSet, names: Sequence[str], settings: FitSettings,
                    plugins: Sequence[str], pool: Any = None) -> tuple[NumericalError, dict[str, Any]]:
    """The approximation-error model of the fitting discretisation (an ensemble of settings.ensemble
    lattices at i) against the continuum (theory.md 5.1: the measurements come from nature, not from a
    finer run of the same code). At the nominal material the error is the model minus the Richardson
    limit of the levels i/2, i/4, ... (pysph2d.convergence, order observed per observable); at each
    candidate's probe points the change of the error with the flow is the two-level estimate
    F (f_i - f_i/2), F = r/(r - 1) (first order, TWO_LEVEL_ORDER), relative to the same estimate at the
    nominal material. What the correction cannot remove goes into sigma, per observation point: the
    limit's GCI as a fully correlated profile of unknown amplitude (compare.SYSTEMATIC), and the lattice
    noise of the corrected run (measured from the member spread at i and i/2) as independent noise. The
    spread of the error between the points is not counted: the interpolation models it."""
    points: list[tuple] = [()]
    where: list[tuple[str, float] | None] = [None]
    searched = {name: search_params(name, mset) for name in names}
    for name in (names if settings.numerical_points == "all" else ()):
        for t, vals in probe_points(searched[name]):
            points.append(((name, vals),))
            where.append((name, t))
    plug = tuple(str(p) for p in plugins)
    spacing, m = settings.particle_spacing_m, settings.ensemble
    calls, spacings = level_calls(str(path), plug, settings)
    n_members = len(calls)
    calls += [(_difference_task, (str(path), plug, pt, spacing, m)) for pt in points[1:]]
    results = _run_tasks(pool, calls)
    groups = level_members(results[:n_members], len(spacings), m)
    levels = [mean_run(g) for g in groups]
    outs = results[n_members:]
    if any(r.failed for r in levels):
        raise CaseError("numerical uncertainty", "a model run at the nominal material or at a finer level failed; "
                                                 "check the set's material")
    lim = extrapolate(levels[:-1], spacings[:-1], None if len(spacings) > 3 else TWO_LEVEL_ORDER)
    model, half = levels[-1], levels[-2]
    # the change of the error with the flow from two levels, at the theory's first order for fronts: the
    # observed order at the nominal point is poorly determined where it is clipped (the tip), and its
    # factor r^p/(r^p - 1) (3.4 at p = 0.5) would amplify the two-level differences' lattice noise
    f = LEVEL_RATIO ** TWO_LEVEL_ORDER / (LEVEL_RATIO ** TWO_LEVEL_ORDER - 1.0)
    factor = dict.fromkeys(lim.order, f)
    base_diff = _difference(model, half)
    nominal = _difference(model, lim.run)
    probes: dict[str, tuple[list[ModelRun], list[float], dict[str, tuple[float, float]]]] = {}
    for at, o in zip(where[1:], outs):
        if o and at is not None:
            name, t = at
            errs, ts, _ = probes.setdefault(name, ([], [], {p.name: (p.off, probe_value(p)) for p in searched[name]}))
            errs.append(_combine(nominal, _scaled(_difference(o["diff"], base_diff), factor), 1.0, 1.0))
            ts.append(t)
    sigma, parts = {}, {}
    for obs in mset.observables:
        gci2 = lim.sigma_on(obs.kind, obs.axis) ** 2
        s_i, s_half = lattice_sigma(groups[-1], obs), lattice_sigma(groups[-2], obs)
        # the fitted run's and the nominal correction's lattice noise (each a mean of m lattices), and a
        # probe's two-level change of the error (f times the difference of two such means)
        noise2 = (2.0 * s_i ** 2 + f ** 2 * (s_i ** 2 + s_half ** 2)) / m
        # the GCI is one error profile of unknown amplitude, not independent noise per sample: it enters the
        # covariance as a rank-one term (compare.chi2), the lattice noise as independent per-sample noise
        sigma[obs.kind] = np.sqrt(noise2)
        sigma[obs.kind + SYSTEMATIC] = lim.profiles_on(obs.kind, obs.axis)
        parts[obs.kind] = {"nominal_correction_rms_m": float(np.sqrt(np.mean(predict(nominal, obs) ** 2))),
                           "limit_gci_m": math.sqrt(float(np.mean(gci2))),
                           "lattice_noise_m": math.sqrt(float(np.mean(noise2))),
                           "observed_order": _num(lim.observed_order[obs.kind]), "order_used": lim.order[obs.kind]}
    info = {"reference": "Richardson limit of " + ", ".join(f"{d:g}" for d in lim.spacings_m) + " m",
            "model": f"mean of {m} lattices at i = {spacing:g} m",
            "points": 1 + sum(len(v[0]) for v in probes.values()), "per_observable": parts, "limit": lim}
    return NumericalError(sigma, nominal, probes), info


def _scaled(run: ModelRun, factor: dict[str, float]) -> ModelRun:
    """A difference run with each observable scaled by its factor (tip, width, deposit)."""
    return ModelRun(run.time_s, factor["tip"] * run.tip_m, factor["width"] * run.width_m, run.max_speed_m_s,
                    run.deposit_s_m, factor["deposit"] * run.deposit_h_m, run.break_s_m)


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


TAU_SPREAD = 0.7                  # candidate grids also try the yield factor at 1 +- TAU_SPREAD x its uncertainty


def fit_candidate(mset: MeasurementSet, case: Case, num: NumericalError, effect: str,
                  settings: FitSettings) -> tuple[Fit, Fit | None]:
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
    far = p.upper if p.off == p.lower else p.lower
    grid = [p.off] + [float(p.off + (far - p.off) * (k / settings.probes) ** 2) for k in range(1, settings.probes + 1)]
    # from the nominal material, not the base fit: without the effect the base fit pushes the material
    # to its bounds to mimic it, which is a poor start once the effect is there
    u = obj.unc[0]
    taus = (1.0 - TAU_SPREAD * u, 1.0, 1.0 + TAU_SPREAD * u)
    values = {(tau, k): obj([tau, 1.0, grid[k]]) for tau in taus for k in range(1, len(grid))}
    tau, k = min(values, key=values.get)
    a, c = sorted((grid[k - 1], grid[min(k + 1, len(grid) - 1)]))
    fit = obj.fit([tau, 1.0, grid[k]], max(settings.candidate_evals - obj.evaluations, 0), key=2, bracket=(a, c))
    return fit, obj.best_null


def improved_base(base: Fit, nulls: list[Fit], settings: FitSettings) -> Fit:
    """The base fit, replaced by the best effect-off evaluation of any candidate fit if that is better:
    the misfit is rough, and every such evaluation is a base-model run, so the base is the minimum over
    all of them (else a candidate would be credited with the base fit's own shortfall)."""
    best = min(nulls, key=lambda f: f.chi2, default=None)
    if best is None or best.chi2 >= base.chi2:
        return base
    return Fit(None, {}, best.tau_factor, best.mu_factor, best.t0_s, best.chi2,
               base.evaluations + settings.refine_evals + len(nulls), best.run)


def nested_fit(fit: Fit, base: Fit) -> Fit:
    """The candidate fit, or the base fit's point with the effect off if that is better (a candidate's
    models include the base model, so its minimum is never above the base's)."""
    if fit.chi2 <= base.chi2:
        return fit
    return Fit(fit.effect, {p.name: p.off for p in REGISTRY[fit.effect].params}, base.tau_factor,
               base.mu_factor, base.t0_s, base.chi2, fit.evaluations, base.run)


REFINE_STEP = 0.06                # the refinement's initial simplex edge, in the unit box


def _refine_task(args: tuple) -> dict[str, Any]:
    """Worker: refine one fit with a smaller Nelder-Mead simplex from its best point."""
    path, plugins, start, num, settings = args
    mset, case = _worker_set(path, plugins, settings.particle_spacing_m)
    obj = Objective(mset, case, num, start.effect, settings.ensemble)
    obj.best = start
    fit = obj.nelder_mead(settings.refine_evals, REFINE_STEP)
    fit.evaluations = start.evaluations + obj.evaluations
    return {"fit": fit, "null": obj.best_null}


def _fit_task(args: tuple) -> dict[str, Any]:
    """Worker: the base fit (effect None) or one candidate's fit (its own process, one thread)."""
    path, plugins, effect, num, settings = args
    mset, case = _worker_set(path, plugins, settings.particle_spacing_m)
    if effect is None:
        return {"fit": fit_base(mset, case, num, settings), "null": None}
    fit, null = fit_candidate(mset, case, num, effect, settings)
    return {"fit": fit, "null": null}


def _noise_task(args: tuple) -> float:
    """Worker: objective_noise at a base fit."""
    path, plugins, base, num, settings = args
    mset, case = _worker_set(path, plugins, settings.particle_spacing_m)
    return objective_noise(mset, case, num, base, settings.ensemble)


@dataclass
class Diagnosis:
    """The outcome: base fit, candidates (best first), the decision and its reasons."""
    mset: MeasurementSet
    base: Fit
    candidates: list[Fit]
    sigma_num: SigmaMap
    verdict: str | None
    reason: str
    thresholds: dict[str, float]
    base_metrics: dict[str, Any] = field(default_factory=dict)
    after_metrics: dict[str, Any] = field(default_factory=dict)
    wall_time_s: float = 0.0
    info: dict[str, Any] = field(default_factory=dict)
    free_run: ModelRun | None = None          # the free-yield-stress run ("what it would take"), if made
    limit: Limit | None = None                # the Richardson limit at the nominal material (the continuum estimate)

    def sigma_rms(self) -> dict[str, float]:
        """The numerical sigma per observable as one number (RMS over its points; for the correlated
        profiles, of their root-sum-square), for display."""
        return {k: float(np.sqrt(np.mean(np.sum(np.square(np.atleast_2d(v)), axis=0)))) for k, v in self.sigma_num.items()}

    def to_json(self) -> dict[str, Any]:
        n = self.mset.n_points
        best = next((c for c in self.candidates if c.effect == self.verdict), None)
        return {
            "set": self.mset.name, "n_points": n,
            "base": {**self.base.to_json(n), "metrics": self.base_metrics},
            "candidates": [{**c.to_json(n), "delta_chi2": _num(self.base.chi2 - c.chi2),
                            "delta_bic": _num(self.base.criterion(n) - c.criterion(n)),
                            **evidence(self.base, c, n, self.thresholds)}
                           for c in self.candidates],
            "verdict": {"missing_effect": self.verdict, "misfit_before": _num(self.base.chi2),
                        "misfit_after": _num(best.chi2) if best else _num(self.base.chi2),
                        "reason": self.reason, "metrics_after": self.after_metrics,
                        "indistinguishable_from": ([c.effect for c in rivals(self.base, self.candidates, n, self.thresholds)]
                                                   if self.verdict else [])},
            "numerical_sigma_m": self.sigma_rms(),
            "numerical_sigma_per_point_m": {k: np.asarray(v, float).tolist() for k, v in self.sigma_num.items()},
            "thresholds": self.thresholds,
            "wall_time_s": round(self.wall_time_s, 1), "info": self.info,
        }


def noise_level(nu: int, correlation: float = 1.0) -> float:
    """The 99 % noise level of chi2 with nu degrees of freedom, for residuals whose correlation leaves
    n_eff = correlation x n independent points: the chi2_nu quantile's excess over nu scaled by the
    standard-deviation factor 1/sqrt(correlation) (Var chi2 = 2 nu n / n_eff; theory.md 5.4 (ii) states
    the same with nu_eff). correlation = 1 gives the chi2 quantile itself."""
    nu = max(nu, 1)
    return nu + (float(chi2_dist.ppf(1 - ALPHA, nu)) - nu) / math.sqrt(min(max(correlation, 1e-3), 1.0))


def thresholds(n: int, qs: Sequence[int], correlation: float = 1.0) -> dict[str, float]:
    """Noise-level chi2 for the base and each q (noise_level), and the LRT thresholds for the best of
    the len(qs) candidates tried: under the null each candidate's drop is ~chi2_q, and the verdict
    looks at the largest, so each is tested at the Sidak level 1 - (1 - ALPHA)^(1/m) (for one
    candidate the 99 % quantile, theory.md 5.4 (i): 6.6 for q = 1; for five, 9.5). Repeat trials on
    the control (verification.trials) named an effect in 2 of 3 fresh noise draws at 6.6."""
    m = max(len(qs), 1)
    level = 1.0 - (1.0 - ALPHA) ** (1.0 / m)
    out = {"noise_base": noise_level(n - N_BASE, correlation), "correlation_factor": correlation,
           "candidates_tried": m}
    for q in sorted(set(qs)):
        out[f"noise_q{q}"] = noise_level(n - N_BASE - q, correlation)
        out[f"lrt_q{q}"] = float(chi2_dist.ppf(1.0 - level, q))
    return out


def correlation_factor(mset: MeasurementSet, run: ModelRun, t0_s: float, sigma_num: SigmaMap) -> float:
    """n_eff / n from the lag-1 autocorrelation of the base fit's normalised residuals per observable,
    n_eff = sum_o n_o (1 - rho_o) / (1 + rho_o) (theory.md 5.2): a smooth (correlated) misfit, such
    as the model's own discretisation error, carries fewer independent points than it has samples."""
    from .compare import total_sigma
    if run is None or run.failed:
        return 1.0
    n_eff = 0.0
    for obs in mset.observables:
        r = (predict(run, obs, t0_s) - obs.value_m) / total_sigma(obs, sigma_num)
        r = r - r.mean()
        rho = float(np.clip((r[1:] @ r[:-1]) / max(r @ r, 1e-300), 0.0, 0.95)) if r.size > 2 else 0.0
        n_eff += obs.n * (1 - rho) / (1 + rho)
    return n_eff / mset.n_points


# relative yield-stress steps probing the roughness: 12, which fit in the refinement round's idle worker
NOISE_STEPS = tuple(s * k * 0.0005 for k in range(1, 7) for s in (-1, 1))
NOISE_Z = 2.33                                   # 99 % one-sided


def roughness_allowance(sigma: float, n_base: int, n_cand: int) -> float:
    """How much lower a candidate's chi2 can come out by luck alone, at 99 %, when the base fit is the
    minimum of a function jittering with standard deviation sigma over n_base evaluations and the
    candidate the minimum over those and its own n_cand (Gaussian extreme values: the minimum of N
    lies sigma sqrt(2 ln N) below the mean, with Gumbel spread sigma pi / sqrt(6) / sqrt(2 ln N))."""
    nb, nc = max(n_base, 2), max(n_base + n_cand, 2)
    luck = math.sqrt(2.0 * math.log(nc)) - math.sqrt(2.0 * math.log(nb))
    spread = math.pi / math.sqrt(6.0) * math.hypot(1.0 / math.sqrt(2.0 * math.log(nb)),
                                                    1.0 / math.sqrt(2.0 * math.log(nc)))
    return sigma * (luck + NOISE_Z * spread)


def tie_allowance(sigma: float, n_a: int, n_b: int) -> float:
    """How far apart, at 99 %, two fits' minima of misfits that jitter with standard deviation sigma can
    land by luck alone, over n_a and n_b evaluations: the difference of their expected extreme-value
    luck plus NOISE_Z times the spread of that difference (Gaussian extreme values, as roughness_allowance)."""
    la, lb = (math.sqrt(2.0 * math.log(max(k, 2))) for k in (n_a, n_b))
    return sigma * (abs(la - lb) + NOISE_Z * math.pi / math.sqrt(6.0) * math.hypot(1.0 / la, 1.0 / lb))


def rivals(base: Fit, candidates: list[Fit], n: int, th: dict[str, float]) -> list[Fit]:
    """The other candidates that also explain the data and whose criterion lies within tie_allowance
    of the best one's: the data do not separate them from it (the verdict still names the best, and
    says so)."""
    if not candidates:
        return []
    best, sigma = candidates[0], th.get("objective_noise", 0.0)
    return [c for c in candidates[1:] if evidence(base, c, n, th)["explains"]
            and c.criterion(n) - best.criterion(n) <= tie_allowance(sigma, best.evaluations, c.evaluations)]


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


def evidence(base: Fit, cand: Fit, n: int, th: dict[str, float]) -> dict[str, Any]:
    """Whether a candidate's misfit drop is real: the drop scaled by n_eff/n beats the 99 % chi2_q
    LRT threshold and the BIC with ln(n_eff) falls, the drop itself beats the misfit's roughness
    (roughness_allowance: both fits are minima of a jittering function); and whether the misfit
    after is at the noise level."""
    q = len(cand.params)
    f = th.get("correlation_factor", 1.0)
    n_eff = max(f * n, 2.0)
    drop = base.chi2 - cand.chi2
    drop_eff = f * drop
    dbic_eff = drop_eff - q * math.log(n_eff)
    rough = roughness_allowance(th.get("objective_noise", 0.0), base.evaluations, cand.evaluations)
    significant = bool(drop_eff > th[f"lrt_q{q}"] and dbic_eff > 0 and drop > rough)
    return {"delta_chi2_effective": _num(drop_eff), "delta_bic_effective": _num(dbic_eff),
            "roughness_allowance": rough, "beats_roughness": bool(drop > rough),
            "significant": significant, "explains": bool(significant and cand.chi2 <= th[f"noise_q{q}"])}


def decide(base: Fit, candidates: list[Fit], n: int, th: dict[str, float]) -> tuple[str | None, str]:
    """The verdict and a sentence saying why."""
    at_noise = base.chi2 <= th["noise_base"]
    state = (f"the base model fits at the noise level (chi2 = {base.chi2:.1f} <= {th['noise_base']:.1f}, n = {n})"
             if at_noise else f"the base model fails (chi2 = {base.chi2:.1f} > {th['noise_base']:.1f}, n = {n})")
    if not candidates:
        return None, state + "; no candidate was tried"
    best = candidates[0]
    ev = evidence(base, best, n, th)
    q = len(best.params)
    if ev["explains"]:
        close = rivals(base, candidates, n, th)
        tie = "".join(f"; {c.effect} fits almost as well (chi2 {c.chi2:.1f}, within the roughness's tie allowance "
                      f"{tie_allowance(th.get('objective_noise', 0.0), best.evaluations, c.evaluations):.1f}): "
                      f"these data barely separate the two" for c in close)
        return best.effect, (f"adding {best.effect} lowers chi2 from {base.chi2:.1f} to {best.chi2:.1f} (noise level "
                             f"{th[f'noise_q{q}']:.1f}); the drop counts as {ev['delta_chi2_effective']:.1f} with "
                             f"n_eff/n = {th.get('correlation_factor', 1.0):.2f} (threshold {th[f'lrt_q{q}']:.1f}), "
                             f"BIC falls by {ev['delta_bic_effective']:.1f} and the drop beats the misfit's "
                             f"roughness allowance {ev['roughness_allowance']:.1f}" + tie)
    if ev["significant"]:
        return None, (f"{state}; the best candidate {best.effect} lowers it to {best.chi2:.1f}, still above the noise "
                      f"level {th[f'noise_q{q}']:.1f}: no candidate in the library explains the misfit")
    return None, (f"{state}; no candidate reduces the misfit significantly (best {best.effect}: drop "
                  f"{base.chi2 - best.chi2:.1f}, effective {ev['delta_chi2_effective']:.1f} with n_eff/n = "
                  f"{th.get('correlation_factor', 1.0):.2f}, thresholds {th[f'lrt_q{q}']:.1f} effective and "
                  f"{ev['roughness_allowance']:.1f} for the misfit's roughness)"
                  + ("" if at_noise else ": no candidate explains it"))


def diagnose(path: str | Path, effects: Sequence[str] | None = None, settings: FitSettings = FitSettings(),
             plugins: Sequence[str] = ()) -> Diagnosis:
    """The full diagnosis of one measurement set (see the module docstring)."""
    started = time.perf_counter()
    if settings.workers < 1 or settings.base_evals < 1 or settings.candidate_evals < 1:
        raise CaseError("--workers", "workers and evaluation budgets must be >= 1")
    single_thread()
    for p in plugins:
        load_plugin(p)
    names = list(effects) if effects else list(DEFAULT_CANDIDATES)
    for name in names:
        if name not in REGISTRY:
            raise CaseError("--effects", f"unknown effect {name!r}; known: {', '.join(sorted(REGISTRY))}")
    mset = load_measurements(path)
    case = model_case(mset, settings.particle_spacing_m)
    plugins = tuple(str(p) for p in plugins)
    pool = (ProcessPoolExecutor(settings.workers, mp_context=get_context("fork"))
            if settings.workers > 1 else None)
    try:
        num, num_info = numerical_error(path, mset, names, settings, plugins, pool)
        limit: Limit = num_info.pop("limit")
        phases = {"numerical_error": time.perf_counter() - started}
        sigma_num = num.sigma_m
        # the base fit and the candidates' fits side by side (the candidates start from the nominal material)
        results = _run_tasks(pool, [(_fit_task, (str(path), plugins, name, num, settings)) for name in [None, *names]])
        base = results[0]["fit"]
        results = results[1:]
        n = mset.n_points
        order = sorted(range(len(results)), key=lambda k: results[k]["fit"].criterion(n))
        top = [k for k in order[:settings.refine_top] if results[k]["fit"].chi2 < base.chi2]
        phases["fits"] = time.perf_counter() - started - sum(phases.values())
        # the base gets the same refinement, so that a drop is not the base fit's shorter search;
        # the misfit's roughness is measured beside it, at the base fit before refinement
        refined = _run_tasks(pool, [(_refine_task, (str(path), plugins, base, num, settings))] +
                             [(_refine_task, (str(path), plugins, results[k]["fit"], num, settings)) for k in top] +
                             [(_noise_task, (str(path), plugins, base, num, settings))])
        noise = refined.pop()
        phases["refinement"] = time.perf_counter() - started - sum(phases.values())
    finally:
        if pool is not None:
            pool.shutdown()
    nulls = [d["null"] for d in results + refined if d["null"] is not None]
    for k, r in zip(top, refined[1:]):
        results[k] = r
    base = improved_base(refined[0]["fit"], nulls, settings)
    fits = sorted((nested_fit(d["fit"], base) for d in results), key=lambda f: f.criterion(n))
    th = thresholds(n, [len(f.params) for f in fits] or [1], correlation_factor(mset, base.run, base.t0_s, sigma_num))
    th["objective_noise"] = noise
    verdict, reason = decide(base, fits, n, th)
    diag = Diagnosis(mset, base, fits, sigma_num, verdict, reason, th)
    diag.base_metrics = _metrics(mset, base, sigma_num)
    if fits:
        diag.after_metrics = _metrics(mset, fits[0], sigma_num)
    diag.info = {"numerical_uncertainty": num_info, "settings": settings.__dict__, "phase_wall_s": phases}
    diag.limit = limit
    if verdict is None and base.chi2 > th["noise_base"]:
        free = free_yield_fit(mset, case, num, base, th["noise_q1"], settings.ensemble)
        diag.free_run = free.pop("run")
        diag.info["what_it_would_take"] = free
        dominance = numerical_dominance(mset, base, sigma_num, limit, th["noise_base"])
        diag.info["model_error"] = dominance
        if dominance["dominates"]:
            diag.reason += "; " + dominance["sentence"]
    diag.wall_time_s = time.perf_counter() - started
    phases["decision"] = diag.wall_time_s - sum(phases.values())
    diag.info["phase_wall_s"] = {k: round(v, 1) for k, v in phases.items()}
    return diag


AFFORDABLE_REFINEMENT = 16.0      # levels finer than the finest / this are not worth proposing
DOMINANCE_FACTOR = 2.0            # the model's own error dominates if this many times its sigma brings the base to the noise level


def numerical_dominance(mset: MeasurementSet, base: Fit, sigma_num: SigmaMap, limit: Limit,
                        noise_chi2: float) -> dict[str, Any]:
    """Whether the model's own numerical uncertainty could account for a failing base fit: the base
    misfit with that uncertainty DOMINANCE_FACTOR times larger (noise and GCI) falls to the noise level.
    Per observable (RMS over its points) the misfit, the numerical and measurement sigma, and the
    spacing at which the limit's GCI, falling as i^p from its finest level, would drop to half the
    measurement sigma: the resolution that settles it."""
    rows: dict[str, Any] = {}
    for obs in mset.observables:
        resid = predict(base.run, obs, base.t0_s) - obs.value_m if base.run is not None else np.full(obs.n, math.nan)
        meas = float(np.sqrt(np.mean(obs.sigma_m ** 2)))
        gci = float(np.sqrt(np.mean(limit.sigma_on(obs.kind, obs.axis) ** 2)))
        p = limit.order[obs.kind]
        need = limit.spacings_m[0] * min((0.5 * meas / gci) ** (1.0 / p), 1.0) if gci > 0 else limit.spacings_m[0]
        prof = np.atleast_2d(sigma_num.get(obs.kind + SYSTEMATIC, np.zeros(obs.n)))
        num = np.sqrt(sigma_num.get(obs.kind, np.zeros(obs.n)) ** 2 + np.sum(prof ** 2, axis=0))
        rows[obs.kind] = {"misfit_rms_m": float(np.sqrt(np.mean(resid ** 2))),
                          "numerical_sigma_rms_m": float(np.sqrt(np.mean(num ** 2))),
                          "measurement_sigma_rms_m": meas, "limit_gci_rms_m": gci, "spacing_needed_m": need}
    inflated = {k: DOMINANCE_FACTOR * v for k, v in sigma_num.items()}
    c2 = chi2(base.run, mset, base.t0_s, inflated) if base.run is not None else math.inf
    dominates = bool(c2 <= noise_chi2)
    need = min(r["spacing_needed_m"] for r in rows.values())
    worst = max(rows, key=lambda k: rows[k]["numerical_sigma_rms_m"] / max(rows[k]["misfit_rms_m"], 1e-12))
    sentence = (f"with the model's own numerical uncertainty taken {DOMINANCE_FACTOR:g} times larger the base misfit "
                f"falls to chi2 = {c2:.1f}, at the noise level ({worst}: numerical sigma "
                f"{1000 * rows[worst]['numerical_sigma_rms_m']:.1f} mm against a misfit of "
                f"{1000 * rows[worst]['misfit_rms_m']:.1f} mm RMS), so the failure may be the model's discretisation, "
                f"not missing physics; " + (
                    f"a continuum limit with levels down to i = {1000 * need:.2g} mm (now {1000 * limit.spacings_m[0]:g} mm) "
                    f"would bring its uncertainty below half the measurement sigma and settle it"
                    if need >= limit.spacings_m[0] / AFFORDABLE_REFINEMENT else
                    f"at the observed order that would take levels down to i = {1000 * need:.2g} mm, far below what "
                    f"SPH can afford (now {1000 * limit.spacings_m[0]:g} mm): a better-converging discretisation "
                    f"of this observable is needed to settle it"))
    return {"dominates": dominates, "chi2_with_inflated_sigma": _num(c2), "per_observable": rows,
            "spacing_needed_m": need, "sentence": sentence}


def _metrics(mset: MeasurementSet, fit: Fit, sigma_num: SigmaMap) -> dict[str, Any]:
    if fit.run is None:
        return {}
    comp = compare_run(mset, fit.run, sigma_num)
    return {"per_observable": {m.kind: m.to_json() for m in comp.metrics}, "where_it_fails": comp.sentence}


FREE_YIELD_BOUNDS = (0.05, 1.95)


def free_yield_fit(mset: MeasurementSet, case: Case, num: NumericalError, base: Fit, noise_chi2: float,
                   members: int = 1, max_evals: int = 12) -> dict[str, Any]:
    """What it would take: the yield stress fitted freely (factor in FREE_YIELD_BOUNDS, viscosity
    kept at its base fit), outside the measured uncertainty; reported, never used for the verdict."""
    obj = Objective(mset, case, num, None, members)
    obj.unc = (1.0 - FREE_YIELD_BOUNDS[0], obj.unc[1])
    lo, hi = FREE_YIELD_BOUNDS
    minimize_scalar(lambda f: obj([f, base.mu_factor]), bounds=(lo, hi), method="bounded",
                    options={"maxiter": max_evals, "xatol": 0.005})
    best = obj.best
    assert best is not None
    return {"run": best.run, "yield_stress_factor": best.tau_factor, "yield_stress_pa": best.tau_factor * mset.material["yield_stress"],
            "misfit": _num(best.chi2), "at_noise_level": bool(best.chi2 <= noise_chi2),
            "evaluations": best.evaluations}


def ladder_comparisons(diag: Diagnosis) -> list[tuple[str, Any]]:
    """The error ladder: the base fit, then the best candidate added (accepted or not)."""
    out = [("base fit", compare_run(diag.mset, diag.base.run, diag.sigma_num))] if diag.base.run else []
    if diag.candidates and diag.candidates[0].run is not None:
        best = diag.candidates[0]
        label = f"+ {best.effect}" + ("" if best.effect == diag.verdict else " (not accepted)")
        out.append((label, compare_run(diag.mset, best.run, diag.sigma_num)))
    free = diag.info.get("what_it_would_take")
    if diag.free_run is not None and free:
        out.append((f"free yield stress {free['yield_stress_pa']:.3g} Pa (outside its uncertainty)",
                    compare_run(diag.mset, diag.free_run, diag.sigma_num)))
    return out


def write_json(diag: Diagnosis, path: str | Path) -> Path:
    """The diagnosis as JSON (base, candidates best first, verdict)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(diag.to_json(), indent=2) + "\n")
    return path


def summary_lines(diag: Diagnosis) -> list[str]:
    """A short text table for the terminal."""
    n = diag.mset.n_points
    lines = [f"{diag.mset.name}: n = {n} points, numerical sigma " +
             ", ".join(f"{k} {1000 * v:.2g} mm" for k, v in diag.sigma_rms().items()) + " (RMS)",
             f"  base: chi2 = {diag.base.chi2:.2f} (yield x{diag.base.tau_factor:.3f}, viscosity "
             f"x{diag.base.mu_factor:.3f}, t0 = {diag.base.t0_s:+.3f} s)"]
    for c in diag.candidates:
        par = ", ".join(f"{k} = {v:.4g}" for k, v in c.params.items())
        lines.append(f"  {c.effect:18s} chi2 = {c.chi2:9.2f}  BIC = {c.criterion(n):9.2f}  ({par})")
    lines.append(f"  verdict: {diag.verdict or 'none'}: {diag.reason} [{diag.wall_time_s:.0f} s]")
    free = diag.info.get("what_it_would_take")
    if free:
        lines.append(f"  what it would take: a free yield stress of {free['yield_stress_pa']:.3g} Pa "
                     f"(x{free['yield_stress_factor']:.3g} the measured value, outside its uncertainty) gives "
                     f"chi2 = {free['misfit']:.1f}{' (at the noise level)' if free['at_noise_level'] else ''}")
    return lines
