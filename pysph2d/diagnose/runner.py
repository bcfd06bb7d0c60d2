"""The diagnosis of one set: the numerical error, the fits side by side on the pool, the refinement,
the decision; pool tasks are module-level functions of picklable arguments."""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ..compare import LATTICE_FACTORS, ModelRun, chi2_terms, model_case
from ..convergence import Limit
from ..core import single_thread
from ..effects import DEFAULT_CANDIDATES, REGISTRY, load_plugin
from ..errors import CaseError
from ..measurements import MeasurementSet, load_measurements
from .evidence import (
    Thresholds,
    base_correlations,
    decide,
    edge_sentence,
    numerical_dominance,
    observable_factors,
    per_observable,
    pooled_factor,
    search_edge,
    thresholds,
    without_trades,
    worsened,
)
from .fitting import (
    N_BASE,
    REFINE_STEP,
    Fit,
    Objective,
    base_parameters,
    fit_base,
    fit_candidate,
    free_yield_fit,
    improved_base,
    judged_fit,
    nested_fit,
    objective_noise,
)
from .numerical import (
    NumericalError,
    guide_spacing,
    iterates,
    judge_spacing,
    numerical_error,
    point_calls,
    point_error,
    search_params,
)
from .pool import open_pool, run_tasks, worker_set
from .report import Diagnosis, metrics
from .settings import DEFAULT_SETTINGS, DROP_FACTORS, GUIDE_SHAPES, TRADES, FitSettings, SigmaMap, num_or_none


def _refine_task(args: tuple) -> dict[str, Any]:
    """Worker: refine one fit with a smaller Nelder-Mead simplex from its best point."""
    path, plugins, start, num, settings = args
    mset, case = worker_set(path, plugins, settings.particle_spacing_m)
    obj = Objective(mset, case, num, start.effect, settings.ensemble)
    obj.best = start
    fit = obj.nelder_mead(settings.refine_evals, REFINE_STEP)
    fit.evaluations = start.evaluations + obj.evaluations
    return {"fit": fit, "null": obj.best_null}


def _iterate_task(args: tuple) -> dict[str, Any]:
    """Worker: refit one fit from its point with the error taken at that point (point_error): the start
    is evaluated again under the new correction (its old chi2 was under the old one), then refined."""
    path, plugins, start, num, settings = args
    mset, case = worker_set(path, plugins, settings.particle_spacing_m)
    obj = Objective(mset, case, num, start.effect, settings.ensemble)
    obj([start.tau_factor, start.mu_factor, *(start.params[p.name] for p in obj.params)])
    fit = obj.nelder_mead(settings.refine_evals, REFINE_STEP)
    fit.evaluations = start.evaluations + obj.evaluations
    return {"fit": fit, "null": obj.best_null}


def point_runs(
    path: str,
    plugins: tuple[str, ...],
    fits: Sequence[Fit],
    settings: FitSettings,
    pool: Any,
    spacings: list[float],
    members: int | None = None,
) -> list[list[ModelRun]]:
    """The runs at each fit's point at the spacings (point_calls, `members` lattices each), all on the pool at
    once, grouped per fit."""
    points = [(f.tau_factor, f.mu_factor, f.effect, dict(f.params)) for f in fits]
    calls = [c for pt in points for c in point_calls(path, plugins, settings, pt, spacings, members)]
    runs = run_tasks(pool, calls)
    per = len(calls) // max(len(points), 1)
    return [runs[k * per : (k + 1) * per] for k in range(len(points))]


def iterate_leaders(
    path: str,
    plugins: tuple[str, ...],
    mset: MeasurementSet,
    base: Fit,
    fits: list[Fit],
    num: NumericalError,
    settings: FitSettings,
    pool: Any,
) -> tuple[Fit, list[Fit], list[Fit], list[str]] | None:
    """The base and the settings.iterate_top leading candidates refitted and judged at their own point (the
    iterated approximation-error model): each is refitted locally under the guide correction taken at its
    first-stage point (point_error: the guide level there), then judged at the refitted point itself, the
    judge level run there plus the nominal gap to the limit (continuum_at_point), with no run at i and so
    none of its lattice noise. Their chi2 then compares like with like, each against the continuum at its
    own parameters. Only these are judged: the other candidates' first-stage chi2 is under another
    correction. `fits` are the candidates' own first-stage fits (not nested_fit's fall-back to the base point):
    the leaders are the best of these and start from their own point, since a candidate that the first stage's
    interpolated correction held at its off value would otherwise never leave the base point. Returns the base,
    the judged fits best first, the first-stage-only fits (nested) and the judged names; None when the base
    could not be judged at its point (then nothing is, and the first stage stands)."""
    n = mset.n_points
    fits = sorted(fits, key=lambda f: f.criterion(n))
    lead = [base] + [f for f in fits[: settings.iterate_top] if f.effect is not None]
    guides = point_runs(path, plugins, lead, settings, pool, [guide_spacing(settings), settings.particle_spacing_m])
    errors = (point_error(g, settings, num, f.effect, dict(f.params)) for f, g in zip(lead, guides))
    todo = [(f, e) for f, e in zip(lead, errors) if e is not None]
    done = run_tasks(pool, [(_iterate_task, (path, plugins, f, e, settings)) for f, e in todo])
    refits = [d["fit"] for d in done]
    sigma = num.judged_sigma_m
    judged_runs = point_runs(path, plugins, refits, settings, pool, [judge_spacing(settings)], settings.judge_ensemble)
    new: dict[int, Fit] = {}
    for (f, _), refit, runs in zip(todo, refits, judged_runs):
        judged = judged_fit(refit, runs, num, mset, sigma)
        if judged is not None:
            new[id(f)] = judged
    if id(base) not in new:  # the base could not be judged at its point: nothing is compared like with like
        return None
    first = base
    base = new[id(base)]
    judged_list = [nested_fit(new[id(f)], base) for f in fits if id(f) in new]
    return (
        base,
        sorted(judged_list, key=lambda f: f.criterion(n)),
        [nested_fit(f, first) for f in fits if id(f) not in new],
        ["base" if f.effect is None else str(f.effect) for f, _ in todo if id(f) in new],
    )


def left_by(verdict: str | None, base: Fit, fits: Sequence[Fit]) -> Fit:
    """The model a verdict leaves: the named effect's fit, or the base when none is named (the best
    candidate that was not named is no part of the verdict's `misfit_after` or `metrics_after`)."""
    return next((f for f in fits if f.effect == verdict), base) if verdict is not None else base


def decision_thresholds(
    n: int, judged: list[Fit], first_stage: list[Fit], correlation: float, base_params: int = N_BASE
) -> Thresholds:
    """The thresholds of the decision: the Sidak correction counts every candidate tried, the judged
    leaders and those left at their first stage alike (the leaders were picked from all of them); the noise
    levels' degrees of freedom the base parameters the set lets move (fitting.base_parameters)."""
    return thresholds(n, [len(f.params) for f in judged + first_stage] or [1], correlation, base_params)


def check_points(mset: MeasurementSet, names: Sequence[str]) -> None:
    """A CaseError for a set with no degree of freedom left once the base's parameters and a candidate's are
    fitted (n - base_parameters - q < 1): its noise levels (theory.md 5.4 (ii)) would mean nothing."""
    q = max((len(REGISTRY[name].params) for name in names), default=1)
    base, n = base_parameters(mset), mset.n_points
    if n < base + q + 1:
        raise CaseError(
            "measurements",
            f"{mset.name} holds {n} measured points; a diagnosis fits {base} base parameters and {q} of a "
            f"candidate, so it needs at least {base + q + 1} (one degree of freedom left for its noise level)",
        )


def own_drop_factors(
    mset: MeasurementSet,
    base: Fit,
    fits: Sequence[Fit],
    sigma_num: SigmaMap,
    th: Thresholds,
    rho: Mapping[str, float],
) -> Thresholds:
    """The thresholds with each observable's own n_eff/n (from the base residuals' correlations rho,
    base_correlations), and the chi2 terms of the base and of each candidate with a run, which effective_drop
    counts with them (theory.md 5.4 (i)); a base without a run keeps the pooled factor."""
    if not rho:
        return th
    for f in (base, *fits):
        if f.run is not None and not f.run.failed:
            f.chi2_terms = chi2_terms(f.run, mset, f.t0_s, sigma_num)
    return th.with_observable_factors(observable_factors(rho))


def _fit_task(args: tuple) -> dict[str, Any]:
    """Worker: the base fit (effect None) or one candidate's fit (its own process, one thread)."""
    path, plugins, effect, num, settings = args
    mset, case = worker_set(path, plugins, settings.particle_spacing_m)
    if effect is None:
        return {"fit": fit_base(mset, case, num, settings), "null": None}
    fit, null = fit_candidate(mset, case, num, effect, settings)
    return {"fit": fit, "null": null}


def _noise_task(args: tuple) -> float:
    """Worker: objective_noise at a base fit."""
    path, plugins, base, num, settings = args
    mset, case = worker_set(path, plugins, settings.particle_spacing_m)
    return objective_noise(mset, case, num, base, settings.ensemble)


def diagnose(
    path: str | Path,
    effects: Sequence[str] | None = None,
    settings: FitSettings = DEFAULT_SETTINGS,
    plugins: Sequence[str] = (),
) -> Diagnosis:
    """The full diagnosis of one measurement set (see the module docstring)."""
    started = time.perf_counter()
    if settings.workers < 1:
        raise CaseError("--workers", f"must be >= 1, got {settings.workers}")
    for name in ("base_evals", "candidate_evals"):
        if getattr(settings, name) < 1:
            raise CaseError(f"settings.{name}", f"evaluation budgets must be >= 1, got {getattr(settings, name)}")
    if not settings.particle_spacing_m > 0:
        raise CaseError("settings.particle_spacing_m", f"must be a spacing > 0 m, got {settings.particle_spacing_m}")
    if settings.trades not in TRADES:
        raise CaseError("settings.trades", f"must be one of {', '.join(TRADES)}, got {settings.trades!r}")
    if settings.guide_shape not in GUIDE_SHAPES:
        raise CaseError(
            "settings.guide_shape", f"must be one of {', '.join(GUIDE_SHAPES)}, got {settings.guide_shape!r}"
        )
    if settings.drop_factors not in DROP_FACTORS:
        raise CaseError(
            "settings.drop_factors", f"must be one of {', '.join(DROP_FACTORS)}, got {settings.drop_factors!r}"
        )
    for name in ("ensemble", "finest_ensemble", "judge_ensemble"):
        if not 1 <= getattr(settings, name) <= len(LATTICE_FACTORS):
            raise CaseError(f"settings.{name}", f"lattices must lie in [1, {len(LATTICE_FACTORS)}]")
    single_thread()
    for p in plugins:
        load_plugin(p)
    names = list(effects) if effects else list(DEFAULT_CANDIDATES)
    for name in names:
        if name not in REGISTRY:
            raise CaseError("--effects", f"unknown effect {name!r}; known: {', '.join(sorted(REGISTRY))}")
    mset = load_measurements(path)
    check_points(mset, names)
    case = model_case(mset, settings.particle_spacing_m)
    plugins = tuple(str(p) for p in plugins)
    pool = open_pool(settings)
    try:
        num, num_info = numerical_error(path, mset, names, settings, plugins, pool)
        limit: Limit = num_info.pop("limit")
        phases = {"numerical_error": time.perf_counter() - started}
        sigma_num = num.sigma_m
        # the base fit and the candidates' fits side by side (the candidates start from the nominal material)
        results = run_tasks(pool, [(_fit_task, (str(path), plugins, name, num, settings)) for name in [None, *names]])
        base = results[0]["fit"]
        results = results[1:]
        n = mset.n_points
        order = sorted(range(len(results)), key=lambda k: results[k]["fit"].criterion(n))
        top = [k for k in order[: settings.refine_top] if results[k]["fit"].chi2 < base.chi2]
        phases["fits"] = time.perf_counter() - started - sum(phases.values())
        # the base gets the same refinement, so that a drop is not the base fit's shorter search;
        # the misfit's roughness is measured beside it, at the base fit before refinement
        refined = run_tasks(
            pool,
            [(_refine_task, (str(path), plugins, base, num, settings))]
            + [(_refine_task, (str(path), plugins, results[k]["fit"], num, settings)) for k in top]
            + [(_noise_task, (str(path), plugins, base, num, settings))],
        )
        noise = refined.pop()
        phases["refinement"] = time.perf_counter() - started - sum(phases.values())
        nulls = [d["null"] for d in results + refined if d["null"] is not None]
        for k, r in zip(top, refined[1:]):
            results[k] = r
        base = improved_base(refined[0]["fit"], nulls, settings)
        fits = sorted((nested_fit(d["fit"], base) for d in results), key=lambda f: f.criterion(n))
        iterated: list[str] = []
        first_stage: list[Fit] = []
        judged_here = False
        if iterates(settings):
            own = [d["fit"] for d in results]
            judged = iterate_leaders(str(path), plugins, mset, base, own, num, settings, pool)
            if judged is not None:  # the judged fits carry their own point's correction and sigma
                base, fits, first_stage, iterated = judged
                judged_here = True
                sigma_num = num.judged_sigma_m
            phases["iteration"] = time.perf_counter() - started - sum(phases.values())
    finally:
        if pool is not None:
            pool.shutdown()
    rho = base_correlations(mset, base, sigma_num)  # once: the pooled factor, the own factors, the record
    th = decision_thresholds(n, fits, first_stage, pooled_factor(mset, rho), base_parameters(mset))
    th = th.with_objective_noise(noise)
    if settings.drop_factors == "own":
        th = own_drop_factors(mset, base, fits, sigma_num, th, rho)
    factors = th.factors([o.kind for o in mset.observables])
    rises = {str(f.effect): worsened(mset, base, f, sigma_num, factors) for f in fits if f.run and not f.run.failed}
    # the veto needs fits judged at their own point: a first-stage fit's rise carries its correction's error
    veto = settings.trades == "veto" and judged_here
    decided, vetoed = without_trades(base, fits, n, th, rises) if veto else (fits, "")
    worse = rises.get(str(decided[0].effect), {}) if decided else {}
    verdict, reason = decide(base, decided, n, th, worse, judged=judged_here, vetoed=vetoed)
    diag = Diagnosis(mset, base, fits, sigma_num, verdict, reason, th)
    diag.base_metrics = metrics(mset, base, sigma_num)
    named = left_by(verdict, base, fits)
    diag.after_metrics = diag.base_metrics if named is base else metrics(mset, named, sigma_num)
    diag.info = {
        "numerical_uncertainty": num_info,
        "settings": settings.__dict__,
        "phase_wall_s": phases,
        "iterated_at_own_point": iterated,
        # the best candidate's rise of each observable's diagonal chi2 over the base's, effective (theory.md 5.4 (v))
        "best_worsens_effective": worse,
        # the same for every candidate with a run (settings.trades = "veto" reads them all)
        "worsens_effective": rises,
        "judged_at_spacing_m": judge_spacing(settings) if iterated else None,
        "first_stage_only": [
            {"effect": f.effect, "chi2_first_stage": num_or_none(f.chi2), "params": dict(f.params)} for f in first_stage
        ],
        # each observable's correlation and chi2 terms, a record the decision does not use (theory.md 5.4 (i))
        "per_observable": per_observable(mset, base, fits[0] if fits else None, sigma_num, rho),
    }
    diag.limit = limit
    edges = search_edge(fits[0], search_params(fits[0].effect, mset)) if fits and fits[0].effect else []
    diag.info["best_at_search_edge"] = edges
    if edges and fits[0].chi2 < base.chi2:
        diag.reason += "; " + edge_sentence(str(fits[0].effect), edges)
    if verdict is None and base.chi2 > th.noise_base:
        free = free_yield_fit(mset, case, num, base, th.noise.get(1, th.noise_base), settings.ensemble)
        diag.free_run = free.pop("run")
        diag.info["what_it_would_take"] = free
        dominance = numerical_dominance(mset, base, sigma_num, limit, th.noise_base)
        diag.info["model_error"] = dominance
        if dominance["dominates"]:
            diag.reason += "; " + dominance["sentence"]
    diag.wall_time_s = time.perf_counter() - started
    phases["decision"] = diag.wall_time_s - sum(phases.values())
    diag.info["phase_wall_s"] = {k: round(v, 1) for k, v in phases.items()}
    return diag
