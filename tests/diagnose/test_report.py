"""pysph2d.diagnose.report: Diagnosis.to_json (its verdict block) and write_json on hand-made fits."""

import json
import math

import numpy as np
import pytest

from pysph2d.diagnose import Fit, thresholds
from pysph2d.diagnose.report import Diagnosis, write_json
from pysph2d.measurements import MeasurementSet, Observable

N = 100  # measured points


def _mset() -> MeasurementSet:
    t = np.linspace(0.0, 1.0, N)
    obs = Observable("tip", "tip.csv", t, 0.1 * t, np.full(N, 0.003))
    return MeasurementSet("hand", "", {}, {}, (obs,), None)  # type: ignore[arg-type]


BASE = Fit(None, {}, 1.0, 1.0, 0.0, 400.0, 10)
# both explain the data (drop ~310 >> the 99 % LRT threshold 6.6, chi2 ~90 under the noise level ~129 for
# n - 4 = 96 degrees of freedom); b lies 1 above a, within 2.33 sqrt(1^2 + 1^2) = 3.3 of their lattice noise
A = Fit("a", {"p": 1.0}, 1.1, 0.9, 0.01, 90.0, 20, chi2_sd=1.0)
B = Fit("b", {"q": 2.0}, 1.0, 1.0, 0.0, 91.0, 20, chi2_sd=1.0)
C = Fit("c", {"r": 3.0}, 1.0, 1.0, 0.0, 300.0, 20, chi2_sd=1.0)  # better than the base, far from the noise level
BASE_METRICS = {"per_observable": {"tip": {"chi2_per_n": 4.0}}, "where_it_fails": "the tip runs short"}


def _diag(verdict, candidates, after_metrics) -> Diagnosis:
    sigma = {"tip": np.full(N, 0.002)}
    return Diagnosis(_mset(), BASE, candidates, sigma, verdict, "why", thresholds(N, [1]), BASE_METRICS, after_metrics)


def test_no_verdict_leaves_the_base_misfit_and_metrics():
    """With no effect named, the misfit after is the base's (not the best candidate's 90) and metrics_after
    is what after_metrics holds: the runner puts the base's there (runner.left_by); no rivals are listed."""
    verdict = _diag(None, [C, A], BASE_METRICS).to_json()["verdict"]
    assert verdict == {
        "missing_effect": None,
        "misfit_before": 400.0,
        "misfit_after": 400.0,
        "reason": "why",
        "metrics_after": BASE_METRICS,
        "indistinguishable_from": [],
    }


def test_a_named_candidate_gives_its_misfit_and_its_rivals():
    """The verdict names a: the misfit after is a's chi2; b (also at the noise level, criterion within the
    lattice-noise allowance) is indistinguishable from it, c (not at the noise level) is not."""
    after = {"per_observable": {"tip": {"chi2_per_n": 0.9}}, "where_it_fails": ""}
    js = _diag("a", [A, B, C], after).to_json()
    verdict = js["verdict"]
    assert verdict["missing_effect"] == "a"
    assert verdict["misfit_before"] == 400.0 and verdict["misfit_after"] == 90.0
    assert verdict["metrics_after"] == after
    assert verdict["indistinguishable_from"] == ["b"]
    assert [c["effect"] for c in js["candidates"]] == ["a", "b", "c"]
    assert js["candidates"][0]["delta_chi2"] == 310.0
    # BIC = chi2 + p ln n: the base has p = 3, b one parameter more, so its drop is 309 less one ln n
    assert js["candidates"][1]["delta_bic"] == pytest.approx(309.0 - math.log(N), abs=1e-9)
    assert js["base"]["metrics"] == BASE_METRICS and js["n_points"] == N and js["set"] == "hand"


def test_the_numerical_sigma_is_shown_as_one_rms_number():
    """A constant 2 mm profile is 2 mm; a correlated pair of rows 3 and 4 mm is their root-sum-square 5 mm."""
    diag = _diag(None, [], {})
    diag.sigma_num = {"tip": np.full(N, 0.002), "width": np.array([np.full(N, 0.003), np.full(N, 0.004)])}
    js = diag.to_json()
    assert js["numerical_sigma_m"] == {"tip": pytest.approx(0.002, rel=1e-12), "width": pytest.approx(0.005, rel=1e-12)}
    assert np.asarray(js["numerical_sigma_per_point_m"]["width"]).shape == (2, N)


def test_non_finite_misfits_are_null_and_the_json_is_strict(tmp_path):
    """A failed base (chi2 = inf) and a failed candidate (NaN): null in the JSON, never Infinity/NaN."""
    diag = _diag(None, [Fit("d", {"p": 1.0}, 1.0, 1.0, 0.0, math.nan, 3)], {})
    diag.base = Fit(None, {}, 1.0, 1.0, 0.0, math.inf, 3)
    js = diag.to_json()
    assert js["verdict"]["misfit_before"] is None and js["verdict"]["misfit_after"] is None
    assert js["candidates"][0]["misfit"] is None and js["candidates"][0]["delta_chi2"] is None
    json.dumps(js, allow_nan=False)  # raises on inf or NaN
    path = write_json(diag, tmp_path / "sub" / "diagnosis.json")
    assert json.loads(path.read_text())["verdict"]["misfit_before"] is None


def test_the_summary_notes_a_base_fit_whose_tip_has_not_settled_on_a_set_with_a_deposit():
    """The deposit of a flow still moving at the run's end is no deposit at rest: the summary says so for
    a set with a deposit; a settled tip, or a set without a deposit, gets no note."""
    from pysph2d.compare import ModelRun
    from pysph2d.diagnose.report import summary_lines

    t = np.linspace(0.0, 1.0, 5)
    s = np.linspace(0.0, 1.0, N)
    deposit = Observable("deposit", "deposit.csv", s, np.zeros(N), np.full(N, 0.001))
    with_deposit = MeasurementSet("hand", "", {}, {}, (*_mset().observables, deposit), None)  # type: ignore[arg-type]
    z = np.zeros(5)
    for tip, mset, noted in (
        (0.1 * t, with_deposit, True),
        (np.minimum(t, 0.5), with_deposit, False),
        (0.1 * t, _mset(), False),
    ):
        base = Fit(None, {}, 1.0, 1.0, 0.0, 400.0, 10, run=ModelRun(t, tip, z, z, s, np.zeros(N), 0.86))
        diag = Diagnosis(mset, base, [], {}, None, "why", thresholds(N, [1]), BASE_METRICS, BASE_METRICS)
        assert any("still moving at the end of the run" in line for line in summary_lines(diag)) is noted


def test_the_summary_says_when_the_free_yield_stress_still_fails():
    """The line "what it would take: a free yield stress of 8.06 Pa ... gives chi2 = 1550.0" read as a remedy on
    a set whose noise level is 321: it now says it is still above that level (and "at the noise level" when the
    fit reaches it)."""
    from pysph2d.diagnose.report import summary_lines

    def line(at_noise: bool, misfit: float) -> str:
        diag = _diag(None, [], BASE_METRICS)
        diag.info["what_it_would_take"] = {
            "yield_stress_factor": 0.448,
            "yield_stress_pa": 8.06,
            "misfit": misfit,
            "at_noise_level": at_noise,
            "noise_level": 320.9,
            "evaluations": 9,
        }
        return next(x for x in summary_lines(diag) if "what it would take" in x)

    failing = line(False, 1550.0)
    assert "chi2 = 1550.0, still above the noise level 320.9" in failing
    assert "does not explain the misfit either" in failing
    fits = line(True, 300.0)
    assert fits.endswith("chi2 = 300.0 (at the noise level)") and "still above" not in fits
