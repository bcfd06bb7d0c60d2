"""pysph2d.diagnose.evidence: the decision (noise level, significance, ties, trades, dominance) on made-up fits."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.stats import chi2 as chi2_dist

from pysph2d.compare import ModelRun
from pysph2d.diagnose import Fit, decide, thresholds
from pysph2d.diagnose.evidence import (
    NOISE_Z,
    chi2_quantile,
    rival_allowance,
    rivals,
    roughness_allowance,
    tie_allowance,
)
from pysph2d.measurements import load_measurements
from tests.diagnose.helpers import _set


@pytest.fixture(scope="module", autouse=True)
def _one_thread(one_thread):
    """Many tiny runs: OpenMP threads only cost time here (conftest.one_thread)."""


def test_decide_rules():
    """The decision in isolation: noise level, significance and BIC, on made-up fits."""
    n = 100
    th = thresholds(n, [1])
    assert th.correlation_factor == 1.0
    base = Fit(None, {}, 1.0, 1.0, 0.0, 400.0, 1)
    good = Fit("a", {"p": 1.0}, 1.0, 1.0, 0.0, 90.0, 1)
    partial = Fit("b", {"p": 1.0}, 1.0, 1.0, 0.0, 300.0, 1)
    assert decide(base, [good, partial], n, th)[0] == "a"
    assert decide(base, [partial], n, th)[0] is None  # better, but not at the noise level
    fine_base = Fit(None, {}, 1.0, 1.0, 0.0, 95.0, 1)
    assert decide(fine_base, [Fit("a", {"p": 1.0}, 1.0, 1.0, 0.0, 93.0, 1)], n, th)[0] is None
    # a large drop counts even when the base model passes the (weak) global chi2 test
    assert decide(fine_base, [Fit("a", {"p": 1.0}, 1.0, 1.0, 0.0, 60.0, 1)], n, th)[0] == "a"
    tiny = Fit("c", {"p": 1.0}, 1.0, 1.0, 0.0, 400.0 - 3.0, 1)
    assert decide(base, [tiny], n, th)[0] is None  # a drop below the LRT threshold
    assert math.isclose(th.lrt[1], 6.635, rel_tol=1e-3)  # theory.md 5.4 (i)
    assert math.isclose(th.noise[1], chi2_dist.ppf(0.99, n - 4), rel_tol=1e-12)  # uncorrelated: the quantile
    five = thresholds(n, [1] * 5).lrt[1]  # the best of five chi2_1 drops ...
    assert math.isclose(1.0 - chi2_dist.cdf(five, 1) ** 5, 0.01, rel_tol=1e-9)  # ... exceeds it 1 % of the time
    wide = thresholds(n, [1], 0.25).noise[1]  # n_eff = n/4: twice the excess
    assert math.isclose(wide - (n - 4), 2.0 * (th.noise[1] - (n - 4)), rel_tol=1e-12)
    jitter = th.with_objective_noise(100.0)  # a misfit that jitters by 100 ...
    assert decide(base, [good], n, jitter)[0] is None  # ... makes a 310 drop luck
    th = replace(th, correlation_factor=0.02)  # a strongly correlated misfit ...
    assert decide(base, [Fit("a", {"p": 1.0}, 1.0, 1.0, 0.0, 150.0, 1)], n, th)[0] is None  # ... weighs less


def test_a_candidate_that_trades_one_observable_for_another_is_named_with_a_caution():
    """theory.md 5.4 (v): a candidate that explains the data by the chi2 rules but fits one observable worse
    than the base by more than the threshold of a drop (counted with n_eff/n) is named with a caution that
    names the observable; a rise below it, or a better fit everywhere, adds none. Made-up fits and rises."""
    n = 100
    th = thresholds(n, [1])
    base = Fit(None, {}, 1.0, 1.0, 0.0, 400.0, 1)
    good = Fit("a", {"p": 1.0}, 1.0, 1.0, 0.0, 90.0, 1)
    for worse in ({"tip": -300.0, "width": -10.0}, {"tip": -300.0, "width": th.lrt[1] - 0.1}):
        verdict, reason = decide(base, [good], n, th, worse)
        assert verdict == "a" and "caution" not in reason
    verdict, reason = decide(base, [good], n, th, {"tip": -300.0, "width": th.lrt[1] + 0.1, "deposit": 1.0})
    assert verdict == "a"
    assert "caution: it fits the width worse than the base model" in reason
    assert decide(base, [Fit("b", {"p": 1.0}, 1.0, 1.0, 0.0, 300.0, 1)], n, th, {"width": 50.0})[0] is None


def test_with_trades_vetoed_a_candidate_that_trades_is_no_explanation():
    """settings.trades = "veto" (docs/continuum.md 19): the best candidate explains the data but fits the width
    worse than the base by more than the drop's threshold, so it is left out and the verdict goes to the next
    that explains without a trade; with none left the verdict is "none". Made-up fits and rises."""
    from pysph2d.diagnose.evidence import without_trades

    n = 100
    th = thresholds(n, [1, 1])
    base = Fit(None, {}, 1.0, 1.0, 0.0, 400.0, 1)
    a, b = Fit("a", {"p": 1.0}, 1.0, 1.0, 0.0, 90.0, 1), Fit("b", {"p": 1.0}, 1.0, 1.0, 0.0, 95.0, 1)
    rises = {"a": {"tip": -300.0, "width": th.lrt[1] + 5.0}, "b": {"tip": -290.0, "width": 1.0}}
    kept, said = without_trades(base, [a, b], n, th, rises)
    assert kept == [b] and "a would explain the misfit only by fitting the width worse" in said
    verdict, reason = decide(base, kept, n, th, rises["b"], vetoed=said)
    assert verdict == "b" and reason.endswith("so it is taken for no explanation")
    assert decide(base, [a, b], n, th, rises["a"])[0] == "a"  # the caution's decision: a, with a caution
    kept, said = without_trades(base, [a], n, th, rises)
    verdict, reason = decide(base, kept, n, th, {}, vetoed=said)
    assert verdict is None and "no candidate explains it without a trade" in reason
    poor = Fit("c", {"p": 1.0}, 1.0, 1.0, 0.0, 399.0, 1)  # a candidate that explains nothing is not vetoed
    assert without_trades(base, [poor], n, th, {"c": {"width": 50.0}}) == ([poor], "")


def test_the_rise_of_an_observable_is_its_diagonal_chi2_change():
    """worsened by hand: a base whose tip is 6 mm off (sigma 3 mm: chi2 4 per point) and whose width is
    exact, a candidate the other way round with the width 3 mm off (1 per point): the tip falls by 4 n,
    the width rises by n, both times n_eff/n. The GCI profile, which each fit would scale for itself,
    does not enter (it would absorb a width offset along it)."""
    from pysph2d.diagnose.evidence import observable_chi2, worsened
    from pysph2d.measurements import Observable

    t = np.linspace(0.0, 2.0, 21)
    s = np.linspace(0.0, 1.0, 11)
    tip, width = 0.5 * t, 0.3 + 0.0 * t
    obs = [
        Observable("tip", "tip.csv", t, tip, np.full(21, 0.003)),
        Observable("width", "w.csv", t, width, np.full(21, 0.003)),
    ]
    mset = replace(load_measurements(_set("control_none")), observables=tuple(obs))

    def fit(effect: str | None, dtip: float, dwidth: float) -> Fit:
        run = ModelRun(t, tip + dtip, width + dwidth, 0 * t, s, 0 * s, 0.86)
        return Fit(effect, {}, 1.0, 1.0, 0.0, 0.0, 1, run)

    base, cand = fit(None, 0.006, 0.0), fit("a", 0.0, 0.003)
    assert observable_chi2(mset, base, {}) == pytest.approx({"tip": 4.0 * 21, "width": 0.0})
    flat = {"width:systematic": np.full((1, 21), 0.01)}  # ignored: diagonal only
    factors = {"tip": 0.5, "width": 0.5}
    assert worsened(mset, base, cand, flat, factors) == pytest.approx({"tip": -0.5 * 4 * 21, "width": 0.5 * 21})
    own = worsened(mset, base, cand, flat, {"tip": 0.25, "width": 0.75})  # each observable's own factor
    assert own == pytest.approx({"tip": -0.25 * 4 * 21, "width": 0.75 * 21})


def test_a_near_tie_is_named_but_flagged():
    """Two candidates that both explain the data, within the roughness's tie allowance of each other:
    the verdict names the better one and says the data barely separate them."""
    n = 100
    th = thresholds(n, [1, 1]).with_objective_noise(5.0)
    base = Fit(None, {}, 1.0, 1.0, 0.0, 400.0, 30)
    a, b, c = (Fit(e, {"p": 1.0}, 1.0, 1.0, 0.0, chi2, 30) for e, chi2 in (("a", 90.0), ("b", 95.0), ("c", 120.0)))
    allowance = tie_allowance(5.0, 30, 30)
    assert 5.0 < allowance < 30.0  # about 8 for these numbers
    assert [f.effect for f in rivals(base, [a, b, c], n, th)] == ["b"]
    verdict, reason = decide(base, [a, b, c], n, th)
    assert verdict == "a" and "b fits almost as well" in reason and "c fits" not in reason
    assert rivals(base, [a, b], n, th.with_objective_noise(0.0)) == []  # no jitter: 5 apart is apart


def test_judged_points_whose_chi2_differ_within_their_lattice_noise_are_a_tie():
    """Two judged candidates 1.8 apart, both at the noise level (as in the detectability table's Coulomb
    2.5 deg row: drag 190.1, Coulomb 191.9, noise level 207.6), on a smooth misfit: with each judged
    chi2's lattice noise 5 the difference is within NOISE_Z times the spread of the difference and the
    verdict says the data barely separate them; with no lattice noise they are apart."""
    n = 152
    th = thresholds(n, [1] * 5).with_objective_noise(0.0)
    base = Fit(None, {}, 1.0, 1.0, 0.0, 308.9, 30, chi2_sd=5.0)
    drag, coulomb = (
        Fit(e, {"p": 1.0}, 1.0, 1.0, 0.0, c2, 30, chi2_sd=5.0) for e, c2 in (("drag", 180.1), ("coulomb", 181.9))
    )
    assert rival_allowance(drag, coulomb, th) == pytest.approx(NOISE_Z * math.hypot(5.0, 5.0))
    verdict, reason = decide(base, [drag, coulomb], n, th)
    assert verdict == "drag" and "coulomb fits almost as well" in reason
    apart = [replace(f, chi2_sd=0.0) for f in (drag, coulomb)]
    assert rivals(replace(base, chi2_sd=0.0), apart, n, th) == []


def test_roughness_allowance_grows_with_the_jitter_and_the_extra_evaluations():
    assert roughness_allowance(0.0, 24, 24) == 0.0
    a = roughness_allowance(10.0, 24, 24)
    assert roughness_allowance(20.0, 24, 24) == pytest.approx(2 * a)
    assert roughness_allowance(10.0, 24, 200) > a  # more tries, more luck
    assert 15.0 < a < 25.0  # about 1.9 sigma for 24 + 24 tries


def test_numerical_dominance_names_the_spacing_that_would_settle_it():
    """A base misfit that twice the numerical sigma would cover is flagged as the model's own error; the spacing
    is where the limit's GCI, falling as i^p from its finest level, reaches half the measurement sigma."""
    from pysph2d.convergence import Limit
    from pysph2d.diagnose import Fit, numerical_dominance
    from pysph2d.measurements import MeasurementSet, Observable

    t = np.linspace(0.0, 1.0, 11)
    obs = Observable("tip", "tip.csv", t, 0.5 * t, np.full(t.size, 0.003))
    mset = MeasurementSet(
        "m",
        "",
        {"density": 1600.0, "yield_stress": 20.0, "viscosity": 0.05},
        {"density": 0.1, "yield_stress": 0.1, "viscosity": 0.1},
        (obs,),
        None,
    )  # type: ignore[arg-type]
    s = np.linspace(0.0, 0.1, 5)
    run = ModelRun(t, 0.5 * t + 0.02, 0 * t, 0 * t, s, 0 * s, 0.86)  # misfit 20 mm everywhere
    lim = Limit(
        run,
        {"tip": np.full(t.size, 0.012), "width": 0 * t, "deposit": 0 * s},
        {"tip": 1.0, "width": 1.0, "deposit": 1.0},
        {"tip": 1.0, "width": 1.0, "deposit": 1.0},
        {"tip": np.full((1, t.size), 0.012)},
        (0.00125, 0.0025),
        (run, run),
    )
    base = Fit(None, {}, 1.0, 1.0, 0.0, 500.0, 10, run)
    # misfit 20 mm, measurement sigma 3 mm: chi2 = 11 x (20/3)^2 = 489 with no numerical sigma
    noise = 11 + 3 * math.sqrt(22)  # a noise level for 11 points
    out = numerical_dominance(mset, base, {"tip": np.full(t.size, 0.012)}, lim, noise)
    assert out["dominates"] and "i = " in out["sentence"]  # 2 x 12 mm covers a 20 mm misfit
    assert out["spacing_needed_m"] == pytest.approx(0.00125 * 0.0015 / 0.012)
    quiet = numerical_dominance(mset, base, {"tip": np.full(t.size, 0.002)}, lim, noise)
    assert not quiet["dominates"]


def test_chi2_quantile_is_scipy_stats_chi2_ppf():
    """evidence's own chi2 quantile (scipy.special, so that a diagnosis does not import scipy.stats)
    equals scipy.stats.chi2.ppf bit for bit at the levels the decision uses (99 %, Sidak-corrected
    for 1..40 candidates) and a few more, nu = 1..300 and large."""
    levels = [0.5, 0.9, 0.95, 0.99, 0.999] + [(1.0 - 0.01) ** (1.0 / m) for m in range(1, 41)]
    for nu in [*range(1, 301), 1000, 20000]:
        for p in levels:
            assert chi2_quantile(p, nu) == float(chi2_dist.ppf(p, nu)), (p, nu)


def test_an_unjudged_drop_on_a_base_at_the_noise_level_is_reported_not_named():
    """With no fit judged at its own point (--quick) a candidate that explains the data by the chi2 rules is
    not named when the base already fits at the noise level: the reason gives its drop and says the full
    diagnosis tells. A failing base, or judged fits, keep the named verdict. Made-up fits."""
    n = 100
    th = thresholds(n, [1])
    good = Fit("a", {"p": 1.0}, 1.0, 1.0, 0.0, 70.0, 1)
    fitting = Fit(None, {}, 1.0, 1.0, 0.0, th.noise_base - 1.0, 1)
    assert th.noise_base - 1.0 - 70.0 > th.lrt[1]  # the drop alone would name "a"
    assert decide(fitting, [good], n, th)[0] == "a"
    verdict, reason = decide(fitting, [good], n, th, judged=False)
    assert verdict is None
    assert "the base model fits at the noise level" in reason and "a would lower it to 70.0" in reason
    assert "the full diagnosis tells" in reason
    failing = Fit(None, {}, 1.0, 1.0, 0.0, th.noise_base + 50.0, 1)
    assert decide(failing, [good], n, th, judged=False)[0] == "a"


def test_a_failing_verdict_does_not_call_a_plugin_candidate_part_of_the_library():
    """A plug-in that lowers the misfit without reaching the noise level was "no candidate in the library
    explains the misfit": the user's own effect was tried and is no library effect. With built-ins only
    the sentence still says "in the library" (an effect outside it may be missing)."""
    n = 100
    th = thresholds(n, [1])
    base = Fit(None, {}, 1.0, 1.0, 0.0, 400.0, 1)
    plugin = Fit("my_entrainment", {"rate_per_m": 0.9}, 1.0, 1.0, 0.0, 300.0, 1)
    builtin = Fit("bed_slip", {"ratio": 0.05}, 1.0, 1.0, 0.0, 300.0, 1)
    verdict, reason = decide(base, [plugin, builtin], n, th)
    assert verdict is None and "still above the noise level" in reason
    assert "in the library" not in reason and "plug-ins' included" in reason
    assert "no candidate in the library explains the misfit" in decide(base, [builtin], n, th)[1]


def test_a_best_candidate_pinned_at_its_searched_bound_is_said_to_be():
    """Bed slip fitted at its lowest ratio (0.05) on an entrainment set read as any other fit: nothing said
    that the misfit asked for more slip than the range allows, the sign of a stand-in."""
    from pysph2d.diagnose.evidence import EDGE_FRACTION, edge_sentence, search_edge
    from pysph2d.effects import Param

    ratio = (Param("ratio", "", 0.05, 1.0, 1.0, "", probe=0.5),)
    pinned = Fit("bed_slip", {"ratio": 0.05}, 1.0, 1.0, 0.0, 1667.0, 1)
    edges = search_edge(pinned, ratio)
    assert [(e["param"], e["bound"]) for e in edges] == [("ratio", 0.05)]
    inside = 0.05 + 2 * EDGE_FRACTION * 0.95  # twice the edge band inside the range
    assert search_edge(replace(pinned, params={"ratio": inside}), ratio) == []
    assert search_edge(replace(pinned, params={"ratio": 1.0}), ratio) == []  # at off: no effect, not an edge
    text = edge_sentence("bed_slip", edges)
    assert "bed_slip is fitted at the edge of its searched range (ratio = 0.05 in [0.05, 1])" in text
    signed = (Param("tilt_deg", "deg", -5.0, 5.0, 0.0, "", probe=1.0),)  # both bounds away from off
    low = Fit("tilt", {"tilt_deg": -5.0}, 1.0, 1.0, 0.0, 10.0, 1)
    assert [e["bound"] for e in search_edge(low, signed)] == [-5.0]


def _ramp_fits(slope_m_s: float) -> tuple:
    """Made-up tip and width series (21 points, sigma 3 mm): the base's tip residual a smooth ramp slope t (lag-1
    correlation 0.857), its width residual alternating (correlation clipped to 0); the candidate "a" removes
    the tip's misfit only. The set, the two fits and the times."""
    from pysph2d.compare import chi2 as total_chi2
    from pysph2d.measurements import Observable

    t = np.linspace(0.0, 2.0, 21)
    s = np.linspace(0.0, 1.0, 11)
    tip, width = 0.5 * t, 0.3 + 0.0 * t
    sig = np.full(21, 0.003)
    mset = replace(
        load_measurements(_set("control_none")),
        observables=(Observable("tip", "tip.csv", t, tip, sig), Observable("width", "w.csv", t, width, sig)),
    )
    alternating = 0.003 * (-1.0) ** np.arange(21)
    base_run = ModelRun(t, tip + slope_m_s * t, width + alternating, 0 * t, s, 0 * s, 0.86)
    best_run = ModelRun(t, tip, width + alternating, 0 * t, s, 0 * s, 0.86)
    base = Fit(None, {}, 1.0, 1.0, 0.0, total_chi2(base_run, mset, 0.0, {}), 1, base_run)
    best = Fit("a", {"p": 1.0}, 1.0, 1.0, 0.0, total_chi2(best_run, mset, 0.0, {}), 1, best_run)
    return mset, base, best, t


def test_per_observable_records_each_terms_and_its_own_factor():
    """The diagnosis JSON's per-observable record (not used by the decision): the chi2 terms sum to compare.chi2
    bit for bit, and the drop discounted by each observable's own n_eff/n is counted by hand. Made-up runs: the
    base's tip residual a smooth ramp (its lag-1 correlation 0.857 for 21 points), its width residual
    alternating (correlation -1, clipped to 0); the candidate removes the tip's misfit only."""
    from pysph2d.diagnose.evidence import base_correlations, per_observable

    mset, base, best, t = _ramp_fits(0.001)
    rec = per_observable(mset, base, best, {}, base_correlations(mset, base, {}))
    assert rec["chi2_base_sum"] == base.chi2 and rec["chi2_best_sum"] == best.chi2
    tip_rec, width_rec = rec["observables"]["tip"], rec["observables"]["width"]
    ramp = t - t.mean()
    rho = float(ramp[1:] @ ramp[:-1] / (ramp @ ramp))
    assert rho == pytest.approx(0.857, abs=1e-3)
    assert tip_rec["rho_base"] == pytest.approx(rho) and width_rec["rho_base"] == 0.0
    drop_tip = float(np.sum((0.001 * t / 0.003) ** 2))
    assert tip_rec["chi2_base"] - tip_rec["chi2_best"] == pytest.approx(drop_tip)
    assert width_rec["chi2_base"] == width_rec["chi2_best"] == pytest.approx(21.0)
    assert rec["drop_effective_own_factors"] == pytest.approx(drop_tip * (1 - rho) / (1 + rho))  # the tip's own
    no_run = Fit(None, {}, 1.0, 1.0, 0.0, 0.0, 1)
    assert per_observable(mset, no_run, None, {}, base_correlations(mset, no_run, {})) == {}


def test_a_drop_in_one_correlated_observable_counts_with_that_observables_own_factor():
    """theory.md 5.4 (i), settings.drop_factors = "own": a candidate that removes a smooth ramp from the tip
    only (lag-1 correlation 0.857: n_eff/n 0.077) while the width's residuals are uncorrelated (n_eff/n 1)
    drops chi2 by 28.7. One pooled factor (0.538, the mean of the two) counts that as 15.4, above the 6.6 of
    one candidate, and names it; the tip's own factor counts it as 2.2, and nothing is named. With equal
    factors the own count is the pooled one."""
    from pysph2d.diagnose.evidence import base_correlations, effective_drop, pooled_factor
    from pysph2d.diagnose.runner import own_drop_factors

    mset, base, best, t = _ramp_fits(0.003)
    n = mset.n_points
    rho = base_correlations(mset, base, {})
    pooled = thresholds(n, [1], pooled_factor(mset, rho))
    drop = base.chi2 - best.chi2
    assert drop == pytest.approx(28.7) and pooled.correlation_factor == pytest.approx(0.538, abs=1e-3)
    assert decide(base, [best], n, pooled)[0] == "a"
    own = own_drop_factors(mset, base, [best], {}, pooled, rho)
    assert own.observable_factors == pytest.approx({"tip": 0.0769, "width": 1.0}, abs=1e-4)
    assert effective_drop(base, best, own) == pytest.approx(0.0769 * drop, abs=1e-3)
    verdict, reason = decide(base, [best], n, own)
    assert verdict is None and "each observable's own n_eff/n (tip 0.08, width 1.00)" in reason
    even = own.with_observable_factors({"tip": 0.538, "width": 0.538})
    assert effective_drop(base, best, replace(even, correlation_factor=0.538)) == pytest.approx(0.538 * drop)


@pytest.mark.parametrize(("field", "value"), [("drop_factors", "median"), ("trades", "ignore")])
def test_a_decision_rule_that_does_not_exist_is_refused(field, value):
    from pysph2d.diagnose import FitSettings, diagnose
    from pysph2d.errors import CaseError

    with pytest.raises(CaseError, match=f"settings.{field}"):
        diagnose(_set("control_none"), settings=FitSettings(**{field: value}))
