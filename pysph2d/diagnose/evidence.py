"""The statistics and the decision: noise levels, likelihood-ratio thresholds (a frozen Thresholds),
the misfit's roughness, whether a candidate explains the data, and whether the model's own error
dominates the misfit."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from scipy.special import gammaincinv

from ..compare import SYSTEMATIC, ModelRun, chi2, chi2_terms, observable_metrics, predict, total_sigma
from ..convergence import Limit
from ..effects import BUILT_IN, Param
from ..measurements import MeasurementSet
from .fitting import N_BASE, Fit
from .settings import SigmaMap, num_or_none

ALPHA = 0.01


def chi2_quantile(p: float, nu: float) -> float:
    """The p quantile of chi2 with nu degrees of freedom, 2 P^-1(nu/2, p) (P: the regularised lower
    incomplete gamma function): scipy.stats.chi2.ppf's own formula, equal to it bit for bit
    (tests/diagnose/test_evidence.py), without importing scipy.stats (about 1 s at start-up)."""
    return float(2.0 * gammaincinv(0.5 * nu, p))


def noise_level(nu: int, correlation: float = 1.0) -> float:
    """The 99 % noise level of chi2 with nu degrees of freedom, for residuals whose correlation leaves
    n_eff = correlation x n independent points: the chi2_nu quantile's excess over nu scaled by the
    standard-deviation factor 1/sqrt(correlation) (Var chi2 taken as 2 nu n / n_eff; theory.md 5.4 (ii): for
    AR(1) residuals that is wider than the (1 + rho^2)/(1 - rho^2) a sum of squares needs, so lenient).
    correlation = 1 gives the chi2 quantile itself."""
    nu = max(nu, 1)
    return nu + (chi2_quantile(1 - ALPHA, nu) - nu) / math.sqrt(min(max(correlation, 1e-3), 1.0))


@dataclass(frozen=True)
class Thresholds:
    """The decision's thresholds for a set of n points: the noise-level chi2 of the base fit and of a
    candidate with q parameters, the LRT threshold of a drop with q parameters, the residuals'
    correlation factor n_eff/n, and the misfit's roughness (objective_noise) once measured."""

    noise_base: float
    noise: Mapping[int, float]  # q -> noise-level chi2 with q more parameters
    lrt: Mapping[int, float]  # q -> 99 % (Sidak) LRT threshold of the drop
    correlation_factor: float = 1.0
    candidates_tried: int = 1
    objective_noise: float = 0.0
    # each observable's own n_eff/n, where a drop is counted with them (effective_drop); empty: the pooled one
    observable_factors: Mapping[str, float] = field(default_factory=dict)

    def with_objective_noise(self, sigma: float) -> Thresholds:
        return replace(self, objective_noise=sigma)

    def with_observable_factors(self, factors: Mapping[str, float]) -> Thresholds:
        return replace(self, observable_factors=dict(factors))

    def factors(self, kinds: Sequence[str]) -> dict[str, float]:
        """The n_eff/n a change in each observable's chi2 counts with: its own, or the pooled one."""
        return {k: self.observable_factors.get(k, self.correlation_factor) for k in kinds}

    def factor_text(self) -> str:
        """How the decision's sentences name the factor a drop was counted with."""
        if not self.observable_factors:
            return f"n_eff/n = {self.correlation_factor:.2f}"
        own = ", ".join(f"{k} {f:.2f}" for k, f in self.observable_factors.items())
        return f"each observable's own n_eff/n ({own})"

    def to_json(self) -> dict[str, float]:
        """The flat form of the diagnosis JSON (noise_q1, lrt_q1, ...)."""
        out: dict[str, float] = {
            "noise_base": self.noise_base,
            "correlation_factor": self.correlation_factor,
            "candidates_tried": self.candidates_tried,
            "objective_noise": self.objective_noise,
        }
        for k, f in self.observable_factors.items():
            out[f"observable_factor_{k}"] = f
        for q in sorted(self.noise):
            out[f"noise_q{q}"] = self.noise[q]
            out[f"lrt_q{q}"] = self.lrt[q]
        return out


def thresholds(n: int, qs: Sequence[int], correlation: float = 1.0, base_params: int = N_BASE) -> Thresholds:
    """Noise-level chi2 for the base and each q (noise_level, n - base_params - q degrees of freedom:
    fitting.base_parameters), and the LRT thresholds for the best of
    the len(qs) candidates tried: under the null each candidate's drop is ~chi2_q, and the verdict
    looks at the largest, so each is tested at the Sidak level 1 - (1 - ALPHA)^(1/m) (for one
    candidate the 99 % quantile, theory.md 5.4 (i): 6.6 for q = 1; for five, 9.5). Repeat trials on
    the control (verification.trials) named an effect in 2 of 3 fresh noise draws at 6.6."""
    m = max(len(qs), 1)
    q_set = sorted(set(qs))
    return Thresholds(
        noise_base=noise_level(n - base_params, correlation),
        noise={q: noise_level(n - base_params - q, correlation) for q in q_set},
        lrt={q: sidak_lrt(q, m) for q in q_set},
        correlation_factor=correlation,
        candidates_tried=m,
    )


def sidak_lrt(q: int, m: int) -> float:
    """The 99 % LRT threshold of the largest of m candidates' chi2 drops with q parameters each (Sidak:
    each tested at 1 - (1 - ALPHA)^(1/m)); 6.6 for one candidate, 9.5 for five, with q = 1."""
    level = 1.0 - (1.0 - ALPHA) ** (1.0 / max(m, 1))
    return chi2_quantile(1.0 - level, q)


def pooled_factor(mset: MeasurementSet, rho: Mapping[str, float]) -> float:
    """n_eff / n from the lag-1 autocorrelations rho of the base fit's normalised residuals per observable
    (base_correlations), n_eff = sum_o n_o (1 - rho_o) / (1 + rho_o) (theory.md 5.2): a smooth (correlated)
    misfit, such as the model's own discretisation error, carries fewer independent points than it has
    samples. 1 without correlations (a base without a run)."""
    if not rho:
        return 1.0
    factors = observable_factors(rho)
    return sum(obs.n * factors[obs.kind] for obs in mset.observables) / mset.n_points


def base_correlations(mset: MeasurementSet, base: Fit, sigma_num: SigmaMap) -> dict[str, float]:
    """residual_correlations of the base fit (empty for a base without a run): computed once per diagnosis
    for the pooled factor, the own factors and the per-observable record."""
    if base.run is None or base.run.failed:
        return {}
    return residual_correlations(mset, base.run, base.t0_s, sigma_num)


def observable_factors(rho: Mapping[str, float]) -> dict[str, float]:
    """Each observable's n_eff/n = (1 - rho) / (1 + rho) from its residuals' lag-1 correlation."""
    return {k: (1 - r) / (1 + r) for k, r in rho.items()}


def residual_correlations(mset: MeasurementSet, run: ModelRun, t0_s: float, sigma_num: SigmaMap) -> dict[str, float]:
    """Per observable, the lag-1 autocorrelation of the run's residuals normalised by their sigma, clipped
    to [0, 0.95] (0 with two points or fewer): what pooled_factor pools."""
    out = {}
    for obs in mset.observables:
        r = (predict(run, obs, t0_s) - obs.value_m) / total_sigma(obs, sigma_num)
        r = r - r.mean()
        out[obs.kind] = float(np.clip((r[1:] @ r[:-1]) / max(r @ r, 1e-300), 0.0, 0.95)) if r.size > 2 else 0.0
    return out


def per_observable(
    mset: MeasurementSet, base: Fit, best: Fit | None, sigma_num: SigmaMap, rho: Mapping[str, float]
) -> dict[str, Any]:
    """A record of each observable for the diagnosis JSON, not used by the decision: its points, the base
    residuals' lag-1 correlation and n_eff/n, and the base's and the best candidate's chi2 terms
    (compare.chi2_terms); with `drop_effective_own_factors`, the drop discounted by each observable's own
    n_eff/n rather than the pooled one (theory.md 5.4 (i): the pooled factor over-counts a drop that lies in
    one correlated observable). Empty for a base without a run. rho: base_correlations."""
    if base.run is None or base.run.failed:
        return {}
    factor = observable_factors(rho)
    cb = chi2_terms(base.run, mset, base.t0_s, sigma_num)
    cc = chi2_terms(best.run, mset, best.t0_s, sigma_num) if best and best.run and not best.run.failed else {}
    obs_out = {
        o.kind: {
            "n": o.n,
            "rho_base": rho[o.kind],
            "n_eff_over_n": factor[o.kind],
            "chi2_base": cb[o.kind],
            "chi2_best": cc.get(o.kind),
        }
        for o in mset.observables
    }
    own = sum(factor[k] * (cb[k] - cc[k]) for k in cb) if cc else None
    return {
        "observables": obs_out,
        "best": best.effect if best else None,
        "chi2_base_sum": sum(cb.values()),
        "chi2_best_sum": sum(cc.values()) if cc else None,
        "drop_effective_own_factors": own,
    }


NOISE_Z = 2.33  # 99 % one-sided


def roughness_allowance(sigma: float, n_base: int, n_cand: int) -> float:
    """How much lower a candidate's chi2 can come out by luck alone, at 99 %, when the base fit is the
    minimum of a function jittering with standard deviation sigma over n_base evaluations and the
    candidate the minimum over those and its own n_cand (Gaussian extreme values: the minimum of N
    lies sigma sqrt(2 ln N) below the mean, with Gumbel spread sigma pi / sqrt(6) / sqrt(2 ln N))."""
    nb, nc = max(n_base, 2), max(n_base + n_cand, 2)
    luck = math.sqrt(2.0 * math.log(nc)) - math.sqrt(2.0 * math.log(nb))
    spread = (
        math.pi / math.sqrt(6.0) * math.hypot(1.0 / math.sqrt(2.0 * math.log(nb)), 1.0 / math.sqrt(2.0 * math.log(nc)))
    )
    return sigma * (luck + NOISE_Z * spread)


def tie_allowance(sigma: float, n_a: int, n_b: int) -> float:
    """How far apart, at 99 %, two fits' minima of misfits that jitter with standard deviation sigma can
    land by luck alone, over n_a and n_b evaluations: the difference of their expected extreme-value
    luck plus NOISE_Z times the spread of that difference (Gaussian extreme values, as roughness_allowance)."""
    la, lb = (math.sqrt(2.0 * math.log(max(k, 2))) for k in (n_a, n_b))
    return sigma * (abs(la - lb) + NOISE_Z * math.pi / math.sqrt(6.0) * math.hypot(1.0 / la, 1.0 / lb))


def rival_allowance(best: Fit, other: Fit, th: Thresholds) -> float:
    """How far above the best one's another fit's criterion may lie and still be a tie: the larger of the
    fits' luck on the rough misfit (tie_allowance) and NOISE_Z times the spread of the difference of their
    judged chi2 from their points' lattice noise (Fit.chi2_sd)."""
    luck = tie_allowance(th.objective_noise, best.evaluations, other.evaluations)
    return max(luck, NOISE_Z * math.hypot(best.chi2_sd, other.chi2_sd))


def rivals(base: Fit, candidates: list[Fit], n: int, th: Thresholds) -> list[Fit]:
    """The other candidates that also explain the data and whose criterion lies within rival_allowance
    of the best one's: the data do not separate them from it (the verdict still names the best, and
    says so)."""
    if not candidates:
        return []
    best = candidates[0]
    return [
        c
        for c in candidates[1:]
        if evidence(base, c, n, th)["explains"] and c.criterion(n) - best.criterion(n) <= rival_allowance(best, c, th)
    ]


def evidence(base: Fit, cand: Fit, n: int, th: Thresholds) -> dict[str, Any]:
    """Whether a candidate's misfit drop is real: the drop scaled by n_eff/n beats the 99 % chi2_q
    LRT threshold and the BIC with ln(n_eff) falls, the drop itself beats the misfit's roughness
    (roughness_allowance: both fits are minima of a jittering function); and whether the misfit
    after is at the noise level."""
    q = len(cand.params)
    n_eff = max(th.correlation_factor * n, 2.0)  # sum_o n_o f_o: the same for the pooled and the own factors
    drop = base.chi2 - cand.chi2
    drop_eff = effective_drop(base, cand, th)
    dbic_eff = drop_eff - q * math.log(n_eff)
    rough = roughness_allowance(th.objective_noise, base.evaluations, cand.evaluations)
    significant = bool(drop_eff > th.lrt[q] and dbic_eff > 0 and drop > rough)
    return {
        "delta_chi2_effective": num_or_none(drop_eff),
        "delta_bic_effective": num_or_none(dbic_eff),
        "roughness_allowance": rough,
        "beats_roughness": bool(drop > rough),
        "significant": significant,
        "explains": bool(significant and cand.chi2 <= th.noise[q]),
    }


def effective_drop(base: Fit, cand: Fit, th: Thresholds) -> float:
    """The candidate's chi2 drop counted with n_eff/n: each observable's term with its own factor where the
    thresholds hold them (theory.md 5.4 (i)), else the whole drop with the pooled one."""
    if not th.observable_factors or not math.isfinite(cand.chi2):
        return th.correlation_factor * (base.chi2 - cand.chi2)
    return sum(f * (base.chi2_terms[k] - cand.chi2_terms[k]) for k, f in th.observable_factors.items())


def observable_chi2(mset: MeasurementSet, fit: Fit, sigma_num: SigmaMap) -> dict[str, float]:
    """Per observable, the fit's chi2 with the measurement and lattice sigma only, at its own time origin
    (compare's chi2/n times n): diagonal, without the limit's GCI profile (whose amplitude each fit sets for
    itself, so that a trade between observables can hide in it). Empty for a fit without a run."""
    if fit.run is None or fit.run.failed:
        return {}
    mets = (observable_metrics(fit.run, mset, obs, fit.t0_s, sigma_num) for obs in mset.observables)
    return {m.kind: m.chi2_per_n * m.n for m in mets}


def worsened(
    mset: MeasurementSet, base: Fit, best: Fit, sigma_num: SigmaMap, factors: Mapping[str, float]
) -> dict[str, float]:
    """Per observable, how much more misfit the candidate leaves than the base (observable_chi2), counted
    with that observable's n_eff/n (factors: Thresholds.factors) like a drop (theory.md 5.4 (v)): negative
    where it fits better."""
    b, c = observable_chi2(mset, base, sigma_num), observable_chi2(mset, best, sigma_num)
    return {k: factors[k] * (c[k] - b[k]) for k in b if k in c}


def trade(worse: Mapping[str, float] | None, lrt: float) -> tuple[str, float] | None:
    """The observable the candidate fits worse than the base by more than the threshold of a drop, and
    by how much (the largest), else None. A candidate that buys its drop on one observable with a rise
    on another may compensate for an effect outside the library (bed slip for a thickness-dependent
    yield on the grid-made sets) - or carry a numerical error of its own point that the GCI profile
    rightly excuses (bed slip on the SPH-made bed-slip set of 2026-12-17): a veto by default since the
    second draws of docs/continuum.md section 19 (without_trades), a caution with settings.trades = "caution"
    (theory.md 5.4 (v))."""
    if not worse:
        return None
    kind = max(worse, key=lambda k: worse[k])
    return (kind, worse[kind]) if worse[kind] > lrt else None


def without_trades(
    base: Fit, candidates: list[Fit], n: int, th: Thresholds, rises: Mapping[str, Mapping[str, float]]
) -> tuple[list[Fit], str]:
    """settings.trades = "veto": the candidates less those that would explain the data only by fitting an
    observable worse than the base by more than the drop's threshold (trade on their rises, worsened), and a
    sentence naming those (docs/continuum.md 19: such a candidate stands in for another effect)."""
    kept, said = [], []
    for c in candidates:
        lrt = th.lrt[len(c.params)]
        traded = trade(rises.get(str(c.effect)), lrt)
        if traded is not None and evidence(base, c, n, th)["explains"]:
            said.append(
                f"{c.effect} would explain the misfit only by fitting the {traded[0]} worse than the base model "
                f"(chi2 there rises by {traded[1]:.1f} effective, above the threshold {lrt:.1f} of a drop), so it "
                f"is taken for no explanation"
            )
        else:
            kept.append(c)
    return kept, "; ".join(said)


def decide(
    base: Fit,
    candidates: list[Fit],
    n: int,
    th: Thresholds,
    worse: Mapping[str, float] | None = None,
    judged: bool = True,
    vetoed: str = "",
) -> tuple[str | None, str]:
    """The verdict and a sentence saying why; `worse`: the best candidate's rise per observable (worsened),
    which adds a caution to a named effect when it exceeds the threshold of a drop (trade). `judged`: False
    when no fit was judged at its own point (--quick): a drop on a base that already fits at the noise
    level is then reported, not named (unjudged_drop). `vetoed`: without_trades' sentence on the candidates
    it left out of `candidates`, said after the verdict's own."""
    verdict, reason = _decide(base, candidates, n, th, worse, judged, bool(vetoed))
    return verdict, reason + ("; " + vetoed if vetoed else "")


def _decide(
    base: Fit,
    candidates: list[Fit],
    n: int,
    th: Thresholds,
    worse: Mapping[str, float] | None,
    judged: bool,
    vetoed: bool,
) -> tuple[str | None, str]:
    at_noise = base.chi2 <= th.noise_base
    state = (
        f"the base model fits at the noise level (chi2 = {base.chi2:.1f} <= {th.noise_base:.1f}, n = {n})"
        if at_noise
        else f"the base model fails (chi2 = {base.chi2:.1f} > {th.noise_base:.1f}, n = {n})"
    )
    if not candidates:
        return None, state + ("; no candidate explains it without a trade" if vetoed else "; no candidate was tried")
    best = candidates[0]
    ev = evidence(base, best, n, th)
    q = len(best.params)
    if ev["explains"] and at_noise and not judged:
        return None, unjudged_drop(state, best, ev, th)
    if ev["explains"]:
        traded = trade(worse, th.lrt[q])
        caution = (
            ""
            if traded is None
            else f"; caution: it fits the {traded[0]} worse than the base model (chi2 there rises by "
            f"{traded[1]:.1f} effective, above the threshold {th.lrt[q]:.1f} of a drop, with the measurement and "
            f"lattice sigma only): it may stand in for an effect outside the library, or its own point's "
            f"numerical error may differ; a finer model resolution would tell"
        )
        close = rivals(base, candidates, n, th)
        tie = "".join(
            f"; {c.effect} fits almost as well (chi2 {c.chi2:.1f}, within the tie allowance "
            f"{rival_allowance(best, c, th):.1f} of the misfit's roughness and the judged points' lattice noise): "
            f"these data barely separate the two"
            for c in close
        )
        return best.effect, (
            f"adding {best.effect} lowers chi2 from {base.chi2:.1f} to {best.chi2:.1f} (noise level "
            f"{th.noise[q]:.1f}); the drop counts as {ev['delta_chi2_effective']:.1f} with "
            f"{th.factor_text()} (threshold {th.lrt[q]:.1f}), "
            f"BIC falls by {ev['delta_bic_effective']:.1f} and the drop beats the misfit's "
            f"roughness allowance {ev['roughness_allowance']:.1f}" + tie + caution
        )
    if ev["significant"]:
        return None, (
            f"{state}; the best candidate {best.effect} lowers it to {best.chi2:.1f}, still above the noise "
            f"level {th.noise[q]:.1f}: no candidate {_tried(candidates)} explains the misfit"
        )
    return None, (
        f"{state}; no candidate reduces the misfit significantly (best {best.effect}: drop "
        f"{base.chi2 - best.chi2:.1f}, effective {ev['delta_chi2_effective']:.1f} with "
        f"{th.factor_text()}, thresholds {th.lrt[q]:.1f} effective and "
        f"{ev['roughness_allowance']:.1f} for the misfit's roughness)"
        + ("" if at_noise else ": no candidate explains it")
    )


def _tried(candidates: list[Fit]) -> str:
    """How the verdict names the candidates tried: "in the library", or with a plug-in among them, not so."""
    if all(c.effect in BUILT_IN for c in candidates):
        return "in the library"
    return "tried (the plug-ins' included)"


def unjudged_drop(state: str, best: Fit, ev: Mapping[str, Any], th: Thresholds) -> str:
    """Why a preview (no fit judged at its own point) names nothing on a base at the noise level: its drop
    may be the candidate's interpolated numerical correction, which only a judged point tells from an
    effect (the controls' previews named bed slip this way, docs/continuum.md section 15)."""
    q = len(best.params)
    return (
        f"{state}; {best.effect} would lower it to {best.chi2:.1f}, a drop counting as "
        f"{ev['delta_chi2_effective']:.1f} (threshold {th.lrt[q]:.1f}), but with no fit judged at its own point "
        f"(--quick) a drop on a base that already fits may be the numerical correction's, not an effect: the "
        f"full diagnosis tells"
    )


EDGE_FRACTION = 0.02  # a fitted parameter this close (of its searched range) to a bound away from off sits at it


def search_edge(fit: Fit, params: Sequence[Param]) -> list[dict[str, float | str]]:
    """The fit's parameters that sit at a bound of their searched range other than off (search_params): the
    data ask for more of the effect than the range allows, the sign of an effect it may stand in for (bed
    slip pinned at its lowest ratio on an entrainment set)."""
    out: list[dict[str, float | str]] = []
    for p in params:
        value = fit.params.get(p.name)
        if value is None or not p.upper > p.lower:
            continue
        end = range_end(value, p.lower, p.upper, EDGE_FRACTION)
        bound = p.lower if end == "lower" else p.upper
        if end and bound != p.off:
            out.append({"param": p.name, "value": value, "bound": bound, "lower": p.lower, "upper": p.upper})
    return out


def range_end(value: float, lower: float, upper: float, fraction: float) -> str:
    """ "lower" or "upper" when value lies within fraction x (upper - lower) of that end of its searched range,
    else "": a fit there may want a value beyond it (the flume's search_edge, the site's SiteFit.edge)."""
    tol = fraction * (upper - lower)
    if abs(value - lower) <= tol:
        return "lower"
    return "upper" if abs(upper - value) <= tol else ""


def edge_sentence(effect: str, edges: Sequence[Mapping[str, Any]]) -> str:
    """The reason's clause for a best candidate at the edge of its searched range."""
    at = "; ".join(f"{e['param']} = {e['value']:.4g} in [{e['lower']:.4g}, {e['upper']:.4g}]" for e in edges)
    return (
        f"{effect} is fitted at the edge of its searched range ({at}): the misfit asks for more of it than the "
        f"range allows, so it may stand in for an effect it does not describe"
    )


AFFORDABLE_REFINEMENT = 16.0  # levels finer than the finest / this are not worth proposing
DOMINANCE_FACTOR = (
    2.0  # the model's own error dominates if this many times its sigma brings the base to the noise level
)


def numerical_dominance(
    mset: MeasurementSet, base: Fit, sigma_num: SigmaMap, limit: Limit, noise_chi2: float
) -> dict[str, Any]:
    """Whether the model's own numerical uncertainty could account for a failing base fit: the base
    misfit with that uncertainty DOMINANCE_FACTOR times larger (noise and GCI) falls to the noise level.
    Per observable (RMS over its points) the misfit, the numerical and measurement sigma, and the
    spacing at which the limit's GCI, falling as i^p from its finest level, would drop to half the
    measurement sigma: the resolution that settles it."""
    rows: dict[str, Any] = {}
    for obs in mset.observables:
        resid = predict(base.run, obs, base.t0_s) - obs.value_m if base.run is not None else np.full(obs.n, math.nan)
        meas = float(np.sqrt(np.mean(obs.sigma_m**2)))
        gci = float(np.sqrt(np.mean(limit.sigma_on(obs.kind, obs.axis) ** 2)))
        p = limit.order[obs.kind]
        need = limit.spacings_m[0] * min((0.5 * meas / gci) ** (1.0 / p), 1.0) if gci > 0 else limit.spacings_m[0]
        prof = np.atleast_2d(sigma_num.get(obs.kind + SYSTEMATIC, np.zeros(obs.n)))
        num = np.sqrt(sigma_num.get(obs.kind, np.zeros(obs.n)) ** 2 + np.sum(prof**2, axis=0))
        rows[obs.kind] = {
            "misfit_rms_m": float(np.sqrt(np.mean(resid**2))),
            "numerical_sigma_rms_m": float(np.sqrt(np.mean(num**2))),
            "measurement_sigma_rms_m": meas,
            "limit_gci_rms_m": gci,
            "spacing_needed_m": need,
        }
    inflated = {k: DOMINANCE_FACTOR * v for k, v in sigma_num.items()}
    c2 = chi2(base.run, mset, base.t0_s, inflated) if base.run is not None else math.inf
    dominates = bool(c2 <= noise_chi2)
    need = min(r["spacing_needed_m"] for r in rows.values())
    worst = max(rows, key=lambda k: rows[k]["numerical_sigma_rms_m"] / max(rows[k]["misfit_rms_m"], 1e-12))
    sentence = (
        f"with the model's own numerical uncertainty taken {DOMINANCE_FACTOR:g} times larger the base misfit "
        f"falls to chi2 = {c2:.1f}, at the noise level ({worst}: numerical sigma "
        f"{1000 * rows[worst]['numerical_sigma_rms_m']:.1f} mm against a misfit of "
        f"{1000 * rows[worst]['misfit_rms_m']:.1f} mm RMS), so the failure may be the model's discretisation, "
        f"not missing physics; "
        + (
            f"a continuum limit with levels down to i = {1000 * need:.2g} mm (now {1000 * limit.spacings_m[0]:g} mm) "
            f"would bring its uncertainty below half the measurement sigma and settle it"
            if need >= limit.spacings_m[0] / AFFORDABLE_REFINEMENT
            else f"at the observed order that would take levels down to i = {1000 * need:.2g} mm, far below what "
            f"SPH can afford (now {1000 * limit.spacings_m[0]:g} mm): a better-converging discretisation "
            f"of this observable is needed to settle it"
        )
    )
    return {
        "dominates": dominates,
        "chi2_with_inflated_sigma": num_or_none(c2),
        "per_observable": rows,
        "spacing_needed_m": need,
        "sentence": sentence,
    }
