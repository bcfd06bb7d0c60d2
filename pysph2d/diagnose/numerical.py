"""The model's own error as an approximation-error model towards the continuum (theory.md 5.1): the
Richardson limit at the nominal material, the change of the error with each candidate, and what the
correction cannot remove (the sigma added to the measurements')."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..compare import SYSTEMATIC, ModelRun, lattice_case, mean_run, predict, run_ensemble, run_model
from ..convergence import extrapolate
from ..effects import REGISTRY, Param, make_effect
from ..errors import CaseError
from ..measurements import MeasurementSet
from .pool import run_tasks, worker_set
from .settings import LEVEL_RATIO, TWO_LEVEL_ORDER, FitSettings, num_or_none


def _difference_task(args: tuple) -> dict[str, Any]:
    """Worker: at one probe point, the model (ensemble at i) minus the same ensemble at a finer spacing,
    on the model's grids: how the error changes with the flow (probe_level)."""
    path, plugins, effect_values, spacing, fine_spacing, members = args
    mset, case = worker_set(path, plugins, spacing)
    effects = [make_effect(name, **vals) for name, vals in effect_values]
    coarse = run_ensemble(case, effects, members)
    fine = run_ensemble(case.replace(numerics={"particle_spacing_m": fine_spacing}), effects, members)
    if coarse.failed or fine.failed:
        return {}
    return {"diff": coarse.minus(fine)}


def _member_task(args: tuple) -> ModelRun:
    """Worker: one lattice member of one level of the continuum limit at the nominal material."""
    path, plugins, spacing, member = args
    mset, case = worker_set(path, plugins, spacing)
    return run_model(lattice_case(case, member))


def level_spacings(settings: FitSettings) -> list[float]:
    """The spacings of the levels i/2^L, ..., i/2, i of the approximation-error model (finest first)."""
    return [settings.particle_spacing_m / LEVEL_RATIO**k for k in range(settings.continuum_levels, -1, -1)]


def level_sizes(settings: FitSettings) -> list[int]:
    """Lattices per level of level_spacings: settings.finest_ensemble at the finest (the costliest
    level, whose lattice noise is the smallest), settings.ensemble at the others."""
    return [settings.finest_ensemble] + [settings.ensemble] * settings.continuum_levels


def level_calls(
    path: str, plugins: tuple[str, ...], settings: FitSettings
) -> tuple[list[tuple[Any, tuple]], list[float]]:
    """The member runs at the nominal material of the levels of level_spacings as separate pool tasks
    (finest first, so the longest start first), and the levels' spacings."""
    spacings = level_spacings(settings)
    calls = [(_member_task, (path, plugins, d, m)) for d, n in zip(spacings, level_sizes(settings)) for m in range(n)]
    return calls, spacings


def level_members(runs: Sequence[ModelRun], sizes: Sequence[int]) -> list[list[ModelRun]]:
    """Runs made in the order of level_calls grouped by level: sizes[k] members at level k."""
    out, start = [], 0
    for n in sizes:
        out.append(list(runs[start : start + n]))
        start += n
    return out


def _point_member_task(args: tuple) -> ModelRun:
    """Worker: one lattice member of one level at a fitted point (material factors and effect values)."""
    path, plugins, spacing, member, tau_factor, mu_factor, effect, values = args
    mset, case = worker_set(path, plugins, spacing)
    mat = mset.material
    case = case.replace(
        material={"yield_stress_pa": mat["yield_stress"] * tau_factor, "viscosity_pa_s": mat["viscosity"] * mu_factor}
    )
    effects = [make_effect(effect, **values)] if effect else []
    return run_model(lattice_case(case, member), effects)


def judge_spacing(settings: FitSettings) -> float:
    """The spacing at which a fitted point is judged: the nominal's second-finest level (1.25 mm at i = 1 cm)."""
    return level_spacings(settings)[1]


def probe_level(settings: FitSettings) -> int:
    """The level of level_spacings against which a probe's error and the guide correction are measured: i/4
    when there are three finer levels or more, else i/2 (--quick, where nothing is iterated)."""
    return 2 if settings.continuum_levels >= 3 else settings.continuum_levels - 1


def guide_spacing(settings: FitSettings) -> float:
    """The spacing of the guide correction at a fitted point, the probes' level (2.5 mm at i = 1 cm): an eighth
    of judge_spacing's cost; it only steers the local refit that judge_spacing then checks."""
    return level_spacings(settings)[probe_level(settings)]


def iterates(settings: FitSettings) -> bool:
    """Whether the iterated error model runs: wanted (iterate_top > 0) and a guide level finer than i exists."""
    return settings.iterate_top > 0 and settings.continuum_levels >= 3


def point_calls(
    path: str,
    plugins: tuple[str, ...],
    settings: FitSettings,
    point: tuple[float, float, str | None, dict[str, float]],
    spacings: Sequence[float],
    members: int | None = None,
) -> list[tuple[Any, tuple]]:
    """The member runs at a fitted point (tau factor, mu factor, effect, its values) at each of the spacings,
    `members` lattices each (default settings.ensemble, the same lattices as every model evaluation)."""
    lattices = range(settings.ensemble if members is None else members)
    return [(_point_member_task, (path, plugins, d, m, *point)) for d in spacings for m in lattices]


def point_error(
    runs: Sequence[ModelRun],
    settings: FitSettings,
    num: NumericalError,
    effect: str | None = None,
    values: dict[str, float] | None = None,
) -> NumericalError | None:
    """The guide correction at one fitted point (effect, values) from the runs of point_calls at
    [guide_spacing, i]: the model at i minus the continuum estimate there, the point's guide level plus the
    nominal's gap from that level to its limit (num.guide_gap). Nothing is extrapolated at the point: on the
    flume the coarser levels are not in their asymptotic range (a three-level limit of 5 / 2.5 / 1.25 mm missed
    the continuum by centimetres, docs/continuum.md section 7). With settings.guide_shape "probes" a
    candidate's correction keeps the variation along its parameters that its probes measured (num.error_at),
    shifted to the point's own error there (shifted_error); "flat" holds the point's error for every value. As a
    NumericalError with the sigma of a point judged at its own point (num.judged_sigma_m); None when a run
    failed."""
    guide, model = (mean_run(g) for g in level_members(runs, [settings.ensemble, settings.ensemble]))
    if guide.failed or model.failed or num.guide_gap is None or num.gap is None:
        return None
    sigma = num.judged_sigma_m
    here = model.minus(guide).minus(num.guide_gap)
    if settings.guide_shape == "probes" and effect in num.probes and num.nominal is not None:
        return shifted_error(num, str(effect), values or {}, here, sigma)
    return NumericalError(sigma, here, {}, num.gap, sigma, num.guide_gap)


def shifted_error(
    num: NumericalError, effect: str, values: dict[str, float], here: ModelRun, sigma: dict[str, np.ndarray]
) -> NumericalError:
    """The candidate's interpolated error model (nominal and probes) shifted by one run so that at `values` it
    is `here`, the error measured at that point: every blend of the shifted nodes is the old blend plus the
    shift. A refit under a constant correction follows the gradient of the model at i alone, which on the
    flume hardly sees a bed-slip ratio below 0.2; under this one it also follows the error's change that the
    probes measured (docs/continuum.md 22)."""
    assert num.nominal is not None
    shift = here.minus(num.error_at(effect, values) or num.nominal)
    errors, ts, axes = num.probes[effect]
    probes = {effect: ([e.combined(shift, 1.0, 1.0) for e in errors], list(ts), axes)}
    return NumericalError(sigma, num.nominal.combined(shift, 1.0, 1.0), probes, num.gap, sigma, num.guide_gap)


def continuum_at_point(runs: Sequence[ModelRun], num: NumericalError) -> ModelRun | None:
    """The continuum estimate at a fitted point from its runs at judge_spacing: their mean plus the nominal's
    gap from that level to the limit (deposit kept >= 0); None when a run failed or there is no gap. No run
    at i enters, so the lattice noise at i does not either: the point is judged at the finer level itself."""
    fine = mean_run(runs)
    if fine.failed or num.gap is None:
        return None
    out = fine.combined(num.gap, 1.0, 1.0)
    out.deposit_h_m = np.maximum(out.deposit_h_m, 0.0)
    return out


def lattice_sigma(members: Sequence[ModelRun], obs: Any) -> np.ndarray:
    """The lattice noise of one member at the observation points: the standard deviation over the
    members (smoothed by local_sigma; zero with one member)."""
    if len(members) < 2:
        return np.zeros(obs.n)
    vals = np.array([predict(r, obs) for r in members])
    return local_sigma(np.var(vals, axis=0, ddof=1))


SIGMA_WINDOW = 5  # samples in the moving average of the local numerical variance
SIGMA_FLOOR = 0.5  # local sigma >= this fraction of its RMS over the observable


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
    return np.sqrt(np.maximum(smooth, SIGMA_FLOOR**2 * pooled))


Axes = dict[str, tuple[float, float, float]]  # parameter -> (off, probe, mirror) of a candidate's probe axis


def axis_position(axes: Axes, values: dict[str, float]) -> float:
    """Where a parameter point lies on a candidate's probe axis: t = (value - off) / (probe - off) of the
    parameter farthest along it (1 at the probe); negative, -(value - off) / (mirror - off), where a signed
    parameter on its mirror's side is at least as far along as any other (the t < 0 points of probe_points
    land there); 0 at off. For parameters searched on one side only this is the largest
    (value - off) / (probe - off), as before signed parameters were searched on both sides."""
    ahead, behind = [], []
    for p, (off, at, mirror) in axes.items():
        v = values.get(p, off)
        if mirror != off and (v - off) * (mirror - off) > 0.0:
            behind.append((v - off) / (mirror - off))
        elif at != off:
            ahead.append((v - off) / (at - off))
    t = max(ahead, default=0.0)
    back = max(behind, default=0.0)
    # a tie is the other side: probe_points puts a signed parameter at its mirror's steps and the one-sided
    # ones at their probe's, the same t, and records those points at -t
    return -back if back > 0.0 and back >= t else t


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

    sigma_m: dict[str, np.ndarray]  # per observation point
    nominal: ModelRun | None = None
    # effect -> (errors at its probe points, their positions t along the axis, {param: (off, probe, mirror)});
    # t = (value - off) / (probe - off): 1 at the probe, PROBE_STEPS further out; on a signed parameter's
    # other side -(value - off) / (mirror - off) (axis_position)
    probes: dict[str, tuple[list[ModelRun], list[float], Axes]] = field(default_factory=dict)
    gap: ModelRun | None = None  # the limit minus the judge level at the nominal material (continuum_at_point)
    # the sigma of a fit judged at its own point (continuum_at_point): no run at i and no probe's change in it
    point_sigma_m: dict[str, np.ndarray] = field(default_factory=dict)
    guide_gap: ModelRun | None = None  # the limit minus the guide level at the nominal material (point_error)

    @property
    def judged_sigma_m(self) -> dict[str, np.ndarray]:
        """The sigma of a fit judged at its own point (point_sigma_m), else the nominal's."""
        return self.point_sigma_m or self.sigma_m

    def error_at(self, effect: str | None, values: dict[str, float]) -> ModelRun | None:
        """The modelled discretisation error at a parameter point: piecewise linear in t between the
        nominal (t = 0) and the probe points (t < 0 on a signed parameter's other side), held beyond the
        last on either side."""
        e0 = self.nominal
        if e0 is None or effect not in self.probes:
            return e0
        errors, ts, axes = self.probes[effect]
        t = axis_position(axes, values)
        pairs = sorted(zip(ts, range(len(ts))))
        nodes = [0.0] + [u for u, _ in pairs if u > 0.0]
        errs = [e0] + [errors[k] for u, k in pairs if u > 0.0]
        if t < 0.0:  # the other side of a signed parameter, mirrored onto the same interpolation
            nodes = [0.0] + [-u for u, _ in reversed(pairs) if u < 0.0]
            errs = [e0] + [errors[k] for u, k in reversed(pairs) if u < 0.0]
            t = -t
        if t <= 0.0 or len(nodes) == 1:
            return e0
        if t >= nodes[-1]:
            return errs[-1]
        k = int(np.searchsorted(nodes, t, side="right")) - 1
        w = (t - nodes[k]) / (nodes[k + 1] - nodes[k])
        return errs[k].combined(errs[k + 1], 1.0 - w, w)

    def correct(self, run: ModelRun, effect: str | None = None, values: dict[str, float] | None = None) -> ModelRun:
        """The run with its modelled discretisation error removed (deposit kept >= 0)."""
        e = self.error_at(effect, values or {})
        if e is None or run.failed:
            return run
        out = run.combined(e, 1.0, -1.0)
        out.deposit_h_m = np.maximum(out.deposit_h_m, 0.0)
        return out


PROBE_STEPS = (1.0, 2.0)  # probe points per candidate: t x (probe - off) from its off value


def probe_value(p: Param) -> float:
    """A parameter's typical "on" value: its probe, else the middle of its range."""
    return p.probe if math.isfinite(p.probe) else 0.5 * (p.lower + p.upper)


def mirror_value(p: Param) -> float:
    """A signed parameter's probe on the other side of off, the same fraction of the way to that side's
    bound as the probe is to its own; off for a parameter searched on one side only."""
    if not p.signed or p.far == p.off:
        return p.off
    return p.off + (probe_value(p) - p.off) * (p.other_bound - p.off) / (p.far - p.off)


def search_params(name: str, mset: MeasurementSet) -> tuple[Param, ...]:
    """A candidate's parameters as the diagnosis searches them: bounds narrowed to the effect's
    effective range for the set's material within its uncertainty (Effect.effective_bounds), and
    the probe moved into that range by the same fraction of the way from off to the far bound.
    Herschel-Bulkley is held at tau_y = 0 below n ~ 0.6 for an 18 Pa mud, so a probe at 0.6
    would measure the error of a yield-free flow and interpolate it onto n = 0.7-0.9."""
    cls = REGISTRY[name]
    mat, unc = mset.material, mset.uncertainty
    ranges = {
        "yield_stress_pa": (
            mat["yield_stress"] * (1 - unc["yield_stress"]),
            mat["yield_stress"] * (1 + unc["yield_stress"]),
        ),
        "viscosity_pa_s": (mat["viscosity"] * (1 - unc["viscosity"]), mat["viscosity"] * (1 + unc["viscosity"])),
    }
    try:
        bounds = dict(cls.effective_bounds(ranges))
        for p in cls.params:
            lo, hi = bounds.get(p.name, (p.lower, p.upper))
            bounds[p.name] = (float(lo), float(hi))
    except Exception as exc:  # noqa: BLE001 -- a plug-in's classmethod: its mistake is one line, not exit 70
        raise CaseError(
            f"plug-in {name}",
            f"effective_bounds raised {type(exc).__name__}: {exc} (it gets {', '.join(ranges)} as (low, high) "
            "and returns {parameter: (lower, upper)})",
        ) from None
    out = []
    for p in cls.params:
        if p.signed and not (math.isfinite(p.probe) and p.probe != p.off):
            raise CaseError(
                f"effect {name}.{p.name}",
                f"off value {p.off:g} inside [{p.lower:g}, {p.upper:g}]: give a probe, the size of a typical "
                "effect (the diagnosis searches and probes both sides of off at that size)",
            )
        lo, hi = bounds.get(p.name, (p.lower, p.upper))
        lo, hi = max(lo, p.lower), min(hi, p.upper)
        if not lo <= p.off <= hi:
            raise CaseError(
                f"effect {name}.{p.name}", f"effective range [{lo:g}, {hi:g}] excludes the off value {p.off:g}"
            )
        far = p.far
        new_far = hi if far == p.upper else lo
        probe = probe_value(p)
        if p.signed and new_far == p.off:  # the probe's side narrowed away: probe the other side, where it acts
            far, new_far = p.other_bound, lo if far == p.upper else hi
            probe = mirror_value(p)
        if far != p.off and new_far != far:
            probe = p.off + (probe - p.off) * (new_far - p.off) / (far - p.off)
        out.append(replace(p, lower=lo, upper=hi, probe=probe))
    return tuple(out)


def probe_points(params: Sequence[Param]) -> list[tuple[float, dict[str, float]]]:
    """(t, parameter values) of a candidate's probe points, clipped to its bounds (distinct t only): at t =
    PROBE_STEPS on the probe's side, and where a parameter is signed the same on the other side (t < 0:
    the signed parameters at their mirror_value's steps, the others as on the probe's side)."""
    out = _side_points(params, {p.name: probe_value(p) for p in params})
    if any(mirror_value(p) != p.off for p in params):
        at = {p.name: mirror_value(p) if mirror_value(p) != p.off else probe_value(p) for p in params}
        out += [(-t, vals) for t, vals in _side_points(params, at)]
    return out


def _side_points(params: Sequence[Param], at: dict[str, float]) -> list[tuple[float, dict[str, float]]]:
    """(t, values) at t = PROBE_STEPS times (at - off) from off, clipped to the bounds (distinct t only)."""
    out: list[tuple[float, dict[str, float]]] = []
    for step in PROBE_STEPS:
        vals, ts = {}, []
        for p in params:
            v = min(max(p.off + step * (at[p.name] - p.off), p.lower), p.upper)
            vals[p.name] = v
            if at[p.name] != p.off:
                ts.append((v - p.off) / (at[p.name] - p.off))
        t = max(ts, default=0.0)
        if t > (out[-1][0] if out else 0.0) + 1e-9:
            out.append((t, vals))
    return out


def point_noise2(groups: Sequence[Sequence[ModelRun]], obs: Any, rp: float, settings: FitSettings) -> np.ndarray:
    """The lattice-noise variance of a point judged at its own point (continuum_at_point), per observation
    point: the point's judge level (settings.judge_ensemble lattices) and the nominal gap, r^p/(r^p - 1) times
    the difference of the finest and the judge level (settings.ensemble lattices there). The finest level's
    noise is measured when it has two lattices or more, else bounded by the judge level's (noise falls under
    refinement). The per-lattice noise is the nominal judge level's spread. No run at i enters."""
    m, mf, mj = settings.ensemble, settings.finest_ensemble, settings.judge_ensemble
    s_fine = lattice_sigma(groups[1], obs)
    s_finest = lattice_sigma(groups[0], obs) if len(groups[0]) > 1 else s_fine
    c = rp / (rp - 1.0)
    return s_fine**2 / mj + c**2 * (s_finest**2 / mf + s_fine**2 / m)


def numerical_error(
    path: str | Path,
    mset: MeasurementSet,
    names: Sequence[str],
    settings: FitSettings,
    plugins: Sequence[str],
    pool: Any = None,
) -> tuple[NumericalError, dict[str, Any]]:
    """The approximation-error model of the fitting discretisation (an ensemble of settings.ensemble
    lattices at i) against the continuum (theory.md 5.1: the measurements come from nature, not from a
    finer run of the same code). At the nominal material the error is the model minus the Richardson
    limit of the levels i/2, i/4, ... (pysph2d.convergence, order observed per observable); at each
    candidate's probe points the error is the model at i minus the probe's own run at the guide level i/4
    and the nominal's gap from that level to the limit (probe_level; with i/2 only, --quick, the two-level
    estimate F (f_i - f_i/2), F = r/(r - 1), first order, relative to the same at the nominal). A yield-free
    Herschel-Bulkley flow or a long bed-slip run-out outruns a first-order change measured at 1 cm and 5 mm;
    at i/4 most of the error is the probe's own. What the correction cannot remove goes into sigma, per
    observation point: the limit's GCI as a fully correlated profile of unknown amplitude (compare.SYSTEMATIC),
    and the lattice noise of the corrected run (the member spread at i and at the probe's level) as
    independent noise. The spread of the error between the points is not counted: the interpolation models it."""
    points: list[tuple] = [()]
    where: list[tuple[str, float] | None] = [None]
    searched = {name: search_params(name, mset) for name in names}
    for name in names if settings.numerical_points == "all" else ():
        for t, vals in probe_points(searched[name]):
            points.append(((name, vals),))
            where.append((name, t))
    plug = tuple(str(p) for p in plugins)
    spacing, m = settings.particle_spacing_m, settings.ensemble
    calls, spacings = level_calls(str(path), plug, settings)
    n_members = len(calls)
    k_probe = probe_level(settings)
    calls += [(_difference_task, (str(path), plug, pt, spacing, spacings[k_probe], m)) for pt in points[1:]]
    results = run_tasks(pool, calls)
    groups = level_members(results[:n_members], level_sizes(settings))
    levels = [mean_run(g) for g in groups]
    outs = results[n_members:]
    if any(r.failed for r in levels):
        raise CaseError(
            "numerical uncertainty",
            "a model run at the nominal material or at a finer level failed; check the set's material",
        )
    lim = extrapolate(levels[:-1], spacings[:-1], None if len(spacings) > 3 else TWO_LEVEL_ORDER)
    model = levels[-1]
    nominal = model.minus(lim.run)
    # a probe's error: with a guide level i/4 (three finer levels or more), the model at i minus the probe's
    # guide level minus the nominal's gap from that level to the limit (as the iterated point_error); with
    # i/2 only (--quick), the nominal error plus the change of the two-level difference scaled to the limit at
    # the theory's first order for fronts (the observed order is poorly determined where it is clipped, and
    # its factor r^p/(r^p - 1), 3.4 at p = 0.5, would amplify the lattice noise)
    two_level = k_probe == len(levels) - 2
    f = LEVEL_RATIO**TWO_LEVEL_ORDER / (LEVEL_RATIO**TWO_LEVEL_ORDER - 1.0)
    base_diff, probe_gap = model.minus(levels[k_probe]), lim.run.minus(levels[k_probe])
    probes: dict[str, tuple[list[ModelRun], list[float], Axes]] = {}
    for at, o in zip(where[1:], outs):
        if o and at is not None:
            name, t = at
            axes = {p.name: (p.off, probe_value(p), mirror_value(p)) for p in searched[name]}
            errs, ts, _ = probes.setdefault(name, ([], [], axes))
            if two_level:
                errs.append(nominal.combined(o["diff"].minus(base_diff).scaled(dict.fromkeys(lim.order, f)), 1.0, 1.0))
            else:
                errs.append(o["diff"].minus(probe_gap))
            ts.append(t)
    sigma, parts, point_sigma = {}, {}, {}
    for obs in mset.observables:
        gci2 = lim.sigma_on(obs.kind, obs.axis) ** 2
        s_i, s_probe = lattice_sigma(groups[-1], obs), lattice_sigma(groups[k_probe], obs)
        # the fitted run's and the probe's lattice noise at i (each a mean of m lattices), and the probe's
        # finer level and the nominal's in the gap; with two levels, f times the change of their difference
        noise2 = (
            (2.0 * s_i**2 + f**2 * (s_i**2 + s_probe**2)) / m if two_level else (2.0 * s_i**2 + 2.0 * s_probe**2) / m
        )
        # the limit's error is not independent noise per sample but its profiles of unknown amplitude (two with
        # three levels or more, convergence.richardson): a low-rank term of the covariance (compare.chi2), the
        # lattice noise independent per-sample noise
        sigma[obs.kind] = np.sqrt(noise2)
        sigma[obs.kind + SYSTEMATIC] = lim.profiles_on(obs.kind, obs.axis)
        point2 = point_noise2(groups, obs, LEVEL_RATIO ** lim.order[obs.kind], settings)
        point_sigma[obs.kind] = np.sqrt(point2)
        point_sigma[obs.kind + SYSTEMATIC] = sigma[obs.kind + SYSTEMATIC]
        parts[obs.kind] = {
            "nominal_correction_rms_m": float(np.sqrt(np.mean(predict(nominal, obs) ** 2))),
            "limit_gci_m": math.sqrt(float(np.mean(gci2))),
            "lattice_noise_m": math.sqrt(float(np.mean(noise2))),
            "lattice_noise_at_own_point_m": math.sqrt(float(np.mean(point2))),
            "observed_order": num_or_none(lim.observed_order[obs.kind]),
            "order_used": lim.order[obs.kind],
        }
    info = {
        "reference": "Richardson limit of " + ", ".join(f"{d:g}" for d in lim.spacings_m) + " m",
        "model": f"mean of {m} lattices at i = {spacing:g} m",
        "lattices_per_level": level_sizes(settings),
        "points": 1 + sum(len(v[0]) for v in probes.values()),
        "per_observable": parts,
        "limit": lim,
    }
    judge_gap = lim.run.minus(levels[1]) if len(levels) > 2 else None
    return NumericalError(sigma, nominal, probes, judge_gap, point_sigma, probe_gap), info
